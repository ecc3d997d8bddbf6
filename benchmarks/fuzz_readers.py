"""Fuzz every flight-log reader: N mutated logs (default 10,000) through the path the ingest stage runs.

Seeds: a fixture of each of the six formats (AirData, DJI verbose CSV, EuRoC, TUM, ROS 2 MCAP, PX4 ULog) and the
real logs of ../shared/data/real/ when present (a DJI Air 2S AirData export, a ROS 2 Nav2 MCAP with compressed
chunks). Mutations (tests/flightlogs/fuzzing.py): truncation at any byte, bit flips, overwritten byte runs
(corrupted compressed chunks and ULog records), deleted / duplicated / reversed rows, shifted columns, renamed
headers, unknown units, NaN / inf / huge / empty / text cells, non-UTF-8 bytes, a header repeated mid-file, and
three benign edits (CRLF, a UTF-8 BOM, trailing blank lines) that must still parse to the unedited samples.

Every case runs in a worker process with a time bound (--timeout, default 20 s): a hang is a failure. Prints
the counts (parsed, typed errors, failures: other exceptions, hangs, partial files, implausible tables,
benign edits that did not parse) per mutation and in total, and lists every failure. Exit status 1 on any
failure.

    .venv/bin/python benchmarks/fuzz_readers.py [--cases 10000] [--seed 0] [--workers 2]
"""
from __future__ import annotations

import argparse
import collections
import multiprocessing as mp
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.flightlogs import fuzzing as F  # noqa: E402


def _worker(conn, seeds, folder, seed):
    while True:
        job = conn.recv()
        if job is None:
            return
        k, seed_name, mname = job
        mutation = next(m for m in F.MUTATIONS if m.name == mname)
        conn.send(F.run_case((seeds, k, seed_name, mutation, folder, seed)))


class Worker:
    def __init__(self, seeds, folder, seed):
        self.args = (seeds, folder, seed)
        self._start()

    def _start(self):
        ctx = mp.get_context("spawn")  # polars' thread pool in this process: no fork
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child, *self.args), daemon=True)
        self.proc.start()
        self.job = None
        self.t0 = None

    def submit(self, job):
        self.job, self.t0 = job, time.monotonic()
        self.conn.send(job)

    def restart(self):
        self.proc.kill()
        self.proc.join()
        self._start()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=20.0, help="seconds a case may take before it counts as a hang")
    a = ap.parse_args(argv)
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="fuzz-") as tmp:
        folder = Path(tmp)
        seeds = F.corpus(folder / "seeds")
        jobs = [(k, s, m.name) for k, s, m in F.cases(seeds, a.cases, a.seed)]
        benign = {m.name for m in F.MUTATIONS if m.benign}
        print(f"== fuzz_readers: {a.cases} cases, seed {a.seed}, {a.workers} workers, {a.timeout:g} s bound; "
              f"seeds: {', '.join(seeds)}", flush=True)
        counts = collections.defaultdict(collections.Counter)
        failures = []
        workers = [Worker(seeds, folder, a.seed) for _ in range(a.workers)]
        todo = list(reversed(jobs))
        busy = 0
        for w in workers:
            if todo:
                w.submit(todo.pop())
                busy += 1
        while busy:
            for w in workers:
                if w.job is None:
                    continue
                if w.conn.poll(0.01):
                    k, seed_name, mname, out = w.conn.recv()
                    kind = out.kind
                    if mname in benign and kind != "parsed":
                        kind, out.detail = "failure", f"benign edit did not parse: {out.detail}"
                    counts[mname][kind] += 1
                    if kind == "failure":
                        failures.append((k, seed_name, mname, out.detail))
                elif time.monotonic() - w.t0 > a.timeout:
                    k, seed_name, mname = w.job
                    counts[mname]["failure"] += 1
                    failures.append((k, seed_name, mname, f"hang: no result after {a.timeout:g} s"))
                    w.restart()
                else:
                    continue
                w.job = None
                busy -= 1
                if todo:
                    w.submit(todo.pop())
                    busy += 1
        for w in workers:
            w.conn.send(None)
            w.proc.join(timeout=5)
    total = collections.Counter()
    print(f"{'mutation':22s} {'parsed':>7s} {'typed':>7s} {'failure':>8s}")
    for m in F.MUTATIONS:
        c = counts[m.name]
        total.update(c)
        print(f"{m.name + (' (benign)' if m.benign else ''):22s} {c['parsed']:7d} {c['typed']:7d} {c['failure']:8d}")
    print(f"{'total':22s} {total['parsed']:7d} {total['typed']:7d} {total['failure']:8d}   "
          f"({sum(total.values())} cases in {time.perf_counter() - t_start:.0f} s)")
    for k, s, m, d in failures[:50]:
        print(f"  FAIL case {k} {s} {m}: {d}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
