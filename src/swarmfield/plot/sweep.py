"""Figures of a sweep (``swarmfield sweep-plot``): a metric against one parameter, one line per
group with its interval, or against two parameters as heat maps, one per group.

``success`` is the rate of runs that reached the goal among those not refused, with its 95 %
Wilson score interval; any other metric is a numeric column, drawn as the median and the
quartiles over the runs that reached the goal. Lines of different groups are drawn a little
apart along ``x`` so equal values stay visible.
"""

from __future__ import annotations

import math
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from swarmfield.errors import OptionError, choice
from swarmfield.plot.figures import legend_outside

#: z of the 95 % interval.
Z95 = 1.959963984540054
#: The side, in inches, of a heat map's cells together.
HEAT_MAP_SIZE = 3.2


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n`` (``(0, 1)`` when ``n`` is 0)."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # exact at the ends, where rounding would leave the rate just outside its interval
    return (0.0 if k == 0 else centre - half), (1.0 if k == n else centre + half)


def _values(rows: list[dict[str, Any]], column: str) -> list[Any]:
    """The distinct values of a column: sorted numbers, or text in order of appearance."""
    seen = list(dict.fromkeys(_key(r[column]) for r in rows))
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in seen):
        return sorted(seen)
    return seen


def _key(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def cell(rows: list[dict[str, Any]], metric: str) -> dict[str, float | int | None]:
    """The metric over some runs: ``value``, ``low``, ``high`` and ``runs`` counted."""
    runs = [r for r in rows if r["status"] != "refused"]
    if metric == "success":
        k = sum(bool(r["reached"]) for r in runs)
        low, high = wilson(k, len(runs))
        value = k / len(runs) if runs else None
        return {"value": value, "low": low, "high": high, "runs": len(runs)}
    data = np.array(
        [float(r[metric]) for r in runs if r["reached"] and r[metric] is not None], dtype=float
    )
    if data.size == 0:
        return {"value": None, "low": None, "high": None, "runs": 0}
    q1, median, q3 = np.percentile(data, [25, 50, 75])
    return {"value": float(median), "low": float(q1), "high": float(q3), "runs": int(data.size)}


def check_columns(table: Any, columns: dict[str, str | None], metric: str) -> None:
    """Refuse, with a did-you-mean hint, an option of ``columns`` (option -> column) naming
    no column of the runs' ``table``, and a ``metric`` that is neither ``success`` nor a
    numeric column."""
    import pyarrow as pa

    names = table.column_names
    for option, column in columns.items():
        if column is not None:
            choice(option, column, names, "column")
    if metric == "success":
        return
    kinds = {n: table[n].type for n in names}
    numeric = [n for n, k in kinds.items() if pa.types.is_integer(k) or pa.types.is_floating(k)]
    if metric in names and metric not in numeric:
        raise OptionError(
            f"--metric: column {metric!r} is not numeric; expected success or one of {numeric}"
        )
    choice("--metric", metric, ["success", *numeric], "metric")


def _check(table: Any, columns: dict[str, str | None], metric: str) -> list[dict[str, Any]]:
    check_columns(table, columns, metric)
    return table.to_pylist()


def _label(metric: str) -> str:
    return "success rate" if metric == "success" else metric


def _note(metric: str, band: bool) -> str:
    """What the figure shows, for its title."""
    if metric == "success":
        return "runs that reached the goal" + (" (95 % Wilson interval)" if band else "")
    what = "median and quartiles" if band else "median"
    return f"{what} of {metric} over the runs that reached the goal"


def sweep_figure(table: Any, x: str, y: str | None, metric: str, by: str) -> Figure:
    """The figure of ``metric`` against ``x`` (and ``y``) per value of ``by``, from the rows
    of [`swarmfield.studies.sweep.read_runs`][]."""
    rows = _check(table, {"--x": x, "--y": y, "--by": by}, metric)
    groups = _values(rows, by)
    if y is None:
        return _lines(rows, x, metric, by, groups)
    return _heat_maps(rows, x, y, metric, by, groups)


def _lines(rows: list[dict], x: str, metric: str, by: str, groups: list[Any]) -> Figure:
    xs = _values(rows, x)
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in xs)
    fig, ax = plt.subplots(figsize=(7.5, 4.5), layout="constrained")
    colours = plt.get_cmap("tab10")
    # groups side by side at each x, so equal values do not hide each other
    span = (max(xs) - min(xs) if numeric and len(xs) > 1 else 1.0) or 1.0
    dodge = 0.012 * span if len(groups) > 1 else 0.0
    for k, group in enumerate(groups):
        mine = [r for r in rows if _key(r[by]) == group]
        cells = [cell([r for r in mine if _key(r[x]) == v], metric) for v in xs]
        keep = [i for i, c in enumerate(cells) if c["value"] is not None]
        pos = np.array([xs[i] if numeric else i for i in keep], dtype=float) + dodge * (
            k - (len(groups) - 1) / 2
        )
        value = np.array([cells[i]["value"] for i in keep], dtype=float)
        low = np.array([cells[i]["low"] for i in keep], dtype=float)
        high = np.array([cells[i]["high"] for i in keep], dtype=float)
        colour = colours(k % 10)
        ax.plot(pos, value, "o-", color=colour, label=f"{by} = {group}")
        ax.fill_between(pos, low, high, color=colour, alpha=0.18, linewidth=0)
    if not numeric:
        ax.set_xticks(range(len(xs)), [str(v) for v in xs])
    ax.set_xlabel(x)
    ax.set_ylabel(_label(metric))
    ax.set_title(_note(metric, band=True), fontsize=10)
    if metric == "success":
        ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3)
    legend_outside(ax, frameon=False, fontsize=None)
    return fig


