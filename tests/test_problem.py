"""The inner problem on a coarse mesh: a real solve, its invariants, warm starts, bad input."""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.metadata
import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from solver import guess as guesses
from solver import problem as problem_module
from solver.criteria import CRITERIA
from solver.export import export_grf, export_states
from solver.model import BUILTIN_MODELS, DEFAULT_MODEL_PATH, model_content_hash
from solver.problem import (
    IPOPT_FIELDS,
    MUMPS_MEM_PERCENT,
    NLP_FIELDS,
    SOLVER_VARIANTS_KEPT,
    STRATEGIES,
    BuiltProblem,
    ProblemConfig,
    get_problem,
    mirror_matrices,
    solve,
)
from solver.solution import GaitSolution, load, load_solution, save, save_solution
from tuner.cli import main
from tuner.inner import initial_guess, parse_speed, parse_weights
from tuner.normative import load_normative
from tuner.tracking import kinematic_curves

MESH = 10
SPEED = 1.2


@pytest.fixture(scope="module")
def problem() -> BuiltProblem:
    return get_problem(ProblemConfig(intervals=MESH))


@pytest.fixture(scope="module")
def cold(problem: BuiltProblem) -> GaitSolution:
    guess = guesses.from_kinematics(problem, kinematic_curves(load_normative()), SPEED)
    return solve(problem, {"muscle_activity": 1.0}, guess, SPEED)


def test_solve_converges_to_a_walk(cold: GaitSolution) -> None:
    assert cold.success, cold.diagnosis()
    assert cold.speed_m_s == SPEED
    assert cold.stride_length_m == pytest.approx(SPEED * cold.stride_duration_s, rel=1e-6)
    weight = cold.cycle.body_mass_kg * 9.80665
    for grf in (cold.cycle.grf_right, cold.cycle.grf_left):
        stance = grf[:, 1] > 0.05 * weight
        # Both feet show stance and swing.
        assert 0.3 < stance.mean() < 0.9
    # Over a whole cycle the vertical impulse carries the body weight (no pelvis residual).
    total = cold.cycle.grf_right[:, 1] + cold.cycle.grf_left[:, 1]
    mean_vertical = np.trapezoid(total, cold.cycle.time) / cold.cycle.duration_s
    assert mean_vertical == pytest.approx(weight, rel=0.03)
    assert cold.is_walk() and cold.walk()["support"] == pytest.approx(mean_vertical / weight)


def test_a_standing_cycle_is_not_a_walk(cold: GaitSolution) -> None:
    cycle = cold.cycle
    both = (cycle.grf_right + cycle.grf_left) / 2
    standing = dataclasses.replace(
        cold, cycle=dataclasses.replace(cycle, grf_right=both, grf_left=both)
    )
    assert standing.walk()["stance_right"] > 0.9 and not standing.is_walk()


def test_terms_sum_to_the_objective(cold: GaitSolution) -> None:
    total = sum(cold.weighted.values()) + cold.regularisation
    assert total == pytest.approx(cold.objective, rel=1e-8)
    assert set(cold.criteria) == set(CRITERIA)


def test_periodicity_and_symmetry(problem: BuiltProblem, cold: GaitSolution) -> None:
    duration, speed, x, u = problem.unpack(cold.variables, SPEED)
    px, pu = mirror_matrices(problem.model, bool(problem.layout.epigraph_rows))
    shift = np.zeros(problem.n_x)
    shift[problem.model.coordinate_index("pelvis_tx")] = speed * duration
    np.testing.assert_allclose(x[:, -1], px @ x[:, 0] + shift, atol=1e-6)
    nc = len(problem.model.muscles) + len(problem.model.actuators)
    np.testing.assert_allclose(u[:nc, -1], (pu @ u[:, 0])[:nc], atol=1e-6)
    # The full cycle's second half is the first with the legs swapped.
    half = (len(cold.cycle.time) - 1) // 2
    q = cold.cycle.coordinates
    right = problem.model.coordinate_index("hip_flexion_r")
    left = problem.model.coordinate_index("hip_flexion_l")
    np.testing.assert_allclose(q[half:, right], q[: half + 1, left], atol=1e-9)


