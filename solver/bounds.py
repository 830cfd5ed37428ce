"""Bounds and scales of the NLP's variables (SI units).

Coordinates are bounded by the model's working ranges: the muscle path fits are valid
there and nowhere else. Every other bound is far wider than walking needs; the scales are
the variables' typical sizes in walking, so that the NLP sees each variable O(1).
"""

from __future__ import annotations

import math

import numpy as np

from solver.model import Model

SPEED_BOUNDS_M_S = (0.4, 2.5)
DURATION_BOUNDS_S = (0.2, 1.2)
ROT_SPEED_MAX = 20.0
TRANS_SPEED_BOUNDS = {"pelvis_tx": (0.0, 4.0), "pelvis_ty": (-2.0, 2.0)}
ROT_ACC_MAX = 800.0
TRANS_ACC_MAX = 80.0
#: A compliant tendon's normalised force F̃_T [-] (its curve's domain starts at −0.2; a
#: tendon does not push) and its rate [1/s] (De Groote et al. 2016, Ann Biomed Eng, bound
#: and scale it alike).
TENDON_FORCE_BOUNDS = (0.0, 5.0)
TENDON_FORCE_RATE_MAX = 100.0
TENDON_FORCE_RATE_SCALE = 10.0
#: A muscle's metabolic slack t [W] (an epigraph ``cot``): at least 0 (the total rate's
#: floor); the upper bound, far above any muscle's rate in walking, keeps it finite; its
#: scale is of the order of a muscle's rate in walking.
EPIGRAPH_BOUNDS_W = (0.0, 1e4)
EPIGRAPH_SCALE_W = 10.0


def variable_bounds(
    model: Model, epigraph: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Lower/upper bounds of the states (q, q̇, a, F̃_T) and the controls (e, τ_act, q̈,
    dF̃_T/dt, and with ``epigraph`` each muscle's metabolic slack t) [SI]."""
    q_lo, q_hi, v_lo, v_hi, acc = [], [], [], [], []
    for c in model.coordinates:
        lo, hi = c.working_range
        if c.name == "pelvis_tx":
            lo, hi = 0.0, SPEED_BOUNDS_M_S[1] * DURATION_BOUNDS_S[1]
        q_lo.append(lo)
        q_hi.append(hi)
        if c.kind == "rotational":
            v_lo.append(-ROT_SPEED_MAX)
            v_hi.append(ROT_SPEED_MAX)
            acc.append(ROT_ACC_MAX)
        else:
            lo_v, hi_v = TRANS_SPEED_BOUNDS.get(c.name, (-2.0, 2.0))
            v_lo.append(lo_v)
            v_hi.append(hi_v)
            acc.append(TRANS_ACC_MAX)
    a_lo = [m.min_control for m in model.muscles]
    a_hi = [m.max_control for m in model.muscles]
    t_lo = [a.min_control * a.optimal_force for a in model.actuators]
    t_hi = [a.max_control * a.optimal_force for a in model.actuators]
    n_ft = len(model.compliant_muscle_names)
    f_lo, f_hi = [TENDON_FORCE_BOUNDS[0]] * n_ft, [TENDON_FORCE_BOUNDS[1]] * n_ft
    r_hi = [TENDON_FORCE_RATE_MAX] * n_ft
    x_lo = np.array(q_lo + v_lo + a_lo + f_lo)
    x_hi = np.array(q_hi + v_hi + a_hi + f_hi)
    n_epi = len(model.muscles) if epigraph else 0
    e_lo, e_hi = [EPIGRAPH_BOUNDS_W[0]] * n_epi, [EPIGRAPH_BOUNDS_W[1]] * n_epi
    u_lo = np.array(a_lo + t_lo + [-a for a in acc] + [-r for r in r_hi] + e_lo)
    u_hi = np.array(a_hi + t_hi + acc + r_hi + e_hi)
    return x_lo, x_hi, u_lo, u_hi


def scales(model: Model, epigraph: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Typical magnitudes of the states and the controls [SI]: the NLP sees each variable
    divided by its scale, so that all are O(1) in walking (bounds are far wider than
    typical values). ``epigraph``: with the metabolic slacks, last among the controls."""
    rot = np.array([c.kind == "rotational" for c in model.coordinates])
    q = np.ones(len(rot))
    qdot = np.where(rot, 5.0, 1.0)
    qddot = np.where(rot, 50.0, 10.0)
    act = np.ones(len(model.muscles))
    tau = np.full(len(model.actuators), 50.0)
    n_ft = len(model.compliant_muscle_names)
    ft, dft = np.ones(n_ft), np.full(n_ft, TENDON_FORCE_RATE_SCALE)
    epi = np.full(len(model.muscles) if epigraph else 0, EPIGRAPH_SCALE_W)
    return np.concatenate([q, qdot, act, ft]), np.concatenate([act, tau, qddot, dft, epi])


def check_speed(speed_m_s: float) -> float:
    """Validate an imposed speed [m/s]."""
    lo, hi = SPEED_BOUNDS_M_S
    if not (
        isinstance(speed_m_s, (int, float)) and math.isfinite(speed_m_s) and lo <= speed_m_s <= hi
    ):
        raise ValueError(f"speed must be within {lo}–{hi} m/s, got {speed_m_s!r}")
    return float(speed_m_s)
