"""The epigraph ``cot`` (``bhargava2004_epigraph``): its slacks, floors and rows exist only
in its NLP, its derivatives are the whole NLP's, and a solve puts each slack on the
maximum of its floors."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
from test_pointwise import whole_nlp_ad_and_ours

from solver import criteria
from solver import guess as guesses
from solver.bounds import EPIGRAPH_BOUNDS_W, EPIGRAPH_SCALE_W
from solver.constraints import stack
from solver.diagnostics import violations
from solver.problem import (
    BuiltProblem,
    ProblemConfig,
    _kernel,
    get_problem,
    solve,
    takes_multipliers,
)
from solver.solution import GaitSolution
from solver.solving import (
    EPIGRAPH_MU_INIT,
    _inert_epigraph,
    epigraph_constraints,
    epigraph_floor,
    evaluate_points,
    without_epigraph_multipliers,
)
from tuner.definition import StudyDefinition

EPIGRAPH = "bhargava2004_epigraph"
PLAIN = "bhargava2004"
SPEED = 1.2


@pytest.fixture(scope="module")
def problem() -> BuiltProblem:
    return get_problem(ProblemConfig(intervals=10, metabolic_model=EPIGRAPH))


def test_only_the_epigraph_has_slacks_floors_and_rows(problem: BuiltProblem) -> None:
    plain = get_problem(ProblemConfig(intervals=10, metabolic_model=PLAIN))
    names_m = problem.model.muscle_names
    nm = len(names_m)
    assert problem.control_names[:-nm] == plain.control_names
    assert problem.control_names[-nm:] == tuple(f"epi:{m}" for m in names_m)
    assert problem.layout.epigraph_rows == list(range(plain.n_u, plain.n_u + nm))
    assert plain.layout.epigraph_rows == [] and plain.layout.epigraph_indices().size == 0
    names = problem.layout.variable_names()
    indices = problem.layout.epigraph_indices()
    assert [names[i] for i in indices[:nm]] == [f"epi:{m}@0" for m in names_m]
    assert sum(n.startswith("epi:") for n in names) == indices.size == nm * problem.n_points
    assert tuple(problem.u_bounds[0][-nm:]) == (EPIGRAPH_BOUNDS_W[0],) * nm
    assert tuple(problem.u_bounds[1][-nm:]) == (EPIGRAPH_BOUNDS_W[1],) * nm
    assert tuple(problem.u_scale[-nm:]) == (EPIGRAPH_SCALE_W,) * nm
    block = next(b for b in problem.blocks if b.name == "epigraph")
    assert len(block.rows) == 2 * nm and block.points == problem.n_points
    rows = slice(block.start, block.start + block.size)
    assert np.all(problem.lbg[rows] == 0.0) and np.all(problem.ubg[rows] == np.inf)
    # The other models' NLP has none of it: empty block, empty parts and node output.
    assert next(b for b in plain.blocks if b.name == "epigraph").size == 0
    kernel, _, _ = _kernel(None, PLAIN)
    assert kernel.sizes["epigraph"] == 0 and kernel.sizes["cot_epigraph"] == 0
    assert kernel.node.size1_out("metabolic_floors") == 0
    assert problem.lbg.size == plain.lbg.size + block.size


def test_assembled_derivatives_equal_whole_nlp_ad() -> None:
    problem = get_problem(ProblemConfig(intervals=4, metabolic_model=EPIGRAPH))
    refs, ours, _, _ = whole_nlp_ad_and_ours(problem, 3)
    labels = ("gradient", "Jacobian", "Hessian")
    for name, ref, got in zip(labels, refs, ours, strict=True):
        ref_a, got_a = ca.densify(ca.DM(ref)).full(), ca.densify(ca.DM(got)).full()
        assert np.abs(ref_a - got_a).max() <= 1e-12 * max(1.0, np.abs(ref_a).max()), name


def test_the_guess_starts_each_slack_above_its_floors(problem: BuiltProblem) -> None:
    guess = guesses.from_reference(problem, SPEED)
    rows = problem.layout.epigraph_rows
    floors = evaluate_points(problem, guess.states, guess.controls)["metabolic_floors"]
    nm = len(rows)
    # By hand: the largest of the two floors and 0.
    top = np.maximum(np.maximum(floors[:nm], floors[nm:]), 0.0)
    np.testing.assert_allclose(guess.controls[rows], top + guesses.EPIGRAPH_GUESS_MARGIN_W)
    np.testing.assert_array_equal(top, epigraph_floor(problem, guess.states, guess.controls))


@pytest.fixture(scope="module")
def cot(problem: BuiltProblem) -> GaitSolution:
    return solve(problem, {"cot": 1.0}, guesses.from_reference(problem, SPEED), SPEED)


def test_a_cot_solve_puts_each_slack_on_its_floors_maximum(
    problem: BuiltProblem, cot: GaitSolution
) -> None:
    assert cot.success, cot.diagnosis()
    _, _, x, u = problem.unpack(cot.variables, SPEED)
    rows = problem.layout.epigraph_rows
    out = evaluate_points(problem, x, u)
    assert np.abs(u[rows] - epigraph_floor(problem, x, u)).max() < 0.02  # W
    # The smoothed rates the solution reports differ from the maximum by the switches'
    # smoothing only: a fraction of a percent of the cot.
    actuators = criteria.smooth_abs(out["actuator_power"], criteria.SMOOTH_ABS["cot"])
    rate = (u[rows].sum(axis=0) + actuators.sum(axis=0) / criteria.ACTUATOR_EFFICIENCY) / (
        problem.model.mass
    )
    cot_slacks = float(rate @ problem.transcription.quadrature) / SPEED
    assert cot.criteria["cot"] == pytest.approx(cot_slacks, rel=5e-3)


def test_without_cot_the_slacks_rest_at_zero_and_a_warm_start_raises_them(
    problem: BuiltProblem, cot: GaitSolution
) -> None:
    other = solve(problem, {"muscle_activity": 1.0}, guesses.from_reference(problem, SPEED), SPEED)
    assert other.success, other.diagnosis()
    _, _, _, u = problem.unpack(other.variables, SPEED)
    rows = problem.layout.epigraph_rows
    assert np.all(u[rows] == 0.0)
    warm = guesses.from_solution(problem, other)
    assert warm.lam_x is not None and warm.lam_g is not None
    top = epigraph_floor(problem, warm.states, warm.controls)
    np.testing.assert_allclose(warm.controls[rows], top + guesses.EPIGRAPH_GUESS_MARGIN_W)
    # Its slacks carry no multipliers, so a solve where cot weighs starts cold from it.
    assert not np.any(warm.lam_x[problem.layout.epigraph_indices()])
    assert not np.any(warm.lam_g[epigraph_constraints(problem)])
    assert not takes_multipliers(problem, {"cot": 1.0}, warm)
    # Where cot does not weigh, the slacks are inert: its other multipliers serve.
    assert takes_multipliers(problem, {"muscle_activity": 2.0}, warm)
    again = solve(problem, {"cot": 1.0}, warm, SPEED)
    assert again.success, again.diagnosis()
    assert [a.strategy for a in again.attempts] == ["adaptive", "polish"]
    # An optimum, not a stall with the slacks above their floors (the optimum it reaches
    # from this gait need not be the reference walk's).
    _, _, x, u = problem.unpack(again.variables, SPEED)
    assert np.abs(u[rows] - epigraph_floor(problem, x, u)).max() < 0.02  # W
    assert again.objective < cot.objective * 1.05


def test_a_solve_stops_at_its_optimum_complementarity_and_all() -> None:
    """At IPOPT's tol 1e-4 and its default complementarity tolerance, this solve stopped
    with every slack μ/λ above its floors, well above its optimum;
    :data:`solver.solving.EPIGRAPH_COMPLEMENTARITY` holds it within 1e-5 of the optimum a
    1e-9 re-solve from it locates."""
    mesh, speed = 12, 1.26
    loose = get_problem(
        ProblemConfig(intervals=mesh, metabolic_model=EPIGRAPH, polish_tolerance=None)
    )
    tight = get_problem(
        ProblemConfig(
            intervals=mesh,
            metabolic_model=EPIGRAPH,
            tolerance=1e-9,
            polish_tolerance=None,
            ipopt_options=(("compl_inf_tol", 1e-12),),
        )
    )
    stopped = solve(loose, {"cot": 1.0}, guesses.from_reference(loose, speed), speed)
    optimum = solve(tight, {"cot": 1.0}, guesses.from_solution(tight, stopped), speed)
    assert stopped.success and optimum.success
    assert [a.strategy for a in stopped.attempts] == ["adaptive"]
    assert abs(stopped.objective / optimum.objective - 1) < 1e-5


def test_a_warm_start_under_new_weights_reaches_the_monotone_rules_optimum(
    problem: BuiltProblem, cot: GaitSolution
) -> None:
    """A warm start with multipliers runs adaptive μ under a ceiling of its configured
    first μ (the user's, where set; a user's ceiling and ``mu_strategy`` come over the
    rule), the other attempts monotone μ without one, and from
    the same start the monotone rule it replaced reaches the same optimum (each slack on
    its floors)."""
    warm = problem.solver_options("warm", epigraph=True)
    assert warm["ipopt.mu_strategy"] == "adaptive"
    assert warm["ipopt.mu_max"] == warm["ipopt.mu_init"] == EPIGRAPH_MU_INIT["warm"]
    assert "ipopt.mu_max" not in problem.solver_options("warm")
    for strategy in ("adaptive", "monotone", "polish"):
        other = problem.solver_options(strategy, epigraph=True)
        assert other["ipopt.mu_strategy"] == "monotone" and "ipopt.mu_max" not in other
    for options, ceiling in (((("mu_init", 3e-7),), 3e-7), ((("mu_max", 1e-6),), 1e-6)):
        user = get_problem(dataclasses.replace(problem.config, ipopt_options=options))
        assert user.solver_options("warm", epigraph=True)["ipopt.mu_max"] == ceiling
    monotone = get_problem(
        dataclasses.replace(problem.config, ipopt_options=(("mu_strategy", "monotone"),))
    )
    assert monotone.solver_options("warm", epigraph=True)["ipopt.mu_strategy"] == "monotone"
    assert cot.success, cot.diagnosis()
    led = {"cot": 1.0, "muscle_activity": 10.0, "head_stability": 20.0}
    start = guesses.from_solution(problem, cot)
    assert takes_multipliers(problem, led, start)
    adaptive, fixed = (solve(p, led, start, SPEED) for p in (problem, monotone))
    for s in (adaptive, fixed):
        assert s.success, s.diagnosis()
        assert [a.strategy for a in s.attempts] == ["warm", "polish"]
    assert adaptive.objective == pytest.approx(fixed.objective, rel=1e-6)
    rows = problem.layout.epigraph_rows
    _, _, x, u = problem.unpack(adaptive.variables, SPEED)
    assert np.abs(u[rows] - epigraph_floor(problem, x, u)).max() < 0.02  # W


def test_a_solve_without_cot_warm_from_one_with_it_drops_the_slacks_multipliers(
    problem: BuiltProblem, cot: GaitSolution
) -> None:
    """Its epigraph rows are freed and its slacks fixed: IPOPT gets no multipliers for
    them (a free row with one is dual infeasible from the start)."""
    from solver.solving import _inert_epigraph

    warm = guesses.from_solution(problem, cot)
    args = {
        "x0": problem.pack(warm),
        "lbx": problem.lbx,
        "ubx": problem.ubx,
        "lbg": problem.lbg,
        "ubg": problem.ubg,
        "lam_x0": warm.lam_x,
        "lam_g0": warm.lam_g,
    }
    inert = _inert_epigraph(problem, args)
    block = next(b for b in problem.blocks if b.name == "epigraph")
    rows = slice(block.start, block.start + block.size)
    slacks = problem.layout.epigraph_indices()
    assert np.any(args["lam_g0"][rows] != 0.0)
    assert np.all(inert["lam_g0"][rows] == 0.0) and np.all(inert["lam_x0"][slacks] == 0.0)
    assert np.all(inert["lbg"][rows] == -np.inf) and np.all(inert["ubx"][slacks] == 0.0)
    solved = solve(problem, {"muscle_activity": 1.0}, warm, SPEED)
    assert solved.success, solved.diagnosis()


def epigraph_study(name: str, **changes: object) -> StudyDefinition:
    """A coarse two-criterion study with the epigraph cot and no normalisation."""
    from tuner.definition import parse_definition

    return parse_definition(
        {
            "name": name,
            "criteria": ["cot", "muscle_activity"],
            "mesh": 15,
            "metabolic_model": EPIGRAPH,
            "normalisation": "none",
            **changes,
        }
    )


def test_a_trial_warm_from_a_gait_without_cot_gets_the_cold_budget() -> None:
    """Its slacks carry no multipliers, so the solve starts cold from the source's gait:
    under the warm budget (here one iteration) it would fail and be solved again from the
    reference walk, the source's gait lost."""
    from tuner.objective import WarmStart, build_context, run_trial

    definition = epigraph_study("epigraph-warm", budget={"warm_iterations": 1})
    context = build_context(definition, {"cot": 1.0, "muscle_activity": 1.0})
    source = run_trial(context, {"muscle_activity": 1.0})
    assert source.solution is not None and source.solution.success
    start = WarmStart(source.solution, 0)
    outcome = run_trial(context, {"cot": 1.0, "muscle_activity": 1.0}, start)
    assert outcome.warm_attempted and not outcome.warm_multipliers
    assert outcome.warm_used and not outcome.fallback_used, outcome.reasons
    assert outcome.solution is not None and outcome.solution.attempts[0].strategy == "adaptive"
    assert outcome.iterations > 1


