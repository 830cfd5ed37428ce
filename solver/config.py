"""What shapes an inner problem: :class:`ProblemConfig`, split into the fields of its NLP
(:data:`NLP_FIELDS`, the key of a build) and IPOPT's settings (:data:`IPOPT_FIELDS`)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from typing import Any

from solver.transcription import Transcription

SPEED_MODES = ("imposed", "free")
DEFAULT_SPEED_M_S = 1.2
# By default a solution may violate a (scaled) constraint by this much: IPOPT's default,
# 0.07 N or 0.01 N·m of inverse-dynamics residual, 1e-4 rad of defect — far below the
# transcription's own error. A tighter tolerance makes warm solves wander on a flat
# optimum.
CONSTRAINT_TOLERANCE = 1e-4
# IPOPT's ``tol`` on the scaled KKT error, and the tighter one a converged solve is
# polished to. The objective is flat near a gait's optimum: at 1e-4 a solve that converges
# quickly (warm, or a fast cold one) can stop with its objective percents above the
# optimum it is heading for and its overall R² off by 0.02; at 1e-6 it stops within
# 1.3e-4 of it (``studies/tolerance.py``, ``studies/results/tolerance.json``). Solving to
# 1e-6 from the start is not robust: one cot-led vector there failed in 2 × 2 000
# iterations, and ``cot`` alone at 50 intervals and 1.26 m/s, which converges at 1e-4,
# reached neither 1e-5 nor 1e-6 in as many (seen in the study-mesh test, in no committed
# output).
OPTIMALITY_TOLERANCE = 1e-4
POLISH_TOLERANCE = 1e-6
POLISH_ITERATIONS = 300


@dataclass(frozen=True)
class ProblemConfig:
    """Everything that shapes the NLP (:data:`NLP_FIELDS`, the key of its build) and how
    IPOPT solves it (:data:`IPOPT_FIELDS`, and ``retry``).

    Attributes
    ----------
    intervals : mesh intervals over the half cycle.
    mesh_nodes : their N + 1 normalised node times, ``None`` for equal intervals (see
        :func:`solver.transcription.refined_nodes`).
    scheme : one of :data:`solver.transcription.SCHEMES` (``trapezoidal``,
        ``hermite_simpson``, ``radau2``, ``radau3``).
    speed_mode : ``imposed`` (speed is a parameter) or ``free`` (a variable).
    metabolic_model : key of :data:`solver.metabolics.METABOLIC_MODELS` for ``cot``.
    model_path : model file, ``None`` for the built-in one.
    tolerance : IPOPT ``tol`` of a solve's attempts.
    polish_tolerance : a solve that converged is solved again warm from its solution to
        this ``tol`` (the ``polish`` strategy), and keeps the polished point if that
        converges within ``polish_iterations`` (at most ``max_iterations``); ``None`` (or
        a value not below ``tolerance``) for no polish. A solve with ``max_wall_time_s``
        is not polished.
    warm_to_polish : a warm start (one with multipliers) solves straight to
        ``polish_tolerance`` and is not polished after, where a solve is polished at all
        (``polish_tolerance`` below ``tolerance``, no ``max_wall_time_s``); ``False``: it
        solves to ``tolerance`` and is polished as a cold start is.
    constraint_tolerance : IPOPT ``constr_viol_tol``, the largest (scaled) constraint
        violation of a solution; smaller ones are not reported as a failure's cause.
    max_iterations : IPOPT ``max_iter`` (per attempt).
    max_wall_time_s : IPOPT ``max_wall_time`` [s] (per attempt), ``None`` for no limit.
    retry : retry a failed solve once with the other strategy (``RETRY_STRATEGY``).
    shift_first : in a cold attempt (:data:`solver.solving.SHIFTED_STRATEGIES`) each IPOPT
        iteration's inertia correction starts from a shift of the Hessian instead of
        factorising the unshifted KKT matrix first (IPOPT's default, ``False``): IPOPT
        solves the NLP with :func:`solver.assembly.with_inert_variable`'s variable, which
        makes it class the Hessian as degenerate.
    ipopt_options : further IPOPT options as (name, value) pairs (names without the
        ``ipopt.`` prefix); they override the defaults.
    """

    intervals: int = 50
    scheme: str = "trapezoidal"
    mesh_nodes: tuple[float, ...] | None = None
    speed_mode: str = "imposed"
    metabolic_model: str = "bhargava2004"
    model_path: str | None = None
    tolerance: float = OPTIMALITY_TOLERANCE
    polish_tolerance: float | None = POLISH_TOLERANCE
    polish_iterations: int = POLISH_ITERATIONS
    warm_to_polish: bool = False
    constraint_tolerance: float = CONSTRAINT_TOLERANCE
    max_iterations: int = 2000
    max_wall_time_s: float | None = None
    retry: bool = True
    shift_first: bool = True
    ipopt_options: tuple[tuple[str, str | float | int], ...] = ()

    def __post_init__(self) -> None:
        if self.mesh_nodes is not None:
            # Hashable and exact whatever sequence was given (the config is a cache key).
            object.__setattr__(self, "mesh_nodes", tuple(float(t) for t in self.mesh_nodes))
        Transcription(self.scheme, self.intervals, self.mesh_nodes)
        if self.speed_mode not in SPEED_MODES:
            raise ValueError(f"speed mode must be one of {SPEED_MODES}, got {self.speed_mode!r}")
        if not (self.tolerance > 0 and self.constraint_tolerance > 0 and self.max_iterations > 0):
            raise ValueError("tolerance, constraint_tolerance and max_iterations must be positive")
        if not (self.polish_tolerance is None or self.polish_tolerance > 0) or not (
            self.polish_iterations > 0
        ):
            raise ValueError("polish_tolerance (or None) and polish_iterations must be positive")
        if self.max_wall_time_s is not None and not (
            isinstance(self.max_wall_time_s, (int, float))
            and math.isfinite(self.max_wall_time_s)
            and self.max_wall_time_s > 0
        ):
            raise ValueError(
                f"max_wall_time_s must be positive and finite or None, got {self.max_wall_time_s!r}"
            )

    @property
    def polishing(self) -> bool:
        """Whether a converged solve is taken further, to ``polish_tolerance``."""
        return self.polish_tolerance is not None and self.polish_tolerance < self.tolerance


#: The fields of :class:`ProblemConfig` that shape the NLP's variables and constraints (the
#: others are IPOPT's settings): a solution of one warm-starts any problem equal in these.
NLP_FIELDS = (
    "intervals",
    "scheme",
    "mesh_nodes",
    "speed_mode",
    "metabolic_model",
    "model_path",
)
#: The fields of :class:`ProblemConfig` that are IPOPT's options: the key of a solver
#: variant (:meth:`BuiltProblem.solver`), shared by every configuration of one NLP.
IPOPT_FIELDS = (
    "tolerance",
    "polish_tolerance",
    "polish_iterations",
    "warm_to_polish",
    "constraint_tolerance",
    "max_iterations",
    "max_wall_time_s",
    "shift_first",
    "ipopt_options",
)


def config_dict(config: ProblemConfig) -> dict[str, Any]:
    """The configuration as plain JSON data (what a saved solution carries)."""
    data: dict[str, Any] = json.loads(json.dumps(asdict(config)))
    return data


def nlp_config(config: ProblemConfig) -> ProblemConfig:
    """``config``'s NLP (:data:`NLP_FIELDS`) with IPOPT's settings at their defaults."""
    return ProblemConfig(**{k: getattr(config, k) for k in NLP_FIELDS})
