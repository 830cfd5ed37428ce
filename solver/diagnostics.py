"""What a solve reports besides its gait: the largest constraint violations and the
variables pinned at their bounds."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from solver.layout import DURATION, EPIGRAPH_PREFIX, SPEED
from solver.solution import Violation

if TYPE_CHECKING:
    from solver.problem import BuiltProblem

#: A variable counts as pinned within this distance of a bound, in its scaled units
#: (rad, 5 rad/s, … : :func:`solver.bounds.scales`): IPOPT's interior point stops about μ
#: away.
PINNED_TOLERANCE = 1e-4


def violations(
    problem: BuiltProblem, g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray, top: int = 8
) -> tuple[Violation, ...]:
    """The largest violations of the constraints' bounds of a solve (``lbg``, ``ubg``: an
    inert epigraph's rows are free), by block, row label and point."""
    over = np.maximum(lbg - g, g - ubg)
    order = np.argsort(over)[::-1][:top]
    out = []
    for i in order:
        if over[i] <= problem.config.constraint_tolerance:
            break
        block = next(b for b in problem.blocks if b.start <= i < b.start + b.size)
        k = int(i - block.start)
        row, point = k % len(block.rows), block.point(k // len(block.rows))
        out.append(Violation(f"{block.name}:{block.rows[row]}", point, float(over[i])))
    return tuple(out)


def at_bounds(problem: BuiltProblem, w: np.ndarray) -> tuple[str, ...]:
    """Variables pinned at a bound that is not an equality, one line each: the variable,
    which bound, its value in SI units and at how many of the mesh points.

    Activations and excitations at their lower bound are a muscle at rest, not a sign
    that the bound shapes the optimum, and a metabolic slack at 0 is the floor of the
    total rate (or an inert epigraph's, fixed there): they are not reported.
    """
    layout = problem.layout
    free = problem.ubx - problem.lbx > 1e-9
    names = layout.variable_names()
    scale = layout.join(np.ones(layout.n_head), problem.x_scale, problem.u_scale)
    counts: dict[tuple[str, str], list[float]] = {}
    for side, bound, near in (
        ("lower", problem.lbx, w - problem.lbx < PINNED_TOLERANCE),
        ("upper", problem.ubx, problem.ubx - w < PINNED_TOLERANCE),
    ):
        for i in np.flatnonzero(free & near):
            name = names[i].split("@")[0]
            if side == "lower" and name.startswith(("a:", "e:", EPIGRAPH_PREFIX)):
                continue
            counts.setdefault((name, side), []).append(float(bound[i] * scale[i]))
    return tuple(
        f"{name} at its {side} bound {values[0]:.4g}"
        + ("" if name in (DURATION, SPEED) else f" at {len(values)} of {layout.n_points} points")
        for (name, side), values in counts.items()
    )
