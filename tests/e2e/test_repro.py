"""The whole DVC graph on the smoke profile in a copy of the repository: every output valid against its
schema; a second `dvc repro` re-runs nothing and leaves every output byte-identical."""
from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from pipeline.schemas import SCHEMAS, validate

from .conftest import dvc

pytestmark = pytest.mark.e2e


def _outs(repo: Path) -> list[Path]:
    spec = yaml.safe_load((repo / "dvc.yaml").read_text())
    out = []
    for stage in spec["stages"].values():
        for key in ("outs", "metrics", "plots"):
            for item in stage.get(key, []) or []:
                name = next(iter(item)) if isinstance(item, dict) else item
                out.append(repo / name)
    return out


def _files(paths: list[Path]) -> dict[str, str]:
    digests = {}
    for p in paths:
        files = sorted(f for f in p.rglob("*") if f.is_file()) if p.is_dir() else [p]
        for f in files:
            digests[str(f)] = hashlib.sha256(f.read_bytes()).hexdigest()
    return digests


@pytest.fixture(scope="module")
def reproduced(smoke_repo):
    t0 = time.perf_counter()
    first = dvc(smoke_repo, "repro", timeout=900)
    return smoke_repo, first, time.perf_counter() - t0


def test_every_output_exists_and_matches_its_schema(reproduced):
    repo, first, elapsed = reproduced
    print(f"smoke dvc repro: {elapsed:.1f} s")
    outs = _outs(repo)
    assert outs, "dvc.yaml declares no outputs"
    checked = 0
    for p in outs:
        assert p.exists(), f"declared output {p.relative_to(repo)} was not produced"
        files = [f for f in p.rglob("*") if f.is_file()] if p.is_dir() else [p]
        for f in files:
            if f.suffix == ".parquet":
                meta = pq.read_schema(f).metadata or {}
                name = meta.get(b"table", b"").decode()
                assert name in SCHEMAS, f"{f}: no known table name in its metadata"
                validate(pq.read_table(f), name, where=str(f))
                checked += 1
            elif f.suffix == ".json":
                json.loads(f.read_text())
    assert checked >= 7  # at least the scenario and demonstration tables


def test_second_repro_is_a_byte_identical_no_op(reproduced):
    repo, _, _ = reproduced
    outs = _outs(repo)
    before = _files(outs)
    t0 = time.perf_counter()
    second = dvc(repo, "repro")
    elapsed = time.perf_counter() - t0
    print(f"second dvc repro (no-op): {elapsed:.2f} s")
    assert "Running stage" not in second.stdout, second.stdout
    assert _files(outs) == before
    status = dvc(repo, "status")
    assert "changed" not in status.stdout, status.stdout


def test_report_figures_metrics_and_report_are_complete(reproduced):
    repo, _, _ = reproduced
    spec = yaml.safe_load((repo / "dvc.yaml").read_text())
    pngs = [next(iter(o)) if isinstance(o, dict) else o for o in spec["stages"]["report_sim"]["outs"]]
    pngs = [repo / p for p in pngs if p.endswith(".png")]
    assert len(pngs) >= 10
    for p in pngs:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and 20_000 < len(data) < 3_000_000, p.name
    sim = json.loads((repo / "reports/metrics/sim.json").read_text())
    assert 8 <= len(sim) <= 12 and all(v is not None for v in sim.values()), sim
    rows = sorted((repo / "reports/metrics").glob("sim*.json"))
    assert len(rows) == 7 and all(set(json.loads(r.read_text())) == set(sim) for r in rows)
    report = (repo / "reports/REPORT.md").read_text()
    assert "nan" not in report.lower() and "## Claims that did not hold" in report
    head = report.split("## Headline numbers by planner", 1)[1].split("\n## ", 1)[0]
    assert sum(line.startswith("| ") for line in head.splitlines()) == 1 + len(rows)  # header + one row each
    assert "## By number of targets" in report and "plan latency" not in report
    latency = (repo / "reports/timings/latency.md").read_text()  # the measured part, untracked
    assert "proposed_new_target" in latency and "commit `" in latency
    for p in pngs:
        assert f"figures/{p.name}" in report
    # `dvc metrics show` reads as a table a person can scan: one row per planner plus the real-flight row
    shown = dvc(repo, "metrics", "show").stdout
    assert len(shown.splitlines()) == 1 + len(rows) + 1 and max(len(line) for line in shown.splitlines()) < 300, shown
    sim_only = dvc(repo, "metrics", "show", *[str(r.relative_to(repo)) for r in rows]).stdout
    assert max(len(line) for line in sim_only.splitlines()) < 200, sim_only


