"""Run many independent pieces of work (trials) in this process, on a local process pool or as Ray tasks,
with one progress bar; ``reproduce`` and ``sweep`` both run their trials through :func:`run_all`.

A piece of work is ``work(item, report)``: a top-level function (so that it pickles) that calls
``report(n)`` as it finishes ``n`` units. Results come back as they finish; callers sort them, so
nothing depends on the backend or the number of jobs. A :class:`WallfollowError` raised in a worker is
raised again here with its message and where, so the CLI prints it as one line.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import queue as queue_module
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from types import ModuleType
from typing import Any, TypeVar

from tqdm import tqdm

from wallfollow.errors import WallfollowError
from wallfollow.optional import import_ray

T = TypeVar("T")
R = TypeVar("R")
Report = Callable[[int], None]
Work = Callable[[T, Report | None], R]

BACKENDS = ("local", "ray")
POLL_S = 0.5  # how often the pool's progress queue is drained


class WorkerError(Exception):
    """A :class:`WallfollowError` on its way back from a worker (it pickles with its message and where)."""

    def __init__(self, message: str, where: str | None) -> None:
        super().__init__(message, where)
        self.message, self.where = message, where


def call(work: Work[T, R], item: T, report: Report | None) -> R:
    """``work(item, report)`` in a worker, its WallfollowError carried back as a :class:`WorkerError`."""
    try:
        return work(item, report)
    except WallfollowError as exc:
        raise WorkerError(exc.message, exc.where) from None


class QueueReport:
    """``report(n)`` from a pool worker: puts ``n`` on a queue the main process drains."""

    def __init__(self, queue: Any) -> None:
        self.queue = queue

    def __call__(self, n: int) -> None:
        self.queue.put(n)


@contextmanager
def progress_bar(desc: str, total: int, unit: str, show: bool = True) -> Iterator[Report]:
    """A tqdm bar on stderr counting ``unit``s up to ``total``, the units named after the count
    (``120/1,400 episodes trained or evaluated``); yields its ``report(n)``."""
    form = (
        f"{{desc}}: {{percentage:3.0f}}%|{{bar}}| {{n_fmt}}/{{total_fmt}} {unit} [{{elapsed}}<{{remaining}}]"
    )
    with tqdm(total=total, desc=desc, disable=not show or not total, file=sys.stderr, mininterval=0.5,
              bar_format=form) as bar:  # fmt: skip
        yield bar.update


def run_all(
    work: Work[T, R],
    items: Sequence[T],
    jobs: int | None = None,
    backend: str = "local",
    report: Report | None = None,
    units: Callable[[T], int] | None = None,
    verbose: bool = False,
) -> Iterator[R]:
    """``work(item, report)`` for every item, each result yielded as it finishes.

    ``local``: in this process for one job or one item, else on a pool of ``jobs`` processes (default:
    every core). ``ray``: Ray tasks (``RAY_ADDRESS`` or a local Ray of ``jobs`` CPUs), whose progress is
    reported when each finishes, as ``units(item)``. ``verbose`` lets Ray log.
    """
    if backend not in BACKENDS:
        raise WallfollowError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "ray":
        return _ray(import_ray(), work, items, jobs, report, units, verbose)  # a missing extra fails now
    jobs = jobs if jobs is not None else (os.cpu_count() or 1)
    if jobs == 1 or len(items) <= 1:
        return (work(item, report) for item in items)
    return _pool(work, items, jobs, report)


def _pool(work: Work[T, R], items: Sequence[T], jobs: int, report: Report | None) -> Iterator[R]:
    """The items on a process pool; the workers' progress comes back through a managed queue."""
    with multiprocessing.Manager() as manager:
        progress = manager.Queue()
        pool = ProcessPoolExecutor(max_workers=min(jobs, len(items)))
        try:
            pending = {pool.submit(call, work, item, QueueReport(progress)) for item in items}
            while pending:
                done, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
                _drain(progress, report)
                for future in done:
                    yield _result(future)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        _drain(progress, report)


def _result(future: Future[R]) -> R:
    try:
        return future.result()
    except WorkerError as exc:
        raise WallfollowError(exc.message, exc.where) from None
    except BrokenProcessPool:
        raise WallfollowError("a worker process died (out of memory?); rerun with fewer --jobs") from None


def _drain(progress: Any, report: Report | None) -> None:
    while True:
        try:
            n = progress.get_nowait()
        except queue_module.Empty:
            return
        if report is not None:
            report(n)


def _ray(
    ray: ModuleType,
    work: Work[T, R],
    items: Sequence[T],
    jobs: int | None,
    report: Report | None,
    units: Callable[[T], int] | None,
    verbose: bool,
) -> Iterator[R]:
    """The items as Ray tasks: on the cluster at ``RAY_ADDRESS`` when set, else on a local Ray of ``jobs``
    CPUs (shut down at the end when started here). A cluster's nodes must share the output's filesystem."""
    if not items:
        return
    started = not ray.is_initialized()
    opts: dict[str, Any] = {"ignore_reinit_error": True}
    if not verbose:
        opts["logging_level"] = logging.WARNING
    address = os.environ.get("RAY_ADDRESS")
    if address:
        ray.init(address=address, **opts)
    else:
        ray.init(num_cpus=jobs, include_dashboard=False, **opts)
    try:
        remote = ray.remote(call)
        refs = {remote.remote(work, item, None): item for item in items}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            yield _ray_result(ray, ready[0])
            if report is not None and units is not None:
                report(units(refs[ready[0]]))
    finally:
        if started:
            ray.shutdown()


def _ray_result(ray: Any, ref: Any) -> Any:
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as exc:
        cause = getattr(exc, "cause", None)
        if isinstance(cause, WorkerError | WallfollowError):
            raise WallfollowError(cause.message, cause.where) from None
        raise