def cell_font(columns: int, rows: int) -> float:
    """The font size, in points, of the numbers in a heat map of ``columns`` by ``rows``
    cells (each map about `HEAT_MAP_SIZE` inches a side): as large as fits five characters
    across a cell and two lines down it, between 6 and 13 points."""
    across = HEAT_MAP_SIZE * 72 / max(columns, 1) / 3.3
    down = HEAT_MAP_SIZE * 72 / max(rows, 1) / 2.0
    return float(np.clip(min(across, down), 6.0, 13.0))


def _heat_maps(rows: list[dict], x: str, y: str, metric: str, by: str, groups: list[Any]) -> Figure:
    xs, ys = _values(rows, x), _values(rows, y)
    fig, axes = plt.subplots(
        1, len(groups), figsize=(4.2 * len(groups) + 1.2, 4.2), layout="constrained", squeeze=False
    )
    grids = []
    for group in groups:
        mine = [r for r in rows if _key(r[by]) == group]
        grid = np.full((len(ys), len(xs)), np.nan)
        for i, vy in enumerate(ys):
            for j, vx in enumerate(xs):
                c = cell([r for r in mine if _key(r[x]) == vx and _key(r[y]) == vy], metric)
                if c["value"] is not None:
                    grid[i, j] = c["value"]
        grids.append(grid)
    finite = np.concatenate([g[np.isfinite(g)] for g in grids]) if grids else np.array([])
    lo, hi = (0.0, 1.0) if metric == "success" or finite.size == 0 else (finite.min(), finite.max())
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.85")
    size = cell_font(len(xs), len(ys))
    image = None
    for ax, group, grid in zip(axes[0], groups, grids, strict=True):
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap=cmap, vmin=lo, vmax=hi)
        for (i, j), v in np.ndenumerate(grid):
            text = "-" if np.isnan(v) else f"{v:.2f}" if metric == "success" else f"{v:.3g}"
            ink = "w" if v < (lo + hi) / 2 else "k"
            ax.text(j, i, text, ha="center", va="center", fontsize=size, color=ink)
        ax.set_xticks(range(len(xs)), [str(v) for v in xs])
        ax.set_yticks(range(len(ys)), [str(v) for v in ys])
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.set_title(f"{by} = {group}")
    fig.colorbar(image, ax=axes[0].tolist(), label=_label(metric), shrink=0.9)
    fig.suptitle(_note(metric, band=False), fontsize=10)
    return fig