def test_warm_start_cuts_iterations(problem: BuiltProblem, cold: GaitSolution) -> None:
    # A small step from the cold solution's weights: since pelvis tilt's range widened, a
    # larger head_stability weight swings that solution's lumbar between its bounds and the
    # warm start no longer converges at this coarse mesh (a tuner's trial then falls back
    # to a cold solve).
    new = {"muscle_activity": 1.0, "head_stability": 0.005}
    from_scratch = solve(
        problem,
        new,
        guesses.from_kinematics(problem, kinematic_curves(load_normative()), SPEED),
        SPEED,
    )
    warm = solve(problem, new, guesses.from_solution(problem, cold), SPEED)
    assert warm.success and from_scratch.success
    assert warm.iterations < from_scratch.iterations
    print(f"iterations cold {from_scratch.iterations}, warm {warm.iterations}")


def test_weights_are_parameters_not_rebuilds(problem: BuiltProblem) -> None:
    assert get_problem(ProblemConfig(intervals=MESH)) is problem


def test_ipopt_settings_share_one_build(monkeypatch: pytest.MonkeyPatch) -> None:
    """Per-trial budgets: the same NLP with another iteration or wall-time cap is not
    rebuilt, and each cap reaches IPOPT (so the solver variants are not mixed up)."""
    base = get_problem(ProblemConfig(intervals=MESH))
    builds: list[ProblemConfig] = []
    real = problem_module.build_problem

    def counted(config: ProblemConfig) -> BuiltProblem:
        builds.append(config)
        return real(config)

    monkeypatch.setattr(problem_module, "build_problem", counted)
    capped_config = ProblemConfig(intervals=MESH, max_iterations=1, retry=False)
    timed_config = ProblemConfig(intervals=MESH, max_wall_time_s=1e-6, retry=False)
    capped, timed = get_problem(capped_config), get_problem(timed_config)
    assert capped.config == capped_config and timed.config == timed_config
    for variant in (capped, timed):
        assert variant.nlp is base.nlp and variant.derivatives is base.derivatives
        assert variant._solvers is base._solvers
    guess = guesses.from_kinematics(base, kinematic_curves(load_normative()), SPEED)
    weights = {"muscle_activity": 1.0}
    default = solve(base, weights, guess, SPEED)
    one = solve(capped, weights, guess, SPEED)
    out_of_time = solve(timed, weights, guess, SPEED)
    again = solve(base, weights, guess, SPEED)
    assert (one.status, one.success, one.iterations) == ("Maximum_Iterations_Exceeded", False, 1)
    assert (out_of_time.status, out_of_time.success) == ("Maximum_WallTime_Exceeded", False)
    assert default.success and again.success and again.iterations == default.iterations
    assert builds == []


def test_mumps_smaller_workspace_solves_the_same(problem: BuiltProblem, cold: GaitSolution) -> None:
    """MUMPS's workspace at :data:`MUMPS_MEM_PERCENT` over its estimate, not IPOPT's
    1000 %, in every strategy's options unless the user sets it; IPOPT's own default
    solves the coarse NLP in the same iterations to the same point (the workspace's size
    changes no pivot)."""
    assert MUMPS_MEM_PERCENT < 1000
    for strategy in STRATEGIES:
        for epigraph in (False, True):
            options = problem.solver_options(strategy, epigraph)
            assert options["ipopt.mumps_mem_percent"] == MUMPS_MEM_PERCENT
    ipopt_default = get_problem(
        dataclasses.replace(problem.config, ipopt_options=(("mumps_mem_percent", 1000),))
    )
    assert ipopt_default.solver_options("adaptive")["ipopt.mumps_mem_percent"] == 1000
    guess = guesses.from_kinematics(problem, kinematic_curves(load_normative()), SPEED)
    same = solve(ipopt_default, {"muscle_activity": 1.0}, guess, SPEED)
    assert same.success and cold.success
    assert same.iterations == cold.iterations
    np.testing.assert_allclose(same.variables, cold.variables, rtol=1e-12, atol=1e-12)