def test_a_failed_start_from_a_gait_without_cot_is_not_retried() -> None:
    """The solve from the reference walk that follows is its retry: with every IPOPT run
    cut to 5 iterations the trial runs 5 from the gait, 5 + 5 from the reference walk
    (first attempt and retry), then the smoothed fallback's 5 + 5: 25, not 30."""
    from tuner.objective import WarmStart, build_context, run_trial

    full = build_context(epigraph_study("epigraph-gait"), {"cot": 1.0, "muscle_activity": 1.0})
    source = run_trial(full, {"muscle_activity": 1.0})
    assert source.solution is not None and source.solution.success
    cut = epigraph_study("epigraph-gait-cut", budget={"iterations": 5, "warm_iterations": 1})
    context = build_context(cut, {"cot": 1.0, "muscle_activity": 1.0})
    start = WarmStart(source.solution, 0)
    outcome = run_trial(context, {"cot": 1.0, "muscle_activity": 1.0}, start)
    assert outcome.warm_attempted and not outcome.warm_multipliers and not outcome.warm_used
    assert outcome.fallback_used
    assert outcome.iterations == 25
    # The 25 are not 10 from a retried gait start and 5 from an unretried fallback.
    assert outcome.solution is not None
    assert [a.strategy for a in outcome.solution.attempts] == ["adaptive", "monotone"]


