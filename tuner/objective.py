"""One trial of a study, as a contract: weights in, a classified :class:`TrialOutcome` out.

:func:`run_trial` solves the inner problem for one set of normalised weights (warm from a
solved gait when one is given, with an iteration budget, else or then cold from the
reference walk), scores the gait against the study's normative set and classifies the
result into one :class:`FailureClass`. A failed solve, or a gait that is not a walk, is a
result: the tuner completes the trial with a penalty value and a violated constraint,
because samplers learn nothing from FAIL trials (Optuna's documented practice). Only
the closed set of outcomes below is caught; any other exception is a bug and propagates.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Literal, get_args

import numpy as np

from solver import guess as guesses
from solver.metabolics import SMOOTHED_COUNTERPARTS
from solver.model import model_content_hash
from solver.problem import (
    DEFAULT_SPEED_M_S,
    NLP_FIELDS,
    SPEED_BOUNDS_M_S,
    BuiltProblem,
    Guess,
    NonFiniteSolutionError,
    ProblemConfig,
    config_dict,
    epigraph_weighs,
    get_problem,
    solve,
    takes_multipliers,
)
from solver.solution import (
    STANDARD_GRAVITY,
    WALK_STANCE_RANGE,
    WALK_SUPPORT_TOLERANCE,
    GaitSolution,
)
from tuner.definition import StudyDefinition
from tuner.evaluation import Metrics, NotAWalkError, evaluate
from tuner.inner import initial_guess, model_path, targets
from tuner.normative import NormativeSet, load_normative
from tuner.records import PENALTY, FailureClass
from tuner.space import solver_weights

log = logging.getLogger("gaittune.tuner")

#: IPOPT statuses of a run stopped by the trial's own budget.
BUDGET_STATUSES = (
    "Maximum_Iterations_Exceeded",
    "Maximum_WallTime_Exceeded",
    "Maximum_CpuTime_Exceeded",
)
#: Walk checks beyond the solver's (:meth:`GaitSolution.is_walk`): a flight phase's
#: total vertical force [BW], the imposed speed's relative error.
FLIGHT_BW = 0.05
SPEED_TOLERANCE = 0.01


@dataclass(frozen=True)
class WarmStart:
    """A solved gait to start from and where it came from (a trial's number, or
    ``None`` for one of the study's reference solves)."""

    solution: GaitSolution
    source_trial: int | None


@dataclass(frozen=True)
class TrialOutcome:
    """What one trial produced.

    Attributes
    ----------
    weights : normalised weights w̃ by criterion (what the user reads).
    solver_weights : the NLP's weights w = w̃ / J_ref.
    solution : the final solve's solution (``None`` when it was not finite).
    metrics : agreement with the normative set (``None`` unless the gait walks).
    failure : the outcome's class.
    reasons : why it is not a scored walk, in words (empty when it walks).
    values : the objective values (the penalty when it does not walk).
    iterations, wall_time_s : IPOPT iterations and seconds of every solve of the trial.
    warm_source : the warm start's source trial (``None``: none, or a reference solve).
    warm_attempted : whether the trial started warm (from a source's gait).
    warm_multipliers : whether that start took the source's IPOPT multipliers (not where
        they say nothing of this NLP or of an epigraph ``cot`` that now weighs: a cold
        solve from the source's gait, with the cold budget).
    warm_used : whether the kept solution is the warm solve's (else the cold one's).
    fallback_used : whether the kept solution is the smoothed counterpart's of an epigraph
        ``cot`` (see :attr:`StudyContext.fallback`).
    nlp : the :func:`nlp_key` of the NLP that produced the kept solution.
    status : IPOPT's status of the kept solve.
    """

    weights: dict[str, float]
    solver_weights: dict[str, float]
    solution: GaitSolution | None
    metrics: Metrics | None
    failure: FailureClass
    reasons: tuple[str, ...]
    values: tuple[float, ...]
    iterations: int
    wall_time_s: float
    warm_source: int | None
    warm_attempted: bool
    warm_multipliers: bool
    warm_used: bool
    fallback_used: bool
    nlp: str
    status: str


def objective_values(objective: str, metrics: Metrics | None) -> tuple[float, ...]:
    """The trial's values: overall R² and/or RMSE, or the penalty when ``metrics`` is None."""
    keys = ("r2", "rmse") if objective == "both" else (objective,)
    if metrics is None:
        return tuple(PENALTY[k] for k in keys)
    by_key = {"r2": metrics.r2_overall, "rmse": metrics.rmse_sd_overall}
    return tuple(by_key[k] for k in keys)


def nlp_key(config: ProblemConfig) -> str:
    """Identity of the NLP (mesh, scheme, speed mode, metabolic model, the model file's
    *content*): a solution warm-starts exactly the problems of its key."""
    fields = {k: v for k, v in config_dict(config).items() if k in NLP_FIELDS and k != "model_path"}
    fields["model"] = model_content_hash(config.model_path)
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class StudyContext:
    """Everything a worker needs to run the trials of one study (built once per worker).

    ``scales`` are the criteria's normalising values J_ref (see :mod:`tuner.space`).
    """

    definition: StudyDefinition
    normative: NormativeSet
    tracking: NormativeSet | None
    speed_m_s: float
    config: ProblemConfig
    scales: Mapping[str, float]

    @cached_property
    def problem(self) -> BuiltProblem:
        return get_problem(self.config)

    @cached_property
    def tracking_targets(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        if self.tracking is None:
            return None, None
        return targets(self.problem, self.tracking)

    @cached_property
    def cold_guess(self) -> Guess:
        """The reference walk at the study's speed: every cold solve starts there."""
        return initial_guess(self.problem, self.normative, "reference", self.speed_m_s)

    @property
    def nlp(self) -> str:
        return nlp_key(self.config)

    @cached_property
    def fallback(self) -> StudyContext | None:
        """This study on the smoothed counterpart of its epigraph ``cot``
        (:data:`solver.metabolics.SMOOTHED_COUNTERPARTS`), else ``None``: now and then an
        epigraph solve fails where its smoothed approximation converges (README,
        "Measured": the default-range study's trial 29), and a trial then solves that."""
        smoothed = SMOOTHED_COUNTERPARTS.get(self.config.metabolic_model)
        if smoothed is None:
            return None
        config = dataclasses.replace(self.config, metabolic_model=smoothed)
        return dataclasses.replace(self, config=config)


def study_speed(definition: StudyDefinition, normative: NormativeSet) -> tuple[str, float]:
    """(speed mode, speed [m/s]): imposed at the definition's speed, else at the
    normative set's (clipped to the solver's bounds), or free from the set's speed."""
    lo, hi = SPEED_BOUNDS_M_S
    default = normative.speed_m_s if normative.speed_m_s is not None else DEFAULT_SPEED_M_S
    default = min(max(default, lo), hi)
    if definition.speed == "free":
        return "free", default
    if definition.speed is None:
        return "imposed", default
    return "imposed", float(definition.speed)


def build_context(definition: StudyDefinition, scales: Mapping[str, float]) -> StudyContext:
    """The study's context: normative sets, speed and the NLP's configuration."""
    normative = load_normative(definition.normative)
    mode, speed = study_speed(definition, normative)
    # The tracking targets serve the searched criterion and a reference walk that tracks
    # (normalising by normal walking: reference_weights {tracking: 1}).
    tracks = "tracking" in definition.criteria or "tracking" in definition.reference_weights
    tracking = (
        load_normative(definition.tracking_normative)
        if tracks and definition.tracking_normative is not None
        else None
    )
    config = ProblemConfig(
        intervals=definition.mesh,
        scheme=definition.scheme,
        speed_mode=mode,
        metabolic_model=definition.metabolic_model,
        model_path=model_path(definition.model),
    )
    return StudyContext(definition, normative, tracking, speed, config, dict(scales))


#: What a trial's solve starts from, which sets its budget (:func:`budget_config`):
#: ``warm``, a previous solve with its multipliers; ``gait``, a previous solve's gait
#: without usable multipliers (a cold start from it); ``reference``, the reference walk.
StartKind = Literal["warm", "gait", "reference"]
START_KINDS: tuple[StartKind, ...] = get_args(StartKind)


def budget_config(
    context: StudyContext, *, start: StartKind, wall_time_left_s: float | None
) -> ProblemConfig:
    """IPOPT settings of one of a trial's solves; the same NLP, so no rebuild.

    Parameters
    ----------
    context : the study's context (its definition's ``budget``).
    start : one of :data:`START_KINDS`. A ``warm`` start is capped at
        ``warm_iterations``, the others get ``iterations``; only a solve from the
        ``reference`` walk is retried: a failed start from a previous solve is followed
        by one from the reference walk, its retry in effect.
    wall_time_left_s : the wall time the trial has left [s] (``None``: no limit).

    Raises
    ------
    ValueError
        An unknown ``start``.
    """
    if start not in START_KINDS:
        raise ValueError(f"unknown start {start!r}; known: {START_KINDS}")
    budget = context.definition.budget
    return dataclasses.replace(
        context.config,
        max_iterations=budget.warm_iterations if start == "warm" else budget.iterations,
        retry=start == "reference",
        max_wall_time_s=wall_time_left_s,
        warm_to_polish=budget.warm_to_polish,
    )


def _solve(
    context: StudyContext,
    weights: dict[str, float],
    guess: Guess,
    *,
    start: StartKind,
    wall_time_left_s: float | None,
) -> GaitSolution:
    """One solve of the trial with the IPOPT settings of its ``start`` and budget."""
    config = budget_config(context, start=start, wall_time_left_s=wall_time_left_s)
    mean, weight = context.tracking_targets
    return solve(get_problem(config), weights, guess, context.speed_m_s, mean, weight)


def walk_problems(solution: GaitSolution, target_speed_m_s: float | None) -> tuple[str, ...]:
    """Why a converged solution is not a walk (empty when it is one): a foot without
    both stance and swing, a flight phase, body weight not carried, speed off target."""
    problems = []
    w = solution.walk()
    lo, hi = WALK_STANCE_RANGE
    for side in ("right", "left"):
        share = w[f"stance_{side}"]
        if not lo < share < hi:
            problems.append(
                f"no alternating stance: {side} foot in stance {100 * share:.0f} % of the cycle "
                f"(a walk: {100 * lo:.0f}–{100 * hi:.0f} %)"
            )
    cycle = solution.cycle
    weight = cycle.body_mass_kg * STANDARD_GRAVITY
    total = (cycle.grf_right[:, 1] + cycle.grf_left[:, 1]) / weight
    if total.min() < FLIGHT_BW:
        k = int(np.argmin(total))
        pct = 100 * (cycle.time[k] - cycle.time[0]) / cycle.duration_s
        problems.append(f"a flight phase: {total.min():.2f} BW on the ground at {pct:.0f} %")
    if abs(w["support"] - 1.0) > WALK_SUPPORT_TOLERANCE:
        problems.append(f"the feet carry {w['support']:.2f} body weights on average")
    if target_speed_m_s is not None:
        error = abs(solution.speed_m_s - target_speed_m_s) / target_speed_m_s
        if error > SPEED_TOLERANCE:
            problems.append(
                f"speed {solution.speed_m_s:.3f} m/s off its target {target_speed_m_s:.3f} m/s"
            )
    return tuple(problems)


def classify(
    solution: GaitSolution, context: StudyContext
) -> tuple[FailureClass, tuple[str, ...], Metrics | None]:
    """The class of a finished solve, why, and its metrics when it is a scored walk."""
    if not solution.success:
        failure = (
            FailureClass.OVER_BUDGET
            if solution.status in BUDGET_STATUSES
            else FailureClass.SOLVER_FAILED
        )
        return failure, (f"IPOPT: {solution.status} after {solution.iterations} iterations",), None
    target = context.speed_m_s if context.config.speed_mode == "imposed" else None
    problems = walk_problems(solution, target)
    if problems:
        return FailureClass.NOT_A_WALK, problems, None
    try:
        metrics = evaluate(solution.cycle, context.normative)
    except NotAWalkError as exc:
        return FailureClass.NOT_A_WALK, (str(exc),), None
    values = objective_values("both", metrics)
    if not all(math.isfinite(v) for v in values):
        return FailureClass.NON_FINITE, ("the overall R² or RMSE is not finite",), None
    return FailureClass.WALKS, (), metrics


def run_trial(
    context: StudyContext, normalised: Mapping[str, float], start: WarmStart | None = None
) -> TrialOutcome:
    """Solve and score one set of normalised weights (the trial contract).

    A warm start with its IPOPT multipliers (see :func:`solver.problem.takes_multipliers`)
    gets ``budget.warm_iterations``, one without them the cold budget from the source's
    gait, without a retry (the solve from the reference walk is its retry); when it
    does not converge (or returns a non-finite point),
    the trial solves again cold from the reference walk with ``budget.iterations`` and a
    retry. Where that fails too and ``cot`` is an epigraph that weighs, the trial solves
    its smoothed counterpart cold, with the same budget (:attr:`StudyContext.fallback`;
    the first time in a worker, that NLP is built within the trial's time), and keeps
    that solve's outcome, even a non-finite one.
    ``budget.wall_time_s`` bounds the whole trial: each solve gets what is left.
    The outcome keeps the last solve's solution, and the iterations and seconds of all.

    Raises
    ------
    ValueError
        Bad weights (unknown criteria, no normalising value) — bad input, not a result.
    """
    weights = solver_weights(normalised, context.scales)
    wall_budget = context.definition.budget.wall_time_s
    t0 = time.perf_counter()
    iterations = 0
    solution: GaitSolution | None = None
    non_finite: NonFiniteSolutionError | None = None
    warm_used = False

    def attempt(guess: Guess, kind: StartKind, on: StudyContext = context) -> GaitSolution | None:
        nonlocal iterations, non_finite
        left = None if wall_budget is None else max(wall_budget - (time.perf_counter() - t0), 1e-3)
        try:
            result = _solve(on, weights, guess, start=kind, wall_time_left_s=left)
        except NonFiniteSolutionError as exc:
            iterations += exc.iterations
            non_finite = exc
            return None
        iterations += result.iterations
        non_finite = None
        return result

    warm_multipliers = False
    if start is not None:
        warm_guess = guesses.from_solution(context.problem, start.solution)
        warm_multipliers = takes_multipliers(context.problem, weights, warm_guess)
        solution = attempt(warm_guess, "warm" if warm_multipliers else "gait")
        warm_used = solution is not None and solution.success
        if not warm_used:
            log.info(
                "warm start from %s ended with %s; solving cold",
                "a reference solve"
                if start.source_trial is None
                else f"trial {start.source_trial}",
                "a non-finite point" if solution is None else solution.status,
            )

    def over_time() -> bool:
        return wall_budget is not None and time.perf_counter() - t0 >= wall_budget

    if not warm_used and not over_time():
        solution = attempt(context.cold_guess, "reference")
    solved_on = context
    fallback = context.fallback
    # Where cot does not weigh, the epigraph's slacks are inert: the counterpart's NLP
    # is the same but for them, and would fail alike.
    failed = solution is None or not solution.success
    weighs = epigraph_weighs(context.problem, weights)
    if fallback is not None and weighs and failed and not over_time():
        log.info(
            "the epigraph cot ended with %s cold; solving its smoothed counterpart",
            "a non-finite point" if solution is None else solution.status,
        )
        solution = attempt(fallback.cold_guess, "reference", fallback)
        solved_on = fallback
    failure: FailureClass
    reasons: tuple[str, ...]
    metrics: Metrics | None
    if solution is None and non_finite is not None:
        failure, reasons, metrics = FailureClass.NON_FINITE, (str(non_finite),), None
        status = non_finite.status
    else:
        assert solution is not None
        failure, reasons, metrics = classify(solution, context)
        status = solution.status
    return TrialOutcome(
        weights=dict(normalised),
        solver_weights=weights,
        solution=solution,
        metrics=metrics,
        failure=failure,
        reasons=reasons,
        values=objective_values(context.definition.objective, metrics),
        iterations=iterations,
        wall_time_s=time.perf_counter() - t0,
        warm_source=start.source_trial if start is not None else None,
        warm_attempted=start is not None,
        warm_multipliers=warm_multipliers,
        warm_used=warm_used,
        fallback_used=solved_on is not context,
        nlp=solved_on.nlp,
        status=status,
    )
