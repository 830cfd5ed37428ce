"""The exported states and GRF files through OpenSim's inverse dynamics (issue 10 §2).

OpenSim's ``InverseDynamicsSolver``, with every force of ``2D_gait.osim`` switched off,
q and q̇ from ``states.sto``, the feet's loads from ``grf.mot`` as ``ExternalForce``\\ s and
the solution's q̈, must give the solution's joint moments and no pelvis residual.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from solver import guess as guesses
from solver.check import DEFAULT_OSIM_PATH
from solver.check_kinematics import exported_inverse_dynamics
from solver.export import export_grf, export_states
from solver.node import node_layout
from solver.problem import BuiltProblem, ProblemConfig, evaluate_points, get_problem, solve
from solver.sides import mirror_indices
from solver.solution import GaitSolution
from tuner.normative import load_normative
from tuner.tracking import kinematic_curves

MESH = 10
SPEED = 1.2
PELVIS = ("pelvis_tilt", "pelvis_tx", "pelvis_ty")


@pytest.fixture(scope="module")
def tight() -> tuple[BuiltProblem, GaitSolution]:
    """A coarse walk whose dynamics hold to a constraint tolerance of 1e-10: the default
    tolerance (1e-4, scaled) leaves inverse-dynamics residuals that the joint moments do
    not contain and OpenSim's inverse dynamics would count as moment errors; a warm
    re-solve at 1e-10 removes them in a few iterations. ``cot`` alone: on this mesh its walk
    pulls each foot down at lift-off, so that the file's free torque is not zero everywhere
    (the ``muscle_activity`` walk's is, at the optimum IPOPT reaches with ``shift_first``)."""
    problem = get_problem(ProblemConfig(intervals=MESH))
    guess = guesses.from_kinematics(problem, kinematic_curves(load_normative()), SPEED)
    cold = solve(problem, {"cot": 1.0}, guess, SPEED)
    assert cold.success, cold.diagnosis()
    strict = get_problem(ProblemConfig(intervals=MESH, constraint_tolerance=1e-10))
    solution = solve(strict, {"cot": 1.0}, guesses.from_solution(strict, cold), SPEED)
    assert solution.success, solution.diagnosis()
    return strict, solution


def _full_cycle(problem: BuiltProblem, half: np.ndarray) -> np.ndarray:
    """A half cycle's per-coordinate samples [n_q × N] over the full cycle [2N − 1 × n_q],
    as :func:`solver.solution.assemble_full_cycle` builds the cycle's q̇ and moments."""
    pq = mirror_indices(problem.model.coordinate_names)
    return np.concatenate([half.T[:-1], half.T[:, pq]])


@pytest.mark.opensim
def test_opensim_inverse_dynamics_of_the_exports_gives_the_joint_moments(
    tmp_path: Path, tight: tuple[BuiltProblem, GaitSolution]
) -> None:
    problem, solution = tight
    model = problem.model
    _, _, x, u = problem.unpack(solution.variables, SPEED)
    lay = node_layout(model)
    qddot = _full_cycle(problem, lay.controls(u)["qddot"])
    residual = _full_cycle(problem, evaluate_points(problem, x, u)["residual"])
    states = export_states(model, solution, tmp_path / "states.sto")
    grf = export_grf(model, solution, tmp_path / "grf.mot")

    theirs = exported_inverse_dynamics(model, DEFAULT_OSIM_PATH, states, grf, qddot)
    np.testing.assert_array_equal(theirs["time"], solution.cycle.time)
    tau = theirs["tau"]
    # Like with like. OpenSim gives the generalised forces the motion needs from
    # whatever the model does not apply, and every force is off but the GRF: so the
    # muscles, the lumbar actuator and the knee limit torque (which 2D_gait.osim does
    # not have at all), all three in the project's joint moments. The project's own
    # inverse dynamics with the spheres' forces is joint moments + the NLP's residual.
    ours = solution.cycle.joint_moments
    assert np.abs(tau - (ours + residual)).max() <= 1e-9
    pelvis = [model.coordinate_index(c) for c in PELVIS]
    actuated = [j for j in range(len(model.coordinates)) if j not in pelvis]
    assert not np.any(ours[:, pelvis])  # nothing actuates the pelvis
    error = np.abs(tau[:, actuated] - ours[:, actuated]).max()
    pelvis_residual = np.abs(tau[:, pelvis]).max()
    print(f"max |τ_OpenSim − joint moment| {error:.2e} N·m, pelvis residual {pelvis_residual:.2e}")
    assert error <= 1e-6
    assert pelvis_residual <= 1e-6
    # The walk loads, lifts and (with the smooth contact's damping) briefly pulls each
    # foot down at lift-off: the file's free torque is not zero everywhere, so
    # the test covers it.
    assert np.abs(np.loadtxt(grf, skiprows=7)[:, [9, 18]]).max() > 1e-3
