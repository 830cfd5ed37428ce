"""The inner problem: predict a periodic walking gait for one set of criterion weights.

Direct collocation of the muscle-driven planar model (CasADi + IPOPT):

- states q, q̇, activations a; controls excitations e, actuator torques and q̈ (implicit
  skeleton dynamics: the inverse-dynamics residual is a path constraint, no residual
  actuators on the pelvis; Falisse et al., *Computationally efficient predictive
  muscle-driven simulations of 3D walking*, congress abstract);
- half a gait cycle with left–right symmetry: the final states and controls equal the
  initial ones with the legs swapped and pelvis_tx advanced by speed × T (Moco's
  example2DWalking); final time T free; speed imposed (a parameter) or free;
- cost Σ wᵢ Jᵢ over :data:`solver.criteria.CRITERIA` plus a small fixed regularisation.

**Build once, solve many.** The weights, the imposed speed and the tracking targets are
NLP parameters: a :class:`BuiltProblem` (built once per NLP, :data:`NLP_FIELDS`) is solved
again with new weights without rebuilding; configurations that differ only in IPOPT's
settings (:data:`IPOPT_FIELDS`, per-trial budgets) share that build.

**Derivatives.** The NLP is written affine in the per-point values ψ of
:mod:`solver.pointwise`; IPOPT gets its gradient, Jacobian and Lagrangian Hessian
assembled from the NLP's own (cheap) derivatives and the per-point kernel's, compiled
once per model (:mod:`solver.codegen`, :mod:`solver.assembly`): far faster and smaller
than CasADi's expansion of the whole NLP.

The pieces, one responsibility each: :mod:`solver.config` (the configuration),
:mod:`solver.layout` (the decision and parameter vectors), :mod:`solver.bounds` (bounds
and scales), :mod:`solver.constraints` (the constraint blocks), :mod:`solver.assembly`
(the derivatives), :mod:`solver.solving` and :mod:`solver.diagnostics` (a solve and what
it reports). This module builds the problem from them and keeps the public names.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from solver import codegen, criteria
from solver.assembly import IpoptSolver, OuterNLP, nlp_functions, with_inert_variable
from solver.bounds import (
    DURATION_BOUNDS_S,
    SPEED_BOUNDS_M_S,
    check_speed,
    scales,
    variable_bounds,
)
from solver.config import (
    CONSTRAINT_TOLERANCE,
    DEFAULT_SPEED_M_S,
    IPOPT_FIELDS,
    NLP_FIELDS,
    SPEED_MODES,
    ProblemConfig,
    config_dict,
    nlp_config,
)
from solver.constraints import Block, gait_constraints, mirror_matrices
from solver.layout import Layout, control_names, state_names, tracked_names
from solver.metabolics import is_epigraph
from solver.model import Model, load_model, model_content_hash
from solver.pointwise import PointKernel, point_kernel
from solver.solving import (
    EPIGRAPH_COMPLEMENTARITY,
    EPIGRAPH_MU_INIT,
    INTERRUPTED_STATUS,
    SHIFTED_STRATEGIES,
    STRATEGIES,
    NonFiniteSolutionError,
    epigraph_weighs,
    evaluate_points,
    solve,
    takes_multipliers,
)
from solver.transcription import Transcription

__all__ = [
    "BUILDS_KEPT",
    "CONSTRAINT_TOLERANCE",
    "DEFAULT_SPEED_M_S",
    "INTERRUPTED_STATUS",
    "IPOPT_FIELDS",
    "MUMPS_MEM_PERCENT",
    "NLP_FIELDS",
    "SOLVER_VARIANTS_KEPT",
    "SPEED_BOUNDS_M_S",
    "SPEED_MODES",
    "STRATEGIES",
    "Block",
    "BuiltProblem",
    "Guess",
    "NonFiniteSolutionError",
    "ProblemConfig",
    "build_problem",
    "check_speed",
    "config_dict",
    "epigraph_weighs",
    "evaluate_points",
    "get_problem",
    "mirror_matrices",
    "nlp_config",
    "solve",
    "takes_multipliers",
    "tracked_names",
]

#: IPOPT variants kept per NLP (the most recently used): each holds its own workspace,
#: and per-trial budgets may make every trial's unique.
SOLVER_VARIANTS_KEPT = 6

#: MUMPS's workspace over its own estimate [%] (IPOPT's ``mumps_mem_percent``; IPOPT's
#: default is 1000).
MUMPS_MEM_PERCENT = 100


@dataclass(frozen=True)
class Guess:
    """Initial values of the NLP variables in SI units.

    ``states`` [n_x × n_points] = (q, q̇, a, F̃_T); ``controls`` [n_u × n_points] = (e, τ_act,
    q̈, dF̃_T/dt, and an epigraph ``cot``'s metabolic slacks t [W]); ``duration_s`` T;
    ``speed_m_s``. ``lam_x``/``lam_g`` are IPOPT multipliers of a previous solve (warm
    start), in the scaled NLP's units.
    """

    states: np.ndarray
    controls: np.ndarray
    duration_s: float
    speed_m_s: float
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None


@dataclass
class BuiltProblem:
    """A built NLP with its solvers and the layout needed to read its solutions.

    ``config`` is the configuration asked for; every :class:`BuiltProblem` of one NLP
    (:func:`get_problem`) shares the other fields, the solver variants included.
    """

    config: ProblemConfig
    model: Model
    transcription: Transcription
    #: Where each block of the decision vector and of the parameters sits.
    layout: Layout
    x_scale: np.ndarray
    u_scale: np.ndarray
    x_bounds: tuple[np.ndarray, np.ndarray]
    u_bounds: tuple[np.ndarray, np.ndarray]
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    blocks: tuple[Block, ...]
    node: ca.Function
    terms: ca.Function
    nlp: dict[str, Any]
    derivatives: dict[str, ca.Function]
    #: ``nlp`` and ``derivatives`` with :func:`solver.assembly.with_inert_variable`'s
    #: variable (``ProblemConfig.shift_first``).
    inert_nlp: dict[str, Any]
    inert_derivatives: dict[str, ca.Function]
    #: The same NLP through the uncompiled kernel, which CasADi's AD can differentiate
    #: (the oracle of the assembled derivatives in the tests).
    plain_nlp: ca.Function
    compiled: bool
    build_time_s: float
    #: The node function mapped over the points (built once, used by every solve).
    node_at_points: ca.Function
    #: SHA-256 of the model file's content when built (:func:`model_content_hash`).
    model_hash: str
    #: IPOPT variants by (strategy, IPOPT settings), least recently used first.
    _solvers: dict[tuple[Any, ...], IpoptSolver] = field(default_factory=dict)

    @property
    def n_points(self) -> int:
        return self.transcription.n_points

    @property
    def n_x(self) -> int:
        return self.layout.n_x

    @property
    def n_u(self) -> int:
        return self.layout.n_u

    @property
    def n_track(self) -> int:
        return self.layout.n_track

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.layout.state_names

    @property
    def control_names(self) -> tuple[str, ...]:
        return self.layout.control_names

    @property
    def warm_goes_to_polish(self) -> bool:
        """Whether a warm start solves straight to ``polish_tolerance`` (``warm_to_polish``,
        where there is a polish: not under a wall-time limit)."""
        c = self.config
        return c.warm_to_polish and c.polishing and c.max_wall_time_s is None

    def shifted(self, strategy: str) -> bool:
        """Whether ``strategy``'s IPOPT starts each iteration's inertia correction from a
        shift: a cold strategy (:data:`SHIFTED_STRATEGIES`) under ``shift_first``."""
        return self.config.shift_first and strategy in SHIFTED_STRATEGIES

    def solver_options(self, strategy: str, epigraph: bool = False) -> dict[str, Any]:
        """The options :meth:`solver` gives ``nlpsol`` for ``strategy`` and ``epigraph``
        (see there): the derivative Functions (of the NLP with the inert variable for
        :data:`SHIFTED_STRATEGIES` under ``shift_first``), the project's IPOPT settings, the
        strategy's, the configuration's ``ipopt_options`` over them, then a polish's
        tolerance and iteration cap (and a warm start's tolerance with
        ``warm_to_polish``) over those.

        Raises
        ------
        ValueError
            An unknown strategy, or a polish without a ``polish_tolerance``.
        """
        if strategy not in STRATEGIES:
            raise ValueError(f"unknown solver strategy {strategy!r}; known: {STRATEGIES}")
        opts: dict[str, Any] = {
            "ipopt.tol": self.config.tolerance,
            "ipopt.constr_viol_tol": self.config.constraint_tolerance,
            # Refine a back-solve only when its residual asks for it: the same
            # iterations in less time per iteration.
            "ipopt.min_refinement_steps": 0,
            "ipopt.max_iter": self.config.max_iterations,
            "ipopt.mu_strategy": "adaptive",
            "ipopt.linear_solver": "mumps",
            # METIS ordering: less time in MUMPS than the automatic choice on this
            # KKT structure, and fewer iterations.
            "ipopt.mumps_pivot_order": 5,
            # A workspace under glibc malloc's largest mmap threshold (32 MiB) at the
            # benchmark's 50 intervals, so that malloc reuses it from one
            # factorisation to the next instead of mapping it afresh and faulting its
            # pages in each time: the same pivots and iterations as at IPOPT's
            # 1000 %, in less time.
            "ipopt.mumps_mem_percent": MUMPS_MEM_PERCENT,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            # λ_p would need the derivatives of ψ w.r.t. the parameters: not used.
            "calc_lam_p": False,
            **(self.inert_derivatives if self.shifted(strategy) else self.derivatives),
        }
        if self.config.max_wall_time_s is not None:
            opts["ipopt.max_wall_time"] = float(self.config.max_wall_time_s)
        if strategy == "monotone":
            opts["ipopt.mu_strategy"] = "monotone"
        if strategy in ("warm", "polish"):
            opts.update(
                {
                    "ipopt.warm_start_init_point": "yes",
                    "ipopt.warm_start_bound_push": 1e-6,
                    "ipopt.warm_start_mult_bound_push": 1e-6,
                    "ipopt.mu_init": 1e-4,
                }
            )
        if epigraph:
            opts.update(
                {
                    "ipopt.mu_strategy": "monotone",
                    "ipopt.mu_init": EPIGRAPH_MU_INIT[strategy],
                    "ipopt.compl_inf_tol": EPIGRAPH_COMPLEMENTARITY,
                    # A cold start's bound multipliers at μ over their slack, not 1:
                    # the slacks' gradients are far below 1, and multipliers of 1
                    # make the first steps restore a dual feasibility that is not
                    # there to restore.
                    "ipopt.bound_mult_init_method": "mu-based",
                }
            )
            if strategy == "warm":
                # Adaptive μ does not start from mu_init: the first μ (the user's, if
                # set) is its ceiling instead; a user's own ceiling comes over it below.
                opts["ipopt.mu_strategy"] = "adaptive"
                opts["ipopt.mu_max"] = dict(self.config.ipopt_options).get(
                    "mu_init", EPIGRAPH_MU_INIT[strategy]
                )
        opts.update({f"ipopt.{k}": v for k, v in self.config.ipopt_options})
        # After the user's options: a polish is defined by its own tolerance, and
        # takes no more iterations than an attempt may.
        if strategy == "polish":
            if self.config.polish_tolerance is None:
                raise ValueError("the polish strategy needs a polish_tolerance")
            opts["ipopt.tol"] = self.config.polish_tolerance
            opts["ipopt.max_iter"] = min(self.config.polish_iterations, self.config.max_iterations)
        if strategy == "warm" and self.warm_goes_to_polish:
            opts["ipopt.tol"] = self.config.polish_tolerance
        return opts

    def solver(self, strategy: str, epigraph: bool = False) -> IpoptSolver:
        """IPOPT on this NLP with one of :data:`STRATEGIES`: ``adaptive`` (adaptive μ, a
        cold start), ``monotone`` (monotone μ, the retry after a failure), ``warm`` (keeps
        the initial point and multipliers; adaptive μ, which sets μ itself, so that the
        1e-4 it is given as ``mu_init`` has no effect; to ``polish_tolerance`` with
        ``warm_to_polish``), ``polish`` (``warm`` to
        ``polish_tolerance`` within ``polish_iterations``, from a converged solution).
        ``epigraph`` (a solve where an epigraph ``cot`` weighs): monotone μ from
        :data:`solver.solving.EPIGRAPH_MU_INIT` of the strategy, but for a warm start
        adaptive μ with that entry as its ceiling (see there), and complementarity below
        :data:`solver.solving.EPIGRAPH_COMPLEMENTARITY`.

        The variants share the problem's derivative Functions (built once, small) and are
        kept by strategy, ``epigraph`` and :data:`IPOPT_FIELDS` for every configuration of
        this NLP (the :data:`SOLVER_VARIANTS_KEPT` most recently used). Where
        :meth:`shifted`, IPOPT solves the NLP with the inert variable; the solver is
        called and answers in the NLP's own variables either way.
        """
        key = (strategy, epigraph, *(getattr(self.config, k) for k in IPOPT_FIELDS))
        found = self._solvers.pop(key, None)
        if found is None:
            opts = self.solver_options(strategy, epigraph)
            inert = self.shifted(strategy)
            try:
                found = IpoptSolver(
                    ca.nlpsol("gait", "ipopt", self.inert_nlp if inert else self.nlp, opts), inert
                )
            except RuntimeError as exc:
                # CasADi checks the options' names here, and IPOPT their values.
                if "Invalid options were detected by Ipopt" in str(exc):
                    given = ", ".join(f"{k}={v!r}" for k, v in self.config.ipopt_options)
                    raise ValueError(
                        f"ipopt_options: IPOPT refused a value among {given or 'the defaults'}"
                        " (its message above gives the option's range)"
                    ) from None
                if "No such IPOPT option" not in str(exc):
                    raise
                unknown = str(exc).rsplit("No such IPOPT option:", 1)[1].strip()
                raise ValueError(f"ipopt_options: IPOPT has no option {unknown!r}") from None
        # Re-inserted last, so that the first is the least recently used.
        self._solvers[key] = found
        while len(self._solvers) > SOLVER_VARIANTS_KEPT:
            del self._solvers[next(iter(self._solvers))]
        return found

    # --- packing -------------------------------------------------------------------
    def pack(self, guess: Guess) -> np.ndarray:
        """Scaled decision vector from SI values."""
        x = np.asarray(guess.states, float) / self.x_scale[:, None]
        u = np.asarray(guess.controls, float) / self.u_scale[:, None]
        head = [guess.duration_s, guess.speed_m_s][: self.layout.n_head]
        return self.layout.join(head, x, u)

    def unpack(
        self, w: np.ndarray, speed_m_s: float
    ) -> tuple[float, float, np.ndarray, np.ndarray]:
        """(T, speed, states, controls) in SI from a scaled decision vector; ``speed_m_s``
        is the imposed speed (a free one is read from ``w``)."""
        w = np.asarray(w, float).ravel()
        speed = self.layout.speed(w, speed_m_s)
        x = self.layout.state_matrix(w) * self.x_scale[:, None]
        u = self.layout.control_matrix(w) * self.u_scale[:, None]
        return float(self.layout.duration(w)), float(speed), x, u

    def variable_names(self) -> list[str]:
        """The name of each entry of the decision vector (:meth:`Layout.variable_names`)."""
        return self.layout.variable_names()

    def parameters(
        self,
        weights: dict[str, float],
        speed_m_s: float,
        target_mean: np.ndarray | None = None,
        target_weight: np.ndarray | None = None,
    ) -> np.ndarray:
        """The NLP parameter vector: weights, speed, tracking targets."""
        shape = (self.n_track, self.n_points)
        mean = np.zeros(shape) if target_mean is None else np.asarray(target_mean, float)
        tw = np.zeros(shape) if target_weight is None else np.asarray(target_weight, float)
        if mean.shape != shape or tw.shape != shape:
            raise ValueError(
                f"tracking targets must have shape {shape}, got {mean.shape} and {tw.shape}"
            )
        if weights.get("tracking", 0.0) > 0 and not np.any(tw):
            raise ValueError(
                "the tracking criterion has a weight but no tracking targets were given"
            )
        return self.layout.parameter_vector(weights, speed_m_s, mean, tw)


@functools.lru_cache(maxsize=4)
def _kernel(
    model_path: str | None, metabolic_model: str
) -> tuple[PointKernel, tuple[ca.Function, ...], bool]:
    """The point kernel of a model, its evaluators (compiled when possible) and whether
    they are compiled. Mesh-independent: built once per process and model."""
    model = load_model(model_path)
    nm, na = len(model.muscles), len(model.actuators)
    epigraph = is_epigraph(metabolic_model)
    xs, us = scales(model, epigraph)
    _, _, _, u_hi = variable_bounds(model, epigraph)
    kernel = point_kernel(
        model, metabolic_model, xs, us, u_hi[nm : nm + na], len(tracked_names(model))
    )
    compiled = codegen.compile_functions(kernel.functions, f"gait_kernel_{metabolic_model}")
    return kernel, compiled or kernel.functions, compiled is not None


def build_problem(config: ProblemConfig) -> BuiltProblem:
    """Build the NLP of ``config`` (use :func:`get_problem` for the cached one).

    The NLP is written affine in the point kernel's values ψ (:mod:`solver.pointwise`):
    its objective and constraints are SX expressions of the variables w, the parameters
    and a symbol for ψ at every point; the first and second derivatives combine those
    expressions' own (cheap, exact) derivatives with the kernel's, evaluated per point
    (:mod:`solver.assembly`).
    """
    t0 = time.perf_counter()
    model_hash = model_content_hash(config.model_path)
    model = load_model(config.model_path)
    tr = Transcription(config.scheme, config.intervals, config.mesh_nodes)
    epigraph = is_epigraph(config.metabolic_model)
    layout = Layout(
        state_names=state_names(model),
        control_names=control_names(model, epigraph),
        n_points=tr.n_points,
        free_speed=config.speed_mode == "free",
        criteria=criteria.CRITERIA,
        n_track=len(tracked_names(model)),
    )
    n, nm = tr.n_points, len(model.muscles)
    x_lo, x_hi, u_lo, u_hi = variable_bounds(model, epigraph)
    xs, us = scales(model, epigraph)
    kernel, compiled_kernel, compiled = _kernel(config.model_path, config.metabolic_model)

    # --- the NLP in terms of w, p and ψ (SX) -------------------------------------
    w = ca.SX.sym("w", layout.n_w)
    p = ca.SX.sym("p", layout.n_p)
    psi = ca.SX.sym("psi", kernel.n_psi, n)
    p_w = p[layout.weights]
    e = layout.control_matrix(w)[:nm, :] * ca.repmat(ca.DM(us[:nm]), 1, n)

    def part(name: str) -> ca.SX:
        return psi[kernel.offset(name), :]

    constraints = gait_constraints(model, tr, layout, w, p, part, xs)
    quad = ca.DM(tr.quadrature)
    values = ca.mtimes(part("criteria"), quad)
    chatter = excitation_chatter(e, tr)
    reg = criteria.REGULARISATION_WEIGHT * (ca.mtimes(part("regularisation"), quad) + chatter)
    # IPOPT sees the weighted sum divided by its typical size, so that its tolerances mean
    # the same for any weights; the optimum is unchanged (the division is by a constant
    # of the parameters) and the reported objective is multiplied back.
    size = criteria.typical_size(p_w)
    # An epigraph cot: the objective weighs cot with the slacks in place of the rates
    # (the same value at an optimum where cot weighs, within the switches' smoothing); the
    # reported cot stays the rates' (OpenSim's smoothed model).
    weighed = values
    if kernel.sizes["cot_epigraph"]:
        k = criteria.CRITERIA.index("cot")
        cot_t = ca.mtimes(part("cot_epigraph"), quad)
        weighed = ca.vertcat(values[:k], cot_t, values[k + 1 :])
    f = ca.dot(p_w, weighed) / size + reg
    outer = OuterNLP(w, p, psi, f, constraints.g, ca.vertcat(values, reg, size))
    functions = nlp_functions(outer, layout, compiled_kernel, kernel.psi)
    inert_nlp, inert_derivatives = with_inert_variable(functions.nlp, functions.derivatives)

    head_bounds = np.array([DURATION_BOUNDS_S, SPEED_BOUNDS_M_S][: layout.n_head])
    x_lo_s = np.tile(x_lo / xs, (n, 1)).T.copy()
    x_hi_s = np.tile(x_hi / xs, (n, 1)).T.copy()
    # The half cycle starts at pelvis_tx = 0.
    tx = model.coordinate_index("pelvis_tx")
    x_lo_s[tx, 0] = x_hi_s[tx, 0] = 0.0

    return BuiltProblem(
        config=config,
        model=model,
        transcription=tr,
        layout=layout,
        x_scale=xs,
        u_scale=us,
        x_bounds=(x_lo, x_hi),
        u_bounds=(u_lo, u_hi),
        lbx=layout.join(head_bounds[:, 0], x_lo_s, u_lo / us),
        ubx=layout.join(head_bounds[:, 1], x_hi_s, u_hi / us),
        lbg=constraints.lbg,
        ubg=constraints.ubg,
        blocks=constraints.blocks,
        node=kernel.node,
        terms=functions.terms,
        nlp=functions.nlp,
        derivatives=functions.derivatives,
        inert_nlp=inert_nlp,
        inert_derivatives=inert_derivatives,
        plain_nlp=functions.plain,
        compiled=compiled,
        build_time_s=time.perf_counter() - t0,
        node_at_points=kernel.node.map(n),
        model_hash=model_hash,
    )


def excitation_chatter(e: Any, tr: Transcription) -> Any:
    """The regularisation's price on excitation changes between consecutive points:
    Σ_j (e_{j+1} − e_j)² / g_j · N / (n − 1), g_j the j-th gap over the mean gap, for
    excitations ``e`` [n_muscles × n_points] (dimensionless, as excitations are).

    Without it the trapezoidal scheme lets excitations alternate from point to point
    (seen in vasti and glut_max) at no cost. Σ Δe² / g discretises the mean gap times
    ∫ ė² dτ wherever the points lie, so that unevenly spaced points (Radau IIA's stages, a
    graded mesh) price a smooth excitation as evenly spaced ones do: a ramp e = a τ costs
    a² N / (n − 1)² on any of them.
    """
    gaps = ca.repmat(ca.DM(np.sqrt(tr.relative_gaps)).T, e.shape[0], 1)
    return ca.sumsqr((e[:, 1:] - e[:, :-1]) / gaps) * (tr.intervals / (tr.n_points - 1))


#: NLPs kept built (the most recently used): each holds its symbolic NLP and derivative
#: Functions.
BUILDS_KEPT = 4


@functools.lru_cache(maxsize=BUILDS_KEPT)
def _built(nlp: ProblemConfig) -> BuiltProblem:
    return build_problem(nlp)


def get_problem(config: ProblemConfig) -> BuiltProblem:
    """The built problem of ``config``: its NLP is built on first use and kept for the
    process (:data:`BUILDS_KEPT` of them); configurations that differ only in IPOPT's
    settings get a :class:`BuiltProblem` of their own ``config`` sharing that build."""
    built = _built(nlp_config(config))
    return built if built.config == config else replace(built, config=config)