def test_rerunning_the_timed_stages_leaves_dvc_lock_unchanged(reproduced):
    """Measured latencies are not stage outputs: re-running every stage that measures time gives byte-identical
    outputs, so dvc.lock (hence `git status` after `make repro` on a fresh clone) does not change."""
    repo, _, _ = reproduced
    lock = (repo / "dvc.lock").read_bytes()
    dvc(repo, "repro", "--force", "--single-item", "expert", "evaluate_sim", "ablations", "report_sim", "report")
    assert (repo / "dvc.lock").read_bytes() == lock
    status = dvc(repo, "status")
    assert "changed" not in status.stdout, status.stdout


def test_outputs_do_not_depend_on_avx512_or_the_numba_target(reproduced, tmp_path):
    """The smoke graph again, forced, as on another x86-64 machine: numpy's AVX-512 loops disabled and OpenBLAS on
    its Haswell kernels explicitly (the first run took the machine as it is, with `pipeline.dispatch` pinning them),
    and every numba kernel compiled for another CPU (haswell, not this host): the same dvc.lock outs. On a machine
    with AVX-512 this is the cross-machine check of `pipeline.dispatch`; on one without, of numba's target. The
    second run also has the warm start off (every stage its own cold process; the first run had its stages forked
    from `pipeline.stages.warm`'s server): the check that a warm stage writes the bytes a cold one does."""
    import llvmlite.binding as llvm

    repo, _, _ = reproduced
    lock = (repo / "dvc.lock").read_bytes()
    host = llvm.get_host_cpu_name()
    other = "haswell" if host != "haswell" else "znver3"
    print(f"numba host CPU {host}; second run compiled for {other}")
    dvc(repo, "repro", "--force", timeout=1200,
        env_extra={"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR", "OPENBLAS_CORETYPE": "Haswell",
                   "NUMBA_CPU_NAME": other, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), "FLYINF_WARM": "0"})
    assert (repo / "dvc.lock").read_bytes() == lock


