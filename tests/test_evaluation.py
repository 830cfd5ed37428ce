"""From a gait cycle to scores: heel strike, assembly, sign conventions, round trip, CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from solver.sides import mirror_name
from solver.solution import (
    STANDARD_GRAVITY,
    GaitCycle,
    assemble_full_cycle,
    load,
    save,
)
from tuner.cli import main
from tuner.evaluation import (
    STANCE_LOAD_BW,
    NotAWalkError,
    evaluate,
    gait_descriptors,
    heel_strike_time,
    model_signals,
    plot_evaluation,
    predicted_curves,
    stance_spells,
)
from tuner.normative import NormativeSet, load_normative

COORDS = (
    "pelvis_tilt",
    "pelvis_tx",
    "pelvis_ty",
    "hip_flexion_l",
    "hip_flexion_r",
    "knee_angle_l",
    "knee_angle_r",
    "ankle_angle_l",
    "ankle_angle_r",
    "lumbar",
)
MUSCLES = tuple(
    f"{m}{side}"
    for side in ("_r", "_l")
    for m in (
        "hamstrings",
        "bifemsh",
        "glut_max",
        "iliopsoas",
        "rect_fem",
        "vasti",
        "gastroc",
        "soleus",
        "tib_ant",
    )
)
MASS = 62.0
G = STANDARD_GRAVITY


def _cycle(n: int, **overrides: np.ndarray | float | bool) -> GaitCycle:
    fields: dict[str, object] = {
        "time": np.linspace(0.0, 1.0, n),
        "coordinates": np.zeros((n, len(COORDS))),
        "coordinate_names": COORDS,
        "speeds": np.zeros((n, len(COORDS))),
        "grf_right": np.zeros((n, 2)),
        "grf_left": np.zeros((n, 2)),
        "joint_moments": np.zeros((n, len(COORDS))),
        "excitations": np.zeros((n, len(MUSCLES))),
        "muscle_names": MUSCLES,
        "body_mass_kg": MASS,
        "speed_m_s": 1.2,
    }
    fields.update(overrides)
    return GaitCycle(**fields)  # type: ignore[arg-type]


# ------------------------------------------------------------------ heel strike


def _trapezoid_grf(t: np.ndarray, onset: float, off: float, slope: float) -> np.ndarray:
    """0 in swing, rising at ``slope`` BW/s from ``onset`` to 1 BW, falling before ``off``."""
    phase = (t - onset) % 1.0
    duration = (off - onset) % 1.0
    rise = np.clip(slope * phase, 0.0, 1.0)
    fall = np.clip(slope * (duration - phase), 0.0, 1.0)
    return np.where(phase <= duration, np.minimum(rise, fall), 0.0)


def test_heel_strike_on_synthetic_grf() -> None:
    t = np.linspace(0.0, 1.0, 101)  # 10 ms samples
    f = _trapezoid_grf(t, onset=0.30, off=0.90, slope=5.0)
    # 0.02 BW is reached 0.02 / 5 s after the onset; the ramp is linear between samples.
    assert heel_strike_time(t, f, 0.02) == pytest.approx(0.304, abs=1e-12)
    assert heel_strike_time(t, f, 0.10) == pytest.approx(0.320, abs=1e-12)


def test_heel_strike_wraps_around_the_cycle_end() -> None:
    t = np.linspace(0.0, 1.0, 101)
    f = _trapezoid_grf(t, onset=0.99, off=0.60, slope=5.0)
    # The crossing lies between the last periodic sample (0.99 s) and the first (1.0 ≡ 0).
    assert heel_strike_time(t, f, 0.02) == pytest.approx(0.994, abs=1e-12)
    f = _trapezoid_grf(t, onset=0.0, off=0.60, slope=5.0)
    assert heel_strike_time(t, f, 0.02) == pytest.approx(0.004, abs=1e-12)


def test_heel_strike_ignores_a_bounce_in_stance() -> None:
    t = np.linspace(0.0, 1.0, 101)
    f = _trapezoid_grf(t, onset=0.30, off=0.90, slope=5.0)
    f[(t > 0.395) & (t < 0.425)] = 0.0  # foot bounces off for 3 samples after landing
    assert heel_strike_time(t, f, 0.02) == pytest.approx(0.304, abs=1e-12)
    # Stance across the cycle's end, the bounce's rise earlier in sample order than landing.
    f = _trapezoid_grf(t, onset=0.60, off=0.20, slope=5.0)
    f[(t > 0.045) & (t < 0.075)] = 0.0
    assert heel_strike_time(t, f, 0.02) == pytest.approx(0.604, abs=1e-12)


def test_heel_strike_needs_contact_and_swing() -> None:
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(NotAWalkError, match="never reaches"):
        heel_strike_time(t, np.zeros(11), 0.02)
    with pytest.raises(NotAWalkError, match="never falls below"):
        heel_strike_time(t, np.ones(11), 0.02)


def _graze(t: np.ndarray) -> np.ndarray:
    """A swing foot grazing the ground: 0.03 BW from 0.16 to 0.21 s, 10 ms ramps."""
    return np.clip(0.03 * np.minimum((t - 0.15) / 0.01, (0.22 - t) / 0.01), 0.0, 0.03)


# Non-uniform samples of one 1 s cycle, with the stance's kinks (0.30, 0.50, 0.70, 0.90 s)
# among them: the ramps are then linear between samples, and interpolated crossings exact.
_UNEVEN = np.unique(
    np.concatenate(
        [[0.0, 0.30, 0.50, 0.70, 0.90, 1.0], np.random.default_rng(11).uniform(0.0, 1.0, 120)]
    )
)
SLOPE = 5.0  # of the stance's ramps [BW/s]


def _grazing_foot(t: np.ndarray) -> np.ndarray:
    """Stance from 0.30 to 0.90 s, and in swing the graze."""
    return _trapezoid_grf(t, onset=0.30, off=0.90, slope=SLOPE) + _graze(t)


@pytest.mark.parametrize("threshold", [0.02, 0.03, 0.05])
def test_heel_strike_ignores_a_graze_in_swing(threshold: float) -> None:
    t = _UNEVEN
    # The graze reaches 0.02 BW (and 0.03) over several samples, and 0.25 s of swing precede
    # it but 0.08 s follow it: the first rise after the longest spell below the threshold
    # (the rule before issue 11) was the graze's, at ≈ 0.157 s.
    assert np.count_nonzero(_graze(t) >= 0.03) > 1
    hs = heel_strike_time(t, _grazing_foot(t), threshold)
    # The stance's ramp crosses the threshold threshold/SLOPE after its onset (≤ 10 ms).
    assert hs == pytest.approx(0.30 + threshold / SLOPE, abs=1e-12)


@pytest.mark.parametrize("threshold", [0.02, 0.05])
def test_stance_fraction_ignores_a_graze_in_swing(threshold: float) -> None:
    t = _UNEVEN
    fy = _grazing_foot(t)
    on, off = 0.30 + threshold / SLOPE, 0.90 - threshold / SLOPE
    assert stance_spells(t, fy, threshold) == pytest.approx(np.array([[on, off]]), abs=1e-12)
    grf = np.stack([np.zeros_like(t), fy * MASS * G], axis=1)
    g = gait_descriptors(_cycle(t.size, time=t, grf_right=grf), threshold)
    assert g.stance_fraction == pytest.approx(off - on, abs=1e-12)
    assert g.heel_strike_time_s == pytest.approx(on, abs=1e-12)


def test_stance_spell_across_the_cycle_end() -> None:
    t = np.linspace(0.0, 1.0, 101)
    f = _trapezoid_grf(t, onset=0.60, off=0.20, slope=5.0)
    assert stance_spells(t, f, 0.02) == pytest.approx(np.array([[0.604, 1.196]]), abs=1e-12)


def test_a_foot_that_only_grazes_never_lands() -> None:
    t = _UNEVEN
    with pytest.raises(NotAWalkError, match=f"never reaches {STANCE_LOAD_BW:g} BW"):
        heel_strike_time(t, _graze(t), 0.02)
    with pytest.raises(ValueError, match="contact threshold must lie in"):
        heel_strike_time(t, _grazing_foot(t), STANCE_LOAD_BW)


# ------------------------------------------------------------------ conventions


def _index(name: str) -> int:
    return COORDS.index(name)


def test_angle_signs_and_units_on_a_known_pose() -> None:
    q = np.zeros((3, len(COORDS)))
    q[:, _index("hip_flexion_r")] = math.radians(30.0)  # thigh forward
    q[:, _index("knee_angle_r")] = math.radians(-40.0)  # OpenSim: negative in flexion
    q[:, _index("ankle_angle_r")] = math.radians(10.0)  # toes up
    q[:, _index("pelvis_tilt")] = math.radians(5.0)  # front of the pelvis up: posterior
    grf = np.tile([-60.0, 620.0], (3, 1))  # braking, upward
    cycle = _cycle(3, coordinates=q, grf_right=grf)
    names = (
        "hip_flexion",
        "knee_flexion",
        "ankle_dorsiflexion",
        "pelvis_tilt_anterior",
        "grf_vertical",
        "grf_anterior_posterior",
    )
    got = model_signals(cycle, names)[0]
    want = [30.0, 40.0, 10.0, -5.0, 620.0 / (MASS * G), -60.0 / (MASS * G)]
    assert got == pytest.approx(want, rel=1e-12)


# Independent oracle for the moment signs: at rest the generalised force the muscles
# must supply equals ∂V/∂q, V the gravitational potential energy (Lagrange). A planar
# right leg hanging from a fixed pelvis, with the 2D_gait segment lengths.
FEMUR_L, TIBIA_L = 0.39690724592144699, 0.41569482537490499
M_THIGH, M_SHANK, M_FOOT = 7.8, 3.1, 1.2
FOOT_COM = np.array([0.10, -0.03])  # in the foot frame: anterior of the ankle


def _rot(theta: float, v: np.ndarray) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _potential(hip: float, knee: float, ankle: float) -> float:
    down = np.array([0.0, -1.0])
    knee_pos = _rot(hip, FEMUR_L * down)
    ankle_pos = knee_pos + _rot(hip + knee, TIBIA_L * down)
    y_thigh = _rot(hip, 0.5 * FEMUR_L * down)[1]
    y_shank = (knee_pos + _rot(hip + knee, 0.5 * TIBIA_L * down))[1]
    y_foot = (ankle_pos + _rot(hip + knee + ankle, FOOT_COM))[1]
    return float(G * (M_THIGH * y_thigh + M_SHANK * y_shank + M_FOOT * y_foot))


def _static_torques(hip: float, knee: float, ankle: float) -> np.ndarray:
    h = 1e-6
    q = np.array([hip, knee, ankle])
    tau = np.zeros(3)
    for k in range(3):
        dq = np.zeros(3)
        dq[k] = h
        tau[k] = (_potential(*(q + dq)) - _potential(*(q - dq))) / (2 * h)
    return tau


def _moments(hip: float, knee: float, ankle: float) -> dict[str, float]:
    tau = _static_torques(hip, knee, ankle)
    m = np.zeros((3, len(COORDS)))
    for k, name in enumerate(("hip_flexion_r", "knee_angle_r", "ankle_angle_r")):
        m[:, _index(name)] = tau[k]
    names = ("hip_extension_moment", "knee_extension_moment", "ankle_plantarflexion_moment")
    values = model_signals(_cycle(3, joint_moments=m), names)[0]
    return dict(zip(names, values.tolist(), strict=True))


def test_moment_signs_holding_the_leg_out_horizontally() -> None:
    # Thigh and shank held horizontally forward (hip flexed 90°, knee straight): the hip
    # flexors and the knee extensors hold the leg up against gravity.
    got = _moments(math.pi / 2, 0.0, 0.0)
    assert got["hip_extension_moment"] < 0
    assert got["knee_extension_moment"] > 0
    # Lever arms horizontal: shank COM at L/2, foot COM (rotated 90°) 0.03 m beyond the ankle.
    want_knee = G * (M_SHANK * TIBIA_L / 2 + M_FOOT * (TIBIA_L + 0.03)) / MASS
    assert got["knee_extension_moment"] == pytest.approx(want_knee, rel=1e-6)


def test_moment_sign_holding_the_foot_up() -> None:
    # Leg hanging, foot horizontal with its COM in front of the ankle: the dorsiflexors
    # hold it, i.e. a negative plantarflexor moment.
    got = _moments(0.0, 0.0, 0.0)
    assert got["ankle_plantarflexion_moment"] == pytest.approx(-G * M_FOOT * 0.10 / MASS, rel=1e-6)


def test_power_generated_when_moment_and_motion_agree() -> None:
    m = np.zeros((3, len(COORDS)))
    qd = np.zeros((3, len(COORDS)))
    m[:, _index("knee_angle_r")] = 31.0  # extensor
    qd[:, _index("knee_angle_r")] = 2.0  # extending: concentric
    m[:, _index("hip_flexion_r")] = -62.0  # extensor
    qd[:, _index("hip_flexion_r")] = 1.0  # flexing: eccentric
    got = model_signals(_cycle(3, joint_moments=m, speeds=qd), ("knee_power", "hip_power"))[0]
    assert got == pytest.approx([31.0 * 2.0 / MASS, -62.0 / MASS])


# ------------------------------------------------------------------ cycles from the norm


def _periodic(ns: NormativeSet, variable: str, phase: np.ndarray) -> np.ndarray:
    """The normative mean at ``phase`` [%] (periodic linear interpolation)."""
    return np.asarray(np.interp(phase % 100.0, ns.grid, ns.mean[ns.index(variable)]))


def _half_cycle_from_norm(
    ns: NormativeSet, start: float, shift: float = 0.0, n: int = 51, stride_s: float = 1.1
) -> GaitCycle:
    """Half cycle whose right leg follows the norm from ``start`` % and the left leg is
    50 % ahead; joint angles (not GRF) additionally delayed by ``shift`` %."""
    t = np.linspace(0.0, stride_s / 2, n)
    phase = start + 100.0 * t / stride_s
    q = np.zeros((n, len(COORDS)))
    tau = np.zeros((n, len(COORDS)))
    exc = np.zeros((n, len(MUSCLES)))
    grf = {}
    for side, ph in (("_r", phase), ("_l", phase + 50.0)):
        pa = ph - shift
        q[:, _index("hip_flexion" + side)] = np.radians(_periodic(ns, "hip_flexion", pa))
        q[:, _index("knee_angle" + side)] = -np.radians(_periodic(ns, "knee_flexion", pa))
        q[:, _index("ankle_angle" + side)] = np.radians(_periodic(ns, "ankle_dorsiflexion", pa))
        tau[:, _index("hip_flexion" + side)] = -MASS * _periodic(ns, "hip_extension_moment", ph)
        tau[:, _index("knee_angle" + side)] = MASS * _periodic(ns, "knee_extension_moment", ph)
        tau[:, _index("ankle_angle" + side)] = -MASS * _periodic(
            ns, "ankle_plantarflexion_moment", ph
        )
        grf[side] = (
            MASS
            * G
            * np.stack(
                [_periodic(ns, "grf_anterior_posterior", ph), _periodic(ns, "grf_vertical", ph)],
                axis=1,
            )
        )
        for muscle, variable in (
            ("hamstrings", "medial_hamstrings"),
            ("vasti", "vastus_lateralis"),
            ("glut_max", "gluteus_maximus"),
            ("rect_fem", "rectus_femoris"),
            ("gastroc", "gastrocnemius_medialis"),
            ("soleus", "soleus"),
            ("tib_ant", "tibialis_anterior"),
        ):
            exc[:, MUSCLES.index(muscle + side)] = 0.4 * _periodic(ns, variable, ph)
    # Pelvis tilt of a symmetric gait has half the stride as its period.
    pelvis = 0.5 * (
        _periodic(ns, "pelvis_tilt_anterior", phase)
        + _periodic(ns, "pelvis_tilt_anterior", phase + 50.0)
    )
    q[:, _index("pelvis_tilt")] = -np.radians(pelvis)
    q[:, _index("pelvis_tx")] = 1.25 * t
    q[:, _index("pelvis_ty")] = 0.95
    qd = np.asarray(np.gradient(q, t, axis=0))
    return _cycle(
        n,
        time=t,
        coordinates=q,
        speeds=qd,
        joint_moments=tau,
        excitations=exc,
        grf_right=grf["_r"],
        grf_left=grf["_l"],
        half_cycle=True,
        speed_m_s=1.25,
    )


def test_assemble_full_cycle_swaps_legs_and_advances() -> None:
    ns = load_normative()
    half = _half_cycle_from_norm(ns, start=30.0)
    full = assemble_full_cycle(half)
    n = half.time.size
    assert not full.half_cycle and full.time.size == 2 * n - 1
    assert full.duration_s == pytest.approx(2 * half.duration_s)
    k = n - 1  # first sample of the second half
    for name in COORDS:
        j, jm = COORDS.index(name), COORDS.index(mirror_name(name))
        want = half.coordinates[:, jm] + (
            half.coordinates[-1, j] - half.coordinates[0, j] if name == "pelvis_tx" else 0.0
        )
        assert np.allclose(full.coordinates[k:, j], want), name
    assert np.array_equal(full.grf_right[k:], half.grf_left)
    assert np.array_equal(
        full.excitations[k:, MUSCLES.index("soleus_r")],
        half.excitations[:, MUSCLES.index("soleus_l")],
    )
    assert full.coordinates[-1, 1] - full.coordinates[0, 1] == pytest.approx(1.25 * 1.1)
    with pytest.raises(ValueError, match="needs a half cycle"):
        assemble_full_cycle(full)


def test_round_trip_of_the_normative_data() -> None:
    """Normative angles in OpenSim convention → half cycle → full cycle → heel strike →
    mapping: the conventions must give the normative curves back."""
    ns = load_normative()
    metrics = evaluate(_half_cycle_from_norm(ns, start=30.0), ns)
    for variable in (
        "hip_flexion",
        "knee_flexion",
        "ankle_dorsiflexion",
        "grf_vertical",
        "grf_anterior_posterior",
        "hip_extension_moment",
        "knee_extension_moment",
        "ankle_plantarflexion_moment",
    ):
        score = metrics.variable(variable)
        assert score.r2 > 0.995, variable
        assert score.r2_cod > 0.99, variable
        assert score.rmse_sd is not None and score.rmse_sd < 0.08, variable
    for variable in ("rectus_femoris", "soleus", "tibialis_anterior", "medial_hamstrings"):
        # Scaled by 0.4 before: the peak scaling must undo it.
        assert metrics.variable(variable).r2_cod > 0.99, variable
    assert metrics.category("angles").r2 > 0.9
    g = metrics.gait
    assert g.stride_duration_s == pytest.approx(1.1)
    assert g.speed_m_s == pytest.approx(1.25)
    assert g.stride_length_m == pytest.approx(1.375)
    # Right heel strike: the norm reaches 0.02 BW just after its 0 %, which the half cycle
    # (starting at 30 %) passes 70 % of the stride later.
    assert g.heel_strike_time_s == pytest.approx(0.70 * 1.1, abs=0.01 * 1.1)
    # Stance of the norm: where its vertical GRF is ≥ 0.02 BW (SOURCES.md: foot off ≈ 59 %).
    assert 0.57 < g.stance_fraction < 0.63
    # Shape mode for the pelvis: predicted mean placed on the normative mean.
    k = ns.index("pelvis_tilt_anterior")
    curves = predicted_curves(assemble_full_cycle(_half_cycle_from_norm(ns, 30.0)), ns)
    assert curves.curve("pelvis_tilt_anterior").mean() == pytest.approx(ns.mean[k].mean())


def test_delayed_angles_score_like_numpy() -> None:
    ns = load_normative()
    metrics = evaluate(_half_cycle_from_norm(ns, start=10.0, shift=8.0, n=101), ns)
    k = ns.index("knee_flexion")
    # Heel strike is detected where the norm's GRF crosses 0.02 BW, just after its 0 %;
    # the half cycle started at 10 %, so the norm's phase at the detected instant is:
    hs_phase = 100.0 * metrics.gait.heel_strike_time_s / metrics.gait.stride_duration_s - 90.0
    assert 0.0 < hs_phase < 0.5
    delayed = _periodic(ns, "knee_flexion", ns.grid + hs_phase - 8.0)
    want = np.corrcoef(delayed, ns.mean[k])[0, 1] ** 2
    assert metrics.variable("knee_flexion").r2 == pytest.approx(want, abs=1e-3)
    assert metrics.variable("knee_flexion").r2 < 0.95


def test_fixed_pelvis_offset() -> None:
    ns = load_normative()
    full = assemble_full_cycle(_half_cycle_from_norm(ns, start=0.0))
    raw = predicted_curves(full, ns, pelvis_tilt_offset_deg=0.0).curve("pelvis_tilt_anterior")
    shifted = predicted_curves(full, ns, pelvis_tilt_offset_deg=11.0)
    assert np.allclose(shifted.curve("pelvis_tilt_anterior"), raw + 11.0)
    assert shifted.pelvis_tilt_offset_deg == 11.0


def test_pelvis_tilt_offset_is_reported_with_the_metrics() -> None:
    """Scored by shape, the pelvis tilt's absolute level is not in any R² or RMSE: the
    offset that aligned it (normative mean minus the predicted mean, in degrees) comes
    with the metrics, so that a tilt wandering off shows. Tilting the pelvis 0.1 rad
    further back (anterior tilt is −pelvis_tilt) moves it by 0.1 rad in degrees and
    leaves every R² as it was."""
    from dataclasses import replace

    ns = load_normative()
    half = _half_cycle_from_norm(ns, start=0.0)
    q = half.coordinates.copy()
    q[:, COORDS.index("pelvis_tilt")] += 0.1
    level, tilted = (
        evaluate(assemble_full_cycle(h), ns) for h in (half, replace(half, coordinates=q))
    )
    raw = predicted_curves(assemble_full_cycle(half), ns, pelvis_tilt_offset_deg=0.0)
    k = ns.index("pelvis_tilt_anterior")
    expected = float(np.mean(ns.mean[k]) - np.mean(raw.curve("pelvis_tilt_anterior")))
    assert level.pelvis_tilt_offset_deg == pytest.approx(expected, abs=1e-9)
    assert tilted.pelvis_tilt_offset_deg - level.pelvis_tilt_offset_deg == pytest.approx(
        math.degrees(0.1), abs=1e-9
    )
    assert tilted.as_flat_dict()["evaluation/pelvis_tilt_offset_deg"] == pytest.approx(
        tilted.pelvis_tilt_offset_deg
    )
    assert tilted.r2_overall == pytest.approx(level.r2_overall, abs=1e-12)


def test_missing_muscle_named() -> None:
    ns = load_normative()
    half = _half_cycle_from_norm(ns, start=0.0)
    keep = [i for i, m in enumerate(MUSCLES) if not m.startswith("soleus")]
    from dataclasses import replace

    bad = replace(
        half, excitations=half.excitations[:, keep], muscle_names=tuple(MUSCLES[i] for i in keep)
    )
    with pytest.raises(ValueError, match="no muscle 'soleus_r'"):
        evaluate(bad, ns)


# ------------------------------------------------------------------ metrics object, files


def test_flat_dict_and_table() -> None:
    ns = load_normative()
    metrics = evaluate(_half_cycle_from_norm(ns, start=30.0), ns)
    flat = metrics.as_flat_dict()
    assert all(isinstance(v, float) for v in flat.values())
    assert flat["r2/angles/knee_flexion"] == metrics.variable("knee_flexion").r2
    assert flat["r2/overall"] == metrics.r2_overall
    assert "rmse_sd/excitations" not in flat and "rmse_sd/excitations/soleus" not in flat
    assert flat["rmse_sd/overall"] == pytest.approx(
        np.mean([flat[f"rmse_sd/{c}"] for c in ("grf", "angles", "moments", "powers")])
    )
    assert flat["normative/speed_m_s"] == ns.speed_m_s
    table = metrics.table()
    assert len(table) == len(ns.variables) + len(metrics.categories) + 1
    assert list(table.columns[:3]) == ["level", "category", "variable"]


def test_save_load_lossless(tmp_path: Path) -> None:
    half = _half_cycle_from_norm(load_normative(), start=30.0)
    path = save(half, tmp_path / "cycle")
    assert path.suffix == ".npz"
    back = load(path)
    for name in (
        "time",
        "coordinates",
        "speeds",
        "grf_right",
        "grf_left",
        "joint_moments",
        "excitations",
    ):
        assert np.array_equal(getattr(back, name), getattr(half, name)), name
    assert back.coordinate_names == half.coordinate_names
    assert back.muscle_names == half.muscle_names
    assert (back.body_mass_kg, back.speed_m_s, back.half_cycle) == (MASS, 1.25, True)


def test_gait_cycle_validates_shapes() -> None:
    with pytest.raises(ValueError, match=r"grf_right: shape \(5, 3\)"):
        _cycle(5, grf_right=np.zeros((5, 3)))
    with pytest.raises(ValueError, match="strictly increasing"):
        _cycle(3, time=np.array([0.0, 0.5, 0.5]))


def test_cli_evaluate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = save(_half_cycle_from_norm(load_normative(), start=30.0), tmp_path / "c.npz")
    assert main(["evaluate", str(path), "--json"]) == 0
    flat = json.loads(capsys.readouterr().out)
    assert flat["r2/angles/hip_flexion"] > 0.99
    plot = tmp_path / "fig.png"
    assert (
        main(["evaluate", str(path), "--normative", "schwartz2008_free", "--plot", str(plot)]) == 0
    )
    out = capsys.readouterr().out
    assert "knee_flexion" in out and "overall" in out
    assert plot.stat().st_size > 10_000
    assert main(["evaluate", str(tmp_path / "absent.npz")]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["evaluate", str(path), "--plot", str(tmp_path / "fig.jpg")]) == 2


def test_plot_svg(tmp_path: Path) -> None:
    ns = load_normative()
    half = _half_cycle_from_norm(ns, start=30.0)
    metrics = evaluate(half, ns)
    out = plot_evaluation(half, ns, metrics, tmp_path / "fig.svg", also=[tmp_path / "fig.png"])
    text = out.read_text()
    assert text.count("R²") >= len(ns.variables)
    # The same drawing in the other format.
    assert (tmp_path / "fig.png").read_bytes().startswith(b"\x89PNG")
    with pytest.raises(ValueError, match=r"fig\.jpg"):
        plot_evaluation(half, ns, metrics, tmp_path / "a.png", also=[tmp_path / "fig.jpg"])