def test_a_trial_whose_epigraph_fails_solves_the_smoothed_counterpart(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A failure of the epigraph (here a real IPOPT run cut to one iteration) does not lose
    the trial: it solves the smoothed model's NLP cold and records that it did."""
    import dataclasses

    from tuner import objective
    from tuner.definition import parse_definition

    definition = epigraph_study("epigraph-fallback")
    context = objective.build_context(definition, {"cot": 1.0, "muscle_activity": 1.0})
    assert context.fallback is not None
    assert context.fallback.config.metabolic_model == PLAIN
    assert context.fallback.nlp != context.nlp
    real = objective._solve

    def epigraph_fails(on: objective.StudyContext, *args: object, **kwargs: object) -> object:
        if on.config.metabolic_model == EPIGRAPH:
            budget = on.definition.budget.model_copy(update={"iterations": 1})
            on = dataclasses.replace(
                on, definition=on.definition.model_copy(update={"budget": budget})
            )
        return real(on, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(objective, "_solve", epigraph_fails)
    outcome = objective.run_trial(context, {"cot": 1.0, "muscle_activity": 0.5})
    assert outcome.fallback_used and outcome.nlp == context.fallback.nlp
    assert outcome.failure is objective.FailureClass.WALKS, outcome.reasons
    assert outcome.solution is not None
    assert outcome.solution.config["metabolic_model"] == PLAIN
    # Where cot is not an epigraph there is nothing to fall back to.
    plain = parse_definition({**definition.model_dump(mode="json"), "metabolic_model": PLAIN})
    assert objective.build_context(plain, {}).fallback is None


@pytest.fixture(scope="module")
def radau() -> BuiltProblem:
    return get_problem(ProblemConfig(intervals=5, scheme="radau2", metabolic_model=EPIGRAPH))


def test_radau_ties_the_first_points_slacks_to_the_last_ones(radau: BuiltProblem) -> None:
    # Radau IIA's first point weighs nothing in the quadrature: its slacks are tied to the
    # last point's (mirrored) instead of floored.
    assert radau.transcription.quadrature[0] == 0.0
    nm = len(radau.model.muscle_names)
    tie = next(b for b in radau.blocks if b.name == "periodic_slacks")
    floors = next(b for b in radau.blocks if b.name == "epigraph")
    assert tie.rows == tuple(f"epi:{m}" for m in radau.model.muscle_names) and tie.points == 1
    assert floors.points == radau.n_points - 1 and floors.start == tie.start + nm
    # Its floors start at point 1: a violation is reported at the point it is at.
    assert floors.point(0) == 1 and floors.point(floors.points - 1) == radau.n_points - 1
    assert tie.point(0) == 0
    rows = epigraph_constraints(radau)
    assert (rows.start, rows.stop) == (tie.start, floors.start + floors.size)
    assert np.all(radau.lbg[tie.start : tie.start + nm] == 0.0)
    assert np.all(radau.ubg[tie.start : tie.start + nm] == 0.0)
    # Schemes whose first point weighs keep its floors and have no tie.
    assert not any(
        b.name == "periodic_slacks"
        for b in get_problem(ProblemConfig(intervals=5, metabolic_model=EPIGRAPH)).blocks
    )


def test_a_violated_radau_defect_is_reported_at_its_stage(radau: BuiltProblem) -> None:
    # Every constraint holds at g = 0; one defect of interval 1's second stage is then
    # violated by 1: its point is that stage's (2 * 1 + 2), not its column's (5 + 1).
    defect = next(b for b in radau.blocks if b.name == "defect")
    column, row = radau.transcription.intervals + 1, 2
    g = np.zeros(radau.lbg.size)
    g[defect.start + column * len(defect.rows) + row] = 1.0
    (worst,) = violations(radau, g, radau.lbg, radau.ubg)
    assert worst.constraint == f"defect:{defect.rows[row]}"
    assert (worst.point, worst.amount) == (4, 1.0)


def test_radau_assembled_derivatives_equal_whole_nlp_ad(radau: BuiltProblem) -> None:
    refs, ours, _, _ = whole_nlp_ad_and_ours(radau, 3)
    for name, ref, got in zip(("gradient", "Jacobian", "Hessian"), refs, ours, strict=True):
        ref_a, got_a = ca.densify(ca.DM(ref)).full(), ca.densify(ca.DM(got)).full()
        assert np.abs(ref_a - got_a).max() <= 1e-12 * max(1.0, np.abs(ref_a).max()), name


def test_radau_puts_every_slack_on_its_floors_maximum_the_first_points_too(
    radau: BuiltProblem,
) -> None:
    sol = solve(radau, {"cot": 1.0}, guesses.from_reference(radau, SPEED), SPEED)
    assert sol.success, sol.diagnosis()
    _, _, x, u = radau.unpack(sol.variables, SPEED)
    gap = np.abs(u[radau.layout.epigraph_rows] - epigraph_floor(radau, x, u))
    assert gap.max() < 0.02 and gap[:, 0].max() < 0.02  # W
    # Without cot the slacks rest at 0.
    other = solve(radau, {"muscle_activity": 1.0}, guesses.from_reference(radau, SPEED), SPEED)
    assert other.success, other.diagnosis()
    assert np.all(radau.unpack(other.variables, SPEED)[3][radau.layout.epigraph_rows] == 0.0)


def test_radau_frees_and_clears_the_tie_with_the_floors(radau: BuiltProblem) -> None:
    rows = epigraph_constraints(radau)
    tie = next(b for b in radau.blocks if b.name == "periodic_slacks")
    ties = slice(tie.start, tie.start + tie.size)
    args = {
        "x0": np.clip(radau.pack(guesses.from_reference(radau, SPEED)), radau.lbx, radau.ubx),
        "lbx": radau.lbx,
        "ubx": radau.ubx,
        "lbg": radau.lbg,
        "ubg": radau.ubg,
    }
    # Where cot does not weigh, the tie is freed with the floors (both are cot's rows).
    inert = _inert_epigraph(radau, args)
    assert np.all(inert["lbg"][rows] == -np.inf) and np.all(inert["ubg"][rows] == np.inf)
    others = np.ones(radau.lbg.size, bool)
    others[rows] = False
    np.testing.assert_array_equal(inert["lbg"][others], radau.lbg[others])
    # A start whose tie alone carries multipliers is warm where cot weighs, and copying
    # the multipliers without the epigraph's clears the tie's too.
    lam_x, lam_g = np.zeros(radau.lbx.size), np.zeros(radau.lbg.size)
    lam_g[ties] = 0.5
    start = dataclasses.replace(guesses.from_reference(radau, SPEED), lam_x=lam_x, lam_g=lam_g)
    assert takes_multipliers(radau, {"cot": 1.0}, start)
    _, cleared = without_epigraph_multipliers(radau, lam_x, lam_g)
    assert not np.any(cleared[ties])


def test_stack_places_columns_and_refuses_column_points_that_do_not_fit() -> None:
    x = ca.SX.sym("x", 2, 3)
    spec = [("b", ("r0", "r1"), x, 0.0, 0.0)]
    block = stack(spec, {"b": [0, 2, 4]}).blocks[0]
    assert [block.point(j) for j in range(3)] == [0, 2, 4]
    assert stack(spec).blocks[0].point(2) == 2
    for bad in ({"b": [0, 1]}, {"c": [0, 1, 2]}):
        with pytest.raises(ValueError, match="one per column"):
            stack(spec, bad)
