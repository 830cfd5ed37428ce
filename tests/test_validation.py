"""Forward integration: the forward dynamics solve the implicit equations; the transcription
error shrinks with the mesh."""

from __future__ import annotations

import json

import numpy as np
import pytest

from solver import guess as guesses
from solver.problem import ProblemConfig, get_problem, solve
from solver.transcription import Transcription
from solver.validation import _control_interpolation, forward_dynamics_function, validate
from tuner.cli import main


def test_forward_dynamics_zero_the_inverse_dynamics_residual() -> None:
    problem = get_problem(ProblemConfig(intervals=10))
    fwd = forward_dynamics_function(problem)
    model = problem.model
    nq, nm, na = len(model.coordinates), len(model.muscles), len(model.actuators)
    rng = np.random.default_rng(4)
    for _ in range(5):
        q = np.array([rng.uniform(*c.working_range) for c in model.coordinates])
        qdot = rng.uniform(-2, 2, nq)
        a = rng.uniform(0.01, 1, nm)
        u = np.concatenate([rng.uniform(0.01, 1, nm), rng.uniform(-50, 50, na)])
        xdot = np.asarray(fwd(np.concatenate([q, qdot, a]), u)).ravel()
        out = problem.node(q=q, qdot=qdot, qddot=xdot[nq : 2 * nq], a=a, e=u[:nm], tau_act=u[nm:])
        assert np.abs(np.asarray(out["residual"])).max() < 1e-6
        np.testing.assert_allclose(xdot[2 * nq :], np.asarray(out["adot"]).ravel(), rtol=1e-12)


@pytest.mark.parametrize(
    ("scheme", "degree"), [("trapezoidal", 1), ("hermite_simpson", 2), ("radau2", 2), ("radau3", 3)]
)
def test_controls_between_points_are_each_intervals_polynomial(scheme: str, degree: int) -> None:
    # Through an interval's s + 1 points a polynomial of degree s is reproduced exactly; the
    # next degree is not (the interpolant is piecewise, not one polynomial).
    tr = Transcription(scheme, 3, (0.0, 0.2, 0.7, 1.0))
    t = tr.tau * 0.6
    powers = np.vstack([t**degree, t ** (degree + 1)])
    within = _control_interpolation(t, tr.mesh_points, powers)
    for time in (0.01, 0.2, 0.33, 0.41, 0.59):
        got = within(time)
        assert got[0] == pytest.approx(time**degree, rel=1e-12)
        assert got[1] != pytest.approx(time ** (degree + 1), rel=1e-6)


@pytest.mark.slow
def test_transcription_error_shrinks_with_the_mesh() -> None:
    errors = []
    for mesh in (10, 20):
        problem = get_problem(ProblemConfig(intervals=mesh))
        sol = solve(problem, {"muscle_activity": 1.0}, guesses.from_reference(problem, 1.2), 1.2)
        assert sol.success
        errors.append(validate(problem, sol).per_interval)
    print("per-interval end-state differences", errors)
    assert errors[1] < errors[0] / 2


@pytest.mark.slow
def test_validate_command_runs_the_papers_problem_with_both_schemes_and_meshes(
    capsys: pytest.CaptureFixture[str],
) -> None:
    schemes = "trapezoidal,hermite_simpson"
    assert main(["validate", "--mesh", "12", "--scheme", schemes, "--refine", "--json"]) == 0
    out = capsys.readouterr().out
    rows = json.loads(out[out.index("[") :])
    assert [(r["scheme"], r["intervals"], r["mesh"]) for r in rows] == [
        ("trapezoidal", 12, "uniform"),
        ("trapezoidal", 12, "refined"),
        ("hermite_simpson", 12, "uniform"),
        ("hermite_simpson", 12, "refined"),
    ]
    assert all(r["status"] == "Solve_Succeeded" for r in rows)
    # Hermite–Simpson's local error is of higher order: smaller on the same mesh. By how
    # much at 12 intervals depends on the solution (it moved when pelvis tilt's range was
    # widened), so the bound asks only for a clear margin.
    assert rows[2]["per_interval_difference"] < 0.8 * rows[0]["per_interval_difference"]
    assert "constraint violation ≤ 1e-06" in out


def test_validate_command_rejects_bad_input_before_solving(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["validate", "--mesh", "10", "--scheme", "trapezoidal,simpson"]) == 2
    assert "unknown scheme 'simpson'" in capsys.readouterr().err
    assert main(["validate", "--mesh", "10", "--constraint-tolerance", "0"]) == 2
    assert "constraint_tolerance" in capsys.readouterr().err
