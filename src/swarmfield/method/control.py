"""The consensus controllers of Table 1 and the control law of eq. 19.

A controller is a direction function ``s`` and a shaping function ``phi``:

==========  =============================  ====================================
name        ``s(z)``                       ``phi(|z|)``
==========  =============================  ====================================
sign        ``sign(z)``
sat         ``5(|z + 0.1| - |z - 0.1|)``   (``= clip(10 z, -1, 1)``)
smooth      ``z / (|z| + 0.1)``
linear                                     ``|z|`` (exponential convergence)
finite-time                                ``2 |z|^0.5``
fixed-time                                 ``2 |z|^0.5 + 2 |z|^1.5``
==========  =============================  ====================================

Eq. 19 applies them to each component of the smoothed force ``F'`` (``mode="componentwise"``,
as printed). ``mode="direction"`` applies them to the norm instead,
``u = gamma s(||F'||) phi(||F'||) F'/||F'||``, which keeps the direction of ``F'``.

``mode="cruise"`` (not in the paper) keeps the direction of ``F'`` and sets the speed from the
distance ``rho`` to the UAV's target instead of from the force ([`Controller.cruise`][]):
``min(v_max, rho / approach, sqrt(2 brake a_max rho))``, so a UAV flies at its speed bound
until it must brake, brakes within ``brake a_max`` into its target and closes the last stretch
at a rate ``1 / approach``, the pace of ORCA's preferred velocity. The linear ``phi`` slows
a field planner as its force falls, which the field does long before the goal. The followers
in their formation slots add the leader's command to their own ([`Controller.carried`][]):
their slots ``X_1 - D_i`` (eq. 2) move with the leader, so a follower in its slot has nothing
left to correct, where without it a follower tracking a slot that moves at ``v_max`` would
trail it by the braking distance ``v_max^2 / (2 brake a_max)`` and eq. 13's consensus term
would hold the leader back to the followers' pace.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from swarmfield.model.sections import ControllerSpec

Array = np.ndarray


def _sign(z: Array) -> Array:
    return np.sign(z)


def _sat(z: Array) -> Array:
    # Table 1's 5 (|z + 0.1| - |z - 0.1|), written as the clip it equals: the printed form
    # cancels to 0 for |z| > ~1e15 in floating point, which would stop a UAV under a huge force.
    return np.clip(10.0 * z, -1.0, 1.0)


def _smooth(z: Array) -> Array:
    return z / (np.abs(z) + 0.1)


def _linear(a: Array) -> Array:
    return a


def _finite_time(a: Array) -> Array:
    return 2.0 * np.sqrt(a)


def _fixed_time(a: Array) -> Array:
    r = np.sqrt(a)
    return 2.0 * r + 2.0 * a * r


DIRECTION_FUNCTIONS: dict[str, Callable[[Array], Array]] = {
    "sign": _sign,
    "sat": _sat,
    "smooth": _smooth,
}
SHAPING_FUNCTIONS: dict[str, Callable[[Array], Array]] = {
    "linear": _linear,
    "finite-time": _finite_time,
    "fixed-time": _fixed_time,
}
MODES = ("componentwise", "direction", "cruise")


@dataclass(frozen=True)
class Controller:
    """One of the nine Table 1 controllers, applied by eq. 19.

    Parameters
    ----------
    s
        Direction function name: ``"sign"``, ``"sat"`` or ``"smooth"``.
    phi
        Shaping function name: ``"linear"``, ``"finite-time"`` or ``"fixed-time"``.
    mode
        ``"componentwise"`` (eq. 19 as printed), ``"direction"`` (direction-preserving) or
        ``"cruise"`` (the speed from the distance to the target, [`cruise`][]).
    approach, brake
        ``cruise``'s closing time (seconds) and braking fraction of ``a_max``.
    """

    s: str = "sat"
    phi: str = "fixed-time"
    mode: str = "componentwise"
    approach: float = 0.25
    brake: float = 0.5

    def __post_init__(self) -> None:
        for value, table, field in (
            (self.s, DIRECTION_FUNCTIONS, "s"),
            (self.phi, SHAPING_FUNCTIONS, "phi"),
            (self.mode, dict.fromkeys(MODES), "mode"),
        ):
            if value not in table:
                raise ValueError(f"{field}: unknown {value!r}, expected one of {sorted(table)}")

    @classmethod
    def of(cls, spec: ControllerSpec) -> Controller:
        """The controller a scenario's ``planner.controller`` section names."""
        return cls(spec.s, spec.phi, spec.mode, spec.approach, spec.brake)

    @property
    def label(self) -> str:
        """Short name such as ``"sat/fixed-time"``."""
        if self.mode == "cruise":
            return "cruise"
        suffix = "" if self.mode == "componentwise" else f" ({self.mode})"
        return f"{self.s}/{self.phi}{suffix}"

    def __call__(self, force: Array, gamma: Array) -> Array:
        """Control input ``u`` (eq. 19).

        Parameters
        ----------
        force
            ``(n, d)`` smoothed resultant force ``F'`` (eq. 17).
        gamma
            ``(n,)`` controller gains ``gamma_i``.

        Returns
        -------
        numpy.ndarray
            ``(n, d)`` velocities.
        """
        if self.mode == "cruise":
            raise ValueError("mode cruise sets the speed from the distance: call cruise")
        s = DIRECTION_FUNCTIONS[self.s]
        phi = SHAPING_FUNCTIONS[self.phi]
        if self.mode == "componentwise":
            return gamma[:, None] * s(force) * phi(np.abs(force))
        norm = np.linalg.norm(force, axis=1)
        scale = np.zeros_like(norm)
        ok = norm > 0
        scale[ok] = s(norm[ok]) * phi(norm[ok]) / norm[ok]
        return (gamma * scale)[:, None] * force

    def cruise(self, force: Array, rho: Array, v_max: Array, a_max: Array | None) -> Array:
        """``mode="cruise"``: ``u = min(v_max, rho / approach, sqrt(2 brake a_max rho))
        F'/||F'||`` (the braking term only with ``a_max``), zero where ``F'`` is.

        Parameters
        ----------
        force
            ``(n, d)`` smoothed resultant force ``F'`` (eq. 17): the direction.
        rho
            ``(n,)`` distances to the targets (``inf``: fly at ``v_max``, as an escape does).
        v_max, a_max
            ``(n,)`` speed and acceleration bounds (``a_max`` may be ``None``).
        """
        speed = np.minimum(v_max, rho / self.approach)
        if a_max is not None:
            speed = np.minimum(speed, np.sqrt(2.0 * self.brake * a_max * rho))
        norm = np.linalg.norm(force, axis=1)
        scale = np.zeros_like(norm)
        ok = norm > 0
        scale[ok] = speed[ok] / norm[ok]
        return scale[:, None] * force

    def carried(
        self, u: Array, rho: Array, v_max: Array, a_max: Array | None, rigid: Array
    ) -> Array:
        """The ``cruise`` commands of the followers in their formation slots carried by the
        leader's ``u_1``: the slot ``X_1 - D_i`` of eq. 2 moves with the leader.

        Follower ``i`` (``rigid_i``: its offset is the formation's ``D_i``) flies
        ``u_i + lambda u_1``, its own command first: ``lambda`` is the largest in ``[0, 1]``
        keeping ``|u_i + lambda u_1| <= v_max``, and at most ``1 - rho_i / r``, fading to
        none at the braking distance ``r = v_max^2 / (2 brake a_max)`` (``v_max approach``
        without ``a_max``) from its slot, so a follower still finding its way to its slot
        is not swept along the leader's way. A follower in a column on a route is not
        carried: its place moves along the route, not with the leader (carried along the
        route, columns stalled at corridor walls in tests of it).

        Parameters
        ----------
        u
            ``(n, d)`` the commands of [`cruise`][] (each at most ``v_max``), the leader's in
            row 0 (kept).
        rho
            ``(n,)`` distances to the targets.
        v_max, a_max
            ``(n,)`` speed and acceleration bounds (``a_max`` may be ``None``).
        rigid
            ``(n,)`` whether each UAV's offset is the formation's.
        """
        w = np.where(rigid[:, None], u[0], 0.0)
        uw = (u * w).sum(axis=1)
        ww = (w * w).sum(axis=1)
        room = np.maximum(v_max * v_max - (u * u).sum(axis=1), 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.where(ww > 0.0, (np.sqrt(uw * uw + ww * room) - uw) / ww, 0.0)
        reach = v_max * self.approach if a_max is None else v_max * v_max / (2 * self.brake * a_max)
        lam = np.minimum(np.minimum(lam, 1.0), np.maximum(1.0 - rho / reach, 0.0))
        out = u.copy()
        out[1:] = u[1:] + lam[1:, None] * w[1:]
        return out
