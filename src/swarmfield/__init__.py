"""swarmfield: multi-UAV formation flight with obstacle avoidance by artificial potential fields.

The three hops from a scenario file to a result:

```python
from swarmfield import load_scenario, simulate

result = simulate(load_scenario("scenarios/paper-4.1-group3.yaml"))
result.save("runs/demo")
```
"""

from swarmfield.engine.simulate import simulate, simulate_batch
from swarmfield.errors import ScenarioError, SwarmfieldError
from swarmfield.method.planners import PLANNERS, Planner
from swarmfield.model.scenario import Scenario, load_scenario, scenario_from_dict
from swarmfield.results.result import Result, Status

__version__ = "0.1.0"

__all__ = [
    "PLANNERS",
    "Planner",
    "Result",
    "Scenario",
    "ScenarioError",
    "Status",
    "SwarmfieldError",
    "__version__",
    "load_scenario",
    "scenario_from_dict",
    "simulate",
    "simulate_batch",
]
