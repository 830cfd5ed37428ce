"""The compliant-Achilles model option (``gait2d_achilles``): its tendons are OpenSim's,
its files are what the scripts derive, and a solve keeps every muscle in equilibrium."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from derived import check_derivation, check_import_and_opensim

from api.solution import solution_json
from solver import guess as guesses
from solver.export import export_states
from solver.layout import control_names, state_names
from solver.model import BUILTIN_MODELS, load_model
from solver.muscles import tendon_kinematics
from solver.node import node_layout
from solver.problem import BuiltProblem, ProblemConfig, get_problem, solve
from solver.solution import GaitSolution, load_solution, save_solution
from solver.solving import evaluate_points
from solver.validation import forward_dynamics_function
from tuner.normative import load_normative
from tuner.tracking import kinematic_curves

ROOT = Path(__file__).resolve().parents[1]
ACHILLES_OSIM = ROOT / "solver" / "models" / "2D_gait_achilles.osim"
TRICEPS = ("gastroc_r", "soleus_r", "gastroc_l", "soleus_l")


def test_only_the_triceps_surae_is_compliant_and_the_nlp_says_so() -> None:
    published = load_model(BUILTIN_MODELS["gait2d"])
    achilles = load_model(BUILTIN_MODELS["gait2d_achilles"])
    assert published.compliant_muscle_names == ()
    assert achilles.compliant_muscle_names == TRICEPS
    for m in achilles.muscles:
        strain = 0.10 if m.name in TRICEPS else 0.049
        assert m.tendon_strain_at_one_norm_force == pytest.approx(strain)
    # The published model's NLP has no tendon variables; the derived one a state and a
    # control per compliant tendon, after the others.
    assert not [n for n in state_names(published) if n.startswith("ft:")]
    assert state_names(achilles)[-4:] == tuple(f"ft:{m}" for m in TRICEPS)
    assert control_names(achilles)[-4:] == tuple(f"dft:{m}" for m in TRICEPS)
    assert state_names(achilles)[:-4] == state_names(published)


def test_derivation_reproduces_the_committed_osim(tmp_path: Path) -> None:
    out = check_derivation(
        tmp_path,
        "derive_achilles_model.py",
        ACHILLES_OSIM,
        ["--strain", "0"],
        "--strain must be between 0 and 0.5",
    )
    assert out.read_text().count("<tendon_compliance_dynamics_mode>implicit<") == 4


@pytest.mark.opensim
def test_achilles_model_reproduces_the_committed_file_and_opensim() -> None:
    """The import gives the committed JSON, and every row of the OpenSim check passes,
    the compliant tendons' equilibrium residual (OpenSim's implicit tendon dynamics at
    drawn tendon forces and rates) among them."""
    check_import_and_opensim(
        ACHILLES_OSIM, BUILTIN_MODELS["gait2d_achilles"], "compliant tendon equilibrium residual"
    )


def test_achilles_model_with_locked_lumbar_is_the_compliant_one_less_the_lumbar() -> None:
    """Veerkamp et al.'s 9 degrees of freedom with compliant triceps surae tendons: the
    compliant model's coordinates but the lumbar, its tendons, no lumbar actuator."""
    model = load_model(BUILTIN_MODELS["gait2d_achilles_locked_lumbar"])
    achilles = load_model(BUILTIN_MODELS["gait2d_achilles"])
    assert model.coordinate_names == tuple(n for n in achilles.coordinate_names if n != "lumbar")
    assert model.compliant_muscle_names == TRICEPS and model.actuators == ()


@pytest.mark.opensim
def test_achilles_model_with_locked_lumbar_reproduces_the_committed_file_and_opensim() -> None:
    """The import of the compliant model with the lumbar joint welded gives the committed
    JSON, and every row of the OpenSim check passes on it."""
    check_import_and_opensim(
        ACHILLES_OSIM,
        BUILTIN_MODELS["gait2d_achilles_locked_lumbar"],
        "compliant tendon equilibrium residual",
        locked=("lumbar",),
    )


@pytest.fixture(scope="module")
def problem() -> BuiltProblem:
    return get_problem(
        ProblemConfig(intervals=10, model_path=str(BUILTIN_MODELS["gait2d_achilles"]))
    )


