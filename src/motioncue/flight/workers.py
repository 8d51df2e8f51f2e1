"""Worker processes of the yardsticks (evaluate, omct, tune): jobs through a process pool, a progress bar."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Callable, Iterable, Iterator, TypeVar

J = TypeVar("J")
R = TypeVar("R")


def progress_bar(enabled: bool, total: int, unit: str):
    """A tqdm bar on stderr (hidden unless stderr is a terminal), or None when not ``enabled``."""
    if not enabled:
        return None
    import sys

    from tqdm import tqdm

    return tqdm(total=total, unit=unit, disable=not sys.stderr.isatty(), leave=False)


def completed(fn: Callable[[J], R], jobs: Iterable[J], n_workers: int, bar=None) -> Iterator[tuple[J, R]]:
    """(job, fn(job)) for every job: in order in this process for one worker, else as a pool ends them.

    ``bar`` (optional) ticks once per job, after the caller has taken its result.
    """
    if n_workers == 1:
        for j in jobs:
            yield j, fn(j)
            if bar is not None:
                bar.update(1)
        return
    with ProcessPoolExecutor(max_workers=n_workers) as pool:
        futs = {pool.submit(fn, j): j for j in jobs}
        for f in as_completed(futs):
            yield futs[f], f.result()
            if bar is not None:
                bar.update(1)
