"""Worker processes: a function over a list of work on a process pool that stops at once on
Ctrl-C (the runs of a study, the UAVs of a tracked flight, a study's figures)."""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator
from typing import Any


def run_pool(
    func: Callable[[Any], Any], work: list[Any], jobs: int | None = None, ordered: bool = True
) -> Iterator[Any]:
    """``func`` over ``work`` in ``jobs`` worker processes (default: one per core), in order
    (or as they finish, with ``ordered`` false); in this process with one job.

    Workers ignore Ctrl-C; the caller's ``KeyboardInterrupt`` (or closing the generator)
    terminates them at once, so a batch stops within a second.
    """
    workers = jobs or os.cpu_count() or 1
    if workers == 1:
        yield from map(func, work)
        return
    with multiprocessing.Pool(workers, initializer=_ignore_interrupts) as pool:  # exit: terminate
        yield from (pool.imap if ordered else pool.imap_unordered)(func, work)


def _ignore_interrupts() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
