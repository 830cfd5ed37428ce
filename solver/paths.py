"""Muscle–tendon lengths, lengthening speeds and moment arms from the polynomial path fits.

For floats, numpy arrays and CasADi values alike (``q`` indexed by coordinate along its
first axis). The moment arm is the exact derivative of the fitted length,
``r_j = −∂l_MT/∂q_j`` (the OpenSim definition), so muscle torques and the length are
consistent by construction (PredSim's practice, Falisse et al. 2019).
"""

from __future__ import annotations

from typing import Any

from solver.model import Model, Muscle


def _monomial(q: list[Any], e: tuple[int, ...]) -> Any:
    out: Any = 1.0
    for qj, ej in zip(q, e, strict=True):
        if ej:
            out = out * qj**ej
    return out


def _crossed(model: Model, muscle: Muscle, q: Any) -> list[Any]:
    return [q[model.coordinate_index(n)] for n in muscle.path.coordinates]


def muscle_tendon_length(model: Model, muscle: Muscle, q: Any) -> Any:
    """Muscle–tendon length l_MT(q) [m]."""
    qc = _crossed(model, muscle, q)
    p = muscle.path
    return sum(c * _monomial(qc, e) for c, e in zip(p.coefficients, p.exponents, strict=True))


def moment_arms(model: Model, muscle: Muscle, q: Any) -> dict[str, Any]:
    """Moment arms −∂l_MT/∂q_j [m] about each crossed coordinate, by coordinate name."""
    qc = _crossed(model, muscle, q)
    p = muscle.path
    out = {}
    for j, name in enumerate(p.coordinates):
        d: Any = 0.0
        for c, e in zip(p.coefficients, p.exponents, strict=True):
            if e[j] == 0:
                continue
            lowered = tuple(ek - 1 if k == j else ek for k, ek in enumerate(e))
            d = d + c * e[j] * _monomial(qc, lowered)
        out[name] = -d
    return out


def lengthening_speed(model: Model, muscle: Muscle, q: Any, qdot: Any) -> Any:
    """dl_MT/dt = −Σ_j r_j q̇_j [m/s]."""
    arms = moment_arms(model, muscle, q)
    return -sum(r * qdot[model.coordinate_index(n)] for n, r in arms.items())
