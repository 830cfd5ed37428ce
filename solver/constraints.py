"""The NLP's constraint blocks: collocation defects, skeleton dynamics, half-cycle
symmetry, tendon equilibrium, an epigraph ``cot``'s slack floors (and, where the first
point weighs nothing in the quadrature, its slacks' tie to the last point's) and
penetration, each a named block of rows × points.

Every block is affine in the point kernel's values ψ (:mod:`solver.pointwise`) given the
variables, as the derivative assembly (:mod:`solver.assembly`) requires.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from solver.layout import Layout
from solver.model import Model
from solver.sides import mirror_indices
from solver.transcription import Transcription

# A sphere may sink at most this far [m]: the smoothed Hertz force of the heel sphere
# reaches about body weight well before, so it is never needed by a walk.
MAX_PENETRATION_M = 0.03


@dataclass(frozen=True)
class Block:
    """A named block of constraints: ``rows`` labels × ``points`` (its columns), column j
    at point ``column_points[j]`` (at point j where ``None``)."""

    name: str
    rows: tuple[str, ...]
    points: int
    start: int
    column_points: tuple[int, ...] | None = None

    @property
    def size(self) -> int:
        return len(self.rows) * self.points

    def point(self, column: int) -> int:
        """The point of the block's ``column``."""
        return column if self.column_points is None else self.column_points[column]


@dataclass(frozen=True)
class Constraints:
    """The stacked constraint vector g, its bounds and its blocks (in g's order)."""

    g: ca.SX
    lbg: np.ndarray
    ubg: np.ndarray
    blocks: tuple[Block, ...]


