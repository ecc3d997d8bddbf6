"""One way to run a function over chunks of work: in process, on joblib/loky workers or on Dask.

Results come back in chunk order whatever the backend, so a stage's output does not depend on
``n_jobs`` or on the backend (tested for the expert and the simulated evaluation).
"""
from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Literal

Backend = Literal["joblib", "dask"]


def map_chunks(fn: Callable[..., Any], chunks: Sequence[Sequence], *args: Any, n_jobs: int = 1,
               backend: Backend = "joblib", dask_scheduler: str | None = None, desc: str = "",
               unit: str = "mission", progress: bool = False) -> list:
    """``[fn(chunk, *args) for chunk in chunks]``: :func:`imap_chunks` collected."""
    return list(imap_chunks(fn, chunks, *args, n_jobs=n_jobs, backend=backend, dask_scheduler=dask_scheduler,
                            desc=desc, unit=unit, progress=progress))


def imap_chunks(fn: Callable[..., Any], chunks: Sequence[Sequence], *args: Any, n_jobs: int = 1,
                backend: Backend = "joblib", dask_scheduler: str | None = None, desc: str = "",
                unit: str = "mission", progress: bool = False) -> Iterator:
    """``fn(chunk, *args)`` of every chunk, yielded in chunk order as they finish, with a progress bar counting
    chunk items. Work runs ahead of the consumer by a bounded number of chunks (joblib: ``2 * n_jobs``
    dispatched; Dask: ``4 *`` workers submitted), so a caller that writes each result away holds a few chunks'
    results in memory, not all of them.

    ``backend="dask"`` submits to ``dask_scheduler`` (an address) or to a local process cluster of
    ``n_jobs`` workers (all cores when ``n_jobs <= 0``); ``joblib`` uses loky processes unless
    ``n_jobs == 1`` or there is a single chunk, which runs in this process.
    """
    from tqdm.auto import tqdm

    bar = tqdm(total=sum(len(c) for c in chunks), desc=desc, unit=unit, disable=not progress)
    try:
        if not chunks:
            return
        if backend == "dask":
            for ch, res in zip(chunks, _run_dask(fn, chunks, args, n_jobs, dask_scheduler)):
                bar.update(len(ch))
                yield res
            return
        if backend != "joblib":
            raise ValueError(f"unknown backend {backend!r}: use 'joblib' or 'dask'")
        if n_jobs == 1 or len(chunks) == 1:
            gen = (fn(ch, *args) for ch in chunks)
        else:
            from joblib import Parallel, delayed

            gen = Parallel(n_jobs=n_jobs, backend="loky", return_as="generator")(delayed(fn)(ch, *args)
                                                                                for ch in chunks)
        for ch, res in zip(chunks, gen):
            bar.update(len(ch))
            yield res
    finally:
        bar.close()


def _run_dask(fn, chunks, args, n_jobs, scheduler) -> Iterator:
    from dask.distributed import Client, LocalCluster, wait

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        n = n_jobs if n_jobs > 0 else None
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        ahead = 4 * max(1, len(client.scheduler_info()["workers"]))
        pending: deque = deque()
        todo = iter(chunks)
        for ch in todo:   # keep `ahead` chunks submitted; yield the oldest when it is done (chunk order)
            pending.append(client.submit(fn, ch, *args, pure=False))
            if len(pending) >= ahead:
                f = pending.popleft()
                wait(f)
                yield f.result()
        while pending:
            yield pending.popleft().result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
