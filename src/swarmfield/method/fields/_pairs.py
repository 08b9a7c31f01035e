"""Summing per-pair terms into per-UAV totals."""

from __future__ import annotations

import numpy as np

#: Smallest obstacle distance used inside a repulsion formula. A UAV closer than this (or inside
#: an obstacle) is in collision; the floor only keeps the force finite so the run can report it.
RHO_FLOOR = 1e-6


def sum_by_uav(uav: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Sum pair values ``(p,)`` or ``(p, d)`` into ``(n,)`` or ``(n, d)`` by UAV index."""
    if values.ndim == 1:
        return np.bincount(uav, weights=values, minlength=n)
    return np.stack(
        [np.bincount(uav, weights=values[:, k], minlength=n) for k in range(values.shape[1])],
        axis=1,
    )


def inverse_gap(dist: np.ndarray, rho0: float) -> tuple[np.ndarray, np.ndarray]:
    """``rho`` floored at `RHO_FLOOR` and ``1/rho - 1/rho0`` for pairs with ``rho < rho0``."""
    rho = np.maximum(dist, RHO_FLOOR)
    return rho, 1.0 / rho - 1.0 / rho0
