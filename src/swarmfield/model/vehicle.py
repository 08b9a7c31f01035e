"""Vehicle limits: what a commanded velocity becomes on a real airframe (not in the paper).

``uavs.v_max`` caps the norm of each UAV's velocity; ``uavs.a_max`` makes the velocity a state
that follows the command at most that fast (a double integrator, ``dV/dt = a`` with
``||a|| <= a_max``), starting at rest. Without either, the velocity is the command, as in the
paper's eq. 1. Units are those of the scenario: metres and seconds throughout.
"""

from __future__ import annotations

import numpy as np

from swarmfield.model.scenario import Scenario


def limit_norm(v: np.ndarray, cap: np.ndarray) -> np.ndarray:
    """Rows of ``v`` ``(n, d)`` shortened to at most ``cap`` ``(n,)`` in norm."""
    norm = np.linalg.norm(v, axis=1)
    scale = np.minimum(1.0, np.divide(cap, norm, out=np.ones_like(norm), where=norm > cap))
    return v * scale[:, None]


class Vehicle:
    """The velocity each UAV actually flies, given the planner's command."""

    def __init__(self, scenario: Scenario) -> None:
        self.v_max = scenario.limit("v_max")
        self.a_max = scenario.limit("a_max")
        self.dt = scenario.sim.dt
        self.V = np.zeros((scenario.n, scenario.dim))

    def velocity(self, command: np.ndarray) -> np.ndarray:
        """The velocity flown this step (``(n, d)``) for the commanded one."""
        if self.v_max is not None:
            command = limit_norm(command, self.v_max)
        if self.a_max is None:
            return command
        self.V = self.V + limit_norm(command - self.V, self.a_max * self.dt)
        return self.V
