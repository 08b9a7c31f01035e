"""Figures published in the paper (Ma, Ji & Fang, Drones 2025, 9(6):390), for comparison only.

Nothing here is an expected output of swarmfield: [`swarmfield.studies.reproduce`][] prints these
beside what our runs give.
"""

from __future__ import annotations

from typing import NamedTuple


class PaperRun(NamedTuple):
    """One reported run: completion time and the leader's final deviation ``V_1(t_end)``."""

    t_end: float
    deviation: tuple[float, ...]


#: Table 2 by (group, s); the group fixes ``phi`` and the gains.
TABLE2: dict[tuple[int, str], PaperRun] = {
    (1, "sign"): PaperRun(0.283, (-0.00937, -0.00144)),
    (1, "sat"): PaperRun(0.268, (-0.00898, -0.00156)),
    (1, "smooth"): PaperRun(0.2905, (-0.00841, -0.00238)),
    (2, "sign"): PaperRun(0.8855, (-0.00936, -0.00013)),
    (2, "sat"): PaperRun(0.864, (-0.00931, -0.00017)),
    (2, "smooth"): PaperRun(0.887, (-0.01002, -0.00001)),
    (3, "sign"): PaperRun(0.1355, (-0.00085, -0.01001)),
    (3, "sat"): PaperRun(0.125, (-0.00264, -0.00773)),
    (3, "smooth"): PaperRun(0.1935, (-0.00604, -0.00644)),
}

#: Section 4.2, complex environment (Group 3, sat / fixed-time).
COMPLEX = PaperRun(0.131, (0.00251, -0.00768))

#: Section 4.3, escape from semi-enclosed obstacles (DSA-AAPF); no final deviation is given.
ESCAPE: dict[str, PaperRun] = {
    "left-open": PaperRun(0.355, ()),
    "bottom-open": PaperRun(0.466, ()),
}
