"""The warm start of the stage processes (pipeline.stages.warm): which command lines are handed over, what the
server is keyed by, and a real server running real stages -- the same bytes, exit codes and error messages as a
cold process, in the caller's directory; a stage process killed mid-run takes its child with it."""
from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.stages import warm

ROOT = Path(__file__).resolve().parents[2]


def test_only_the_plain_stage_command_line_is_handed_over():
    assert warm.stage_argv(["python", "-m", "pipeline.stages.gng", "real"]) == ["gng", "real"]
    assert warm.stage_argv(["/x/python3", "-m", "pipeline.stages.ingest"]) == ["ingest"]
    for argv in (["python", "-X", "importtime", "-m", "pipeline.stages.gng", "real"],   # interpreter options
                 ["python", "-m", "cProfile", "-m", "pipeline.stages.gng"],             # another module first
                 ["python", "-m", "pipeline.stages.warm"], ["python", "-m", "pipeline.stages.profile", "x.yaml"],
                 ["python", "-c", "from pipeline.stages.warm import serve"], ["pytest", "-q"],
                 ["python", "-m", "pipeline.stages.a.b"], ["python"]):
        assert warm.stage_argv(argv) is None, argv


def test_the_key_follows_the_environment_and_the_sources_but_not_dvcs_per_stage_variables(monkeypatch):
    env = {"PATH": "/usr/bin", "HOME": "/root"}
    k = warm.server_key(env)
    assert warm.server_key(dict(env, DVC_STAGE="ingest", DVC_ROOT="/r", PYTEST_CURRENT_TEST="t")) == k
    assert warm.server_key(dict(env, NPY_DISABLE_CPU_FEATURES="X86_V4")) != k
    assert warm.server_key(dict(env, PATH="/opt/bin")) != k
    import pipeline.kernel_cache as kc
    monkeypatch.setattr(kc, "sources_digest", lambda root: "an edited checkout")
    assert warm.server_key(env) != k


def test_the_key_follows_the_installed_libraries(monkeypatch, tmp_path):
    """A pip install or upgrade changes site-packages' listing (its mtime): a server importing the old libraries is
    not asked any more."""
    site = tmp_path / "prefix" / "lib" / "site-packages"
    site.mkdir(parents=True)
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "prefix"))
    monkeypatch.setattr(sys, "path", [*sys.path, str(site)])
    env = {"PATH": "/usr/bin"}
    k = warm.server_key(env)
    assert warm.server_key(env) == k
    (site / "newlib-1.0.dist-info").mkdir()
    st = site.stat()
    os.utime(site, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    assert warm.server_key(env) != k


def _env(sock_dir: Path, **extra) -> dict[str, str]:
    env = dict(os.environ, **extra)
    env[warm.ENV_DIR] = str(sock_dir)
    env["PYTHONPATH"] = str(ROOT)
    env.pop(warm.ENV_OFF, None)
    return env


def _stage(args: list[str], cwd: Path, env: dict, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=300, **kw)


def _served(args: list[str], cwd: Path, env: dict) -> subprocess.CompletedProcess:
    """``args`` run through the server only (a NoServer is an error, not a cold fallback)."""
    code = ("import sys; from pipeline.stages.warm import run_on_server, server_key; "
            f"sys.exit(run_on_server(server_key(), {[a.removeprefix('pipeline.stages.') for a in args]!r}))")
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=300)