def _sigkill_mid_stage(repo: Path, stage: str, temps: str, fallback_s: float) -> str:
    """`dvc repro --force --single-item stage`, SIGKILLed (its whole process group) as soon as a temporary output
    matching ``temps`` appears -- mid-write -- or ``fallback_s`` after the stage started; returns how it was
    killed. Fails if the stage had already finished."""
    import os
    import signal
    import subprocess
    import sys
    import threading

    env = dict(os.environ, PATH=str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", ""))
    proc = subprocess.Popen([str(Path(sys.executable).parent / "dvc"), "repro", "--force", "--single-item", stage],
                            cwd=repo, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    started = threading.Event()

    def read():
        for line in proc.stdout:
            if f"Running stage '{stage}'" in line:
                started.set()
    threading.Thread(target=read, daemon=True).start()
    assert started.wait(120), f"{stage} did not start"
    t0 = time.monotonic()
    how = f"{fallback_s:g} s after the start"
    while time.monotonic() - t0 < fallback_s:
        if list(repo.glob(temps)):
            how = "while writing its outputs"
            break
        time.sleep(0.002)
    alive = proc.poll() is None
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(30)
    assert alive, f"{stage} finished before it could be killed"
    return how


def test_sigkill_in_the_middle_of_expert_and_ingest_then_repro_completes(reproduced):
    """Crash safety end to end: `dvc repro` SIGKILLed in the middle of `expert` and of `ingest` (mid-write when the
    temporary outputs can be caught); the next `dvc repro` completes, every output is valid and byte-identical to
    the uninterrupted run's and dvc.lock is unchanged. (A SIGKILL leaves the killed write's temporary file next to
    its output: it is never read, and is listed.)"""
    repo, _, _ = reproduced
    outs = _outs(repo)
    before = _files(outs)
    lock = (repo / "dvc.lock").read_bytes()
    how = {stage: _sigkill_mid_stage(repo, stage, temps, fallback)
           for stage, temps, fallback in (("expert", "data/demos/.*.tmpdir/*.parquet", 4.0),
                                          ("ingest", "data/flights/.samples.*.tmpdir/*.parquet", 8.0))}
    print(f"killed: {how}")
    dvc(repo, "repro", timeout=900)
    assert _files(outs) == before
    assert (repo / "dvc.lock").read_bytes() == lock
    assert "changed" not in dvc(repo, "status").stdout
    left = [f.name for p in outs if p.parent.is_dir() for f in p.parent.glob(f".{p.name}.*")]
    print(f"temporary files a SIGKILL left next to outputs (never read): {left}")


def test_report_page_draws_offline_in_a_headless_browser(reproduced, tmp_path):
    """The results page of the smoke run, network cut off, at 1400 px and at phone width: every image and every
    interactive chart drawn, no failed request, the claims above the first figure, a screenshot that is not blank."""
    import re

    from tests.browser import look, not_blank

    repo, _, _ = reproduced
    page = repo / "reports/index.html"
    text = page.read_text()
    body = text[text.index('<header class="top">'):]
    assert body.index('id="claims"') < body.index("<img ") and body.index('id="findings"') < body.index('id="claims"')
    assert not re.search(r"""(src|href)=["']https?:""", text)
    n_img, n_chart = body.count("<img "), body.count('class="chart"')
    assert n_img >= 10 and n_chart >= 3
    print(f"page: {len(text.encode()) / 1e6:.2f} MB, {n_img} images, {n_chart} interactive charts")
    for width in (1400, 400):
        title, dom, shot = look(page, tmp_path / str(width), width, 2400)
        assert title == f"ok {n_chart} charts {n_img} images", f"{width} px: {title}"
        assert not_blank(shot) > 0.05


def test_dvc_plots_show_draws_every_plot_offline(reproduced, tmp_path):
    """`dvc plots show` with the project's template (.dvc/config): the Vega bundle inlined, no CDN, every plot drawn
    with the network cut off."""
    from tests.browser import look, not_blank

    repo, _, _ = reproduced
    spec = yaml.safe_load((repo / "dvc.yaml").read_text())
    dvc(repo, "plots", "show", "-o", str(tmp_path / "plots"))
    html = (tmp_path / "plots/index.html").read_text()
    assert "jsdelivr" not in html and "cdn." not in html
    title, _, shot = look(tmp_path / "plots/index.html", tmp_path / "b", 1400, 3000)
    assert title.startswith("ok ") and int(title.split()[1]) >= len(spec["plots"]), title
    assert not_blank(shot) > 0.02                           # thin lines on white: drawn, not blank


# ---- the drop-in loop: these two tests add logs to the reproduced copy, so they stay last in this module
FLIGHT_SIDE = {"ingest", "features_real", "gng_real", "belief_correction", "success_rate", "report"}


def _sim_side_outputs(repo: Path) -> dict[str, str]:
    spec = yaml.safe_load((repo / "dvc.yaml").read_text())
    paths = []
    for name, stage in spec["stages"].items():
        if name in FLIGHT_SIDE:
            continue
        for key in ("outs", "metrics", "plots"):
            for item in stage.get(key, []) or []:
                paths.append(repo / (next(iter(item)) if isinstance(item, dict) else item))
    return _files(paths)


def _drop_in(repo: Path) -> tuple[set[str], float]:
    import re

    before = _sim_side_outputs(repo)
    t0 = time.perf_counter()
    out = dvc(repo, "repro", timeout=900).stdout
    elapsed = time.perf_counter() - t0
    assert _sim_side_outputs(repo) == before, "a dropped-in log changed a file derived from the demonstrations"
    return set(re.findall(r"Running stage '([^']+)'", out)), elapsed


@pytest.fixture(scope="module")
def dropped_in(reproduced):
    """One drop-in `dvc repro` after adding a synthetic AirData experiment and, when ../shared/data is here, the
    real DJI Air 2S export nobody here wrote (no manifest: a single-UAV, dwell-detected experiment)."""
    import shutil

    from tests.conftest import SHARED
    from tests.flightlogs import writers as W

    repo, _, _ = reproduced
    exp = repo / "data/raw/flights/my_flight"
    exp.mkdir(parents=True)
    t, pos, vel, yaw = W.circle(duration=40.0)
    W.write_airdata(exp / "dji_uav1.csv", t, pos, vel, yaw, n_nofix=4)
    (exp / "manifest.yaml").write_text(yaml.safe_dump({
        "origin": {"lat": W.ORIGIN[0], "lon": W.ORIGIN[1], "alt": W.ORIGIN[2]},
        "flights": [{"file": "dji_uav1.csv", "uav": 1}]}))
    _SUCCESS_CACHE_BEFORE.update(_success_cache(repo))
    real = all((SHARED / "real" / f).is_file() for f in REAL_DROPS.values())
    if real:   # each real log nobody here wrote as its own experiment, without a manifest
        for folder, f in REAL_DROPS.items():
            (repo / "data/raw/flights" / folder).mkdir(parents=True)
            shutil.copy(SHARED / "real" / f, repo / "data/raw/flights" / folder / Path(f).name)
    ran, elapsed = _drop_in(repo)
    print(f"drop-in dvc repro (a synthetic experiment{' and the real DJI, MAVLink and mocap logs' if real else ''}): "
          f"{elapsed:.1f} s, stages {sorted(ran)}")
    return repo, ran, real


_SUCCESS_CACHE_BEFORE: dict = {}     # the success_rate stage's cache entries before the drop-in


def _success_cache(repo: Path) -> dict:
    path = repo / ".cache/success_rate/entries.json"
    return json.loads(path.read_text())["entries"] if path.is_file() else {}


REAL_DROPS = {"air2s": "dji_air2s_airdata.csv", "pixhawk": "mavlink/pixhawk_waypoint_mission.tlog",
              "crazyflie": "mocap/crazyflie_mocap_pose.csv"}


def test_dropping_a_flight_log_reruns_only_the_flight_side(dropped_in):
    repo, ran, real = dropped_in
    assert ran == FLIGHT_SIDE
    n_exp = 4 + 3 * real
    report = json.loads((repo / "reports/ingest.json").read_text())
    assert report["n_rejected"] == 0 and report["n_experiments"] == n_exp
    real_json = json.loads((repo / "reports/eval/real.json").read_text())
    mine = {e["experiment_id"]: e for e in real_json["experiments"]}["my_flight"]
    assert not mine["synthetic"] and mine["pilot_allocation"] is False
    assert mine["division"] is None and mine["route"] is None                  # no pilots' allocation: n/a
    assert mine["motion"] is not None and 0.0 <= mine["motion"] <= 1.0
    belief = json.loads((repo / "reports/eval/belief.json").read_text())
    head = belief["headline"]
    assert head["n_experiments"] == n_exp and head["n_experiments_truth"] == 3      # only the synthetic pilots
    per = {e["experiment_id"]: e for e in belief["experiments"]}
    assert per["my_flight"]["n_truth"] == 0 and per["my_flight"]["truth_corrected_error"] is None   # not scorable
    assert all(per[f"pilot_sim/exp0{k}"]["n_truth"] == per[f"pilot_sim/exp0{k}"]["n_windows"] for k in (1, 2, 3))
    row = json.loads((repo / "reports/metrics/real.json").read_text())
    assert len(row) <= 9 and row["err_corr_truth"] == head["truth_corrected_error"]
    assert "my_flight" in (repo / "reports/REPORT.md").read_text()
    assert "Running stage" not in dvc(repo, "repro").stdout


def test_a_real_dji_log_nobody_here_wrote_through_both_stages(dropped_in, shared_data):
    import math

    repo, ran, real = dropped_in
    assert real and ran == FLIGHT_SIDE
    real_json = json.loads((repo / "reports/eval/real.json").read_text())
    air = next(e for e in real_json["experiments"] if e["experiment_id"].startswith("air2s"))
    assert air["targets"] == "dwell" and air["n_targets"] >= 1 and air["division"] is None
    for key in ("motion", "completion", "scale", "unseen_completion"):
        assert air[key] is not None and math.isfinite(air[key]), key
    belief = json.loads((repo / "reports/eval/belief.json").read_text())
    row = next(e for e in belief["experiments"] if e["experiment_id"].startswith("air2s"))
    assert row["n_windows"] > 100 and all(math.isfinite(row[k]) for k in ("prior_error", "forecast_error"))
    assert row["n_truth"] == 0 and row["truth_corrected_error"] is None      # a real log has no ground truth
    paths = real_json["paths"]
    assert any(k.startswith("air2s") and math.isfinite(v["rmse"]) for k, v in paths.items())


def test_a_real_mavlink_log_and_a_real_mocap_table_through_both_stages(dropped_in, shared_data):
    """The tlog's experiment takes its targets and their order from the log's mission (2 waypoints); the Crazyflie
    table is detected without a manifest; both appear in the report's real section with finite numbers and n/a
    where due (one vehicle: nothing to divide; the mocap hop has no targets)."""
    import math

    repo, ran, real = dropped_in
    assert real and ran == FLIGHT_SIDE
    flights = {r["experiment_id"]: r for r in json.loads((repo / "reports/ingest.json").read_text())["files"]}
    real_json = {e["experiment_id"]: e
                 for e in json.loads((repo / "reports/eval/real.json").read_text())["experiments"]}
    tl = next(e for k, e in real_json.items() if k.startswith("pixhawk"))
    assert tl["formats"] == "tlog" and tl["targets"] == "mission" and tl["n_targets"] == 2 and tl["pilot_allocation"]
    for key in ("route", "route_flown", "completion", "duration_s"):
        assert tl[key] is not None and math.isfinite(tl[key]), key
    cf = next(e for k, e in real_json.items() if k.startswith("crazyflie"))
    assert cf["formats"] == "table" and cf["division"] is None and cf["route"] is None
    assert any(k.startswith("crazyflie") for k in flights)
    report = (repo / "reports/REPORT.md").read_text()
    sec = report.split("## Real flights (logs dropped into data/raw/flights/)", 1)[1].split("\n## ", 1)[0]
    assert "the log's mission" in sec and "| tlog |" in sec and "| table |" in sec and "n/a" in sec
    rows = [ln for ln in sec.splitlines() if ln.startswith("| ")]
    synthetic = [k for k, e in real_json.items() if e.get("synthetic")]
    assert synthetic and rows                                       # synthetic experiments are reported apart:
    assert not any(f"| {k} |" in ln for ln in rows for k in synthetic)   # none is a row of the real table
    assert all(any(f"| {k} |" in ln for ln in rows) for k, e in real_json.items() if not e.get("synthetic"))


def test_a_drop_in_flies_only_the_new_experiments_and_the_cache_changes_no_byte(dropped_in):
    """Issue 25 §4: every experiment keeps its closed-loop seeds when another is added (its cache entry from before
    the drop-in is used again, unchanged), one entry per new experiment is added, and the stage run without its
    cache writes byte-identical outputs."""
    import shutil
    import sys

    from .conftest import run

    repo, _, real = dropped_in
    before, after = _SUCCESS_CACHE_BEFORE, _success_cache(repo)
    assert len(before) == 3                                    # the smoke run's three synthetic experiments
    assert all(after.get(k) == v for k, v in before.items())   # taken from the cache, not flown again
    flown = [e for e in json.loads((repo / "reports/eval/real.json").read_text())["experiments"]
             if e["completion"] is not None]                   # the experiments with targets and a depot
    assert len(after) == len(flown)
    outs = ["data/eval/success.parquet", "reports/eval/real.json", "reports/metrics/real.json"]
    cached = {o: (repo / o).read_bytes() for o in outs}
    shutil.rmtree(repo / ".cache/success_rate")
    run([sys.executable, "-m", "pipeline.stages.success_rate"], cwd=repo)
    assert {o: (repo / o).read_bytes() for o in outs} == cached
    assert _success_cache(repo) == after                       # the same entries, computed again
    assert "Running stage" not in dvc(repo, "repro").stdout


def test_demonstrations_and_closed_loop_flights_are_safe(reproduced):
    """Issue 24 §2 on the smoke run: no kept demonstration below d_min or inside an inflated obstacle, no rejected
    plan among the demonstrations, and the proposed planner's closed-loop flights violate neither."""
    from tests.safety_checks import check_run

    repo, _, _ = reproduced
    print(check_run(repo, min_flights=3))
