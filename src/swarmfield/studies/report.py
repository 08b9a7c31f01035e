"""The evidence of ``swarmfield reproduce ... --out DIR``: figures for every run and a
``report.md`` that embeds them beside the comparison with the paper, written into the folder
being staged ([`swarmfield.io.folders.staged`][])."""

from __future__ import annotations

from pathlib import Path

from swarmfield.results.result import Result
from swarmfield.studies.reproduce import Comparison, error_summary


def _row(c: Comparison) -> str:
    s = c.summary
    v = ", ".join(f"{x:.5f}" for x in s["leader_final_deviation"])
    p = ", ".join(f"{x:.5f}" for x in c.paper.deviation) or "-"
    error = "-" if c.error is None else f"{100 * c.error:+.1f} %"
    ratio = "-" if s["path_ratio"] is None else f"{s['path_ratio'][0]:.2f}"
    return (
        f"| {c.label} | {s['planner']} | {s['dt']:g} | {s['status']} | {s['t_end']:.4g} | "
        f"{c.paper.t_end:g} | {error} | ({v}) | ({p}) | {s['path_length'][0]:.2f} | {ratio} | "
        f"{s['escapes']} | {s['collisions']} |"
    )


def write_figures(result: Result, run_dir: Path) -> list[Path]:
    """Trajectory and deviation figures of one run, into its folder."""
    from swarmfield.plot import save_run_figures

    return save_run_figures(result, run_dir, names=("trajectory", "deviation"))


def _figures_job(job: tuple[Path, Result]) -> list[Path]:
    return write_figures(job[1], job[0])


def write_all_figures(runs: dict[Path, Result], jobs: int | None = None) -> None:
    """[`write_figures`][] of every run (folder -> result) on ``jobs`` worker processes
    (default: one per core); matplotlib is imported before they start, so none imports it
    again."""
    import swarmfield.plot  # noqa: F401
    from swarmfield.io.workers import run_pool

    for _ in run_pool(_figures_job, list(runs.items()), jobs, ordered=False):
        pass


def side_by_side(results: dict[str, Result], out: Path) -> Path:
    """Trajectories of several runs of one scenario next to each other (e.g. apf vs dsa-aapf)."""
    import matplotlib.pyplot as plt

    from swarmfield.plot import trajectory

    fig, axes = plt.subplots(1, len(results), figsize=(6.5 * len(results), 6))
    for ax, result in zip(axes, results.values(), strict=True):
        trajectory(result, ax=ax)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def write_report(experiment: str, rows: list[Comparison], out: Path, extra: list[Path]) -> Path:
    """``out/report.md``: the comparison table and every figure, by relative path."""
    lines = [
        f"# swarmfield reproduce {experiment}",
        "",
        "| run | planner | dt | status | t_end | paper t_end | t_end error | V_1(t_end) | "
        "paper V | leader path | leader path ratio | escapes | collisions |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        *(_row(r) for r in rows),
        "",
        *(f"{line}." for line in error_summary(rows)),
        "",
    ]
    for path in extra:
        lines += [f"![{path.stem}]({path.relative_to(out).as_posix()})", ""]
    for r in rows:
        lines += [
            f"## {r.label}",
            "",
            f"![trajectory]({r.label}/trajectory.png)",
            f"![deviation]({r.label}/deviation.png)",
            "",
        ]
    (out / "report.md").write_text("\n".join(lines), encoding="utf-8")
    return out / "report.md"