def test_shift_first_shifts_every_iteration_and_keeps_the_optimum(problem: BuiltProblem) -> None:
    """Under ``shift_first`` (the default) a cold attempt's IPOPT shifts the Hessian in
    every iteration after its first three, where it tests whether the KKT matrix is
    singular; its own inertia correction, which warm starts and polishes keep, leaves
    iterations unshifted. Both reach the same optimum of
    ``cot`` alone on the coarse mesh (the same NLP: the inert variable enters nothing),
    the solution has the NLP's own variables and multipliers, and a shifted solve repeats
    itself to the bit."""
    assert problem.config.shift_first
    assert [s for s in STRATEGIES if problem.shifted(s)] == ["adaptive", "monotone"]
    assert problem.solver("adaptive").inert and not problem.solver("polish").inert
    guess = guesses.from_kinematics(problem, kinematic_curves(load_normative()), SPEED)
    unshifted = get_problem(dataclasses.replace(problem.config, shift_first=False))
    assert not any(unshifted.shifted(s) for s in STRATEGIES)
    solutions, shifts = [], []
    for built in (problem, unshifted, problem):
        solutions.append(solve(built, {"cot": 1.0}, guess, SPEED))
        shifts.append(built.solver("adaptive").stats()["iterations"]["regularization_size"])
    shifted, own, again = solutions
    assert all(s.success for s in solutions), [s.status for s in solutions]
    assert min(shifts[0][4:]) > 0
    assert shifts[1][4:].count(0.0) > 0
    assert shifted.objective == pytest.approx(own.objective, rel=1e-6)
    np.testing.assert_allclose(shifted.variables, own.variables, atol=1e-4)
    assert shifted.variables.size == shifted.lam_x.size == problem.lbx.size
    assert shifted.lam_g.size == problem.lbg.size
    assert again.iterations == shifted.iterations
    np.testing.assert_array_equal(again.variables, shifted.variables)


def test_solver_variants_are_bounded() -> None:
    def cold(cap: int) -> object:
        return get_problem(ProblemConfig(intervals=MESH, max_iterations=cap)).solver("adaptive")

    made = [cold(100 + i) for i in range(SOLVER_VARIANTS_KEPT + 2)]
    assert len(get_problem(ProblemConfig(intervals=MESH))._solvers) == SOLVER_VARIANTS_KEPT
    # The most recent is kept (the same Function); the oldest was dropped (made anew).
    assert cold(100 + SOLVER_VARIANTS_KEPT + 1) is made[-1]
    assert cold(100) is not made[0]


def test_every_setting_is_the_nlps_or_ipopts() -> None:
    names = {f.name for f in dataclasses.fields(ProblemConfig)}
    assert names == set(NLP_FIELDS) | set(IPOPT_FIELDS) | {"retry"}
    assert not set(NLP_FIELDS) & set(IPOPT_FIELDS)


def test_save_load_lossless(tmp_path: Path, problem: BuiltProblem, cold: GaitSolution) -> None:
    path = save_solution(cold, tmp_path / "s.npz")
    back = load_solution(path)
    assert back.summary() == cold.summary()
    np.testing.assert_array_equal(back.variables, cold.variables)
    np.testing.assert_array_equal(back.cycle.coordinates, cold.cycle.coordinates)
    np.testing.assert_array_equal(back.activations, cold.activations)
    # A reloaded solution still warm-starts its own problem (multipliers included).
    assert guesses.from_solution(problem, back).lam_x is not None
    # It says which model (by content) and which code solved it.
    digest = hashlib.sha256(DEFAULT_MODEL_PATH.read_bytes()).hexdigest()
    assert back.model_hash == cold.model_hash == problem.model_hash == digest
    assert back.code_version == importlib.metadata.version("gaittune")


