"""Direct-collocation transcriptions: trapezoidal, Hermite–Simpson and Radau IIA.

A transcription fixes where the variables live on the normalised time τ = t/T ∈ [0, 1]
(its *points*), the collocation defects that tie consecutive points together, and the
quadrature weights that integrate a path quantity. Both work on any ``casadi`` or numpy
matrix with one column per point.

- ``trapezoidal`` (Ackermann & van den Bogert 2010, J Biomech; eq. 3 of *Simulation of
  gait using a 3D musculoskeletal model*, an abstract of the same group): points at the
  N + 1 mesh nodes; defect x_{k+1} − x_k − h/2 (f_k + f_{k+1}); quadrature h/2 (f_k + f_{k+1}).
  Second-order accurate.
- ``hermite_simpson`` (separated form, Betts 2010 §4.6.5): points at nodes and interval
  midpoints (2N + 1); defects x_m − (x_k + x_{k+1})/2 − h/8 (f_k − f_{k+1}) and
  x_{k+1} − x_k − h/6 (f_k + 4 f_m + f_{k+1}); Simpson quadrature. Fourth-order in the
  states, third-order in the defect.
- ``radau2``, ``radau3`` (Radau IIA collocation with s = 2 or 3 stages, Hairer & Wanner
  1996 §IV.5; Falisse et al. 2019, J R Soc Interface, used s = 3 for gait): points at the
  nodes and at each interval's stages τ_k + c_i h (sN + 1); defects
  x_{k,i} − x_k − h Σ_j A_ij f_{k,j}; quadrature h Σ_i b_i f_{k,i} (b the last row of A,
  so the first point weighs nothing). Order 2s − 1 at the nodes. Unlike the two above
  (Lobatto IIIA methods) they are L-stable: a stiff mode, such as the foot's contact, is
  damped within an interval instead of flipping sign (trapezoidal) or persisting
  (Hermite–Simpson) from one interval to the next.

The mesh is uniform unless its nodes are given (normalised times from 0 to 1), for
example by :func:`refined_nodes`, which spreads a solution's local error evenly over the
intervals (error equidistribution, Betts 2010 §4.7).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

_R6 = float(np.sqrt(6.0))
#: Radau IIA collocation (Hairer & Wanner 1996, *Solving Ordinary Differential Equations
#: II*, Springer, §IV.5, Table 5.5): the stages' normalised times c within an interval
#: (the last at its end node) and the coefficients A with x_i = x_k + h Σ_j A_ij f_j.
RADAU = {
    "radau2": ((1 / 3, 1.0), ((5 / 12, -1 / 12), (3 / 4, 1 / 4))),
    "radau3": (
        ((4 - _R6) / 10, (4 + _R6) / 10, 1.0),
        (
            ((88 - 7 * _R6) / 360, (296 - 169 * _R6) / 1800, (-2 + 3 * _R6) / 225),
            ((296 + 169 * _R6) / 1800, (88 + 7 * _R6) / 360, (-2 - 3 * _R6) / 225),
            ((16 - _R6) / 36, (16 + _R6) / 36, 1 / 9),
        ),
    ),
}
SCHEMES = ("trapezoidal", "hermite_simpson", *RADAU)


#: Local error order of each scheme: an interval of width h errs by O(h^(p+1)).
LOCAL_ORDER = {"trapezoidal": 2, "hermite_simpson": 4} | {
    k: 2 * len(c) - 1 for k, (c, _) in RADAU.items()
}


@dataclass(frozen=True)
class Transcription:
    """A scheme on a mesh of ``intervals`` intervals: equal ones, or between ``nodes``
    (the N + 1 normalised node times, 0 first, 1 last, increasing)."""

    scheme: str
    intervals: int
    nodes: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"unknown scheme {self.scheme!r}; known: {', '.join(SCHEMES)}")
        if not isinstance(self.intervals, int) or self.intervals < 2:
            raise ValueError(f"mesh intervals must be an integer ≥ 2, got {self.intervals!r}")
        if self.nodes is not None:
            t = np.asarray(self.nodes, dtype=float)
            if t.shape != (self.intervals + 1,):
                raise ValueError(
                    f"a mesh of {self.intervals} intervals needs {self.intervals + 1} nodes, "
                    f"got {t.size}"
                )
            if not (t[0] == 0.0 and t[-1] == 1.0 and np.all(np.diff(t) > 0)):
                raise ValueError("mesh nodes must increase from 0 to 1")

    @property
    def node_tau(self) -> np.ndarray:
        """Normalised times of the mesh nodes."""
        if self.nodes is None:
            return np.linspace(0.0, 1.0, self.intervals + 1)
        return np.asarray(self.nodes, dtype=float)

    @property
    def widths(self) -> np.ndarray:
        """Normalised widths of the intervals (they sum to 1)."""
        if self.nodes is None:
            # Exactly 1/N (differences of linspace are off in the last bit), so that a
            # uniform mesh gives the same NLP to the bit as before meshes could vary.
            return np.full(self.intervals, 1.0 / self.intervals)
        return np.diff(self.node_tau)

    @property
    def stages(self) -> tuple[float, ...]:
        """Normalised times of an interval's points after its first node (the last is its
        end node)."""
        if self.scheme in RADAU:
            return RADAU[self.scheme][0]
        return (1.0,) if self.scheme == "trapezoidal" else (0.5, 1.0)

    @property
    def n_points(self) -> int:
        """Number of points carrying variables."""
        return len(self.stages) * self.intervals + 1

    @property
    def tau(self) -> np.ndarray:
        """Normalised times of the points, from 0 to 1."""
        nodes = self.node_tau
        if self.scheme == "trapezoidal":
            return nodes
        out = np.empty(self.n_points)
        out[self.mesh_points] = nodes
        if self.scheme == "hermite_simpson":
            # Not node + h/2, which differs in the last bit: the points (and every solve's
            # iterations) stay those of the scheme before Radau IIA joined it.
            out[1::2] = (nodes[:-1] + nodes[1:]) / 2
            return out
        s = len(self.stages)
        for i, c in enumerate(self.stages[:-1]):
            out[1 + i :: s] = nodes[:-1] + c * self.widths
        return out

    @property
    def mesh_points(self) -> np.ndarray:
        """Indices of the mesh nodes among the points."""
        return np.arange(0, self.n_points, len(self.stages))

    @property
    def evenly_spaced(self) -> bool:
        """Whether the points are evenly spaced: a uniform mesh with the node-only or the
        node-and-midpoint points (not Radau IIA's stages)."""
        return self.nodes is None and self.scheme in ("trapezoidal", "hermite_simpson")

    @property
    def relative_gaps(self) -> np.ndarray:
        """Each gap between consecutive points over their mean gap: exactly 1 where the
        points are evenly spaced."""
        if self.evenly_spaced:
            return np.ones(self.n_points - 1)
        return np.diff(self.tau) * (self.n_points - 1)

    @property
    def first_point_weighs(self) -> bool:
        """Whether the quadrature gives the first point a weight (not Radau IIA's)."""
        return self.scheme not in RADAU

    @property
    def quadrature(self) -> np.ndarray:
        """Weights w with ∫₀ᵀ f dt ≈ T Σ_k w_k f_k (they sum to 1)."""
        h = self.widths
        w = np.zeros(self.n_points)
        if self.scheme == "trapezoidal":
            w[:-1] += h / 2
            w[1:] += h / 2
            return w
        if self.scheme in RADAU:
            s = len(self.stages)
            for i, b in enumerate(RADAU[self.scheme][1][-1]):
                w[1 + i :: s] += h * b
            return w
        w[:-1:2] += h / 6
        w[1::2] += 4 * h / 6
        w[2::2] += h / 6
        return w

    @property
    def defect_points(self) -> np.ndarray:
        """The point each column of :meth:`defects` determines (its state enters with
        coefficient 1), in the columns' order: an interval's end node (trapezoidal), its
        midpoint then its end node (Hermite–Simpson's two blocks), each of its stages
        (Radau IIA), so that a violated defect is reported where it is."""
        s = len(self.stages)
        return np.concatenate([np.arange(self.intervals) * s + 1 + i for i in range(s)])

    def defects(self, x: Any, f: Any, duration: Any) -> Any:
        """Collocation defects, one column per constraint block.

        Parameters
        ----------
        x : states [n_x × n_points].
        f : their time derivatives at the points [n_x × n_points].
        duration : T [s].
        """
        numeric = isinstance(x, np.ndarray)

        def times_h(values: Any) -> Any:
            """Each column (one per interval) times its width T·Δτ_k."""
            if numeric:
                return values * (duration * self.widths)
            return ca.mtimes(values, ca.diag(ca.DM(self.widths))) * duration

        if self.scheme == "trapezoidal":
            return x[:, 1:] - x[:, :-1] - times_h(f[:, 1:] + f[:, :-1]) / 2
        if self.scheme in RADAU:
            s, a = len(self.stages), RADAU[self.scheme][1]
            start = x[:, 0:-1:s]
            blocks = [
                x[:, 1 + i :: s]
                - start
                - times_h(sum(a[i][j] * f[:, 1 + j :: s] for j in range(s)))
                for i in range(s)
            ]
            return np.hstack(blocks) if numeric else ca.horzcat(*blocks)
        i, m, j = slice(0, -1, 2), slice(1, None, 2), slice(2, None, 2)
        mid = x[:, m] - (x[:, i] + x[:, j]) / 2 - times_h(f[:, i] - f[:, j]) / 8
        simpson = x[:, j] - x[:, i] - times_h(f[:, i] + 4 * f[:, m] + f[:, j]) / 6
        if numeric:
            return np.hstack([mid, simpson])
        return ca.horzcat(mid, simpson)


def refined_nodes(tr: Transcription, errors: np.ndarray, floor: float = 0.1) -> tuple[float, ...]:
    """A mesh of as many intervals that spreads the local error evenly over them.

    An interval of width h errs by e ≈ C h^(p+1) (p: :data:`LOCAL_ORDER`), so C(τ)^(1/(p+1))
    is the density of nodes that makes every interval's error equal (Betts 2010 §4.7).
    The density is floored at ``floor`` times its mean so that quiet stretches keep some
    nodes, and the new nodes divide its integral into equal parts.

    Parameters
    ----------
    tr : the transcription the errors were measured on.
    errors : local error of each of its intervals (e.g. the mean absolute difference
        after integrating the interval from its collocated start).
    """
    errors = np.asarray(errors, dtype=float)
    if errors.shape != (tr.intervals,) or not np.all(np.isfinite(errors)) or errors.min() < 0:
        raise ValueError(f"need {tr.intervals} finite, non-negative interval errors")
    h = tr.widths
    exponent = 1.0 / (LOCAL_ORDER[tr.scheme] + 1)
    density = np.maximum(errors, 1e-300) ** exponent / h
    density = np.maximum(density, floor * float(density @ h))
    cumulative = np.concatenate([[0.0], np.cumsum(density * h)])
    cumulative /= cumulative[-1]
    nodes = np.interp(np.linspace(0.0, 1.0, tr.intervals + 1), cumulative, tr.node_tau)
    nodes[0], nodes[-1] = 0.0, 1.0
    return tuple(float(t) for t in nodes)
