"""Adaptive artificial potential field (paper section 3.2, eqs. 11-18).

Conventions (see ``docs/equations.md``): ``X_gi`` are the virtual targets of eq. 2, held
constant when differentiating; ``Y_i = X_i + D_i`` is the leader position UAV ``i`` implies, so
the formation is in place exactly when all ``Y_i`` agree.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from swarmfield.method.fields._pairs import inverse_gap, sum_by_uav
from swarmfield.model.geometry import Contacts

#: ``delta`` of eq. 18.
GAIN_DELTA = 1e-8
#: Smallest goal distance used where eqs. 12, 15 and 16 divide by it or raise it to ``b - 1``.
RHO_G_FLOOR = 1e-8


def formation_attraction(
    X: np.ndarray,
    goals: np.ndarray,
    offsets: np.ndarray,
    laplacian: sp.csr_array | np.ndarray,
    k: np.ndarray,
    k_consensus: np.ndarray | float | None = None,
) -> np.ndarray:
    """Goal plus consensus attraction (eq. 13, sign corrected), ``(n, d)``.

    ``F_att,i = -k_i (X_i - X_gi) - c_i sum_j a_ij (Y_i - Y_j)`` with ``Y = X + D``, i.e.
    ``-k (X - X_g) - c L Y``. The printed ``-(D_i - D_j)`` would drive the formation to its
    mirror image; with eq. 2 the consistent sign is ``+(D_i - D_j)``.

    Parameters
    ----------
    k
        ``(n,)`` gain of the goal term (eq. 18's adaptive ``k_att,i``).
    k_consensus
        Gain ``c`` of the consensus term, ``(n,)`` or a scalar; ``None`` means ``k``
        (eq. 13 as printed, one gain on both terms). Eq. 11 carries a single ``k_att`` over
        the whole double sum, which reads as ``c = k_att0``.
    """
    c = k if k_consensus is None else np.broadcast_to(np.asarray(k_consensus, float), k.shape)
    return -k[:, None] * (X - goals) - c[:, None] * (laplacian @ (X + offsets))


def formation_potential(
    X: np.ndarray,
    goals: np.ndarray,
    offsets: np.ndarray,
    edges: np.ndarray,
    k: np.ndarray,
    k_consensus: np.ndarray | float | None = None,
) -> np.ndarray:
    """The part of eq. 11 that depends on ``X_i``, per UAV, ``(n,)``.

    ``U_i = k_i ||X_i - X_gi||^2 / 2 + c_i sum_j a_ij ||Y_i - Y_j||^2 / 2``; its gradient in
    ``X_i`` is ``-F_att,i`` of [`formation_attraction`][] with the same gains.

    Parameters
    ----------
    edges
        ``(2E, 2)`` directed edge list holding both ``(i, j)`` and ``(j, i)``.
    k, k_consensus
        As in [`formation_attraction`][].
    """
    c = k if k_consensus is None else np.broadcast_to(np.asarray(k_consensus, float), k.shape)
    Y = X + offsets
    gap = Y[edges[:, 0]] - Y[edges[:, 1]]
    consensus = sum_by_uav(edges[:, 0], np.einsum("ed,ed->e", gap, gap), X.shape[0])
    rel = X - goals
    return 0.5 * (k * np.einsum("nd,nd->n", rel, rel) + c * consensus)


def _goal_terms(X: np.ndarray, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``rho_g`` floored, and the unit vector from the goal to the UAV (zero at the goal)."""
    rel = X - goals
    rho_g = np.linalg.norm(rel, axis=1)
    safe = np.maximum(rho_g, RHO_G_FLOOR)
    return safe, rel / safe[:, None]


def repulsion(
    contacts: Contacts,
    X: np.ndarray,
    goals: np.ndarray,
    k_rep: float,
    rho0: float,
    b: float,
) -> np.ndarray:
    """Goal-scaled repulsion summed over obstacles (eqs. 14-16 with 10), ``(n, d)``.

    ``F_rep1 = k_rep (1/rho - 1/rho0) rho^-2 rho_g^b grad rho`` pushes away from the obstacle;
    ``F_rep2 = -(b/2) k_rep (1/rho - 1/rho0)^2 rho_g^(b-1) (X - X_g)/rho_g`` pulls toward the
    goal; ``rho_g = ||X_i - X_gi||``. Zero for ``rho >= rho0``.
    """
    n = X.shape[0]
    rho, gap = inverse_gap(contacts.dist, rho0)
    rho_g, e_g = _goal_terms(X, goals)
    u = contacts.uav
    away = (k_rep * gap / rho**2 * rho_g[u] ** b)[:, None] * contacts.normal
    toward = (-0.5 * b * k_rep * gap**2 * rho_g[u] ** (b - 1.0))[:, None] * e_g[u]
    return sum_by_uav(u, away + toward, n)


def repulsion_potential(
    contacts: Contacts,
    X: np.ndarray,
    goals: np.ndarray,
    k_rep: float,
    rho0: float,
    b: float,
) -> np.ndarray:
    """``U_rep = k_rep (1/rho - 1/rho0)^2 rho_g^b / 2`` summed over obstacles (eq. 12), ``(n,)``."""
    _, gap = inverse_gap(contacts.dist, rho0)
    rho_g, _ = _goal_terms(X, goals)
    u = contacts.uav
    return sum_by_uav(u, 0.5 * k_rep * gap**2 * rho_g[u] ** b, X.shape[0])


def adaptive_gain(
    in_zone: np.ndarray,
    rho_g: np.ndarray,
    k_att0: float,
    h: np.ndarray,
    tau: np.ndarray,
    rho_g_threshold: float,
) -> np.ndarray:
    """Adaptive attractive gain ``k_att,i`` (eq. 18), ``(n,)``.

    ``k_att0`` inside any obstacle's influence zone (``F_rep != 0``); otherwise ``h_i k_att0``
    within ``rho_g_threshold`` of the target, and ``tau_i k_att0 / (rho_g + delta)`` beyond it.
    """
    free = np.where(rho_g < rho_g_threshold, h * k_att0, tau * k_att0 / (rho_g + GAIN_DELTA))
    return np.where(in_zone, k_att0, free)