def test_files_are_written_once_and_atomically(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, cold: GaitSolution
) -> None:
    writes: list[object] = []
    real = np.savez

    def counted(file: Any, **arrays: Any) -> None:
        writes.append(file)
        real(file, **arrays)

    monkeypatch.setattr(np, "savez", counted)
    # np.savez would append .npz to a name without it; so does save_solution, itself.
    path = save_solution(cold, tmp_path / "s")
    assert path == tmp_path / "s.npz" and len(writes) == 1
    assert load_solution(path).summary() == cold.summary()
    cycle_path = save(cold.cycle, tmp_path / "cycle")
    assert cycle_path == tmp_path / "cycle.npz" and len(writes) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cycle.npz", "s.npz"]
    # A write that fails halfway leaves the old file whole and no temporary file behind.
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}

    def broken(file: Any, **arrays: Any) -> None:
        file.write(b"PK half an archive")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken)
    with pytest.raises(OSError, match="disk full"):
        save_solution(cold, path)
    with pytest.raises(OSError, match="disk full"):
        save(cold.cycle, cycle_path)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    np.testing.assert_array_equal(load(cycle_path).time, cold.cycle.time)


def test_format_2_solutions_still_load(
    tmp_path: Path, problem: BuiltProblem, cold: GaitSolution
) -> None:
    path = save_solution(cold, tmp_path / "s.npz")
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["solution_json"]))
    del meta["model_hash"], meta["code_version"]
    arrays.update(solution_format_version=np.int64(2), solution_json=np.array(json.dumps(meta)))
    old = tmp_path / "old.npz"
    np.savez(old, **arrays)
    back = load_solution(old)
    assert back.model_hash is None and back.code_version is None
    # Without a hash there is nothing to check: it still warm-starts its own problem.
    assert guesses.from_solution(problem, back).lam_x is not None


def test_a_solution_of_another_model_is_refused(
    tmp_path: Path, problem: BuiltProblem, cold: GaitSolution
) -> None:
    copy = tmp_path / "copy.json"
    shutil.copyfile(DEFAULT_MODEL_PATH, copy)
    text = copy.read_text()
    assert text.count('"max_isometric_force": 2700.0') == 2  # the hamstrings of both legs
    edited = tmp_path / "edited.json"
    edited.write_text(
        text.replace('"max_isometric_force": 2700.0', '"max_isometric_force": 2701.0', 1)
    )
    # The same content under another path: the same model, a solution of it is taken
    # (resampled, as the model path is part of the NLP's configuration).
    elsewhere = get_problem(ProblemConfig(intervals=MESH, model_path=str(copy)))
    assert elsewhere.model_hash == problem.model_hash == cold.model_hash
    assert guesses.from_solution(elsewhere, cold).states.shape[1] == elsewhere.n_points
    # A solution of the edited copy (one muscle 1 N stronger) is refused for the original.
    other_hash = model_content_hash(edited)
    assert other_hash != problem.model_hash
    foreign = dataclasses.replace(cold, model_hash=other_hash)
    message = f"another model \\(model {other_hash[:12]}\\).*model {problem.model_hash[:12]}"
    with pytest.raises(ValueError, match=message):
        guesses.from_solution(problem, foreign)
    with pytest.raises(ValueError, match=message):
        guesses.resample_solution(problem, foreign)
    # Choosing a warm start passes it over.
    assert guesses.closest_solution([foreign, cold], {"cot": 1.0}, problem=problem) is cold
    with pytest.raises(ValueError, match="of this problem's model"):
        guesses.closest_solution([foreign], {"cot": 1.0}, problem=problem)


