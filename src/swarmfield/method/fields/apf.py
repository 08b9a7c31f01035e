"""Classical artificial potential field (paper section 3.1, eqs. 4-10).

``k`` may be a scalar or an ``(n,)`` array of per-UAV gains. Contacts come from
[`swarmfield.model.geometry.World.query`][] with radius ``rho0``.
"""

from __future__ import annotations

import numpy as np

from swarmfield.method.fields._pairs import inverse_gap, sum_by_uav
from swarmfield.model.geometry import Contacts


def attraction(X: np.ndarray, goals: np.ndarray, k: float | np.ndarray) -> np.ndarray:
    """``F_att = -k (X - X_g)`` (eq. 8), ``(n, d)``."""
    return -np.reshape(k, (-1, 1)) * (X - goals)


def attraction_potential(X: np.ndarray, goals: np.ndarray, k: float | np.ndarray) -> np.ndarray:
    """``U_att = k ||X - X_g||^2 / 2`` (eq. 5), ``(n,)``."""
    return 0.5 * np.asarray(k) * np.einsum("nd,nd->n", X - goals, X - goals)


def repulsion(contacts: Contacts, n: int, k_rep: float, rho0: float) -> np.ndarray:
    """Classical repulsion summed over obstacles (eqs. 9-10), ``(n, d)``.

    ``F = k_rep (1/rho - 1/rho0) rho^-2 grad rho`` for ``rho < rho0``, zero beyond (eq. 9 with
    its printed comma read as a minus).
    """
    rho, gap = inverse_gap(contacts.dist, rho0)
    return sum_by_uav(contacts.uav, (k_rep * gap / rho**2)[:, None] * contacts.normal, n)


def repulsion_potential(contacts: Contacts, n: int, k_rep: float, rho0: float) -> np.ndarray:
    """``U_rep = k_rep (1/rho - 1/rho0)^2 / 2`` summed over obstacles (eq. 6), ``(n,)``."""
    _, gap = inverse_gap(contacts.dist, rho0)
    return sum_by_uav(contacts.uav, 0.5 * k_rep * gap**2, n)
