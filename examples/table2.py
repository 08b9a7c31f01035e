"""The paper's Table 2: nine runs (three controller groups x three direction functions) of the
section 4.1 formation, each time to the goal compared with the published one.

    python examples/table2.py

The same as ``swarmfield reproduce table2`` without the figures; see "Reproducing the
paper" in the docs (``docs/reproduction.md``) for what the columns mean.
"""

from __future__ import annotations

from swarmfield.studies.reproduce import error_stats, run_experiment


def main() -> None:
    rows = run_experiment("table2")
    print(f"{'run':<15}{'status':<14}{'t_end (s)':>10}{'paper (s)':>10}{'error':>9}")
    for row in rows:
        s = row.summary
        error = "-" if row.error is None else f"{100 * row.error:+.1f} %"
        print(
            f"{row.label:<15}{s['status']:<14}{s['t_end']:>10.4f}{row.paper.t_end:>10.4f}{error:>9}"
        )
    stats = error_stats([row.error for row in rows])
    if stats is not None:
        rms, worst = stats
        print(f"error against the paper: rms {100 * rms:.1f} %, max {100 * worst:.1f} %")


if __name__ == "__main__":
    main()
