"""Shared fixtures. Tests that need ../shared/data skip cleanly when it is absent."""
from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"


@pytest.fixture
def shared_data() -> Path:
    if not SHARED.is_dir():
        pytest.skip(f"reference data not available ({SHARED} is absent)")
    return SHARED


def pytest_sessionfinish(session):
    """Stop the warm stage servers (pipeline.stages.warm) that the session's `dvc repro` runs started in its
    temporary repositories, instead of leaving them to their idle timeout."""
    import os
    import signal

    try:
        base = Path(session.config._tmp_path_factory.getbasetemp()).resolve()
    except (AttributeError, OSError):
        return
    for pid in filter(str.isdigit, os.listdir("/proc") if os.path.isdir("/proc") else []):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
            cwd = Path(os.readlink(f"/proc/{pid}/cwd").removesuffix(" (deleted)"))
        except OSError:
            continue
        if b"from pipeline.stages.warm import serve" in cmd and cwd.is_relative_to(base):
            try:
                os.kill(int(pid), signal.SIGTERM)
            except OSError:
                pass
