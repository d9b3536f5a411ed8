"""Progress display for the command line (stderr); the numerics only call callbacks."""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager

from tqdm import tqdm


@contextmanager
def stage(label: str, enabled: bool = True):
    """Print ``label …`` and, on exit, the elapsed time."""
    t0 = time.perf_counter()
    if enabled:
        print(f"[squidflow] {label} ...", file=sys.stderr, flush=True)
    yield
    if enabled:
        print(f"[squidflow] {label}: done in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)


def bar(total: int, desc: str, unit: str, enabled: bool = True):
    """A tqdm bar on stderr with rate and ETA, and a ``progress(done, total)`` callback for it."""
    pbar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=not enabled, leave=True,
                dynamic_ncols=True, mininterval=0.5)

    def callback(done: int, _total: int) -> None:
        pbar.update(done - pbar.n)

    return pbar, callback