@pytest.mark.opensim
def test_exports_load_in_opensim(tmp_path: Path, problem: BuiltProblem, cold: GaitSolution) -> None:
    states = export_states(problem.model, cold, tmp_path / "states.sto")
    grf = export_grf(problem.model, cold, tmp_path / "grf.mot")
    osim_model = Path(__file__).resolve().parents[1] / "solver" / "models" / "2D_gait.osim"
    script = (
        "import opensim as osim; osim.Logger.setLevelString('error');"
        f"m = osim.Model(r'{osim_model}'); m.initSystem();"
        f"t = osim.TimeSeriesTable(r'{states}');"
        "traj = osim.StatesTrajectory.createFromStatesTable(m, t, True, False, False);"
        f"g = osim.TimeSeriesTable(r'{grf}');"
        "print(traj.getSize(), g.getNumRows(), g.getNumColumns())"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    size, rows, cols = (int(v) for v in out.stdout.split())
    assert size == rows == len(cold.cycle.time) and cols == 18


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("speed=1", "unknown criteria"),
        ("cot=-1", "must be finite and ≥ 0"),
        ("cot=nan", "must be finite"),
        ("cot", "expected criterion=value"),
        ("cot=0", "at least one"),
        ("cot=abc", "non-numeric"),
    ],
)
def test_bad_weights_rejected(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_weights(text)


@pytest.mark.parametrize("text", ["0.1", "9", "fast", "-1"])
def test_impossible_speeds_rejected(text: str) -> None:
    with pytest.raises(ValueError, match="speed"):
        parse_speed(text)


def test_bad_configuration_rejected() -> None:
    with pytest.raises(ValueError, match="scheme"):
        ProblemConfig(scheme="rk4")
    with pytest.raises(ValueError, match="speed mode"):
        ProblemConfig(speed_mode="fast")
    with pytest.raises(ValueError, match="intervals"):
        ProblemConfig(intervals=0)
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="max_wall_time_s"):
            ProblemConfig(max_wall_time_s=bad)


def test_tracking_weight_needs_targets(problem: BuiltProblem) -> None:
    guess = guesses.from_kinematics(problem, kinematic_curves(load_normative()), SPEED)
    with pytest.raises(ValueError, match="tracking targets"):
        solve(problem, {"tracking": 1.0}, guess, SPEED)


@pytest.mark.parametrize(
    "config",
    [
        ProblemConfig(intervals=8, scheme="hermite_simpson"),
        ProblemConfig(intervals=MESH, speed_mode="free"),
    ],
    ids=["hermite_simpson", "free_speed"],
)
def test_other_configurations_converge(config: ProblemConfig) -> None:
    problem = get_problem(config)
    guess = guesses.from_kinematics(problem, kinematic_curves(load_normative()), SPEED)
    sol = solve(problem, {"muscle_activity": 1.0}, guess, SPEED)
    assert sol.success, sol.diagnosis()
    assert sum(sol.weighted.values()) + sol.regularisation == pytest.approx(sol.objective, rel=1e-8)
    if config.speed_mode == "free":
        assert 0.4 <= sol.speed_m_s <= 2.5
    else:
        assert sol.speed_m_s == SPEED


def test_reference_guess_converges(problem: BuiltProblem) -> None:
    guess = guesses.from_reference(problem, SPEED)
    # The reference walks 0.6235 m per half cycle (its pelvis_tx), at the imposed speed.
    assert guess.duration_s == pytest.approx(0.62347006 / SPEED, rel=1e-6)
    sol = solve(problem, {"muscle_activity": 1.0}, guess, SPEED)
    assert sol.success, sol.diagnosis()


def test_reference_guess_rejects_another_model(tmp_path: Path, problem: BuiltProblem) -> None:
    bad = tmp_path / "ref.csv"
    bad.write_text("time,hip\n0,0\n1,1\n")
    with pytest.raises(ValueError, match=r"the reference walk has no .*start from the normative"):
        guesses.from_reference(problem, SPEED, bad)


