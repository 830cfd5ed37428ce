"""Solving a built problem: IPOPT's attempts, and the gait of its solution.

A failed solve is a result, not an error (:func:`solve`); the solution's full gait cycle
is the half cycle followed by its mirror (:func:`full_cycle`).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from solver import criteria
from solver.bounds import check_speed
from solver.config import DEFAULT_SPEED_M_S, config_dict
from solver.diagnostics import at_bounds, violations
from solver.node import node_layout
from solver.sides import mirror_indices
from solver.solution import Attempt, GaitCycle, GaitSolution, assemble_full_cycle, code_version

if TYPE_CHECKING:
    from solver.problem import BuiltProblem, Guess

#: IPOPT's status when an exception stopped it from outside (CasADi's interrupt check).
INTERRUPTED_STATUS = "NonIpopt_Exception_Thrown"


#: IPOPT set-ups of a solve (see :meth:`BuiltProblem.solver`): ``adaptive`` μ for a cold
#: start, ``warm`` for a start with multipliers (adaptive μ from a small μ, the point
#: kept), and ``monotone`` μ (from IPOPT's default μ) for the retry of a failed attempt,
#: from the same initial point. Adaptive μ is the faster on average; now and then it
#: stalls where monotone μ gets through. Monotone μ from 0.01 as the first attempt of
#: cot-led cold solves was measured (``studies/results/benchmark_inner_mu.json``) and not
#: kept: it halved their iterations at 1.2 m/s, but at 1.26 m/s ``cot`` alone failed
#: with it and again with adaptive μ, so that a study could not be normalised.
#: ``polish`` then takes a converged solution to ``ProblemConfig.polish_tolerance``.
STRATEGIES = ("adaptive", "monotone", "warm", "polish")
RETRY_STRATEGY = {"adaptive": "monotone", "warm": "monotone"}
#: The strategies that start from a point without multipliers, where the Hessian has the
#: wrong inertia in most iterations: under ``shift_first`` they start each iteration's
#: inertia correction from a shift (see :func:`solver.assembly.with_inert_variable`). A
#: warm start or a polish keeps IPOPT's own correction: shifted, they gained little or
#: lost side by side (README, "A shifted first factorisation"), as IPOPT's degeneracy test
#: adds factorisations to the first iterations, which weigh on a short solve.
SHIFTED_STRATEGIES = ("adaptive", "monotone")
#: An epigraph ``cot`` that weighs adds two active inequalities per muscle and point, each
#: slack's share of the objective tiny, so that the barrier holds each slack about μ / λ
#: above its floors and the objective about μ per row above its optimum. Adaptive μ
#: stalls at a large μ there, so each attempt but a warm start runs monotone μ from a
#: small value, by strategy (the polish's near the μ a converged attempt ends at), with the bound
#: multipliers of a cold start at μ over their slack, and converges only
#: once complementarity is below :data:`EPIGRAPH_COMPLEMENTARITY`, or it stops far above
#: its optimum (README, "Measured"; ``tests/test_epigraph.py``). A warm start's source
#: ended with its complementarity below that, every slack as close to its floor: a first
#: μ far above it pushes them all back, one at it leaves the active floors no room to
#: change, so a warm start's μ lies between (README, "Measured": ``studies/epigraph_warm.py``).
#: No first μ serves every start: the counts are chaotic in μ's start and the speed. So a
#: warm start runs IPOPT's adaptive rule (which sets μ itself, ignoring ``mu_init``) with
#: the warm entry as its ceiling (:meth:`BuiltProblem.solver`): a near start's μ then
#: drops at once, where monotone μ solves one barrier problem after another; a higher
#: ceiling lets the rule raise μ for far starts, whose iterations it cuts, but then it
#: stalls high on some of them, as a larger first μ does, and they run out of their
#: budget (README, "Measured": ``studies/warm_paired.py``).
EPIGRAPH_MU_INIT = {"adaptive": 1e-5, "warm": 1e-7, "monotone": 1e-6, "polish": 1e-9}
EPIGRAPH_COMPLEMENTARITY = 1e-9


class NonFiniteSolutionError(ArithmeticError):
    """IPOPT returned a point with non-finite variables or criteria: no gait to build.

    A result of the solve (the tuner classifies it), not bad input. Carries IPOPT's
    ``status`` and the ``iterations`` of all attempts.
    """

    def __init__(self, status: str, iterations: int) -> None:
        super().__init__(f"IPOPT returned a non-finite point ({status}, {iterations} iterations)")
        self.status = status
        self.iterations = iterations


def solve(
    problem: BuiltProblem,
    weights: dict[str, float],
    guess: Guess,
    speed_m_s: float = DEFAULT_SPEED_M_S,
    target_mean: np.ndarray | None = None,
    target_weight: np.ndarray | None = None,
) -> GaitSolution:
    """Solve the built problem for one set of weights.

    A cold start runs ``adaptive`` then, if that fails, ``monotone``; a warm start
    ``warm`` then ``monotone``; a converged attempt is polished (``polish``, see
    :class:`~solver.config.ProblemConfig`), unless the solve has a wall-time limit or is
    a warm start solved straight to the polish tolerance (``warm_to_polish``).
    ``iterations`` and ``wall_time_s`` count every attempt, ``status`` is the accepted
    one's.

    A failed solve is a result: the returned solution says why (``success`` false, the
    IPOPT status, the largest violations and the variables at their bounds); it never
    raises for a non-converged NLP. Bad input raises ``ValueError``; a non-finite point
    :class:`NonFiniteSolutionError`; a Ctrl-C during the solve ``KeyboardInterrupt``.

    Parameters
    ----------
    problem : a built problem (:func:`get_problem`).
    weights : criterion weights by key (missing keys weigh 0).
    guess : initial point; with multipliers (``lam_x``/``lam_g``) the warm-start solver
        is used (not where an epigraph ``cot`` weighs and the slacks have none: a cold
        start from the point).
    speed_m_s : imposed speed [m/s] (the guess's speed seeds a free-speed problem).
    target_mean, target_weight : tracking targets [n_track × n_points]
        (see :func:`tracked_names`).
    """
    weights = criteria.validate_weights(weights)
    speed_m_s = check_speed(speed_m_s)
    p = problem.parameters(weights, speed_m_s, target_mean, target_weight)
    w0 = np.clip(problem.pack(guess), problem.lbx, problem.ubx)
    args: dict[str, Any] = {
        "x0": w0,
        "p": p,
        "lbx": problem.lbx,
        "ubx": problem.ubx,
        "lbg": problem.lbg,
        "ubg": problem.ubg,
    }
    epigraph = epigraph_weighs(problem, weights)
    warm = takes_multipliers(problem, weights, guess)
    if warm:
        args.update(lam_x0=guess.lam_x, lam_g0=guess.lam_g)
    if problem.layout.epigraph_rows and not epigraph:
        args = _inert_epigraph(problem, args)
    first = "warm" if warm else "adaptive"
    strategies = [first] + ([RETRY_STRATEGY[first]] if problem.config.retry else [])
    attempts: list[Attempt] = []
    for strategy in strategies:
        result, stats = _attempt(
            problem, strategy, args if strategy == "warm" else _cold(args), attempts, epigraph
        )
        if stats["success"]:
            break
    accepted = attempts[-1]
    config = problem.config
    # Under a wall-time limit the attempts already had all of it: no polish.
    polished_already = accepted.strategy == "warm" and problem.warm_goes_to_polish
    if (
        stats["success"]
        and config.polishing
        and config.max_wall_time_s is None
        and not polished_already
    ):
        start = {
            **args,
            "x0": result["x"],
            "lam_x0": result["lam_x"],
            "lam_g0": result["lam_g"],
        }
        polished, polished_stats = _attempt(problem, "polish", start, attempts, epigraph)
        # An unpolished solution has still converged (to ``tolerance``): kept when the
        # polish does not converge within its iterations.
        if polished_stats["success"]:
            result, stats, accepted = polished, polished_stats, attempts[-1]
    w = np.asarray(result["x"]).ravel()
    g = np.asarray(result["g"]).ravel()
    terms = np.asarray(problem.terms(w, p)).ravel()
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(terms))):
        raise NonFiniteSolutionError(accepted.status, sum(a.iterations for a in attempts))
    values = {k: float(terms[i]) for i, k in enumerate(criteria.CRITERIA)}
    size = float(terms[-1])
    cycle, activations, torques, tendons = full_cycle(problem, w, speed_m_s)
    success = bool(stats["success"])
    return GaitSolution(
        cycle=cycle,
        activations=activations,
        tendon_forces=tendons,
        tendon_names=problem.model.compliant_muscle_names,
        actuator_torques=torques,
        actuator_names=tuple(a.name for a in problem.model.actuators),
        success=success,
        status=accepted.status,
        iterations=sum(a.iterations for a in attempts),
        wall_time_s=sum(a.wall_time_s for a in attempts),
        objective=float(result["f"]) * size,
        criteria=values,
        weights=weights,
        regularisation=float(terms[-2]) * size,
        stride_length_m=float(
            cycle.coordinates[-1, problem.model.coordinate_index("pelvis_tx")]
            - cycle.coordinates[0, problem.model.coordinate_index("pelvis_tx")]
        ),
        stride_duration_s=cycle.duration_s,
        config=config_dict(problem.config),
        variables=w,
        lam_x=np.asarray(result["lam_x"]).ravel(),
        lam_g=np.asarray(result["lam_g"]).ravel(),
        violations=() if success else violations(problem, g, args["lbg"], args["ubg"]),
        at_bounds=at_bounds(problem, w),
        primal_infeasibility=_last(stats, "inf_pr"),
        dual_infeasibility=_last(stats, "inf_du"),
        attempts=tuple(attempts),
        model_hash=problem.model_hash,
        code_version=code_version(),
    )


def _attempt(
    problem: BuiltProblem,
    strategy: str,
    args: dict[str, Any],
    attempts: list[Attempt],
    epigraph: bool = False,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One IPOPT run with ``strategy`` (for an epigraph ``cot`` that weighs with
    ``epigraph``, see :meth:`BuiltProblem.solver`):
    its result and statistics, its :class:`Attempt` appended to ``attempts``.

    Raises
    ------
    KeyboardInterrupt
        A Ctrl-C during the run.
    """
    nlp_solver = problem.solver(strategy, epigraph)
    t0 = time.perf_counter()
    result = nlp_solver(**args)
    stats = nlp_solver.stats()
    if stats["return_status"] == INTERRUPTED_STATUS:
        # The NLP has no Python callbacks, so the exception IPOPT saw is CasADi's
        # KeyboardInterruptException: a Ctrl-C (SIGINT) that CasADi turned into a
        # status. Raised again, it stops the caller as Python's own would; retried, the
        # interrupt would be lost.
        raise KeyboardInterrupt("the solve was interrupted")
    status, iterations = str(stats["return_status"]), int(stats["iter_count"])
    attempts.append(Attempt(strategy, status, iterations, time.perf_counter() - t0))
    return result, stats


def _inert_epigraph(problem: BuiltProblem, args: dict[str, Any]) -> dict[str, Any]:
    """Solver arguments for an epigraph ``cot`` that does not weigh: nothing would
    determine its slacks, so they are fixed at 0 and their rows freed (bounds −∞…∞): the
    NLP is the one without the epigraph, plus inert rows."""
    slacks = problem.layout.epigraph_indices()
    lbx, ubx, x0 = (np.array(args[key], float) for key in ("lbx", "ubx", "x0"))
    lbx[slacks] = ubx[slacks] = x0[slacks] = 0.0
    rows = epigraph_constraints(problem)
    lbg, ubg = np.array(args["lbg"], float), np.array(args["ubg"], float)
    lbg[rows], ubg[rows] = -np.inf, np.inf
    inert = {**args, "lbx": lbx, "ubx": ubx, "x0": x0, "lbg": lbg, "ubg": ubg}
    # A warm start from a solve where cot weighed: free rows and fixed slacks carry no
    # multipliers.
    if "lam_g0" in args:
        lam_x, lam_g = without_epigraph_multipliers(problem, args["lam_x0"], args["lam_g0"])
        inert.update(lam_g0=lam_g, lam_x0=lam_x)
    return inert


def without_epigraph_multipliers(
    problem: BuiltProblem, lam_x: np.ndarray, lam_g: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Copies of IPOPT's multipliers (of the bounds on w, of g) with those of the
    metabolic slacks' bounds and of the epigraph's rows (floors, and the slacks' tie where
    there is one) at 0."""
    lam_x, lam_g = np.array(lam_x, float), np.array(lam_g, float)
    lam_x[problem.layout.epigraph_indices()] = 0.0
    lam_g[epigraph_constraints(problem)] = 0.0
    return lam_x, lam_g


def epigraph_constraints(problem: BuiltProblem) -> slice:
    """Where an epigraph ``cot``'s rows sit in g: its floor rows, after the slacks' tie
    to the last point where there is one (empty without an epigraph)."""
    blocks = [b for b in problem.blocks if b.name in ("periodic_slacks", "epigraph")]
    if not blocks:
        return slice(0, 0)
    if len(blocks) == 2 and blocks[0].start + blocks[0].size != blocks[1].start:
        raise AssertionError("the slacks' tie must sit right before the epigraph's floors")
    return slice(blocks[0].start, blocks[-1].start + blocks[-1].size)


def epigraph_weighs(problem: BuiltProblem, weights: dict[str, float]) -> bool:
    """Whether ``problem``'s ``cot`` is an epigraph and ``cot`` weighs in ``weights``
    (missing keys weigh 0): only then do its slacks and floor rows take part."""
    return bool(problem.layout.epigraph_rows) and weights.get("cot", 0.0) > 0


def takes_multipliers(problem: BuiltProblem, weights: dict[str, float], guess: Guess) -> bool:
    """Whether :func:`solve` starts warm from ``guess``, with its multipliers (else cold,
    from its point).

    Not when the guess has none, nor where an epigraph ``cot`` weighs and its slacks carry
    none (the guess comes from a solve where ``cot`` did not weigh): a warm start's small
    first μ needs them.

    Parameters
    ----------
    problem : the built problem.
    weights : criterion weights by key (missing keys weigh 0).
    guess : the initial point, with or without ``lam_x``/``lam_g``.
    """
    if guess.lam_x is None or guess.lam_g is None:
        return False
    if not epigraph_weighs(problem, weights):
        return True
    slacks = problem.layout.epigraph_indices()
    rows = epigraph_constraints(problem)
    return bool(np.any(guess.lam_x[slacks]) or np.any(guess.lam_g[rows]))


def _cold(args: dict[str, Any]) -> dict[str, Any]:
    """Solver arguments without the initial multipliers."""
    return {k: v for k, v in args.items() if k not in ("lam_x0", "lam_g0")}


def _last(stats: dict[str, Any], key: str) -> float:
    """The last iterate's value of an IPOPT iteration statistic (nan when absent)."""
    history = stats.get("iterations", {}).get(key, [])
    return float(history[-1]) if history else float("nan")


def evaluate_points(
    problem: BuiltProblem, states: np.ndarray, controls: np.ndarray
) -> dict[str, np.ndarray]:
    """The node function's outputs at every point of a trajectory (SI arrays)."""
    sizes = node_layout(problem.model)
    mapped = (
        problem.node_at_points
        if states.shape[1] == problem.n_points
        else problem.node.map(states.shape[1])
    )
    out = mapped(**sizes.states(states), **sizes.controls(controls))
    return {k: np.asarray(v) for k, v in out.items()}


def epigraph_floor(problem: BuiltProblem, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """The largest of each muscle's epigraph floors, max(E, 0, m · 1 W/kg + Ẇ) [W], at
    every point of a trajectory [n_m × n] (what a slack equals at an optimum where cot
    weighs; :func:`solver.metabolics.bhargava2004_epigraph_floors`)."""
    floors = evaluate_points(problem, states, controls)["metabolic_floors"]
    nm = len(problem.model.muscles)
    return np.asarray(np.maximum(np.maximum(floors[:nm], floors[nm:]), 0.0), float)


def full_cycle(
    problem: BuiltProblem, w: np.ndarray, speed_m_s: float
) -> tuple[GaitCycle, np.ndarray, np.ndarray, np.ndarray]:
    """The full gait cycle of a solution (half cycle, then mirrored), with its activations,
    actuator torques and compliant tendons' normalised forces, each [N × n]."""
    model = problem.model
    duration, speed, x, u = problem.unpack(w, speed_m_s)
    out = evaluate_points(problem, x, u)
    sizes = node_layout(model)
    xs, us = sizes.states(x), sizes.controls(u)
    half = GaitCycle(
        time=problem.transcription.tau * duration,
        coordinates=xs["q"].T,
        coordinate_names=model.coordinate_names,
        speeds=xs["qdot"].T,
        grf_right=out["grf"][0:2].T,
        grf_left=out["grf"][2:4].T,
        joint_moments=out["moments"].T,
        excitations=us["e"].T,
        muscle_names=model.muscle_names,
        body_mass_kg=model.mass,
        speed_m_s=speed,
        half_cycle=True,
    )
    full = assemble_full_cycle(half)
    pm = mirror_indices(model.muscle_names)
    pa = mirror_indices(tuple(a.name for a in model.actuators))
    pt = mirror_indices(model.compliant_muscle_names)

    def mirrored(half_cycle: np.ndarray, swap: list[int]) -> np.ndarray:
        return np.concatenate([half_cycle[:-1], half_cycle[:, swap]])

    return (
        full,
        mirrored(xs["a"].T, pm),
        mirrored(us["tau_act"].T, pa),
        mirrored(xs["ft"].T, pt),
    )
