"""Choosing a warm start: objectives of solved gaits under new weights, by hand."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pytest
from gaits import smallest_cycle

from solver import guess as guesses
from solver.criteria import CRITERIA
from solver.problem import BuiltProblem, ProblemConfig, config_dict, get_problem
from solver.solution import GaitSolution

MESH = 10

# Σ w·s of the weights below (s: solver.criteria.TYPICAL, cot 2, head_stability 3):
# {cot: 1} → 2, {head_stability: 1} → 3, {cot: 1, head_stability: 1} → 5.
NEW = {"cot": 1.0, "head_stability": 1.0}


def gait(
    cot: float,
    head: float,
    regularisation: float,
    solved: Mapping[str, float],
    *,
    success: bool = True,
    config: ProblemConfig | None = None,
    n_variables: int = 0,
) -> GaitSolution:
    """A solved gait that carries only what choosing a warm start reads."""
    values = dict.fromkeys(CRITERIA, 0.0) | {"cot": cot, "head_stability": head}
    return GaitSolution(
        cycle=smallest_cycle(),
        activations=np.zeros((3, 0)),
        actuator_torques=np.zeros((3, 0)),
        actuator_names=(),
        success=success,
        status="Solve_Succeeded" if success else "Maximum_Iterations_Exceeded",
        iterations=1,
        wall_time_s=0.0,
        objective=0.0,
        criteria=values,
        weights={k: float(solved.get(k, 0.0)) for k in CRITERIA},
        regularisation=regularisation,
        stride_length_m=1.2,
        stride_duration_s=1.0,
        config=config_dict(config or ProblemConfig(intervals=MESH)),
        variables=np.zeros(n_variables),
        lam_x=np.zeros(n_variables),
        lam_g=np.zeros(0),
    )


# Under NEW (Σ w'·s = 5), by hand:
#   a: Σ w'J = 1 + 1 = 2.00, regularisation 0.20 / 2 · 5 = 0.50 → 2.50
#   b: Σ w'J = 1.05 + 1 = 2.05, regularisation 0.12 / 3 · 5 = 0.20 → 2.25  (the best)
# Adding the stored regularisations as they are: a 2.20, b 2.17 → b, right by chance;
# with every weight ×10: a 20.20, b 20.62 → a, wrong (the right values: 25.0 and 22.5).
A = gait(1.0, 1.0, 0.20, {"cot": 1.0})
B = gait(1.05, 1.0, 0.12, {"head_stability": 1.0})


def _objective(solution: GaitSolution, weights: Mapping[str, float]) -> float:
    return guesses.objective_under(
        solution.criteria, solution.regularisation, solution.weights, weights
    )


def test_objective_under_rescales_the_regularisation_by_hand() -> None:
    assert _objective(A, NEW) == pytest.approx(2.50, rel=1e-14)
    assert _objective(B, NEW) == pytest.approx(2.25, rel=1e-14)
    ten = {k: 10 * w for k, w in NEW.items()}
    assert _objective(A, ten) == pytest.approx(25.0, rel=1e-14)
    assert _objective(B, ten) == pytest.approx(22.5, rel=1e-14)
    # Plain mappings, as a tuner's trial attributes give them (missing keys weigh 0).
    plain = guesses.objective_under({"cot": 1.0}, 0.1, {"cot": 2.0}, {"cot": 1.0})
    assert plain == pytest.approx(1.0 + 0.1 / 4.0 * 2.0, rel=1e-14)


def test_the_choice_survives_scaling_every_weight_by_ten() -> None:
    pool = [A, B]
    assert guesses.closest_solution(pool, NEW) is B
    assert guesses.closest_solution(pool, {k: 10 * w for k, w in NEW.items()}) is B


@pytest.mark.parametrize("factor", [1e-3, 0.37, 10.0, 4e4])
def test_scaling_the_new_weights_scales_every_objective(factor: float) -> None:
    pool = [A, B, gait(0.5, 3.0, 0.5, {"cot": 2.0, "head_stability": 0.1})]
    scaled = {k: factor * w for k, w in NEW.items()}
    for solution in pool:
        assert _objective(solution, scaled) == pytest.approx(
            factor * _objective(solution, NEW), rel=1e-12
        )
    for weights in (NEW, {"cot": 3.0, "head_stability": 0.2}, {"head_stability": 1.0}):
        best = guesses.closest_solution(pool, weights)
        assert guesses.closest_solution(pool, {k: factor * w for k, w in weights.items()}) is best


def test_closest_solution_scores_best_under_the_new_weights() -> None:
    # Solved with {cot: 1} (Σ w·s = 2); by hand, cot·w_cot + head·w_head + reg·Σw'·s/2:
    efficient = gait(1.0, 9.0, 0.0, {"cot": 1.0})
    stable = gait(4.0, 1.0, 0.0, {"cot": 1.0})
    smooth = gait(2.0, 2.0, 0.2, {"cot": 1.0})
    pool = [efficient, stable, smooth]
    # (1, 1), Σw'·s 5: 10, 5, 4 + 0.5 = 4.5 → smooth;
    # (3, 0.2), Σw'·s 6.6: 4.8, 12.2, 6.4 + 0.66 = 7.06 → efficient;
    # (1, 0.6), Σw'·s 3.8: 6.4, 4.6, 3.2 + 0.38 = 3.58 → smooth;
    # (1, 0.8), Σw'·s 4.4: 8.2, 4.8, 3.6 + 0.44 = 4.04 → smooth; with reg 0.6: 4.92 → stable.
    assert guesses.closest_solution(pool, {"cot": 1, "head_stability": 1}) is smooth
    assert guesses.closest_solution(pool, {"cot": 3, "head_stability": 0.2}) is efficient
    assert guesses.closest_solution(pool, {"cot": 1, "head_stability": 0.6}) is smooth
    assert guesses.closest_solution(pool, {"cot": 1, "head_stability": 0.8}) is smooth
    rough = gait(2.0, 2.0, 0.6, {"cot": 1.0})
    pool = [efficient, stable, rough]
    assert guesses.closest_solution(pool, {"cot": 1, "head_stability": 0.8}) is stable


def test_bad_pools_and_weights_are_refused() -> None:
    with pytest.raises(ValueError, match="no solved gait"):
        guesses.closest_solution([], NEW)
    with pytest.raises(ValueError, match="unknown criteria"):
        guesses.closest_solution([A], {"elegance": 1})
    with pytest.raises(ValueError, match="does not report"):
        guesses.objective_under({"cot": 1.0}, 0.0, {"cot": 1.0}, {"impact": 1.0})
    failed = gait(0.0, 0.0, 0.0, {"cot": 1.0}, success=False)
    with pytest.raises(ValueError, match="none of the 1 solved gaits converged"):
        guesses.closest_solution([failed], NEW)


def test_unconverged_and_other_problems_are_passed_over() -> None:
    problem: BuiltProblem = get_problem(ProblemConfig(intervals=MESH))
    size = problem.lbx.size
    # The failed gait and the one of a finer mesh would score lowest (0 and 1).
    failed = gait(0.0, 0.0, 0.0, {"cot": 1.0}, success=False, n_variables=size)
    finer = gait(0.5, 0.5, 0.0, {"cot": 1.0}, config=ProblemConfig(intervals=MESH + 2))
    mine = gait(1.0, 1.0, 0.0, {"cot": 1.0}, n_variables=size)
    pool = [failed, finer, mine]
    assert guesses.closest_solution(pool, NEW) is finer
    assert guesses.closest_solution(pool, NEW, problem=problem) is mine
    only = r"none of the 1 converged gaits is of this problem's model .* and NLP"
    with pytest.raises(ValueError, match=only):
        guesses.closest_solution([failed, finer], NEW, problem=problem)


def test_a_kinematics_guess_sits_at_radau_stages_uneven_times() -> None:
    # Radau IIA's stages are not evenly spaced: a curve linear in the cycle's phase must
    # come out at each point's own phase, τ/2 of the cycle (the half cycle's first half).
    problem = get_problem(ProblemConfig(intervals=3, scheme="radau2"))
    guess = guesses.from_kinematics(problem, {"hip_flexion_r": 0.2 * np.linspace(0, 1, 101)}, 1.2)
    hip = problem.model.coordinate_index("hip_flexion_r")
    tau = problem.transcription.tau
    assert not np.allclose(np.diff(tau), tau[1])
    np.testing.assert_allclose(guess.states[hip], 0.2 * tau / 2, atol=1e-12)