def test_failed_solve_is_a_result_that_says_why(problem: BuiltProblem) -> None:
    """An iteration cap too small to converge: no exception, a diagnosis a user can act on."""
    capped = get_problem(ProblemConfig(intervals=MESH, max_iterations=3))
    guess = guesses.from_kinematics(capped, kinematic_curves(load_normative()), SPEED)
    sol = solve(capped, {"muscle_activity": 1.0}, guess, SPEED)
    assert not sol.success
    assert sol.status == "Maximum_Iterations_Exceeded" and sol.iterations == 6
    # Retried once with the other μ strategy, each attempt capped; both are reported.
    assert [(a.strategy, a.iterations) for a in sol.attempts] == [
        ("adaptive", 3),
        ("monotone", 3),
    ]
    assert "Attempts: adaptive: Maximum_Iterations_Exceeded, 3 iterations" in sol.diagnosis()
    assert sol.violations, "an unconverged point far from the guess violates constraints"
    text = sol.diagnosis()
    assert "Largest constraint violations" in text
    assert any(
        v.constraint.startswith(("defect:", "dynamics:", "periodic")) for v in sol.violations
    )
    assert sol.primal_infeasibility > 1e-6


def test_an_unknown_ipopt_option_is_named() -> None:
    bad = get_problem(ProblemConfig(intervals=MESH, ipopt_options=(("mu_stratgy", "monotone"),)))
    with pytest.raises(ValueError, match="ipopt_options: IPOPT has no option 'mu_stratgy'"):
        bad.solver("adaptive")
    # A value outside IPOPT's range (0…7 for this one) is refused in one line too.
    out_of_range = get_problem(
        ProblemConfig(intervals=MESH, ipopt_options=(("mumps_permuting_scaling", 99),))
    )
    with pytest.raises(ValueError, match="IPOPT refused a value among mumps_permuting_scaling=99"):
        out_of_range.solver("adaptive")


def test_no_retry_when_asked(problem: BuiltProblem) -> None:
    capped = get_problem(ProblemConfig(intervals=MESH, max_iterations=3, retry=False))
    guess = guesses.from_kinematics(capped, kinematic_curves(load_normative()), SPEED)
    sol = solve(capped, {"muscle_activity": 1.0}, guess, SPEED)
    assert [a.strategy for a in sol.attempts] == ["adaptive"] and sol.iterations == 3


def test_warm_start_carries_over_ipopt_settings_not_meshes(cold: GaitSolution) -> None:
    # Only IPOPT's settings differ: the same NLP, so the multipliers carry over.
    looser = get_problem(ProblemConfig(intervals=MESH, tolerance=1e-3, retry=False))
    same = guesses.from_solution(looser, cold)
    assert same.lam_x is not None and same.lam_g is not None
    np.testing.assert_allclose(looser.pack(same), cold.variables, rtol=1e-14, atol=1e-14)
    # Another mesh: resampled, no multipliers.
    finer = get_problem(ProblemConfig(intervals=MESH + 2))
    other = guesses.from_solution(finer, cold)
    assert other.lam_x is None and other.states.shape[1] == finer.n_points