def mirror_matrices(model: Model, epigraph: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Permutations swapping legs: of the states (q, q̇, a, F̃_T) and of the controls (e, τ,
    q̈, dF̃_T/dt, and with ``epigraph`` the muscles' metabolic slacks)."""

    def swap(names: tuple[str, ...]) -> np.ndarray:
        return np.eye(len(names))[mirror_indices(names)]

    pq, pm = swap(model.coordinate_names), swap(model.muscle_names)
    pa = swap(tuple(a.name for a in model.actuators))
    pt = swap(model.compliant_muscle_names)
    pe = pm if epigraph else np.zeros((0, 0))
    blocks_x = [b for b in (pq, pq, pm, pt) if b.size]
    blocks_u = [b for b in (pm, pa, pq, pt, pe) if b.size]
    return ca.diagcat(*blocks_x).full(), ca.diagcat(*blocks_u).full()


def _bound(value: float | np.ndarray, rows: int, cols: int) -> np.ndarray:
    """A bound per row (or one for all) over every column, in g's order."""
    column = np.asarray(value, float).reshape(-1, 1) if np.ndim(value) else value
    return np.broadcast_to(column, (rows, cols)).ravel(order="F")


def stack(
    specs: list[tuple[str, tuple[str, ...], ca.SX, float | np.ndarray, float | np.ndarray]],
    column_points: dict[str, Sequence[int]] | None = None,
) -> Constraints:
    """Blocks (name, row labels, [rows × points] expression, lower, upper) stacked in order;
    ``column_points``: the point of each of a block's columns where column j is not at
    point j.

    Raises
    ------
    ValueError
        ``column_points`` for a block not among ``specs``, or not one per column.
    """
    sizes = {name: expr.size2() for name, _, expr, _, _ in specs}
    for name, given in (column_points or {}).items():
        if len(given) != sizes.get(name, -1):
            raise ValueError(f"column points for {name!r}: one per column of a block needed")
    blocks: list[Block] = []
    for name, rows, expr, _, _ in specs:
        start = sum(b.size for b in blocks)
        points = (column_points or {}).get(name)
        blocks.append(
            Block(name, rows, expr.size2(), start, None if points is None else tuple(points))
        )
    return Constraints(
        g=ca.vertcat(*(ca.vec(expr) for _, _, expr, _, _ in specs)),
        lbg=np.concatenate([_bound(lo, len(r), e.size2()) for _, r, e, lo, _ in specs]),
        ubg=np.concatenate([_bound(hi, len(r), e.size2()) for _, r, e, _, hi in specs]),
        blocks=tuple(blocks),
    )


def gait_constraints(
    model: Model,
    transcription: Transcription,
    layout: Layout,
    w: ca.SX,
    p: ca.SX,
    part: Callable[[str], ca.SX],
    x_scale: np.ndarray,
) -> Constraints:
    """The constraints of the half-cycle walk.

    Parameters
    ----------
    model, transcription, layout : the NLP's model, mesh and vector layout.
    w, p : the decision vector and the parameters (SX symbols).
    part : the rows of ψ at every point by part name (:data:`solver.pointwise.PARTS`).
    x_scale : the states' scales (:func:`solver.bounds.scales`).
    """
    xt, ut = layout.state_matrix(w), layout.control_matrix(w)
    nc = len(model.muscles) + len(model.actuators)
    tx = model.coordinate_index("pelvis_tx")
    px, pu = mirror_matrices(model, epigraph=bool(layout.epigraph_rows))
    shift = ca.SX.zeros(layout.n_x)
    speed = layout.speed(w, p[layout.speed_parameter])
    shift[tx] = speed * layout.duration(w) / x_scale[tx]
    epigraph_muscles = model.muscle_names if layout.epigraph_rows else ()
    # Where the first point carries no quadrature weight (Radau IIA), nothing prices its
    # slacks: they are tied to the last point's instead of floored, since floors there
    # would repeat the last point's and make the Jacobian rank-deficient.
    tied = bool(epigraph_muscles) and not transcription.first_point_weighs
    floors = part("epigraph")[:, 1:] if tied else part("epigraph")
    rows = layout.epigraph_rows
    return stack(
        [
            # Collocation defects in the states' scales (ψ holds T·ẋ / scale).
            (
                "defect",
                layout.state_names,
                transcription.defects(xt, part("t_xdot"), 1.0),
                0.0,
                0.0,
            ),
            # Implicit skeleton dynamics: translational rows in body weights, rotational
            # in 100 N·m.
            (
                "dynamics",
                tuple(f"residual:{c}" for c in model.coordinate_names),
                part("residual"),
                0.0,
                0.0,
            ),
            # Half-cycle symmetry with forward translation.
            (
                "periodic_states",
                layout.state_names,
                xt[:, -1] - ca.mtimes(ca.DM(px), xt[:, 0]) - shift,
                0.0,
                0.0,
            ),
            # Excitations and actuator torques are periodic; q̈ (and a tendon force's rate)
            # is not constrained: with the states periodic, the dynamics (and the muscle's
            # equilibrium) at the last point would then repeat those at the first, and the
            # duplicate constraints make the Jacobian rank-deficient.
            (
                "periodic_controls",
                layout.control_names[:nc],
                ut[:nc, -1] - ca.mtimes(ca.DM(pu[:nc, :nc]), ut[:nc, 0]),
                0.0,
                0.0,
            ),
            # Compliant tendons carry what their fibres pull (De Groote et al. 2016).
            (
                "equilibrium",
                tuple(f"equilibrium:{m}" for m in model.compliant_muscle_names),
                part("equilibrium"),
                0.0,
                0.0,
            ),
            # Right before the floors: the epigraph's rows are one slice of g.
            *(
                [
                    (
                        "periodic_slacks",
                        tuple(layout.control_names[r] for r in rows),
                        ut[rows, -1] - ca.mtimes(ca.DM(pu[np.ix_(rows, rows)]), ut[rows, 0]),
                        0.0,
                        0.0,
                    )
                ]
                if tied
                else []
            ),
            # An epigraph cot: each muscle's slack is at least its two floors, E and
            # m · 1 W/kg + Ẇ (and 0, its bound), in the slacks' scale.
            (
                "epigraph",
                tuple(f"epigraph_total:{m}" for m in epigraph_muscles)
                + tuple(f"epigraph_heat:{m}" for m in epigraph_muscles),
                floors,
                0.0,
                np.inf,
            ),
            # Spheres may not sink beyond the contact model's reach.
            (
                "penetration",
                tuple(f"gap:{c.name}" for c in model.contacts),
                part("gap"),
                -MAX_PENETRATION_M,
                np.inf,
            ),
        ],
        {
            "defect": [int(k) for k in transcription.defect_points],
            # The tied floors start at point 1.
            **({"epigraph": range(1, transcription.n_points)} if tied else {}),
        },
    )
