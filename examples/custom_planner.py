"""A planner of your own, registered by name and flown on a shipped scenario.

``Straight`` flies each UAV at its virtual target (eq. 2) at ``uavs.v_max``, slowing down
over the last metre, and avoids nothing: a template for a real planner, not one. Run it as

    python examples/custom_planner.py

It prints each run's status: in the open the formation reaches its goal; in the shipped
``example-open`` field of circles, and in ``example-moving`` with its crossing circles, it
flies into one, which the simulator detects and reports (the loop measures every body's
clearance itself, whatever the planner says).
"""

from __future__ import annotations

import numpy as np

from swarmfield import load_scenario, simulate
from swarmfield.errors import ScenarioError
from swarmfield.method.contract import Planner, Step
from swarmfield.method.planners import register
from swarmfield.model.scenario import Scenario
from swarmfield.studies.reproduce import scenario_path


@register
class Straight(Planner):
    """Straight at each UAV's virtual target at ``uavs.v_max``, slowing over the last metre;
    no obstacle avoidance."""

    name = "straight"
    uses = ()

    @classmethod
    def check(cls, scenario: Scenario) -> None:
        if scenario.uavs.v_max is None:
            raise ScenarioError("uavs.v_max: planner straight needs a speed; set uavs.v_max")

    def step(self, t: float, X: np.ndarray) -> Step:
        goals = self.formation.targets(X)
        to_goal = goals - X
        distance = np.linalg.norm(to_goal, axis=1, keepdims=True)
        speed = self.scenario.limit("v_max")[:, None] * np.minimum(distance, 1.0)
        u = np.divide(to_goal, distance, out=np.zeros_like(X), where=distance > 0) * speed
        return Step(u, u, goals, self.world.clearance(X) < self.params.rho0)


def main() -> int:
    path = scenario_path("example-open.yaml")
    runs = {
        "open": load_scenario(path, ["planner.name=straight", "obstacles=[]"]),
        "example-open": load_scenario(path, ["planner.name=straight"]),
        "example-moving": load_scenario(
            scenario_path("example-moving.yaml"), ["planner.name=straight"]
        ),
    }
    for label, scenario in runs.items():
        result = simulate(scenario)
        print(f"{label}: {result.status} ({result.message}), engine {result.engine}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
