"""The node function: CasADi Jacobians of the muscle torques and the whole residual agree
with central finite differences; the residual is the one the parts imply."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from solver import paths, skeleton
from solver.model import BUILTIN_MODELS, Model, load_model
from solver.node import INPUTS, node_function


def _point(model: Model, rng: np.random.Generator) -> dict[str, np.ndarray]:
    q = np.array([rng.uniform(*c.working_range) for c in model.coordinates])
    # Feet well above the ground: away from the friction law's kink at the transition
    # velocity, where finite differences are meaningless.
    q[model.coordinate_index("pelvis_ty")] = 1.2
    return {
        "q": q,
        "qdot": rng.uniform(-2, 2, len(q)),
        "qddot": rng.uniform(-20, 20, len(q)),
        "a": rng.uniform(0.05, 0.9, len(model.muscles)),
        "e": rng.uniform(0.05, 0.9, len(model.muscles)),
        "tau_act": rng.uniform(-50, 50, len(model.actuators)),
        # Compliant tendons (none in the published model): forces and rates in walking's
        # range.
        "ft": rng.uniform(0.05, 1.0, len(model.compliant_muscle_names)),
        "dft": rng.uniform(-5, 5, len(model.compliant_muscle_names)),
    }


@pytest.mark.parametrize("name", ["gait2d", "gait2d_achilles"])
def test_jacobians_match_central_differences(name: str) -> None:
    model = load_model(BUILTIN_MODELS[name])
    f = node_function(model)
    sizes = [f.size1_in(i) for i in range(f.n_in())]
    x = ca.SX.sym("x", sum(sizes))
    parts = ca.vertsplit(x, np.cumsum([0, *sizes]).tolist())
    out = f(*parts)
    residual, moments = out[0], out[8]
    fun = ca.Function("rm", [x], [ca.vertcat(residual, moments)])
    jac = ca.Function("jrm", [x], [ca.jacobian(ca.vertcat(residual, moments), x)])
    rng = np.random.default_rng(12)
    for _ in range(3):
        p = _point(model, rng)
        xv = np.concatenate([p[k] for k in INPUTS])
        exact = np.asarray(jac(xv))
        h = 1e-6
        fd = np.column_stack(
            [
                (np.asarray(fun(xv + h * e)) - np.asarray(fun(xv - h * e))).ravel() / (2 * h)
                for e in np.eye(xv.size)
            ]
        )
        scale = np.maximum(np.abs(exact), 1.0)
        assert np.max(np.abs(exact - fd) / scale) < 1e-5


def test_muscle_moments_are_force_times_moment_arm(model: Model) -> None:
    """Hand-assembled τ_j = Σ r_ij F_i (+ actuator, + knee limit) equals the node's output."""
    f = node_function(model)
    p = _point(model, np.random.default_rng(3))
    out = f(**p)
    forces = np.asarray(out["muscle_force"]).ravel()
    expected = np.zeros(len(model.coordinates))
    for i, m in enumerate(model.muscles):
        for name, r in paths.moment_arms(model, m, p["q"]).items():
            expected[model.coordinate_index(name)] += r * forces[i]
    for k, act in enumerate(model.actuators):
        expected[model.coordinate_index(act.coordinate)] += p["tau_act"][k]
    for name in ("knee_angle_r", "knee_angle_l"):
        j = model.coordinate_index(name)
        expected[j] += skeleton.knee_limit_torque(model, p["q"][j], p["qdot"][j])
    np.testing.assert_allclose(np.asarray(out["moments"]).ravel(), expected, rtol=1e-10, atol=1e-9)
    # In the air (no contact), the residual is the bare inverse dynamics minus these moments.
    tau = skeleton.stack(skeleton.inverse_dynamics(model, p["q"], p["qdot"], p["qddot"]))
    np.testing.assert_allclose(
        np.asarray(out["residual"]).ravel(), tau - expected, rtol=1e-8, atol=1e-6
    )
