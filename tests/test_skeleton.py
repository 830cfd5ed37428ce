"""Skeleton: analytic oracles, OpenSim's InverseDynamicsSolver, and Jacobians."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from solver import skeleton
from solver.check import DEFAULT_OSIM_PATH
from solver.check_kinematics import compare_inverse_dynamics
from solver.model import Coordinate, Model, Segment, load_model


def pendulum_model(m: float = 2.0, length: float = 0.7, izz: float = 0.05) -> Model:
    """A planar root (held still) carrying one pendulum of mass m at distance ``length``."""
    base = Segment(
        "base", 1.0, (0.0, 0.0), 0.01, None, "free", ("rz", "tx", "ty"), (0.0, 0.0), (0.0, 0.0)
    )
    pend = Segment(
        "pend", m, (0.0, -length), izz, "base", "pin", ("theta",), (0.1, 0.2), (0.0, 0.0)
    )
    coords = tuple(
        Coordinate(n, k, (-9.0, 9.0), (-1.0, 1.0))
        for n, k in (
            ("rz", "rotational"),
            ("tx", "translational"),
            ("ty", "translational"),
            ("theta", "rotational"),
        )
    )
    full = load_model()
    return Model(
        name="pendulum",
        source="test",
        gravity=(0.0, -9.81),
        coordinates=coords,
        segments=(base, pend),
        muscles=(),
        contacts=(),
        actuators=(),
        head=full.head,
        knee_limit=full.knee_limit,
    )


def test_pendulum_matches_hand_derived_equation() -> None:
    m, length, izz, g = 2.0, 0.7, 0.05, 9.81
    model = pendulum_model(m, length, izz)
    rng = np.random.default_rng(1)
    for _ in range(20):
        th, thd, thdd = rng.uniform(-1.5, 1.5), rng.uniform(-3, 3), rng.uniform(-20, 20)
        tau = skeleton.inverse_dynamics(model, [0, 0, 0, th], [0, 0, 0, thd], [0, 0, 0, thdd])
        # I_O θ̈ + m g l sin θ about the pin (base held still).
        expected_pin = (izz + m * length**2) * thdd + m * g * length * math.sin(th)
        assert tau[3] == pytest.approx(expected_pin, rel=1e-12, abs=1e-12)
        # The base must hold the pendulum: vertical force = weight + m·(centripetal and
        # tangential acceleration of the centre of mass, y component) + base weight.
        ay = length * (thdd * math.sin(th) + thd**2 * math.cos(th))
        assert tau[2] == pytest.approx(m * (ay + g) + 1.0 * g, rel=1e-12)


def test_external_force_enters_as_jacobian_transpose(model: Model) -> None:
    """τ(F) − τ(0) = −Jᵀ F for a force on the heel, with J from CasADi."""
    q = ca.SX.sym("q", len(model.coordinates))
    kin = skeleton.segment_kinematics(model, q, ca.SX.zeros(len(model.coordinates)))
    sphere = model.contacts[0]
    p = skeleton.point_kinematics(kin, sphere.segment, sphere.location).pos
    jac = ca.Function("J", [q], [ca.jacobian(ca.vertcat(*p), q)])
    rng = np.random.default_rng(3)
    qv = np.array([rng.uniform(*c.working_range) for c in model.coordinates])
    pos = skeleton.point_kinematics(
        skeleton.segment_kinematics(model, qv, np.zeros(10)), sphere.segment, sphere.location
    ).pos
    f = (30.0, 700.0)
    zero = np.zeros(len(model.coordinates))
    with_f = skeleton.inverse_dynamics(
        model, qv, zero, zero, [skeleton.ExternalForce(sphere.segment, pos, f)]
    )
    without = skeleton.inverse_dynamics(model, qv, zero, zero)
    expected = -np.asarray(jac(qv)).T @ np.array(f)
    np.testing.assert_allclose(
        np.array(with_f) - np.array(without), expected, rtol=1e-10, atol=1e-9
    )


def test_mass_matrix_symmetric_positive_definite(model: Model) -> None:
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = np.array([rng.uniform(*c.working_range) for c in model.coordinates])
        mm = np.array(skeleton.mass_matrix(model, q), dtype=float)
        np.testing.assert_allclose(mm, mm.T, atol=1e-12)
        assert np.linalg.eigvalsh(mm).min() > 0
        # Translational block: total mass.
        assert mm[1, 1] == pytest.approx(model.mass, rel=1e-12)


def test_inverse_dynamics_jacobian_matches_finite_differences(model: Model) -> None:
    n = len(model.coordinates)
    x = ca.SX.sym("x", 3 * n)
    tau = ca.vertcat(*skeleton.inverse_dynamics(model, x[:n], x[n : 2 * n], x[2 * n :]))
    f = ca.Function("id", [x], [tau])
    jf = ca.Function("jid", [x], [ca.jacobian(tau, x)])
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = np.array([rng.uniform(*c.working_range) for c in model.coordinates])
        xv = np.concatenate([q, rng.uniform(-3, 3, n), rng.uniform(-20, 20, n)])
        jac = np.asarray(jf(xv))
        h = 1e-6
        fd = np.stack(
            [
                (np.asarray(f(xv + h * e)) - np.asarray(f(xv - h * e))).ravel() / (2 * h)
                for e in np.eye(3 * n)
            ],
            axis=1,
        )
        scale = np.maximum(np.abs(jac), 1.0)
        assert np.max(np.abs(jac - fd) / scale) < 1e-5


def test_inverse_dynamics_finite_over_grid(model: Model) -> None:
    grid = [np.linspace(*c.working_range, 7) for c in model.coordinates]
    q = np.array([np.resize(g, 7**3) for g in grid])
    tau = skeleton.stack(skeleton.inverse_dynamics(model, q, q * 2, q * 10))
    assert tau.shape == (10, 7**3)
    assert np.isfinite(tau).all()


def test_knee_limit_torque_analytic(model: Model) -> None:
    lim = model.knee_limit
    k_deg = lim.stiffness * math.pi / 180
    assert k_deg == pytest.approx(2.0)
    # Fully extended (0° flexion, 5° past the limit): ≈ −2 N·m/deg × 5°.
    assert skeleton.knee_limit_torque(model, 0.0, 0.0) == pytest.approx(-10.0, rel=1e-2)
    # In the working range of stance (20° flexion) the limit is silent.
    assert abs(skeleton.knee_limit_torque(model, math.radians(-20), 1.0)) < 1e-6
    # Damping while extending into the limit: 0.2 N·m·s/deg × 10 deg/s = 2 N·m more.
    fast = skeleton.knee_limit_torque(model, 0.0, math.radians(10))
    assert fast - skeleton.knee_limit_torque(model, 0.0, 0.0) == pytest.approx(-2.0, rel=1e-3)


@pytest.mark.opensim
def test_inverse_dynamics_equals_opensim(model: Model) -> None:
    row = compare_inverse_dynamics(model, DEFAULT_OSIM_PATH, 50, 11)
    print(row)
    assert row.passed