def test_validate_refuses_compliant_tendons(problem: BuiltProblem) -> None:
    """The forward integration of ``validate`` knows explicit dynamics only; a compliant
    tendon's rate is implicit, so it says so instead of integrating the wrong model."""
    with pytest.raises(ValueError, match=r"rigid-tendon models only.*soleus_r"):
        forward_dynamics_function(problem)


@pytest.fixture(scope="module")
def solved(problem: BuiltProblem) -> GaitSolution:
    guess = guesses.from_kinematics(problem, kinematic_curves(load_normative()), 1.2)
    return solve(problem, {"cot": 1.0}, guess, 1.2)


def test_a_solve_keeps_the_tendons_in_equilibrium_and_stretches_them(
    problem: BuiltProblem, solved: GaitSolution
) -> None:
    """At 10 intervals under cot, the solution's equilibrium rows hold, the tendon force
    is the fibre's, and the soleus tendon stretches by what its force–length curve says
    (by hand: l_TS (ln((F̃ + 0.2)/0.2) ε₀/ln 6 + 1))."""
    sol = solved
    assert sol.success, sol.diagnosis()
    _, _, x, u = problem.unpack(sol.variables, sol.speed_m_s)
    sizes = node_layout(problem.model)
    out = evaluate_points(problem, x, u)
    assert np.abs(out["equilibrium"]).max() < 1e-6
    ft = sizes.states(x)["ft"]
    k = list(problem.model.muscle_names).index("soleus_r")
    soleus = problem.model.muscles[k]
    np.testing.assert_allclose(
        out["muscle_force"][k], soleus.max_isometric_force * ft[1], rtol=1e-12
    )
    peak = float(ft[1].max())
    assert peak > 0.3
    length, _ = tendon_kinematics(peak, 0.0, soleus.tendon_slack_length, 0.10)
    by_hand = soleus.tendon_slack_length * (np.log((peak + 0.2) / 0.2) * 0.10 / np.log(6) + 1)
    assert length == pytest.approx(by_hand, rel=1e-14)
    assert length - soleus.tendon_slack_length > 5e-3


def test_the_guess_starts_every_tendon_in_equilibrium(problem: BuiltProblem) -> None:
    """A cold guess's tendons carry what their fibres pull at its activations (the
    equilibrium rows zero), within the bounds of the tendon force."""
    guess = guesses.from_kinematics(problem, kinematic_curves(load_normative()), 1.2)
    sizes = node_layout(problem.model)
    out = evaluate_points(problem, guess.states, guess.controls)
    assert np.abs(out["equilibrium"]).max() < 1e-9
    ft = sizes.states(guess.states)["ft"]
    assert ft.min() >= 0.0 and ft.max() <= 5.0 and ft.max() > 0.05


def test_the_tendon_forces_are_kept_over_the_full_cycle(
    tmp_path: Path, problem: BuiltProblem, solved: GaitSolution
) -> None:
    """The solution's full-cycle tendon forces are the half cycle's, then the other
    side's (the legs swap), they survive a save and load, and the states file carries
    them as OpenSim's ``normalized_tendon_force``."""
    _, _, x, _ = problem.unpack(solved.variables, solved.speed_m_s)
    ft = node_layout(problem.model).states(x)["ft"]
    n = ft.shape[1]
    full = solved.tendon_forces
    assert full.shape == (2 * n - 1, 4)
    np.testing.assert_array_equal(full[: n - 1], ft.T[:-1])
    # TRICEPS = (gastroc_r, soleus_r, gastroc_l, soleus_l): the second half's right soleus
    # is the first half's left one.
    np.testing.assert_array_equal(full[n - 1 :, 1], ft[3])
    saved = save_solution(solved, tmp_path / "s.npz")
    again = load_solution(saved)
    np.testing.assert_array_equal(again.tendon_forces, full)
    assert again.tendon_names == TRICEPS
    # The service's reader (numpy only) gives them by muscle.
    served = solution_json(saved.read_bytes())["tendon_forces"]
    assert list(served) == list(TRICEPS)
    np.testing.assert_array_equal(served["soleus_l"], full[:, 3])
    states = export_states(problem.model, solved, tmp_path / "states.sto")
    header = next(line for line in states.read_text().splitlines() if line.startswith("time"))
    columns = header.split("\t")
    k = columns.index("/soleus_r/normalized_tendon_force")
    rows = np.loadtxt(states, skiprows=states.read_text().splitlines().index(header) + 1)
    np.testing.assert_array_equal(rows[:, k], full[:, 1])


