"""Direct-collocation transcriptions: trapezoidal and Hermite–Simpson.

A transcription fixes where the variables live on the normalised time τ = t/T ∈ [0, 1]
(its *points*), the collocation defects that tie consecutive points together, and the
quadrature weights that integrate a path quantity. Both work on any ``casadi`` or numpy
matrix with one column per point.

- ``trapezoidal`` (Ackermann & van den Bogert 2010; `000_*.txt` eq. 3): points at the
  N + 1 mesh nodes; defect x_{k+1} − x_k − h/2 (f_k + f_{k+1}); quadrature h/2 (f_k + f_{k+1}).
  Second-order accurate.
- ``hermite_simpson`` (separated form, Betts 2010 §4.6.5): points at nodes and interval
  midpoints (2N + 1); defects x_m − (x_k + x_{k+1})/2 − h/8 (f_k − f_{k+1}) and
  x_{k+1} − x_k − h/6 (f_k + 4 f_m + f_{k+1}); Simpson quadrature. Fourth-order in the
  states, third-order in the defect.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

SCHEMES = ("trapezoidal", "hermite_simpson")


@dataclass(frozen=True)
class Transcription:
    """A scheme on a mesh of ``intervals`` equal intervals."""

    scheme: str
    intervals: int

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"unknown scheme {self.scheme!r}; known: {', '.join(SCHEMES)}")
        if not isinstance(self.intervals, int) or self.intervals < 2:
            raise ValueError(f"mesh intervals must be an integer ≥ 2, got {self.intervals!r}")

    @property
    def n_points(self) -> int:
        """Number of points carrying variables."""
        return self.intervals + 1 if self.scheme == "trapezoidal" else 2 * self.intervals + 1

    @property
    def tau(self) -> np.ndarray:
        """Normalised times of the points, from 0 to 1."""
        return np.linspace(0.0, 1.0, self.n_points)

    @property
    def mesh_points(self) -> np.ndarray:
        """Indices of the mesh nodes among the points."""
        step = 1 if self.scheme == "trapezoidal" else 2
        return np.arange(0, self.n_points, step)

    @property
    def quadrature(self) -> np.ndarray:
        """Weights w with ∫₀ᵀ f dt ≈ T Σ_k w_k f_k (they sum to 1)."""
        n = self.intervals
        if self.scheme == "trapezoidal":
            w = np.full(n + 1, 2.0)
            w[0] = w[-1] = 1.0
            return w / (2.0 * n)
        w = np.append(np.tile([2.0, 4.0], n), 1.0)
        w[0] = 1.0
        return w / (6.0 * n)

    def defects(self, x: Any, f: Any, duration: Any) -> Any:
        """Collocation defects, one column per constraint block.

        Parameters
        ----------
        x : states [n_x × n_points].
        f : their time derivatives at the points [n_x × n_points].
        duration : T [s].
        """
        h = duration / self.intervals
        if self.scheme == "trapezoidal":
            return x[:, 1:] - x[:, :-1] - h / 2 * (f[:, 1:] + f[:, :-1])
        i, m, j = slice(0, -1, 2), slice(1, None, 2), slice(2, None, 2)
        mid = x[:, m] - (x[:, i] + x[:, j]) / 2 - h / 8 * (f[:, i] - f[:, j])
        simpson = x[:, j] - x[:, i] - h / 6 * (f[:, i] + 4 * f[:, m] + f[:, j])
        if isinstance(x, np.ndarray):
            return np.hstack([mid, simpson])
        return ca.horzcat(mid, simpson)
