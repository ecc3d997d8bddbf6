"""map_chunks: the same list in chunk order from every backend; bad backend named."""
import pytest

from pipeline.parallel import map_chunks


def _square_sum(chunk, offset):
    return sum(x * x for x in chunk) + offset


CHUNKS = [list(range(i, i + 3)) for i in range(0, 30, 3)]
EXPECTED = [sum(x * x for x in ch) + 7 for ch in CHUNKS]


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_joblib_keeps_chunk_order(n_jobs):
    assert map_chunks(_square_sum, CHUNKS, 7, n_jobs=n_jobs) == EXPECTED


def test_dask_keeps_chunk_order():
    assert map_chunks(_square_sum, CHUNKS, 7, n_jobs=2, backend="dask") == EXPECTED


def test_empty_and_unknown_backend():
    assert map_chunks(_square_sum, [], 7, n_jobs=2) == []
    with pytest.raises(ValueError, match="unknown backend 'ray'"):
        map_chunks(_square_sum, CHUNKS, 7, backend="ray")


def test_dask_on_a_running_scheduler_as_the_readme_starts_it(tmp_path):
    """`dask scheduler` + `dask worker ADDRESS` in their own processes, and ``dask_scheduler=ADDRESS``: the
    path a cluster run takes (the client connects, nothing is started locally)."""
    import os
    import socket
    import subprocess
    import sys
    import time
    from pathlib import Path

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    addr = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=str(root))
    procs = [subprocess.Popen(dask + ["--host", "127.0.0.1", "--port", str(port), "--dashboard-address", ":0"],
                              cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", addr, "--nthreads", "1",
                                       "--no-dashboard"], cwd=root, env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
        from dask.distributed import Client

        deadline = time.monotonic() + 60
        while True:   # wait for the worker to register
            try:
                with Client(addr, timeout=5) as c:
                    if c.scheduler_info()["workers"]:
                        break
            except OSError:
                pass
            assert time.monotonic() < deadline, "the dask worker did not register within 60 s"
            time.sleep(0.5)
        assert map_chunks(_square_sum, CHUNKS, 7, backend="dask", dask_scheduler=addr) == EXPECTED
    finally:
        for p in reversed(procs):
            p.terminate()
            p.wait(timeout=30)
