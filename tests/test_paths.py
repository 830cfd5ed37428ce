"""Muscle paths: the polynomial fits against OpenSim, and their internal consistency."""

from __future__ import annotations

import numpy as np
import pytest

from solver import paths
from solver.check import DEFAULT_OSIM_PATH
from solver.check_kinematics import compare_lengths, compare_moment_arms
from solver.model import Model


def test_moment_arm_is_minus_length_derivative(model: Model) -> None:
    """r = −∂l/∂q: the hand-derived polynomial derivative against central differences."""
    rng = np.random.default_rng(5)
    q = np.array([rng.uniform(*c.working_range) for c in model.coordinates])
    h = 1e-6
    for m in model.muscles:
        arms = paths.moment_arms(model, m, q)
        for name, r in arms.items():
            e = np.zeros_like(q)
            e[model.coordinate_index(name)] = h
            fd = (
                paths.muscle_tendon_length(model, m, q + e)
                - paths.muscle_tendon_length(model, m, q - e)
            ) / (2 * h)
            assert r == pytest.approx(-fd, abs=1e-8)


def test_lengthening_speed_is_chain_rule(model: Model) -> None:
    rng = np.random.default_rng(6)
    q = np.array([rng.uniform(*c.working_range) for c in model.coordinates])
    qdot = rng.uniform(-3, 3, len(q))
    h = 1e-6
    for m in model.muscles:
        fd = (
            paths.muscle_tendon_length(model, m, q + h * qdot)
            - paths.muscle_tendon_length(model, m, q - h * qdot)
        ) / (2 * h)
        assert paths.lengthening_speed(model, m, q, qdot) == pytest.approx(fd, abs=1e-8)


def test_fit_errors_are_stored_and_within_tolerance(model: Model) -> None:
    for m in model.muscles:
        p = m.path
        assert 0 < p.length_rms <= 0.5e-3 and p.length_max <= 2e-3, m.name
        assert 0 < p.moment_arm_rms <= 1e-3 and p.moment_arm_max <= 3e-3, m.name


@pytest.mark.opensim
def test_lengths_equal_opensim(model: Model) -> None:
    row = compare_lengths(model, DEFAULT_OSIM_PATH, 100, 21)
    print(row)
    assert row.passed


@pytest.mark.opensim
def test_moment_arms_equal_opensim(model: Model) -> None:
    row = compare_moment_arms(model, DEFAULT_OSIM_PATH, 100, 22)
    print(row)
    assert row.passed