def test_a_refined_mesh_is_its_own_problem(tmp_path: Path, cold: GaitSolution) -> None:
    from solver.transcription import refined_nodes
    from solver.validation import validate

    uniform = get_problem(ProblemConfig(intervals=MESH))
    local = validate(uniform, cold).interval_differences
    nodes = refined_nodes(uniform.transcription, local)
    # Given as a list, stored as a tuple: the configuration stays a cache key.
    config = ProblemConfig(intervals=MESH, mesh_nodes=list(nodes))
    assert config.mesh_nodes == nodes and get_problem(config) is get_problem(config)
    refined = get_problem(config)
    np.testing.assert_allclose(refined.transcription.tau, nodes)
    # A uniform solution is resampled onto it, without multipliers.
    start = guesses.from_solution(refined, cold)
    assert start.lam_x is None
    sol = solve(refined, {"muscle_activity": 1.0}, start, SPEED)
    assert sol.success and sol.is_walk(), sol.diagnosis()
    total = sum(sol.weights[k] * sol.criteria[k] for k in CRITERIA) + sol.regularisation
    assert total == pytest.approx(sol.objective, rel=1e-8)
    # Saved and reloaded, it warm-starts its own mesh and only that one.
    back = load_solution(save_solution(sol, tmp_path / "refined.npz"))
    assert guesses.from_solution(refined, back).lam_x is not None
    assert guesses.from_solution(uniform, back).lam_x is None
    # The interval that erred most is narrower on the refined mesh.
    worst = int(np.argmax(local))
    middle = (uniform.transcription.node_tau[worst] + uniform.transcription.node_tau[worst + 1]) / 2
    k = int(np.searchsorted(refined.transcription.node_tau, middle)) - 1
    assert refined.transcription.widths[k] < 1.0 / MESH


