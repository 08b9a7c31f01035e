"""The compiled engine built before it is needed: ``python -m swarmfield.engine.warmup``.

numba compiles the engine's kernels on their first call in a new installation and keeps the
machine code in its on-disk cache; that first compilation takes minutes
(``docs/engines.md``). [`build`][] makes it happen once, by running short versions of the
shipped scenarios that call every kernel (a 2D world, an escape, 3D, moving obstacles and a
batch). [`start`][] runs it in a detached, low-priority process, which ``swarmfield run``
uses when the cache is empty: that first run takes the numpy engine (the same result to
rounding) while the engine is built for the runs after it. One build runs at a time (a lock
file in the temporary folder); another start while it runs does nothing.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario

#: Shipped scenarios that, cut short, call every kernel; with the ``sim.t_max`` each runs to.
WORLDS = {
    "paper-4.1-group1.yaml": 0.01,
    "paper-4.3-left-open.yaml": 0.05,  # the annealing escape
    "example-3d.yaml": 0.05,
    "example-moving.yaml": 0.05,
}
#: Name of the lock file beside numba's cache index.
LOCK = "swarmfield-build.lock"


def worlds() -> list[Scenario]:
    """The scenarios of `WORLDS`, loaded from the package's shipped files."""
    from swarmfield.model.scenario import load_scenario

    shipped = Path(__file__).resolve().parent.parent / "scenarios"
    return [
        load_scenario(shipped / name, [f"sim.t_max={t}", "sim.engine=compiled"])
        for name, t in WORLDS.items()
    ]


def build(extra: Sequence[Scenario] = ()) -> None:
    """Compile (or load from the cache) every kernel of the compiled engine: one run of each
    of `worlds` and ``extra``, and a batch of the first two."""
    from swarmfield.engine.compiled import loop as compiled

    scenarios = [*worlds(), *extra]
    for sc in scenarios:
        compiled.simulate_compiled(sc)
    compiled.simulate_batch(scenarios[:2])


def _lock_path() -> Path:
    """The lock file of this installation's builds, in the temporary folder (named by a
    digest of where the package is, as each installation has a cache of its own)."""
    where = str(Path(__file__).resolve().parent).encode()
    name = f"swarmfield-build-{hashlib.blake2b(where, digest_size=6).hexdigest()}.lock"
    return Path(tempfile.gettempdir()) / name


@contextlib.contextmanager
def _held(path: Path) -> Iterator[bool]:
    """Whether this process holds the lock at ``path`` (``False``: another build runs)."""
    import fcntl

    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def running() -> bool:
    """Whether a build holds the lock now."""
    if sys.platform == "win32":
        return False
    with _held(_lock_path()) as mine:
        return not mine


def start() -> bool:
    """Start a build in a detached process at low priority, unless one runs; whether one
    was started. Its output is dropped: a build that fails leaves the cache as it was, and
    the next run compiles in the foreground."""
    if sys.platform == "win32" or running():
        return False
    subprocess.Popen(
        [sys.executable, "-m", "swarmfield.engine.warmup"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # not stopped by the terminal's Ctrl-C, nor waited for
    )
    return True


def main() -> int:
    """Build under the lock, at low priority; 0 when built (or another build holds the
    lock), 2 without numba."""
    from swarmfield.engine.compiled import loop as compiled

    if compiled.numba is None:
        print("the compiled engine needs numba: pip install 'swarmfield[fast]'", file=sys.stderr)
        return 2
    os.nice(10)  # the user's own work first
    with _held(_lock_path()) as mine:
        if mine:
            build()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
