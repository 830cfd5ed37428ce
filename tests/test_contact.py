"""Smooth sphere–half-space contact: analytic limits, smoothness, Jacobians, OpenSim."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
import pytest

from solver.check import DEFAULT_OSIM_PATH
from solver.check_forces import (
    CONTACT_DEPTH_RANGE,
    CONTACT_FLOOR,
    compare_contact,
    contact_arrays,
    contact_states,
)
from solver.contact import ContactForce, contact_force
from solver.model import ContactSphere, Model

# heel_r of 2D_gait.osim.
HEEL = ContactSphere(
    name="contactHeel_r",
    segment="calcn_r",
    location=(0.0313, 0.0104),
    radius=0.035,
    stiffness=3067776.0,
    dissipation=2.0,
    static_friction=0.8,
    dynamic_friction=0.8,
    viscous_friction=0.5,
    transition_velocity=0.2,
    constant_contact_force=1e-5,
    hertz_smoothing=300.0,
    hunt_crossley_smoothing=50.0,
)


def at_depth(
    depth: Any, vx: float = 0.0, vy: float = 0.0, omega: float = 0.0, sphere: ContactSphere = HEEL
) -> ContactForce:
    return contact_force(sphere, 0.3, sphere.radius - depth, vx, vy, omega)


def test_no_force_far_above_ground() -> None:
    f = at_depth(-0.1, vx=1.0, vy=-1.0, omega=3.0)
    assert abs(f.fx) < 1e-15 and abs(f.fy) < 1e-15


def test_hertz_scaling_at_depth() -> None:
    # Deep enough that the smoothing constant c_f is negligible: F = (4/3) E* sqrt(r) δ^1.5
    # with E* = k^(3/2), k = E^(2/3)/2.
    k = 0.5 * HEEL.stiffness ** (2 / 3)
    for depth in (0.1, 0.2):
        hertz = 4 / 3 * k**1.5 * np.sqrt(HEEL.radius) * depth**1.5
        assert at_depth(depth).fy == pytest.approx(hertz, rel=1e-3)
    assert at_depth(0.2).fy / at_depth(0.1).fy == pytest.approx(2**1.5, rel=1e-3)
    # Monotonic in depth, from ~0 in the air to large forces in the ground.
    depths = np.linspace(-0.05, 0.02, 701)
    fy = at_depth(depths).fy
    assert np.all(np.diff(fy) > 0)
    assert fy[0] < 1e-6 and fy[-1] > 500.0


def test_hunt_crossley_dissipation() -> None:
    depth, vn = 0.005, 0.1
    static = at_depth(depth).fy
    # Approaching the ground (v_y < 0) stiffens by (1 + 1.5 c v_n); the tanh switch is ~1.
    assert at_depth(depth, vy=-vn).fy == pytest.approx(
        static * (1 + 1.5 * HEEL.dissipation * vn), rel=1e-12
    )
    # Leaving faster than 2/(3c) the force vanishes instead of pulling.
    assert 0.0 <= at_depth(depth, vy=1.0).fy < 1e-10 * static


def test_friction_opposes_slip_and_rotation_counts() -> None:
    depth = 0.004
    normal = at_depth(depth).fy
    for vx in (-1.0, -0.05, 0.05, 1.0):
        f = at_depth(depth, vx=vx)
        assert np.sign(f.fx) == -np.sign(vx)
        assert f.fy == pytest.approx(normal, rel=1e-14)
    # Fast slip: μ = μ_d + 2(μ_s − μ_d)/(1 + v_r²) + μ_v v_s with μ_s = μ_d.
    f = at_depth(depth, vx=2.0)
    v_s = np.sqrt(4.0 + HEEL.constant_contact_force)
    assert -f.fx / f.fy == pytest.approx(
        (HEEL.dynamic_friction + HEEL.viscous_friction * v_s) * 2.0 / v_s, rel=1e-12
    )
    # Slip is that of the contact point, r − δ/2 below the centre: ω = +1 rad/s alone is a
    # forward slip of r − δ/2.
    lever = HEEL.radius - depth / 2
    assert at_depth(depth, omega=1.0).fx == pytest.approx(at_depth(depth, vx=lever).fx, rel=1e-12)
    assert at_depth(depth, vx=lever, omega=-1.0).fx == pytest.approx(0.0, abs=1e-12 * normal)
    # Odd in slip.
    assert at_depth(depth, vx=0.3, omega=2.0).fx == pytest.approx(
        -at_depth(depth, vx=-0.3, omega=-2.0).fx
    )


def test_application_point_midway_into_the_indentation() -> None:
    depth = 0.006
    f = contact_force(HEEL, 0.42, HEEL.radius - depth, 0.1, 0.0, 0.0)
    assert f.px == 0.42
    assert f.py == pytest.approx(-depth / 2, abs=1e-15)
    assert f.moment_about(0.0, 0.0) == pytest.approx(0.42 * f.fy + depth / 2 * f.fx)


def test_finite_over_a_grid() -> None:
    y, vx, vy, w = np.meshgrid(
        np.linspace(-0.05, 0.1, 31),
        np.linspace(-3, 3, 13),
        np.linspace(-3, 3, 13),
        np.linspace(-10, 10, 5),
        indexing="ij",
    )
    f = contact_force(HEEL, 0.0, y, vx, vy, w)
    assert np.all(np.isfinite(f.fx)) and np.all(np.isfinite(f.fy))
    # The smoothed Hunt–Crossley switch lets the force pull, but only by a tiny fraction
    # of the elastic force (when leaving the ground faster than 2/(3c)).
    static = contact_force(HEEL, 0.0, y, 0.0, 0.0, 0.0).fy
    assert np.all(f.fy >= -1e-3 * static)
    # |μ| ≤ μ_s + μ_v v_s, the slip v_s taken at the contact point.
    slip = np.abs(vx + w * (HEEL.radius - (HEEL.radius - y) / 2)) + 1e-2
    bound = (HEEL.static_friction + HEEL.viscous_friction * slip) * np.abs(f.fy)
    assert np.all(np.abs(f.fx) <= bound + 1e-12)


def test_casadi_jacobian_matches_finite_differences() -> None:
    x = ca.SX.sym("x", 4)  # y, vx, vy, omega
    f = contact_force(HEEL, 0.1, x[0], x[1], x[2], x[3])
    out = ca.vertcat(f.fx, f.fy)
    fun = ca.Function("f", [x], [out])
    jac = ca.Function("j", [x], [ca.jacobian(out, x)])
    rng = np.random.default_rng(3)
    checked = 0
    while checked < 30:
        depth = rng.uniform(-0.002, 0.012)
        pt = np.array(
            [HEEL.radius - depth, rng.uniform(-1, 1), rng.uniform(-0.3, 0.3), rng.uniform(-5, 5)]
        )
        slip = pt[1] + pt[3] * (HEEL.radius - depth / 2)
        if abs(abs(slip) - HEEL.transition_velocity) < 5e-3:
            continue  # min(v_r, 1) has a kink at the transition velocity (as in OpenSim)
        h = np.array([1e-7, 1e-6, 1e-6, 1e-6])
        fd = np.column_stack(
            [
                (
                    np.array(fun(pt + h[k] * np.eye(4)[k]))
                    - np.array(fun(pt - h[k] * np.eye(4)[k]))
                ).ravel()
                / (2 * h[k])
                for k in range(4)
            ]
        )
        exact = np.array(jac(pt))
        scale = np.maximum(np.abs(exact), 1e-6 * np.abs(exact).max())
        np.testing.assert_array_less(np.abs(fd - exact) / scale, 1e-5)
        checked += 1


@pytest.mark.opensim
def test_contact_force_matches_opensim(model: Model) -> None:
    row = compare_contact(model, DEFAULT_OSIM_PATH, 50, 0)
    print(f"\ncontact force: max {row.max_error:.2e}, rms {row.rms_error:.2e}, n {row.samples}")
    assert row.passed, row


@pytest.mark.opensim
def test_contact_states_cover_contact_and_air_and_the_application_point(model: Model) -> None:
    a = contact_arrays(model, DEFAULT_OSIM_PATH, 50, 2)
    radius = np.array([c.radius for c in model.contacts])
    depth = radius - a["oracle.position"][..., 1]
    fy = a["theirs"][..., 1]
    assert np.sum(fy > CONTACT_FLOOR) >= 20  # in contact
    # In the air: the smoothing still gives ~0.7 N at 1 cm above ground, none at 5 cm.
    assert np.sum(depth < -0.05) >= 20
    assert np.all(np.abs(a["ours"][depth < -0.05]) < 1e-6)
    assert np.all(np.abs(a["theirs"][depth < -0.05]) < 1e-6)
    # The targeted spheres sit a few millimetres deep.
    targets = contact_states(model, 50, 2)["targets"]
    chosen = targets[:, 0] >= 0
    rows = np.flatnonzero(chosen)
    np.testing.assert_allclose(
        depth[rows, targets[chosen, 0].astype(int)], targets[chosen, 1], atol=1e-9
    )
    assert np.all(
        (targets[chosen, 1] >= CONTACT_DEPTH_RANGE[0])
        & (targets[chosen, 1] <= CONTACT_DEPTH_RANGE[1])
    )
    # OpenSim's half-space gets the opposite force.
    np.testing.assert_allclose(a["oracle.half_space_force"], -a["theirs"], rtol=0, atol=1e-9)
    # The torque about the sphere body's origin matches the force applied at our point.
    big = np.abs(a["theirs_moment"]) > 1e-3
    rel = np.abs(a["ours_moment"][big] - a["theirs_moment"][big]) / np.abs(a["theirs_moment"][big])
    assert rel.max() < 1e-6


def test_the_floor_point_keeps_the_moment_of_forces_applied_below_the_floor() -> None:
    from solver.export import floor_point_x

    # Two spheres' forces (N) at points (m) a little below the floor, by hand:
    # Mz = 0.1·400 − (−0.01)·50 + 0.3·200 − (−0.005)·(−20) = 100.4 N·m, Σfy = 600 N.
    px, py = np.array([[0.1], [0.3]]), np.array([[-0.01], [-0.005]])
    fx, fy = np.array([[50.0], [-20.0]]), np.array([[400.0], [200.0]])
    x = floor_point_x(px, py, fx, fy)
    np.testing.assert_allclose(x, [100.4 / 600.0], rtol=1e-15)
    # The summed force applied there, on the floor, has that moment; the force-weighted
    # mean of px (the old centre of pressure) missed it by 0.4 N·m.
    assert x[0] * 600.0 - 0.0 * 30.0 == pytest.approx(100.4, rel=1e-14)
    assert (0.1 * 400 + 0.3 * 200) / 600 * 600.0 == pytest.approx(100.0)
