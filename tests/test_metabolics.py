"""Metabolic rates: Bhargava 2004 (OpenSim's smoothed model) and smoothed Umberger 2010."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from solver import backend as bk
from solver import metabolics as me
from solver.check import DEFAULT_OSIM_PATH
from solver.check_forces import METABOLIC_FLOOR, compare_metabolics, metabolic_arrays
from solver.model import Model, Muscle, PathFit
from solver.muscles import active_force_length, fiber_forces

# soleus_r of 2D_gait.osim.
MUSCLE = Muscle(
    name="soleus_r",
    max_isometric_force=5137.0,
    optimal_fiber_length=0.04817055,
    tendon_slack_length=0.24085276,
    pennation_angle_at_optimal=0.43633231,
    max_contraction_velocity=10.0,
    activation_time_constant=0.015,
    deactivation_time_constant=0.060,
    fiber_damping=0.01,
    passive_fiber_strain_at_one_norm_force=0.6,
    active_force_width_scale=1.0,
    tendon_strain_at_one_norm_force=0.049,
    activation_dynamics_smoothing=0.1,
    ignore_tendon_compliance=True,
    ignore_passive_fiber_force=False,
    min_control=0.01,
    max_control=1.0,
    path=PathFit((), (), (), 0.0, 0.0, 0.0, 0.0),
)
L_OPT = MUSCLE.optimal_fiber_length
MASS = me.muscle_mass(MUSCLE)


def forces(a: object, norm_length: object, velocity: object) -> tuple[object, object]:
    """Active and total fibre force [N] at a fibre velocity [m/s]."""
    f = fiber_forces(
        a,
        norm_length,
        velocity / (MUSCLE.max_contraction_velocity * L_OPT),  # type: ignore[operator]
        MUSCLE.max_isometric_force,
        MUSCLE.fiber_damping,
    )
    return f.active, f.total


def bhargava(
    e: float, a: float, norm_length: float, v: float, **options: object
) -> me.MetabolicTerms:
    f_act, f_tot = forces(a, norm_length, v)
    opts = dataclasses.replace(me.Bhargava2004Options(), **options)  # type: ignore[arg-type]
    return me.bhargava2004_terms(MUSCLE, e, a, norm_length * L_OPT, v, f_act, f_tot, opts)


def umberger(e: float, a: float, norm_length: float, v: float) -> me.MetabolicTerms:
    f_act, f_tot = forces(a, norm_length, v)
    return me.umberger2010_terms(MUSCLE, e, a, norm_length * L_OPT, v, f_act, f_tot)


def test_muscle_mass_from_specific_tension_and_density() -> None:
    assert MASS == pytest.approx(5137.0 / 0.25e6 * 1059.7 * L_OPT, rel=1e-15)


def test_registry() -> None:
    assert set(me.METABOLIC_MODELS) == {
        "bhargava2004",
        "bhargava2004_huber",
        "bhargava2004_epigraph",
        "umberger2010",
    }
    assert me.metabolic_model("umberger2010") is me.umberger2010_rate
    # The epigraph reports OpenSim's smoothed rate; only it has floors.
    assert me.metabolic_model("bhargava2004_epigraph") is me.bhargava2004_rate
    assert set(me.EPIGRAPH_MODELS) == {"bhargava2004_epigraph"}
    assert me.is_epigraph("bhargava2004_epigraph") and not me.is_epigraph("bhargava2004")
    with pytest.raises(ValueError, match="bhargava2004"):
        me.metabolic_model("margaria1968")


# -- Bhargava 2004 -----------------------------------------------------------------------


def test_maintenance_length_dependence_nodes() -> None:
    x = np.array([-1.0, 0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 12.0])
    expected = [0.5, 0.5, 0.5, 0.5, 0.75, 1.0, 0.5, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(me.bhargava_fiber_length_dependence(x), expected, atol=1e-15)


def test_bhargava_isometric_full_excitation() -> None:
    t = bhargava(1.0, 1.0, 1.0, 0.0)
    # Recruitment at e = 1: u_s = r, u_f = 1 − r, with r = 0.5.
    assert t.activation == pytest.approx(MASS * (40 + 133) / 2, rel=1e-14)
    assert t.maintenance == pytest.approx(MASS * (74 + 111) / 2, rel=1e-14)
    assert abs(t.shortening) < 1e-9 and t.mechanical_work == 0.0
    assert t.total == pytest.approx(MASS * (40 + 133 + 74 + 111) / 2, rel=1e-12)


def test_bhargava_minimum_heat_rate_without_excitation() -> None:
    t = bhargava(0.0, 0.01, 1.0, 0.0)
    assert t.activation == 0.0 and t.maintenance == 0.0
    assert t.total == pytest.approx(MASS * 1.0, rel=1e-8)


def test_bhargava_shortening_and_lengthening() -> None:
    short = bhargava(0.6, 0.6, 1.0, -0.2, use_smoothing=False)
    f_act, f_tot = forces(0.6, 1.0, -0.2)
    # Shortening: heat 0.25 F_M |v| (Anderson 1999), positive work F_act |v|.
    assert short.shortening == pytest.approx(0.25 * f_tot * 0.2, rel=1e-12)
    assert short.mechanical_work == pytest.approx(f_act * 0.2, rel=1e-14)
    # OpenSim's velocity smoothing (10 s/m) is wide: 2 % off at 0.2 m/s, 1e-8 at 1 m/s.
    smooth = bhargava(0.6, 0.6, 1.0, -0.2).shortening
    assert smooth / short.shortening == pytest.approx(1 - (0.5 + 0.5 * np.tanh(-2.0)), rel=1e-12)
    fast = bhargava(0.6, 0.6, 1.0, -1.0)
    assert fast.shortening == pytest.approx(
        bhargava(0.6, 0.6, 1.0, -1.0, use_smoothing=False).shortening, rel=1e-8
    )
    # Fast lengthening: the negative work makes the total vanish (clamped at zero power).
    long = bhargava(0.6, 0.6, 1.0, 0.3)
    assert long.mechanical_work < -100.0
    assert abs(long.total) < 1e-6


def test_huber_ramp_pieces_and_convexity() -> None:
    b = 10.0
    # Zero below −1/(2b), x above 1/(2b), (b x + ½)²/(2b) between: values and slopes join.
    x = np.array([-1.0, -0.05, -0.02, 0.0, 0.03, 0.05, 0.7])
    expected = [0.0, 0.0, (b * -0.02 + 0.5) ** 2 / (2 * b), 0.0125, (0.8**2) / 20, 0.05, 0.7]
    np.testing.assert_allclose(bk.huber_ramp(x, b), expected, rtol=1e-14, atol=1e-15)
    sym = ca.SX.sym("x")
    ramp = bk.huber_ramp(sym, b)
    d1 = ca.Function("d1", [sym], [ca.gradient(ramp, sym)])
    d2 = ca.Function("d2", [sym], [ca.hessian(ramp, sym)[0]])
    for at, slope in [(-0.05, 0.0), (0.05, 1.0)]:
        assert float(d1(at - 1e-12)) == pytest.approx(slope, abs=1e-9)
        assert float(d1(at + 1e-12)) == pytest.approx(slope, abs=1e-9)
    grid = np.linspace(-1.0, 1.0, 2001)
    assert min(float(d2(g)) for g in grid) >= 0.0
    # The tanh blend x·σ(x) it replaces is concave beyond |x| ≈ 1.2/b.
    blend = sym * bk.smooth_step(sym, b)
    blend_d2 = ca.Function("b2", [sym], [ca.hessian(blend, sym)[0]])
    assert float(blend_d2(0.2)) < 0.0 and float(blend_d2(-0.2)) < 0.0


def test_bhargava_huber_differs_from_tanh_only_inside_the_switch_bands() -> None:
    # Far from every switch (fast shortening, heat well above 1 W/kg, positive total) the
    # two smoothings agree with the exact model; inside the velocity band they differ.
    args = (0.8, 0.8, 1.0, -0.8)
    exact = bhargava(*args, use_smoothing=False).total
    assert bhargava(*args, smoothing_type="huber").total == pytest.approx(exact, rel=1e-9)
    assert bhargava(*args).total == pytest.approx(exact, rel=1e-6)
    near = (0.8, 0.8, 1.0, -0.01)
    huber, tanh = bhargava(*near, smoothing_type="huber"), bhargava(*near)
    _, f_tot = forces(0.8, 1.0, -0.01)
    assert huber.shortening == pytest.approx(0.25 * f_tot * (10 * 0.01 + 0.5) ** 2 / 20, rel=1e-9)
    assert abs(huber.shortening - tanh.shortening) > 1.0
    with pytest.raises(ValueError, match="smoothing_type"):
        me.Bhargava2004Options(smoothing_type="sigmoid")


def test_bhargava_steep_smoothing_equals_opensims_exact_switches() -> None:
    steep = {"velocity_smoothing": 1e9, "power_smoothing": 1e9, "heat_rate_smoothing": 1e9}
    for args in [
        (0.8, 0.5, 0.9, -0.25),
        (0.3, 0.7, 1.2, 0.1),
        (0.05, 0.02, 1.1, -0.01),
        (1.0, 1.0, 0.7, 0.4),
        (0.0, 0.2, 1.3, 0.05),
    ]:
        for force_dependent in (False, True):
            for negative_work in (False, True):
                extra = {
                    "use_force_dependent_shortening_prop_constant": force_dependent,
                    "include_negative_mechanical_work": negative_work,
                }
                exact = bhargava(*args, use_smoothing=False, **extra).total
                for kind in me.SMOOTHING_TYPES:
                    smooth = bhargava(*args, **steep, smoothing_type=kind, **extra).total
                    assert smooth == pytest.approx(exact, rel=1e-9, abs=1e-9), (args, extra, kind)


def test_bhargava_force_dependent_shortening_constant() -> None:
    _, f_tot = forces(0.9, 1.0, -0.1)
    t = bhargava(
        0.9, 0.9, 1.0, -0.1, use_force_dependent_shortening_prop_constant=True, use_smoothing=False
    )
    f_iso = 0.9 * 1.0 * MUSCLE.max_isometric_force
    assert t.shortening == pytest.approx((0.16 * f_iso + 0.18 * f_tot) * 0.1, rel=1e-12)
    _, f_long = forces(0.9, 1.0, 0.1)
    t = bhargava(
        0.9,
        0.9,
        1.0,
        0.1,
        use_force_dependent_shortening_prop_constant=True,
        use_smoothing=False,
        forbid_negative_total_power=False,  # else the negative work raises the heat
    )
    assert t.shortening == pytest.approx(-0.157 * f_long * 0.1, rel=1e-12)


# -- Umberger 2010 -----------------------------------------------------------------------


def test_umberger_activation_maintenance() -> None:
    # Ascending limb, isometric, e = a = 1: (128 (1 − r) + 25) S per kg.
    assert umberger(1.0, 1.0, 0.9, 0.0).total == pytest.approx(MASS * 89.0 * 1.5, rel=1e-8)
    # A = e when e > a; A = (e + a)/2 when e < a; the heat scales with A^0.6.
    assert umberger(0.5, 0.2, 0.9, 0.0).activation == pytest.approx(
        MASS * 89.0 * 1.5 * 0.5**0.6, rel=1e-8
    )
    assert umberger(0.2, 0.6, 0.9, 0.0).activation == pytest.approx(
        MASS * 89.0 * 1.5 * 0.4**0.6, rel=1e-8
    )


def test_umberger_shortening_lengthening_and_work() -> None:
    v = L_OPT  # one optimal fibre length per second
    a = 0.5
    alpha_slow = 100.0 / (MUSCLE.max_contraction_velocity / 2.5)
    alpha_fast = 153.0 / MUSCLE.max_contraction_velocity
    short = umberger(a, a, 0.9, -v)
    assert short.shortening == pytest.approx(
        MASS * (alpha_slow + alpha_fast) / 2 * a**2 * 1.5, rel=1e-8
    )
    f_act, _ = forces(a, 0.9, -v)
    assert short.mechanical_work == pytest.approx(f_act * v, rel=1e-8)
    # Umberger 2010: lengthening heat 0.3 α_S,ST, no negative work.
    long = umberger(a, a, 0.9, v)
    assert long.shortening == pytest.approx(MASS * 0.3 * alpha_slow * a * 1.5, rel=1e-8)
    assert abs(long.mechanical_work) < 1e-8 * MASS
    # Descending limb: shortening heat scales with F_iso.
    desc = umberger(a, a, 1.3, -v)
    assert desc.shortening == pytest.approx(short.shortening * active_force_length(1.3), rel=1e-8)


def _state_grid(n_e: int, n_a: int, n_l: int, n_v: int) -> list[np.ndarray]:
    """Excitation 0…1, activation 0.01…1, normalised fibre length 0.5…1.6 and fibre
    velocity −0.4…0.4 m/s, every combination."""
    return np.meshgrid(
        np.linspace(0.0, 1.0, n_e),
        np.linspace(0.01, 1.0, n_a),
        np.linspace(0.5, 1.6, n_l),
        np.linspace(-0.4, 0.4, n_v),
        indexing="ij",
    )


def test_epigraph_floors_are_the_exact_switches_maximum() -> None:
    # max(E, 0, m + Ẇ) is the total with OpenSim's two switches on the total exact (here
    # near-exact: steepness 1e9) and its velocity switch smoothed as OpenSim's.
    e, a, norm_l, v = _state_grid(6, 6, 12, 21)
    f_act, f_tot = forces(a, norm_l, v)
    total, heat_floor = me.bhargava2004_epigraph_floors(
        MUSCLE, e, a, norm_l * L_OPT, v, f_act, f_tot
    )
    top = np.maximum(np.maximum(total, heat_floor), 0.0)
    sharp = me.bhargava2004_terms(
        MUSCLE,
        e,
        a,
        norm_l * L_OPT,
        v,
        f_act,
        f_tot,
        me.Bhargava2004Options(power_smoothing=1e9, heat_rate_smoothing=1e9),
    ).total
    assert np.max(np.abs(top - sharp)) < 1e-6
    # The smoothed total stays within a few hundredths of a watt of it.
    assert (
        np.max(np.abs(top - me.bhargava2004_rate(MUSCLE, e, a, norm_l * L_OPT, v, f_act, f_tot)))
        < 0.1
    )


def test_umberger_minimum_heat_rate() -> None:
    assert umberger(0.0, 1e-4, 0.9, 0.0).total == pytest.approx(MASS * 1.0, rel=1e-6)


# -- both --------------------------------------------------------------------------------


@pytest.mark.parametrize("key", sorted(me.METABOLIC_MODELS))
def test_finite_over_a_grid_and_never_negative(key: str) -> None:
    e, a, norm_l, v = _state_grid(11, 11, 23, 41)
    f_act, f_tot = forces(a, norm_l, v)
    rate = me.METABOLIC_MODELS[key](MUSCLE, e, a, norm_l * L_OPT, v, f_act, f_tot)
    assert np.all(np.isfinite(rate))
    # Zero power is enforced smoothly (a few hundredths of a watt of slack).
    assert rate.min() > -0.05


@pytest.mark.parametrize("key", sorted(me.METABOLIC_MODELS))
def test_casadi_matches_numpy_with_finite_gradients(key: str) -> None:
    x = ca.SX.sym("x", 6)  # e, a, l_M, v_M, F_act, F_M
    rate = me.METABOLIC_MODELS[key](MUSCLE, x[0], x[1], x[2], x[3], x[4], x[5])
    fun = ca.Function("f", [x], [rate, ca.gradient(rate, x)])
    rng = np.random.default_rng(11)
    for _ in range(20):
        e, a = rng.uniform(0.01, 1.0, 2)
        norm_l = rng.uniform(0.6, 1.5)
        v = rng.uniform(-0.3, 0.3)
        f_act, f_tot = forces(a, norm_l, v)
        pt = [e, a, norm_l * L_OPT, v, f_act, f_tot]
        value, grad = fun(pt)
        assert float(value) == pytest.approx(me.METABOLIC_MODELS[key](MUSCLE, *pt), rel=1e-13)
        assert np.all(np.isfinite(np.array(grad)))


# -- OpenSim -----------------------------------------------------------------------------


@pytest.mark.opensim
def test_bhargava_matches_opensim(model: Model) -> None:
    row = compare_metabolics(model, DEFAULT_OSIM_PATH, 50, 0)
    print(f"\nBhargava rate: max {row.max_error:.2e}, rms {row.rms_error:.2e}, n {row.samples}")
    assert row.passed, row


@pytest.mark.opensim
def test_bhargava_huber_matches_opensim(model: Model) -> None:
    row = compare_metabolics(model, DEFAULT_OSIM_PATH, 50, 0, "huber")
    assert row.passed, row
    # The two smoothings differ by watts on these states, so the row tells them apart.
    a = metabolic_arrays(model, DEFAULT_OSIM_PATH, 50, 0, "huber")
    assert np.abs(a["ours"] - a["theirs"]).max() < 1e-9
    tanh = metabolic_arrays(model, DEFAULT_OSIM_PATH, 50, 0)
    assert np.abs(a["theirs"] - tanh["theirs"]).max() > 1.0


@pytest.mark.opensim
def test_bhargava_zero_rates_match_opensim(model: Model) -> None:
    # Where eccentric work cancels the heat, OpenSim's rate is ~0 W and the relative row
    # leaves it out: compare those absolutely.
    a = metabolic_arrays(model, DEFAULT_OSIM_PATH, 50, 3)
    small = np.abs(a["theirs"]) <= METABOLIC_FLOOR
    assert small.sum() > 0
    assert np.abs(a["ours"][small] - a["theirs"][small]).max() < 1e-9