@pytest.mark.opensim
def test_opensim_reads_the_exported_states_as_its_own(
    tmp_path: Path, problem: BuiltProblem, solved: GaitSolution
) -> None:
    """OpenSim takes the states file strictly (every state of the model a column, every
    column a state) and its tendon force of each compliant tendon is F_max F̃_T."""
    from solver.opensim_oracle.client import run_oracle

    states = export_states(problem.model, solved, tmp_path / "states.sto")
    theirs = run_oracle(
        "states_table", {"osim": str(ACHILLES_OSIM), "states": str(states), "muscles": TRICEPS}
    )
    f_max = np.array(
        [
            problem.model.muscles[problem.model.muscle_names.index(m)].max_isometric_force
            for m in TRICEPS
        ]
    )
    np.testing.assert_allclose(theirs["tendon_force"], solved.tendon_forces * f_max, rtol=1e-12)


def test_another_mesh_starts_from_the_solutions_tendon_forces(solved: GaitSolution) -> None:
    """A solution resampled to another mesh keeps its tendon forces (interpolated in
    time), not a fresh equilibrium guess."""
    finer = get_problem(
        ProblemConfig(intervals=14, model_path=str(BUILTIN_MODELS["gait2d_achilles"]))
    )
    guess = guesses.from_solution(finer, solved)
    ft = node_layout(finer.model).states(guess.states)["ft"]
    half = (len(solved.cycle.time) + 1) // 2
    t_half = solved.cycle.time[:half] - solved.cycle.time[0]
    t = finer.transcription.tau * t_half[-1]
    for k in range(4):
        np.testing.assert_allclose(ft[k], np.interp(t, t_half, solved.tendon_forces[:half, k]))


@pytest.mark.opensim
def test_the_solved_tendons_are_in_opensims_equilibrium(
    problem: BuiltProblem, solved: GaitSolution
) -> None:
    """OpenSim's own ``getEquilibriumResidual`` at the solution's points (its q, q̇,
    activations, tendon forces and rates set as OpenSim's state): the independent check
    of what the NLP claims. What remains is the path fits' error alone (our residual at
    OpenSim's own l_MT and v_MT is OpenSim's), within what a 0.2 mm l_MT error makes of a
    48 mm soleus fibre; a rate of the wrong sign would leave residuals of order 0.1."""
    from solver.check_forces import _our_muscles, _request
    from solver.opensim_oracle.client import run_oracle

    _, _, x, u = problem.unpack(solved.variables, solved.speed_m_s)
    sizes = node_layout(problem.model)
    xs, us = sizes.states(x), sizes.controls(u)
    request = {
        **_request(problem.model, ACHILLES_OSIM, {"q": xs["q"].T, "qdot": xs["qdot"].T}),
        "muscles": list(problem.model.muscle_names),
        "activation": xs["a"].T.tolist(),
        "compliant": list(TRICEPS),
        "tendon_force": xs["ft"].T.tolist(),
        "tendon_force_rate": us["dft"].T.tolist(),
    }
    res = run_oracle("fiber_force", request)
    theirs = res["equilibrium"]
    assert theirs.shape == (x.shape[1], 4)
    assert np.abs(theirs).max() < 2e-3
    mts = _our_muscles(problem.model, res, request)
    by_name = dict(zip(problem.model.muscle_names, mts, strict=True))
    ours = np.column_stack([by_name[m].equilibrium for m in TRICEPS])
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)
    flipped = run_oracle("fiber_force", {**request, "tendon_force_rate": (-us["dft"].T).tolist()})
    assert np.abs(flipped["equilibrium"]).max() > 50 * np.abs(theirs).max()
