"""The NLP's two vectors, each declared once: the decision vector w and the parameters p.

As opty documents its decision vector, the blocks in order:

- w = [T, (v), vec(X), vec(U)]: the half cycle's duration T [s], the speed v [m/s] when it
  is free, the states X [n_x × n_points] = (q, q̇, a, F̃_T) and the controls U
  [n_u × n_points] = (e, τ_act, q̈, dF̃_T/dt, and with an epigraph ``cot`` each muscle's
  metabolic slack t [W]), each matrix stored column by column (one
  point after the other) and each variable divided by its scale
  (:func:`solver.bounds.scales`);
- p = [w_crit, v, vec(Ȳ), vec(W)]: the weight of each criterion (in
  :data:`solver.criteria.CRITERIA` order), the imposed speed [m/s] (unused when the speed
  is free), the tracking targets' mean Ȳ and weight W [n_track × n_points]
  (:func:`tracked_names`), each stored column by column.

Everything that reads or writes either vector — packing, unpacking, the symbolic
reshapes of the NLP (NumPy, SX or MX alike), the position of each point's kernel inputs,
the variables' names — goes through :class:`Layout`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from solver.model import Model
from solver.sides import LEFT, RIGHT

#: Names of the head variables before the states, when the speed is imposed or free.
DURATION = "duration"
SPEED = "speed"
#: Label prefix of a muscle's metabolic slack, the last block of the controls when
#: ``cot``'s metabolic model is an epigraph.
EPIGRAPH_PREFIX = "epi:"


def state_names(model: Model) -> tuple[str, ...]:
    """Labels of the states (q, q̇, a, F̃_T), e.g. ``q:hip_flexion_r``, ``a:soleus_r``,
    ``ft:soleus_r`` (the normalised tendon force of a compliant tendon)."""
    return (
        tuple(f"q:{c}" for c in model.coordinate_names)
        + tuple(f"qdot:{c}" for c in model.coordinate_names)
        + tuple(f"a:{m}" for m in model.muscle_names)
        + tuple(f"ft:{m}" for m in model.compliant_muscle_names)
    )


def control_names(model: Model, epigraph: bool = False) -> tuple[str, ...]:
    """Labels of the controls (e, τ_act, q̈, dF̃_T/dt, t), e.g. ``e:soleus_r``, ``tau:lumbar``,
    ``dft:soleus_r``, ``epi:soleus_r`` (with ``epigraph``, each muscle's metabolic slack:
    see :data:`solver.metabolics.EPIGRAPH_MODELS`)."""
    return (
        tuple(f"e:{m}" for m in model.muscle_names)
        + tuple(f"tau:{a.name}" for a in model.actuators)
        + tuple(f"qddot:{c}" for c in model.coordinate_names)
        + tuple(f"dft:{m}" for m in model.compliant_muscle_names)
        + (tuple(f"{EPIGRAPH_PREFIX}{m}" for m in model.muscle_names) if epigraph else ())
    )


def tracked_names(model: Model) -> tuple[str, ...]:
    """The quantities a tracking target can address, in the order of the tracked vector.

    GRF of each foot in body weights (``grf_x_r`` …), every coordinate [rad | m] and every
    excitation, in the model's units and OpenSim's signs.
    """
    grf = tuple(f"grf_{axis}{side}" for side in (RIGHT, LEFT) for axis in ("x", "y"))
    return (
        grf
        + tuple(f"q:{n}" for n in model.coordinate_names)
        + tuple(f"e:{n}" for n in model.muscle_names)
    )


def _matrix(v: Any, rows: int, cols: int) -> Any:
    """A vector as a [rows × cols] matrix, column by column (NumPy, SX or MX)."""
    if isinstance(v, np.ndarray):
        return v.reshape((rows, cols), order="F")
    return ca.reshape(v, rows, cols)


@dataclass(frozen=True)
class Layout:
    """Where each block of the decision vector w and of the parameters p sits.

    Attributes
    ----------
    state_names, control_names : labels of the n_x states and n_u controls.
    n_points : collocation points n.
    free_speed : whether the speed is a variable (after T) rather than a parameter.
    criteria : the criteria's keys, in the order of their weights in p.
    n_track : length of the tracked vector (:func:`tracked_names`).
    """

    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    n_points: int
    free_speed: bool
    criteria: tuple[str, ...]
    n_track: int

    # --- the decision vector w ---------------------------------------------------
    @property
    def head_names(self) -> tuple[str, ...]:
        """The scalar variables before the states: T, and v when it is free."""
        return (DURATION, SPEED) if self.free_speed else (DURATION,)

    @property
    def n_head(self) -> int:
        return len(self.head_names)

    @property
    def n_x(self) -> int:
        return len(self.state_names)

    @property
    def n_u(self) -> int:
        return len(self.control_names)

    @property
    def n_w(self) -> int:
        return self.n_head + (self.n_x + self.n_u) * self.n_points

    @property
    def states(self) -> slice:
        """The states' entries of w."""
        start = self.n_head
        return slice(start, start + self.n_x * self.n_points)

    @property
    def controls(self) -> slice:
        """The controls' entries of w."""
        return slice(self.states.stop, self.n_w)

    def duration(self, w: Any) -> Any:
        """T [s] from w (an entry of a NumPy, SX or MX vector)."""
        return w[self.head_names.index(DURATION)]

    def speed(self, w: Any, imposed: Any) -> Any:
        """v [m/s]: from w when it is free, else ``imposed`` (p's
        :attr:`speed_parameter`, or its value)."""
        return w[self.head_names.index(SPEED)] if self.free_speed else imposed

    def state_matrix(self, w: Any) -> Any:
        """The scaled states [n_x × n_points] of w."""
        return _matrix(w[self.states], self.n_x, self.n_points)

    def control_matrix(self, w: Any) -> Any:
        """The scaled controls [n_u × n_points] of w."""
        return _matrix(w[self.controls], self.n_u, self.n_points)

    @property
    def epigraph_rows(self) -> list[int]:
        """Rows of the metabolic slacks in the controls (empty without an epigraph)."""
        return [i for i, s in enumerate(self.control_names) if s.startswith(EPIGRAPH_PREFIX)]

    def epigraph_indices(self) -> np.ndarray:
        """Where the metabolic slacks sit in w, point after point (empty without an
        epigraph)."""
        k = np.arange(self.n_points)[:, None]
        rows = np.array(self.epigraph_rows, int)
        return np.asarray(self.controls.start + k * self.n_u + rows, int).ravel()

    def join(self, head: Any, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
        """A NumPy vector laid out as w from its blocks.

        Parameters
        ----------
        head : one value per head variable (:attr:`head_names`).
        states, controls : [n_x × n_points] and [n_u × n_points], or one column [n_x] and
            [n_u] repeated at every point.
        """
        n = self.n_points

        def columns(block: np.ndarray, rows: int) -> np.ndarray:
            block = np.asarray(block, float)
            full = np.broadcast_to(block.reshape(rows, -1), (rows, n))
            return full.ravel(order="F")

        head = np.asarray(head, float).ravel()
        if head.size != self.n_head:
            raise ValueError(f"{self.n_head} head values expected, got {head.size}")
        return np.concatenate([head, columns(states, self.n_x), columns(controls, self.n_u)])

    def variable_names(self) -> list[str]:
        """The name of each entry of w: the head's, then ``label@point``."""
        names = list(self.head_names)
        for labels in (self.state_names, self.control_names):
            names += [f"{s}@{j}" for j in range(self.n_points) for s in labels]
        return names

    def kernel_index(self) -> np.ndarray:
        """[n_points × (n_x + n_u + 2)] where each input (z, T, v) of the point kernel sits
        in w at each point (−1: not a variable, the speed when it is a parameter)."""
        n, n_x, n_u = self.n_points, self.n_x, self.n_u
        k = np.arange(n)[:, None]
        index = np.empty((n, n_x + n_u + 2), int)
        index[:, :n_x] = self.states.start + k * n_x + np.arange(n_x)
        index[:, n_x : n_x + n_u] = self.controls.start + k * n_u + np.arange(n_u)
        index[:, n_x + n_u] = self.head_names.index(DURATION)
        index[:, n_x + n_u + 1] = self.head_names.index(SPEED) if self.free_speed else -1
        return index

    # --- the parameters p ---------------------------------------------------------
    @property
    def weights(self) -> slice:
        """The criterion weights' entries of p."""
        return slice(0, len(self.criteria))

    @property
    def speed_parameter(self) -> int:
        """The imposed speed's entry of p."""
        return len(self.criteria)

    @property
    def target_mean(self) -> slice:
        """The tracking mean's entries of p."""
        start = self.speed_parameter + 1
        return slice(start, start + self.n_track * self.n_points)

    @property
    def target_weight(self) -> slice:
        """The tracking weight's entries of p."""
        return slice(self.target_mean.stop, self.n_p)

    @property
    def n_p(self) -> int:
        return len(self.criteria) + 1 + 2 * self.n_track * self.n_points

    def targets(self, p: Any) -> Any:
        """The tracking targets [2 n_track × n_points] of p: mean rows, then weight rows."""
        n_track, n = self.n_track, self.n_points
        return ca.vertcat(
            _matrix(p[self.target_mean], n_track, n), _matrix(p[self.target_weight], n_track, n)
        )

    def parameter_vector(
        self,
        weights: dict[str, float],
        speed_m_s: float,
        target_mean: np.ndarray,
        target_weight: np.ndarray,
    ) -> np.ndarray:
        """p from its blocks: ``weights`` by criterion key, the speed [m/s] and the
        targets [n_track × n_points]."""
        return np.concatenate(
            [
                [weights[k] for k in self.criteria],
                [speed_m_s],
                np.asarray(target_mean, float).ravel(order="F"),
                np.asarray(target_weight, float).ravel(order="F"),
            ]
        )
