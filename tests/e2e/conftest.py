"""e2e helpers: a throw-away copy of the repository on the smoke profile, and a `dvc` runner."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _repo_files() -> list[str]:
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                         check=True, capture_output=True).stdout.decode()
    return [f for f in out.split("\0") if f and (ROOT / f).is_file()]


def copy_repo(dest: Path) -> Path:
    """Copy the tracked + untracked-not-ignored files, numba's kernel caches, .git and .dvc (no data, no .venv) to
    ``dest``."""
    for f in _repo_files():
        target = dest / f
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, target)
    pkg = ROOT / "pipeline"
    for f in [*pkg.rglob("__pycache__/*.nb[ic]"), *pkg.glob("__pycache__/kernels.stamp")]:
        target = dest / f.relative_to(ROOT)        # numba's compiled kernels: the copy's sources keep their mtimes
                                                   # (copy2), so the caches and their stamp (kernel_cache) stay valid
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, target)
    shutil.copytree(ROOT / ".git", dest / ".git", dirs_exist_ok=True)
    shutil.copytree(ROOT / ".dvc", dest / ".dvc", dirs_exist_ok=True, ignore=shutil.ignore_patterns("tmp", "cache"))
    return dest


def run(cmd: list[str], cwd: Path, timeout: float = 600, env_extra: dict | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, **(env_extra or {}))
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env.setdefault("CI", "true")
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({proc.returncode}):\nSTDOUT\n{proc.stdout[-4000:]}\n"
                             f"STDERR\n{proc.stderr[-8000:]}")
    return proc


def dvc(repo: Path, *args: str, timeout: float = 600, env_extra: dict | None = None) -> subprocess.CompletedProcess:
    return run([str(Path(sys.executable).parent / "dvc"), *args], cwd=repo, timeout=timeout, env_extra=env_extra)


@pytest.fixture(scope="session")
def smoke_repo(tmp_path_factory) -> Path:
    """A copy of the repository with params-smoke.yaml merged onto params.yaml (not yet reproduced)."""
    repo = copy_repo(tmp_path_factory.mktemp("smoke") / "repo")
    run([sys.executable, "-m", "pipeline.stages.profile", "params-smoke.yaml"], cwd=repo)
    return repo
