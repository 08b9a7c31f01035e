"""The leader's potential field as a map: why a U-trap traps.

The map is the leader's own field, ``U(x) = k ||x - X_g1||^2 / 2 + U_rep(x)`` with the
scenario's repulsion (eq. 12 for the AAPF family, eq. 6 for ``apf``), without the consensus
term (it depends on where the followers are). The gain is held at ``k_att0``, its value inside
influence zones (eq. 18), because the switching of eq. 18 makes ``U`` jump at zone borders and
would show minima there that are artefacts of the map, not traps. Moving obstacles are drawn and
counted where they are at ``t = 0`` (the title says so).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from scipy.optimize import minimize

from swarmfield.method.fields import aapf, apf
from swarmfield.model.scenario import Scenario
from swarmfield.model.sections import MAX_PAIRS
from swarmfield.plot.figures import draw_obstacles

#: Planners whose repulsion is the goal-scaled one of eqs. 12-16.
_AAPF_FAMILY = ("aapf", "dsa-aapf")


def leader_field(scenario: Scenario, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``U`` and the force ``-grad U`` of the leader's field at ``(p, 2)`` points."""
    p = scenario.planner
    goals = np.broadcast_to(scenario.formation_model.goal, points.shape)
    c = scenario.world.query(points, p.rho0)
    k = np.full(points.shape[0], p.k_att0)
    if p.name in _AAPF_FAMILY:
        rep_u = aapf.repulsion_potential(c, points, goals, p.k_rep, p.rho0, p.b)
        rep_f = aapf.repulsion(c, points, goals, p.k_rep, p.rho0, p.b)
    else:
        rep_u = apf.repulsion_potential(c, points.shape[0], p.k_rep, p.rho0)
        rep_f = apf.repulsion(c, points.shape[0], p.k_rep, p.rho0)
    return apf.attraction_potential(points, goals, k) + rep_u, apf.attraction(
        points, goals, k
    ) + rep_f


def _on_grid(scenario: Scenario, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """[`leader_field`][] and the clearance at many points, in chunks of at most
    `MAX_PAIRS` point-obstacle pairs, so memory stays bounded."""
    chunk = max(1, MAX_PAIRS // max(1, scenario.field_elements))
    U, F, clearance = [], [], []
    for s in range(0, points.shape[0], chunk):
        part = points[s : s + chunk]
        u, f = leader_field(scenario, part)
        U.append(u)
        F.append(f)
        clearance.append(scenario.world.clearance(part))
    return np.concatenate(U), np.concatenate(F), np.concatenate(clearance)


def _extent(scenario: Scenario, margin: float) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = scenario.extent(until=0.0)
    return lo - margin, hi + margin


def local_minima(scenario: Scenario, resolution: int = 200, margin: float = 2.0) -> np.ndarray:
    """Local minima of the leader's field other than the goal, ``(k, 2)``.

    Grid points lower than their eight neighbours (outside obstacles) are refined with
    Nelder-Mead and merged when closer than two grid cells.
    """
    lo, hi = _extent(scenario, margin)
    xs, ys = np.linspace(lo[0], hi[0], resolution), np.linspace(lo[1], hi[1], resolution)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    U, _, clearance = _on_grid(scenario, pts)
    U = U.reshape(gx.shape)
    free = clearance.reshape(gx.shape) > 0
    U = np.where(free, U, np.inf)
    core = U[1:-1, 1:-1]
    is_min = np.isfinite(core)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dx or dy:
                is_min &= core < U[1 + dy : U.shape[0] - 1 + dy, 1 + dx : U.shape[1] - 1 + dx]
    rows, cols = np.nonzero(is_min)
    cell = max((hi[0] - lo[0]), (hi[1] - lo[1])) / (resolution - 1)
    goal = scenario.formation_model.goal

    def energy(x: np.ndarray) -> float:
        if scenario.world.clearance(x[None])[0] <= 0:
            return np.inf
        return float(leader_field(scenario, x[None])[0][0])

    found: list[np.ndarray] = []
    for r, c in zip(rows + 1, cols + 1, strict=True):
        x = minimize(
            energy,
            np.array([gx[r, c], gy[r, c]]),
            method="Nelder-Mead",
            options={"xatol": cell / 10, "fatol": 1e-9},
        ).x
        if np.linalg.norm(x - goal) < 2 * cell:
            continue
        if all(np.linalg.norm(x - y) > 2 * cell for y in found):
            found.append(x)
    return np.array(found).reshape(-1, 2)


def field_map(
    scenario: Scenario, ax: Axes | None = None, resolution: int = 200, margin: float = 2.0
) -> tuple[Figure, dict]:
    """Heat map and contours of the leader's ``U``, streamlines of its force, obstacles and the
    local minima found by [`local_minima`][] (2D scenarios)."""
    if scenario.dim != 2:
        raise ValueError("field maps are 2D; this scenario is 3D")
    if ax is None:
        fig, ax = plt.subplots(figsize=(7.5, 6))
    else:
        fig = ax.figure
    lo, hi = _extent(scenario, margin)
    xs, ys = np.linspace(lo[0], hi[0], resolution), np.linspace(lo[1], hi[1], resolution)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    U, F, clearance = _on_grid(scenario, pts)
    inside = clearance <= 0
    U = np.ma.masked_array(U, inside).reshape(gx.shape)
    positive = U.compressed()[U.compressed() > 0]
    # The repulsion next to a wall dwarfs everything else; saturate the top 5 %.
    norm = (
        LogNorm(vmin=max(positive.min(), 1e-3), vmax=float(np.percentile(positive, 95)))
        if positive.size
        else None
    )
    mesh = ax.pcolormesh(gx, gy, U, norm=norm, cmap="viridis", shading="auto", zorder=0)
    contours = ax.contour(
        gx,
        gy,
        U,
        levels=np.geomspace(norm.vmin, norm.vmax, 14) if norm else 14,
        colors="white",
        linewidths=0.4,
        alpha=0.6,
        zorder=1,
    )
    Fx = np.where(inside, np.nan, F[:, 0]).reshape(gx.shape)
    Fy = np.where(inside, np.nan, F[:, 1]).reshape(gx.shape)
    stream = ax.streamplot(
        xs, ys, Fx, Fy, color="white", linewidth=0.5, density=1.2, arrowsize=0.6, zorder=2
    )
    patches, _ = draw_obstacles(ax, scenario, zones=False)
    minima = local_minima(scenario, resolution=min(resolution, 160), margin=margin)
    marks = ax.scatter(
        *minima.T,
        marker="X",
        s=90,
        color="white",
        edgecolor="black",
        zorder=5,
        label=f"local minima ({len(minima)})",
    )
    ax.scatter(
        *scenario.formation_model.goal,
        marker="*",
        s=160,
        color="gold",
        edgecolor="black",
        zorder=5,
        label="goal",
    )
    fig.colorbar(mesh, ax=ax, label="U (leader, gain k_att0)")
    ax.set_aspect("equal")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    when = ", obstacles at t = 0" if scenario.world.moving else ""
    ax.set_title(
        f"{scenario.name}: leader's potential and force ({scenario.planner.name}{when})",
        fontsize=10,
    )
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize=8)
    return fig, {
        "mesh": mesh,
        "contours": contours,
        "stream": stream,
        "obstacles": patches,
        "minima": minima,
        "minima_markers": marks,
    }
