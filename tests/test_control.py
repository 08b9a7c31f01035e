"""Table 1 controllers and eq. 19, including the convergence laws of the three phi shapes:
for one UAV, no obstacle and constant gain k, the goal error e obeys
``de/dt = -gamma phi(k e)`` (s = sign), whose solutions are

* linear, ``phi = |z|``: ``e(t) = e0 exp(-gamma k t)`` (exponential, never exactly zero);
* finite-time, ``phi = 2|z|^0.5``: ``sqrt(e) = sqrt(e0) - gamma sqrt(k) t``;
* fixed-time, ``phi = 2|z|^0.5 + 2|z|^1.5``: with ``z = k e``,
  ``t = (arctan sqrt(z0) - arctan sqrt(z)) / (gamma k) < pi / (2 gamma k)`` for any ``e0``.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import single_uav
from swarmfield.engine.simulate import simulate
from swarmfield.method.control import DIRECTION_FUNCTIONS, SHAPING_FUNCTIONS, Controller
from swarmfield.model.scenario import scenario_from_dict


def test_table1_direction_functions():
    z = np.linspace(-1, 1, 2001)
    printed = 5.0 * (np.abs(z + 0.1) - np.abs(z - 0.1))  # Table 1 as printed
    np.testing.assert_allclose(DIRECTION_FUNCTIONS["sat"](z), printed, atol=1e-12)
    huge = np.array([-4.7e17, 1e16, 1e300])  # where the printed form cancels to 0
    np.testing.assert_array_equal(DIRECTION_FUNCTIONS["sat"](huge), [-1.0, 1.0, 1.0])
    np.testing.assert_allclose(DIRECTION_FUNCTIONS["sign"](z), np.sign(z))
    np.testing.assert_allclose(DIRECTION_FUNCTIONS["smooth"](z), z / (np.abs(z) + 0.1))
    for s in DIRECTION_FUNCTIONS.values():
        np.testing.assert_allclose(s(-z), -s(z), atol=1e-15)


def test_table1_shaping_functions():
    a = np.array([0.0, 0.25, 1.0, 4.0])
    np.testing.assert_allclose(SHAPING_FUNCTIONS["linear"](a), a)
    np.testing.assert_allclose(SHAPING_FUNCTIONS["finite-time"](a), [0, 1, 2, 4])
    np.testing.assert_allclose(SHAPING_FUNCTIONS["fixed-time"](a), [0, 1.25, 4, 20])


def test_componentwise_law_is_eq19_as_printed(rng):
    F = rng.normal(scale=3, size=(6, 2))
    gamma = rng.uniform(1, 5, size=6)
    u = Controller("smooth", "fixed-time")(F, gamma)
    for i in range(6):
        for k in range(2):
            z = F[i, k]
            want = gamma[i] * z / (abs(z) + 0.1) * (2 * abs(z) ** 0.5 + 2 * abs(z) ** 1.5)
            assert u[i, k] == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("s", ["sign", "sat", "smooth"])
@pytest.mark.parametrize("phi", ["linear", "finite-time", "fixed-time"])
def test_direction_mode_keeps_the_force_direction(rng, s, phi):
    F = rng.normal(size=(8, 3))
    F[0] = 0.0
    u = Controller(s, phi, "direction")(F, np.ones(8))
    cross = np.cross(u, F)
    np.testing.assert_allclose(cross, 0.0, atol=1e-9)
    assert np.all(np.einsum("nd,nd->n", u[1:], F[1:]) > 0)
    np.testing.assert_array_equal(u[0], 0.0)


def test_unknown_controller_names_are_rejected():
    with pytest.raises(ValueError, match="s: unknown 'sgn'"):
        Controller("sgn", "linear")


def run_single(e0: float, k: float, phi: str, dt: float, tol: float = 1e-3):
    data = single_uav(
        [0.0, 0.0], [e0, 0.0], k_att0=k, k_rep=0.0, controller={"s": "sign", "phi": phi}
    )
    data["sim"].update(dt=dt, tol=tol, t_max=5.0)
    return simulate(scenario_from_dict(data))


def test_linear_phi_gives_the_exponential_solution():
    k, e0, dt, tol = 10.0, 5.0, 1e-4, 1e-3
    r = run_single(e0, k, "linear", dt, tol)
    e = e0 - r.X[:, 0, 0]
    np.testing.assert_allclose(e, e0 * np.exp(-k * r.t), rtol=5e-3)
    # Explicit Euler solves e_{j+1} = (1 - k dt) e_j exactly: the first j with e_j < tol.
    steps = int(np.ceil(np.log(tol / e0) / np.log(1 - k * dt)))
    assert r.steps == steps
    continuous = np.log(e0 / tol) / k
    assert abs(r.t_end - continuous) <= continuous * k * dt
    np.testing.assert_array_equal(r.X[:, 0, 1], 0.0)


def test_finite_time_phi_reaches_the_goal_at_the_predicted_time():
    k, e0, dt = 16.0, 9.0, 1e-4
    r = run_single(e0, k, "finite-time", dt)
    e = e0 - r.X[:, 0, 0]
    np.testing.assert_allclose(np.sqrt(e), np.sqrt(e0) - np.sqrt(k) * r.t, atol=2e-3)
    predicted = (np.sqrt(e0) - np.sqrt(1e-3)) / np.sqrt(k)
    assert r.t_end == pytest.approx(predicted, abs=5 * dt)


@pytest.mark.parametrize("e0", [1.0, 100.0])
def test_fixed_time_phi_is_bounded_whatever_the_start(e0):
    k, dt, tol = 10.0, 2e-5, 1e-3
    r = run_single(e0, k, "fixed-time", dt, tol)
    predicted = (np.arctan(np.sqrt(k * e0)) - np.arctan(np.sqrt(k * tol))) / k
    assert r.t_end == pytest.approx(predicted, rel=5e-3, abs=3 * dt)
    assert r.t_end < np.pi / (2 * k)


def test_exponential_time_grows_with_distance_but_fixed_time_does_not():
    lin = [run_single(e0, 10.0, "linear", 1e-4).t_end for e0 in (1.0, 100.0)]
    fixed = [run_single(e0, 10.0, "fixed-time", 2e-5).t_end for e0 in (1.0, 100.0)]
    assert lin[1] - lin[0] == pytest.approx(np.log(100.0) / 10.0, rel=0.01)
    assert fixed[1] - fixed[0] < 0.2 * (lin[1] - lin[0])
