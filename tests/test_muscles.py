"""DeGroote–Fregly 2016 muscle: published curve values, smoothness, Jacobians, OpenSim."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from solver import muscles as mu
from solver.check import DEFAULT_OSIM_PATH
from solver.check_forces import compare_fiber_force, muscle_arrays
from solver.model import Model, Muscle, PathFit

NO_PATH = PathFit((), (), (), 0.0, 0.0, 0.0, 0.0)


def make_muscle(**overrides: object) -> Muscle:
    """soleus_r of 2D_gait.osim (the most pennated muscle), with overrides."""
    params: dict[str, object] = {
        "name": "soleus_r",
        "max_isometric_force": 5137.0,
        "optimal_fiber_length": 0.04817055,
        "tendon_slack_length": 0.24085276,
        "pennation_angle_at_optimal": 0.43633231,
        "max_contraction_velocity": 10.0,
        "activation_time_constant": 0.015,
        "deactivation_time_constant": 0.060,
        "fiber_damping": 0.01,
        "passive_fiber_strain_at_one_norm_force": 0.6,
        "active_force_width_scale": 1.0,
        "tendon_strain_at_one_norm_force": 0.049,
        "activation_dynamics_smoothing": 0.1,
        "ignore_tendon_compliance": True,
        "ignore_passive_fiber_force": False,
        "min_control": 0.01,
        "max_control": 1.0,
        "path": NO_PATH,
    }
    params.update(overrides)
    return Muscle(**params)  # type: ignore[arg-type]


# -- curves ------------------------------------------------------------------------------


def test_active_force_length_peaks_at_one_at_optimal_length() -> None:
    assert mu.active_force_length(1.0) == pytest.approx(1.0, abs=1e-12)
    x = np.linspace(0.3, 1.8, 3001)
    f = mu.active_force_length(x)
    # Rising limb, plateau near 1, descending limb (De Groote 2016, supplement fig.).
    assert np.all(np.diff(f[x < 0.95]) > 0)
    assert np.all(np.diff(f[x > 1.1]) < 0)
    assert f.max() < 1.01
    assert 0.0 < f.min() < 0.1


def test_active_force_width_scale_stretches_about_optimal_length() -> None:
    x = np.linspace(0.4, 1.6, 25)
    scale = 1.7
    np.testing.assert_allclose(
        mu.active_force_length(1.0 + scale * (x - 1.0), scale),
        mu.active_force_length(x),
        rtol=1e-14,
    )


def test_force_velocity_passes_through_key_points() -> None:
    assert mu.force_velocity(0.0) == pytest.approx(1.0, abs=1e-12)
    assert mu.force_velocity(-1.0) == pytest.approx(0.0, abs=1e-12)
    # OpenSim documents a range of [0, 1.794] on [−1, 1].
    assert mu.force_velocity(1.0) == pytest.approx(1.794, abs=1e-3)
    v = np.linspace(-1.0, 1.0, 401)
    assert np.all(np.diff(mu.force_velocity(v)) > 0)


def test_passive_force_length_zero_at_min_length_and_one_at_reference_strain() -> None:
    for e0 in (0.6, 0.4):
        assert mu.passive_force_length(0.2, e0) == pytest.approx(0.0, abs=1e-15)
        assert mu.passive_force_length(1.0 + e0, e0) == pytest.approx(1.0, rel=1e-14)
    x = np.linspace(0.2, 1.8, 200)
    assert np.all(np.diff(mu.passive_force_length(x)) > 0)
    # OpenSim's offset curve: small but positive at the optimal length.
    assert 0.0 < mu.passive_force_length(1.0) < 0.02


# -- rigid tendon and fibre force --------------------------------------------------------


def test_rigid_tendon_pennation_geometry() -> None:
    m = make_muscle()
    l_mt = m.tendon_slack_length + m.optimal_fiber_length * np.linspace(0.5, 1.5, 11)

    def rigid(length: object, speed: float) -> tuple:
        return mu.fiber_kinematics(
            length,
            speed,
            m.optimal_fiber_length,
            m.tendon_slack_length,
            0.0,
            m.pennation_angle_at_optimal,
        )

    l_m, v_m, cos_a = rigid(l_mt, 0.3)
    width = m.optimal_fiber_length * np.sin(m.pennation_angle_at_optimal)
    np.testing.assert_allclose(l_m * cos_a, l_mt - m.tendon_slack_length, rtol=1e-14)
    np.testing.assert_allclose(l_m * np.sqrt(1 - cos_a**2), width, rtol=1e-12)
    # At the optimal fibre length the pennation angle is the optimal one.
    l_opt_mt = m.tendon_slack_length + m.optimal_fiber_length * np.cos(m.pennation_angle_at_optimal)
    l0, _, c0 = rigid(l_opt_mt, 0.0)
    assert l0 == pytest.approx(m.optimal_fiber_length, rel=1e-14)
    assert c0 == pytest.approx(np.cos(m.pennation_angle_at_optimal), rel=1e-14)
    # v_M is the time derivative of l_M: v_M / v_MT = dl_M/dl_MT.
    h = 1e-7
    lp, _, _ = rigid(l_mt + h, 0.0)
    lm, _, _ = rigid(l_mt - h, 0.0)
    np.testing.assert_allclose(v_m / 0.3, (lp - lm) / (2 * h), rtol=1e-7)


def test_isometric_force_at_optimal_length() -> None:
    m = make_muscle()
    l_mt = m.tendon_slack_length + m.optimal_fiber_length * np.cos(m.pennation_angle_at_optimal)
    st = mu.muscle_tendon_force(m, 1.0, l_mt, 0.0)
    expected = m.max_isometric_force * (1.0 + mu.passive_force_length(1.0))
    assert st.fiber.total == pytest.approx(expected, rel=1e-12)
    assert st.tendon_force == pytest.approx(
        expected * np.cos(m.pennation_angle_at_optimal), rel=1e-12
    )
    assert st.fiber.damping == 0.0


def test_fiber_damping_is_linear_in_normalised_velocity() -> None:
    m = make_muscle(pennation_angle_at_optimal=0.0)
    l_mt = m.tendon_slack_length + m.optimal_fiber_length
    v_max = m.max_contraction_velocity * m.optimal_fiber_length
    st = mu.muscle_tendon_force(m, 0.0, l_mt, -0.4 * v_max)
    assert st.fiber.active == 0.0
    assert st.fiber.damping == pytest.approx(
        -0.4 * m.fiber_damping * m.max_isometric_force, rel=1e-14
    )
    assert st.fiber.passive == pytest.approx(st.fiber.passive_elastic + st.fiber.damping)
    no_passive = mu.muscle_tendon_force(
        make_muscle(pennation_angle_at_optimal=0.0, ignore_passive_fiber_force=True),
        0.0,
        l_mt,
        -0.4 * v_max,
    )
    assert no_passive.fiber.passive_elastic == 0.0
    assert no_passive.fiber.total == pytest.approx(st.fiber.damping)


def test_tendon_state_is_required_exactly_for_a_compliant_tendon() -> None:
    with pytest.raises(ValueError, match="compliant tendon"):
        mu.muscle_tendon_force(make_muscle(ignore_tendon_compliance=False), 0.5, 0.3, 0.0)
    with pytest.raises(ValueError, match="rigid tendon"):
        mu.muscle_tendon_force(make_muscle(), 0.5, 0.3, 0.0, 0.4, 0.0)
    with pytest.raises(ValueError, match="strain"):
        mu.tendon_stiffness(0.0)


def test_tendon_curve_by_hand() -> None:
    """OpenSim's constants c1 = 0.2, c2 = 1, c3 = 0.2: zero force at the slack length,
    one at the strain ε₀, and k_T = ln((1 + c3)/c1)/ε₀ = ln 6/ε₀."""
    for strain in (0.049, 0.10):
        assert mu.tendon_stiffness(strain) == pytest.approx(np.log(6.0) / strain, rel=1e-15)
        assert mu.tendon_force_length(1.0, strain) == pytest.approx(0.0, abs=1e-15)
        assert mu.tendon_force_length(1.0 + strain, strain) == pytest.approx(1.0, rel=1e-14)
        # The tendon kinematics invert the curve, and their speed is its time derivative.
        forces = np.linspace(0.0, 1.5, 7)
        length, _ = mu.tendon_kinematics(forces, 0.0, 0.3, strain)
        np.testing.assert_allclose(mu.tendon_force_length(length / 0.3, strain), forces, atol=1e-14)
        h = 1e-6
        up, _ = mu.tendon_kinematics(forces + h, 0.0, 0.3, strain)
        down, _ = mu.tendon_kinematics(forces - h, 0.0, 0.3, strain)
        _, speed = mu.tendon_kinematics(forces, 2.0, 0.3, strain)
        np.testing.assert_allclose(speed, 2.0 * (up - down) / (2 * h), rtol=1e-7)


def test_compliant_tendon_equilibrium_by_hand() -> None:
    """At the tendon force that the fibre carries the residual is zero, and the tendon
    force is F_max F̃_T; the fibre takes the path length the tendon leaves it."""
    m = make_muscle(ignore_tendon_compliance=False, tendon_strain_at_one_norm_force=0.1)
    strain = 0.1
    ft = 0.6
    # l̃_T = ln((F̃_T + 0.2)/0.2)/k_T + 1, by hand.
    tendon_length = m.tendon_slack_length * (np.log((ft + 0.2) / 0.2) * strain / np.log(6.0) + 1.0)
    along = 0.9 * m.optimal_fiber_length * np.cos(m.pennation_angle_at_optimal)
    l_mt = tendon_length + along
    st = mu.muscle_tendon_force(m, 0.7, l_mt, 0.0, ft, 0.0)
    width = m.optimal_fiber_length * np.sin(m.pennation_angle_at_optimal)
    assert st.fiber_length == pytest.approx(np.hypot(along, width), rel=1e-13)
    assert st.tendon_force == pytest.approx(ft * m.max_isometric_force, rel=1e-15)
    expected = ft - st.fiber.total * along / np.hypot(along, width) / m.max_isometric_force
    assert st.equilibrium == pytest.approx(expected, abs=1e-14)
    # A tendon stretching at the path's own speed leaves the fibre isometric.
    k = np.log(6.0) / strain
    rate = 0.25
    v_t = m.tendon_slack_length * rate / (k * (ft + 0.2))
    moving = mu.muscle_tendon_force(m, 0.7, l_mt, v_t, ft, rate)
    assert moving.fiber_velocity == pytest.approx(0.0, abs=1e-15)
    assert moving.fiber.total == pytest.approx(st.fiber.total, rel=1e-14)


def test_muscle_force_finite_and_smooth_over_a_grid() -> None:
    m = make_muscle()
    lo = m.tendon_slack_length + 0.45 * m.optimal_fiber_length
    hi = m.tendon_slack_length + 1.7 * m.optimal_fiber_length
    v_max = m.max_contraction_velocity * m.optimal_fiber_length
    v_mt = np.linspace(-0.9 * v_max, 0.9 * v_max, 41)[:, None]

    def second_differences(n: int) -> np.ndarray:
        l_mt = np.linspace(lo, hi, n)[None, :]
        f = mu.muscle_tendon_force(m, 0.6, l_mt, v_mt).tendon_force
        assert np.all(np.isfinite(f))
        return np.abs(np.diff(f, 2, axis=1)).max(axis=1)

    # C² in length: halving the step divides second differences by 4 (a kink: by 2).
    ratio = second_differences(201) / second_differences(401)
    assert np.all((ratio > 3.9) & (ratio < 4.1))


def test_numpy_and_casadi_agree() -> None:
    m = make_muscle()
    x = ca.SX.sym("x", 3)
    st = mu.muscle_tendon_force(m, x[0], x[1], x[2])
    f = ca.Function("f", [x], [st.tendon_force, st.fiber_length, st.fiber_velocity])
    pt = [0.7, m.tendon_slack_length + 0.05, -0.1]
    num = mu.muscle_tendon_force(m, *pt)
    got = f(pt)
    assert float(got[0]) == pytest.approx(num.tendon_force, rel=1e-14)
    assert float(got[1]) == pytest.approx(num.fiber_length, rel=1e-14)
    assert float(got[2]) == pytest.approx(num.fiber_velocity, rel=1e-14)


@pytest.mark.parametrize("pennation", [0.0, 0.43633231])
def test_casadi_jacobian_matches_finite_differences(pennation: float) -> None:
    m = make_muscle(pennation_angle_at_optimal=pennation)
    x = ca.SX.sym("x", 3)  # activation, l_MT, v_MT
    st = mu.muscle_tendon_force(m, x[0], x[1], x[2])
    f = ca.Function("f", [x], [st.tendon_force])
    jac = ca.Function("j", [x], [ca.jacobian(st.tendon_force, x)])
    rng = np.random.default_rng(7)
    v_max = m.max_contraction_velocity * m.optimal_fiber_length
    for _ in range(20):
        pt = np.array(
            [
                rng.uniform(0.05, 1.0),
                m.tendon_slack_length + m.optimal_fiber_length * rng.uniform(0.6, 1.5),
                v_max * rng.uniform(-0.8, 0.8),
            ]
        )
        h = np.array([1e-6, 1e-7, 1e-6])
        fd = np.array(
            [
                (float(f(pt + h[k] * np.eye(3)[k])) - float(f(pt - h[k] * np.eye(3)[k])))
                / (2 * h[k])
                for k in range(3)
            ]
        )
        exact = np.array(jac(pt)).ravel()
        scale = np.maximum(np.abs(exact), 1e-3 * np.abs(exact).max())
        np.testing.assert_array_less(np.abs(fd - exact) / scale, 1e-5)


# -- activation dynamics and torques -----------------------------------------------------


def test_activation_dynamics_signs_and_time_constants() -> None:
    ta, td = 0.015, 0.060
    assert mu.activation_rate(0.8, 0.2, ta, td) > 0
    assert mu.activation_rate(0.2, 0.8, ta, td) < 0
    assert mu.activation_rate(0.4, 0.4, ta, td) == 0.0
    # A steep switch recovers the two first-order regimes (Raasch et al. 1997 scaling).
    a = 0.3
    up = mu.activation_rate(0.9, a, ta, td, smoothing=1e4)
    down = mu.activation_rate(0.01, a, ta, td, smoothing=1e4)
    assert up == pytest.approx((0.9 - a) / (ta * (0.5 + 1.5 * a)), rel=1e-12)
    assert down == pytest.approx((0.01 - a) * (0.5 + 1.5 * a) / td, rel=1e-12)
    # The published b = 0.1 leaves the switch nearly at its midpoint.
    mid = 0.5 / (ta * (0.5 + 1.5 * a)) + 0.5 * (0.5 + 1.5 * a) / td
    slow = mu.activation_rate(a + 1e-6, a, ta, td)
    assert slow / 1e-6 == pytest.approx(mid, rel=1e-6)
    m = make_muscle()
    assert mu.muscle_activation_rate(m, 0.9, a) == mu.activation_rate(0.9, a, ta, td, 0.1)


def test_joint_torques_numpy_and_casadi() -> None:
    forces = np.array([100.0, 250.0, 40.0])
    arms = np.array([[0.05, 0.0], [-0.02, 0.03], [0.0, -0.04]])
    tau = mu.joint_torques(forces, arms)
    np.testing.assert_allclose(tau, [100 * 0.05 - 250 * 0.02, 250 * 0.03 - 40 * 0.04], atol=1e-12)
    sym = mu.joint_torques(ca.DM(forces), ca.DM(arms))
    np.testing.assert_allclose(np.array(sym).ravel(), tau, atol=1e-12)


# -- OpenSim -----------------------------------------------------------------------------


@pytest.mark.opensim
def test_fiber_force_matches_opensim(model: Model) -> None:
    row = compare_fiber_force(model, DEFAULT_OSIM_PATH, 50, 0)
    print(
        f"\nfibre & tendon force: max {row.max_error:.2e}, rms {row.rms_error:.2e}, n {row.samples}"
    )
    assert row.passed, row


@pytest.mark.opensim
def test_fiber_state_matches_opensim(model: Model) -> None:
    a = muscle_arrays(model, DEFAULT_OSIM_PATH, 50, 1)
    np.testing.assert_allclose(a["ours.fiber_length"], a["theirs.fiber_length"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        a["ours.fiber_velocity"], a["theirs.fiber_velocity"], rtol=0, atol=1e-12
    )
    for k in ("active_fiber_force", "passive_fiber_force", "fiber_force", "tendon_force"):
        np.testing.assert_allclose(a[f"ours.{k}"], a[f"theirs.{k}"], rtol=1e-9, atol=1e-9)
