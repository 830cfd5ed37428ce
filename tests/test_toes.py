"""The toe-joint model option (``gait2d_toes``): at ``mtp_angle = 0`` it is the published
model, its spring is OpenSim's, and its files are what the scripts derive."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from derived import check_derivation, check_import_and_opensim
from test_node import _point

from solver.model import BUILTIN_MODELS, load_model
from solver.node import node_function
from solver.skeleton import spring_torque

ROOT = Path(__file__).resolve().parents[1]
TOES_OSIM = ROOT / "solver" / "models" / "2D_gait_toes.osim"


def test_toes_at_zero_are_the_published_model() -> None:
    """With the toes straight and still, every node output of the toes model equals the
    published model's (the independent oracle: the model the toes were freed from), and
    its mtp residual is the toes' own inverse dynamics, which the published model lacks."""
    published = load_model(BUILTIN_MODELS["gait2d"])
    toes = load_model(BUILTIN_MODELS["gait2d_toes"])
    extra = [n for n in toes.coordinate_names if n not in published.coordinate_names]
    assert extra == ["mtp_angle_l", "mtp_angle_r"]
    assert toes.mass == pytest.approx(published.mass, rel=1e-12)
    f_pub, f_toes = node_function(published), node_function(toes)
    index = [toes.coordinate_index(n) for n in published.coordinate_names]
    rng = np.random.default_rng(5)
    pushed = 0.0
    for _ in range(20):
        p = _point(published, rng)
        # One foot on the ground, so that the forefoot spheres (now on the toes) push.
        p["q"][published.coordinate_index("pelvis_ty")] = 0.93
        t = dict(p)
        for key in ("q", "qdot", "qddot"):
            t[key] = np.zeros(len(toes.coordinates))
            t[key][index] = p[key]
        out_p, out_t = f_pub(**p), f_toes(**t)
        for key in ("grf", "head_acc", "metabolic", "sphere_gap", "muscle_force"):
            np.testing.assert_allclose(
                np.asarray(out_t[key]), np.asarray(out_p[key]), rtol=1e-10, atol=1e-8
            )
        res_p = np.asarray(out_p["residual"]).ravel()
        res_t = np.asarray(out_t["residual"]).ravel()
        np.testing.assert_allclose(res_t[index], res_p, rtol=1e-9, atol=1e-7)
        pushed = max(pushed, float(np.max(np.abs(np.asarray(out_p["grf"])))))
    assert pushed > 100.0  # the contact was exercised, not only the swing


def test_the_toe_springs_act_on_the_mtp_residual() -> None:
    """With the toes bent and moving, the node's mtp residual is that of the same model
    without springs minus each spring's torque, and no other residual moves."""
    import dataclasses

    toes = load_model(BUILTIN_MODELS["gait2d_toes"])
    bare = dataclasses.replace(toes, springs=())
    p = _point(toes, np.random.default_rng(8))
    mtp = [toes.coordinate_index(k.coordinate) for k in toes.springs]
    p["q"][mtp] = [0.4, -0.2]
    p["qdot"][mtp] = [3.0, -1.0]
    with_springs = np.asarray(node_function(toes)(**p)["residual"]).ravel()
    without = np.asarray(node_function(bare)(**p)["residual"]).ravel()
    expected = without.copy()
    for k, j in zip(toes.springs, mtp, strict=True):
        expected[j] -= spring_torque(k, p["q"][j], p["qdot"][j])
    np.testing.assert_allclose(with_springs, expected, rtol=1e-12, atol=1e-10)
    assert np.all(np.abs(with_springs[mtp] - without[mtp]) > 1.0)


def test_spring_torque_is_hookes_law() -> None:
    toes = load_model(BUILTIN_MODELS["gait2d_toes"])
    spring = next(k for k in toes.springs if k.coordinate == "mtp_angle_r")
    # −k (q − q₀) − c q̇ by hand: k 25 N·m/rad, c 0.03 N·m·s/rad, q₀ 0.
    assert spring_torque(spring, 0.2, -1.5) == pytest.approx(-25.0 * 0.2 + 0.03 * 1.5)
    assert {k.coordinate for k in toes.springs} == {"mtp_angle_r", "mtp_angle_l"}


def test_derivation_reproduces_the_committed_osim(tmp_path: Path) -> None:
    out = check_derivation(
        tmp_path,
        "derive_toe_model.py",
        TOES_OSIM,
        ["--stiffness", "0"],
        "--stiffness must be positive",
    )
    root = ET.parse(out).getroot()
    pins = [j.get("name") for j in root.iter("PinJoint")]
    assert {"mtp_r", "mtp_l"} <= set(pins) and not list(root.iter("WeldJoint"))[2:]


@pytest.mark.opensim
def test_toes_model_reproduces_the_committed_file_and_opensim() -> None:
    check_import_and_opensim(TOES_OSIM, BUILTIN_MODELS["gait2d_toes"], "coordinate spring torque")


def test_ankle_study_refuses_toe_springs_on_a_model_without_them() -> None:
    ankle = str(ROOT / "studies" / "ankle.py")
    run = subprocess.run(
        [sys.executable, ankle, "--model=gait2d", "--toe-stiffness=10"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2
    assert "model gait2d has no toe springs" in run.stderr
