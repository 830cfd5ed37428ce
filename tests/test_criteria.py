"""The criteria's integrands and their normalisation, by hand (Veerkamp et al. 2021 §2.3)."""

from __future__ import annotations

import numpy as np
import pytest

from solver import criteria


def _out(knee: list[float]) -> dict[str, np.ndarray]:
    one = np.ones((1, 1))
    return {
        "metabolic": 2.0 * np.ones((3, 1)),
        "actuator_power": 0.0 * one,
        "head_acc": np.array([[3.0], [-4.0]]),
        "grf_rate": np.array([[0.0], [5000.0], [0.0], [0.0]]),
        "knee_limit": np.array(knee).reshape(2, 1),
    }


def test_integrands_by_hand() -> None:
    a = np.array([[0.5], [0.1]])
    tracked, mean, weight = np.array([[1.0]]), np.array([[0.5]]), np.array([[4.0]])
    rows = criteria.integrands(_out([-20.0, 0.0]), a, np.zeros((1, 1)), tracked, mean, weight, 62.0)
    eps = criteria.SMOOTH_ABS
    act = criteria.ACTUATOR_EFFICIENCY
    assert rows["cot"][0, 0] == pytest.approx((6.0 + eps["actuator_power"] / act) / 62.0)
    assert rows["muscle_activity"][0, 0] == pytest.approx(0.26)
    head = np.hypot(3.0, eps["head_stability"]) + np.hypot(4.0, eps["head_stability"])
    assert rows["head_stability"][0, 0] == pytest.approx(head)
    assert rows["impact"][0, 0] == pytest.approx(
        3 * eps["impact"] + np.hypot(5000.0, eps["impact"])
    )
    assert rows["tracking"][0, 0] == pytest.approx(4.0 * 0.25)
    # A knee off its limit adds nothing; one at 20 N·m adds about 20 N·m.
    e = eps["knee_ligament"]
    assert rows["knee_ligament"][0, 0] == pytest.approx(np.hypot(20.0, e) - e)
    assert criteria.integrands(_out([0.0, 0.0]), a, np.zeros((1, 1)), tracked, mean, weight, 62.0)[
        "knee_ligament"
    ][0, 0] == pytest.approx(0.0, abs=1e-15)


def test_normalisation_by_distance_and_duration() -> None:
    rows = {k: np.array([[1.0, 1.0, 1.0]]) for k in criteria.CRITERIA}
    quad = np.array([0.25, 0.5, 0.25])
    values = criteria.criterion_values(rows, quad, 0.5, 0.6)
    for key in ("cot", "muscle_activity", "head_stability", "impact"):
        assert values[key] == pytest.approx(0.5 / 0.6)
    assert values["knee_ligament"] == pytest.approx(0.5)
    assert values["tracking"] == pytest.approx(1.0)