def _wait_for_server(key: str, env: dict, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while not warm.socket_path(key, env).exists():
        assert time.monotonic() - t0 < timeout, "the warm server did not come up"
        time.sleep(0.1)


def _digest(d: Path) -> dict[str, str]:
    return {str(f.relative_to(d)): hashlib.sha256(f.read_bytes()).hexdigest() for f in sorted(d.rglob("*.parquet"))}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A real server for this checkout, started the way a stage starts it: a cold stage process that found none."""
    sock_dir = tmp_path_factory.mktemp("warm")
    env = _env(sock_dir)
    key = warm.server_key(env)
    first = _stage(["pipeline.stages.gng", "neither"], ROOT, env)
    assert first.returncode == 1 and "usage:" in first.stderr
    _wait_for_server(key, env)
    yield key, env
    assert warm.stop_server(key, env)
    t0 = time.monotonic()
    while warm.socket_path(key, env).exists() or (sock_dir / f"{key}.lock").exists():
        assert time.monotonic() - t0 < 30, "the server did not stop and clean up"
        time.sleep(0.05)
    assert not (sock_dir / f"{key}.log").exists()            # nothing went wrong: no error log left


def test_a_served_stage_writes_the_bytes_a_cold_one_does_in_the_callers_directory(server, tmp_path):
    key, env = server
    runs = {}
    for how in ("cold", "warm"):
        d = _smoke_dir(tmp_path / how, env)
        if how == "cold":
            p = _stage(["pipeline.stages.scenarios"], d, dict(env, FLYINF_WARM="0"))
        else:
            p = _served(["pipeline.stages.scenarios"], d, env)
        assert p.returncode == 0, p.stderr
        assert "wrote" in p.stderr                        # the stage's log reached the caller's stderr
        runs[how] = _digest(d / "data")
    assert runs["warm"] == runs["cold"] and len(runs["cold"]) == 3


def test_errors_and_exit_codes_are_the_cold_processes(server, tmp_path):
    key, env = server
    for args, cwd in ((["pipeline.stages.gng", "neither"], ROOT),       # usage error: SystemExit with a message
                      (["pipeline.stages.features", "real"], tmp_path)):  # no dvc.yaml here: a typed error
        cold = _stage(args, cwd, dict(env, FLYINF_WARM="0"))
        served = _served(args, cwd, env)
        assert cold.returncode != 0
        assert (served.returncode, served.stdout) == (cold.returncode, cold.stdout)
        strip = lambda s: [ln for ln in s.splitlines() if not ln[:4].isdigit()]   # noqa: E731 - log timestamps
        assert strip(served.stderr)[-1] == strip(cold.stderr)[-1]


def _smoke_dir(d: Path, env: dict, **scenarios) -> Path:
    d.mkdir()
    for f in ("dvc.yaml", "params.yaml"):
        shutil.copy(ROOT / f, d / f)
    subprocess.run([sys.executable, "-m", "pipeline.stages.profile", str(ROOT / "params-smoke.yaml")], cwd=d,
                   env=dict(env, FLYINF_WARM="0"), check=True, capture_output=True)
    if scenarios:
        import yaml
        p = yaml.safe_load((d / "params.yaml").read_text())
        p["scenarios"].update(scenarios)
        (d / "params.yaml").write_text(yaml.safe_dump(p, sort_keys=False))
    return d


def test_a_stage_process_killed_mid_run_takes_its_child_with_it(server, tmp_path):
    """SIGKILL the waiting process (as when `dvc repro` is killed with its process group): the server ends the
    child it forked for it, which leaves no output behind (the writes are atomic)."""
    key, env = server
    d = _smoke_dir(tmp_path / "big", env, n_train=200_000)
    code = ("import sys; from pipeline.stages.warm import run_on_server, server_key; "
            "sys.exit(run_on_server(server_key(), ['scenarios']))")
    p = subprocess.Popen([sys.executable, "-c", code], cwd=d, env=env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    while not (children := _stage_children(key)):
        assert time.monotonic() - t0 < 30 and p.poll() is None, "no child was forked"
        time.sleep(0.02)
    time.sleep(0.5)
    assert p.poll() is None, "the stage finished before it could be killed: make it bigger"
    p.kill()
    p.wait(30)
    t0 = time.monotonic()
    while any(map(_alive, children)) and time.monotonic() - t0 < 3:   # the stage alone runs far longer
        time.sleep(0.05)
    assert not any(map(_alive, children))
    assert not list((d / "data").rglob("*.parquet")) if (d / "data").exists() else True


def test_ctrl_c_of_a_served_stage_is_the_cold_processes(server, tmp_path):
    """The plain stage command (the hand-over in `pipeline.stages`, not the test helper) served by the server; SIGINT
    to it reaches the child as KeyboardInterrupt, and it ends as a cold process would: by SIGINT, traceback on
    stderr."""
    key, env = server
    d = _smoke_dir(tmp_path / "big", env, n_train=200_000)
    p = subprocess.Popen([sys.executable, "-m", "pipeline.stages.scenarios"], cwd=d, env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not (children := _stage_children(key)):
        assert time.monotonic() - t0 < 30 and p.poll() is None, "the stage was not handed to the server"
        time.sleep(0.02)
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == -signal.SIGINT
    assert "KeyboardInterrupt" in err
    assert not any(map(_alive, children))


def _proc(pid: str) -> tuple[int, str, bytes] | None:
    """(parent pid, state, command line) of a process, None when it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return int(stat[1]), stat[0], Path(f"/proc/{pid}/cmdline").read_bytes()
    except (OSError, IndexError, ValueError):
        return None


def _stage_children(key: str) -> list[int]:
    """The server's forked children (same command line as the server, the server as parent)."""
    procs = {pid: _proc(pid) for pid in filter(str.isdigit, os.listdir("/proc"))}
    mark = f"serve({key!r})".encode()
    servers = {int(pid) for pid, pr in procs.items() if pr and mark in pr[2] and int(pid) != os.getpid()}
    return [int(pid) for pid, pr in procs.items() if pr and pr[0] in servers and mark in pr[2]]


def _alive(pid: int) -> bool:
    pr = _proc(str(pid))
    return pr is not None and pr[1] != "Z"