def test_pinned_variables_are_reported_for_every_solve(
    problem: BuiltProblem, cold: GaitSolution, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A point moved onto a bound by hand is reported with its variable, bound and count;
    a converged solve records its own, and ``evaluate`` warns of them."""
    from solver.diagnostics import at_bounds

    w = cold.variables.copy()
    names = problem.variable_names()
    height = [i for i, n in enumerate(names) if n.split("@")[0] == "q:pelvis_ty"]
    w[height[:3]] = problem.ubx[height[:3]]
    hi = problem.x_bounds[1][problem.state_names.index("q:pelvis_ty")]
    expected = f"q:pelvis_ty at its upper bound {hi:.4g} at 3 of {problem.n_points} points"
    assert expected in at_bounds(problem, w)
    assert expected not in at_bounds(problem, cold.variables)
    # Muscles at rest (activation at its lower bound) are not reported.
    assert not any(b.startswith(("a:", "e:")) and "lower" in b for b in cold.at_bounds)
    pinned = dataclasses.replace(cold, at_bounds=(expected,))
    path = save_solution(pinned, tmp_path / "pinned.npz")
    assert load_solution(path).at_bounds == (expected,)
    assert main(["evaluate", str(path)]) == 0
    assert f"warning: {path}: {expected}" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["gait2d_locked_lumbar", "gait2d_achilles_locked_lumbar"])
def test_locked_lumbar_model_walks_from_the_reference(name: str) -> None:
    """The 9-degree-of-freedom models (lumbar locked, no lumbar actuator; rigid or
    compliant Achilles tendons) solve from the reference walk's columns of their own
    coordinates, and a study definition selects them."""
    from tuner.definition import parse_definition
    from tuner.objective import build_context

    context = build_context(
        parse_definition(
            {
                "name": "l",
                "criteria": ["cot", "impact"],
                "mesh": MESH,
                "model": name,
            }
        ),
        {"cot": 1.0, "impact": 1.0},
    )
    assert context.config.model_path == str(BUILTIN_MODELS[name])
    locked = context.problem
    assert "lumbar" not in locked.model.coordinate_names and not locked.model.actuators
    sol = solve(locked, {"muscle_activity": 1.0}, context.cold_guess, SPEED)
    assert sol.success and sol.is_walk(), sol.diagnosis()
    assert sol.cycle.coordinate_names == locked.model.coordinate_names
    # The normative set's kinematics start it too: its lumbar curve is left out.
    normative = initial_guess(locked, load_normative(), "normative", SPEED)
    assert normative.states.shape[0] == locked.n_x


def test_a_converged_solve_is_polished_to_its_optimum() -> None:
    """At IPOPT's tol 1e-4 this solve stops with its objective well above the optimum it
    is heading for (the objective is flat there); the polish (warm, to 1e-6) brings it to
    within 1e-4 of that optimum, which a 1e-9 re-solve from the polished point locates.
    With the smoothed cot (an epigraph's complementarity tolerance stops its solves at
    their optimum already: ``tests/test_epigraph.py``), and IPOPT's own inertia correction
    (``shift_first`` off): this solve's early stop is that path's; with the shifted first
    factorisation it stops closer to its optimum than the test's threshold."""
    mesh, speed = 12, 1.26
    base = ProblemConfig(intervals=mesh, metabolic_model="bhargava2004", shift_first=False)
    loose = get_problem(dataclasses.replace(base, polish_tolerance=None))
    polishing = get_problem(base)
    tight = get_problem(dataclasses.replace(base, tolerance=1e-9, polish_tolerance=None))
    start = guesses.from_reference(loose, speed)
    cot = solve(polishing, {"cot": 1.0}, start, speed)
    hand = {"cot": 1.0, "muscle_activity": 0.162, "head_stability": 0.134, "impact": 1.086}
    weights = {k: w / cot.criteria[k] for k, w in hand.items()} | {"knee_ligament": 95.77}
    weights["knee_ligament"] /= cot.criteria["knee_ligament"]

    def objective(s: GaitSolution) -> float:
        # What IPOPT minimises (criteria and regularisation, in the weights' units).
        return s.objective

    stopped = solve(loose, weights, start, speed)
    polished = solve(polishing, weights, start, speed)
    optimum = solve(tight, weights, guesses.from_solution(tight, polished), speed)
    assert stopped.success and polished.success and optimum.success
    assert [a.strategy for a in polished.attempts] == ["adaptive", "polish"]
    assert polished.iterations == sum(a.iterations for a in polished.attempts)
    gap_stopped = objective(stopped) / objective(optimum) - 1
    gap_polished = objective(polished) / objective(optimum) - 1
    assert gap_stopped > 1e-3  # the early stop is real at this mesh
    assert abs(gap_polished) < 1e-4
    # Without a polish tolerance below tol, nothing is polished.
    assert [a.strategy for a in stopped.attempts] == ["adaptive"]
    # A polish that does not converge within its iterations leaves the converged point.
    short = get_problem(dataclasses.replace(base, polish_iterations=1))
    kept = solve(short, weights, start, speed)
    assert [a.strategy for a in kept.attempts] == ["adaptive", "polish"]
    assert kept.success and kept.status == kept.attempts[0].status == stopped.status
    assert kept.attempts[1].status == "Maximum_Iterations_Exceeded"
    assert objective(kept) == pytest.approx(objective(stopped), rel=1e-12)
    # A solve with a wall-time limit is not polished.
    timed = get_problem(dataclasses.replace(base, max_wall_time_s=600.0))
    assert [a.strategy for a in solve(timed, weights, start, speed).attempts] == ["adaptive"]
    with pytest.raises(ValueError, match="polish_tolerance"):
        ProblemConfig(polish_tolerance=0.0)
    # A warm start: solved to 1e-4 and polished, or (warm_to_polish) straight to 1e-6, in
    # one attempt that ends as close to its optimum as a polished solve does.
    warm_start = guesses.from_solution(polishing, cot)
    warm = solve(polishing, weights, warm_start, speed)
    assert [a.strategy for a in warm.attempts] == ["warm", "polish"]
    direct_problem = get_problem(dataclasses.replace(base, warm_to_polish=True))
    direct = solve(direct_problem, weights, warm_start, speed)
    assert direct.success and [a.strategy for a in direct.attempts] == ["warm"]
    # Where nothing is polished (a wall-time limit, no polish tolerance), nor is it.
    for off in ({"max_wall_time_s": 600.0}, {"polish_tolerance": None}):
        config = dataclasses.replace(base, warm_to_polish=True, **off)
        assert not get_problem(config).warm_goes_to_polish
    its_optimum = solve(tight, weights, guesses.from_solution(tight, direct), speed)
    assert its_optimum.success
    assert abs(objective(direct) / objective(its_optimum) - 1) < 1e-4
