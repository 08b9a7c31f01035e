"""The paths a vehicle model flew for a run: ``RUN_DIR/track/flown.npz``.

[`swarmfield.flight.track`][] writes the folder `TRACK_FOLDER` inside a run folder; this
module names its files and reads back the part every other reader needs (times and positions
in the scenario's own units and axes), so that the replay ([`swarmfield.export.replay`][])
can draw the flown paths beside the planned ones without knowing how they were flown.
"""

from __future__ import annotations

import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swarmfield.errors import RunFolderError
from swarmfield.results.result import _npy_header

#: The folder ``swarmfield track`` writes inside a run folder.
TRACK_FOLDER = "track"
#: The flown trajectories inside it (``np.savez``, read with ``allow_pickle=False``).
FLOWN_FILE = "flown.npz"
#: Most samples per UAV read back (an hour at 100 Hz).
MAX_SAMPLES = 360_000


@dataclass(frozen=True)
class Flown:
    """Flown paths in the scenario's units and axes.

    Attributes
    ----------
    t
        ``(T,)`` sample times, seconds, the run's clock (increasing).
    X
        ``(T, n, d)`` flown positions in scenario units (a 2D run's flight level left out).
    """

    t: np.ndarray
    X: np.ndarray


def read_flown(path: str | Path, n: int, d: int) -> Flown:
    """The times and positions of a ``flown.npz`` file for a run of ``n`` UAVs in ``d``
    dimensions, checked from the array headers before they are read.

    Raises
    ------
    RunFolderError
        The file is missing or damaged, or its arrays do not fit the run (shapes, types,
        more than `MAX_SAMPLES` samples, times not increasing, positions not finite).
    """
    path = Path(path)
    if not path.is_file():
        raise RunFolderError(f"{path}: missing (write it again with swarmfield track --force)")
    try:
        with zipfile.ZipFile(path) as archive:
            (t_shape, t_type), (x_shape, x_type) = (
                _npy_header(archive, f"{name}.npy") for name in ("t", "X")
            )
        samples = t_shape[0] if len(t_shape) == 1 else -1
        if not 1 <= samples <= MAX_SAMPLES or x_shape != (samples, n, d):
            raise RunFolderError(
                f"{path}: t {t_shape} and X {x_shape} do not fit a run of {n} UAVs in {d}D"
            )
        if t_type.kind != "f" or x_type.kind != "f" or max(t_type.itemsize, x_type.itemsize) > 8:
            raise RunFolderError(f"{path}: t and X must be float64, not {t_type} and {x_type}")
        with np.load(path, allow_pickle=False) as data:
            t, X = data["t"].astype(float), data["X"].astype(float)
    except RunFolderError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as err:
        raise RunFolderError(f"{path}: damaged ({err})") from None
    if not (np.isfinite(t).all() and np.isfinite(X).all() and np.all(np.diff(t) > 0)):
        raise RunFolderError(f"{path}: times not increasing or positions not finite")
    return Flown(t, X)


def flown_paths(run_dir: str | Path | None, n: int, d: int) -> Flown | None:
    """The flown paths in ``run_dir/track/`` ([`read_flown`][]), or ``None`` when there is
    no such folder (or no ``run_dir``)."""
    if run_dir is None:
        return None
    track = Path(run_dir) / TRACK_FOLDER
    if not track.is_dir():
        return None
    return read_flown(track / FLOWN_FILE, n, d)
