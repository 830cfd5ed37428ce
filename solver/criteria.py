"""The cost-function criteria of Veerkamp et al. 2021 (J Biomech, §2.3), one key each.

Every criterion is an integral over the simulated half cycle of a per-point integrand, and
most are divided by the distance travelled, as the paper defines them:

- ``cot``: ∫ Σ_m Ė_m dt / (mass · distance) [J/(kg·m)] — metabolic cost of transport;
- ``muscle_activity``: ∫ Σ_m a_m² dt / distance [s/m] — MusAct;

The model's ideal torque actuators (the lumbar one) count as muscles would: their
absolute mechanical power divided by the muscle efficiency :data:`ACTUATOR_EFFICIENCY`
is metabolic power in ``cot``, and (τ/τ_max)² an activation in ``muscle_activity``.
Without this an ideal actuator is a free source of energy, and the optimum walks on the
lumbar torque.

- ``head_stability``: ∫ (|a_x| + |a_y|) dt / distance [1/s] — HeadStab, the head
  point's acceleration;
- ``impact``: ∫ Σ (|dGRF_x/dt| + |dGRF_y/dt|) (both feet) dt / distance [N/m] —
  FGImpact, the GRF yank;
- ``knee_ligament``: ∫ (|τ_limit,r| + |τ_limit,l|) dt [N·m·s] — KneeExt, not divided
  by distance (the paper's formula);
- ``tracking``: (1/T) ∫ Σ_v W_v (y_v − ȳ_v)² dt [-] — ExpTrack, the squared errors
  normalised by the data's SD as in eq. 4 of *Simulation of gait using a 3D
  musculoskeletal model* (a conference abstract of Ackermann and van den Bogert's
  group), with W_v = 1/(σ_v² n_category) supplied with the targets.

Each criterion is declared once, in :data:`REGISTRY` (:class:`Criterion`: key,
integrand, normalisation, typical size, smoothing, unit, source); :data:`CRITERIA`,
:data:`TYPICAL`, :data:`SMOOTH_ABS`, :func:`integrands` and :func:`criterion_values`
derive from it, and the NLP's parameters hold one weight per entry, in its order.

|x| is smoothed as √(x² + ε²) − ε with ε in the quantity's unit (:data:`SMOOTH_ABS`):
zero where x is, so that each criterion measures its quantity, not its smoothing. With
√(x² + ε²) alone, a floor of ε per smoothed term would remain: ``head_stability``
optimised alone sits on 2ε/v (its two head accelerations at zero: the pelvis glides the
head at constant velocity) and ``impact`` alone is mostly its floor 4ε/v;
``knee_ligament``, not divided by distance, would reward shorter cycles. At an imposed
speed the floor is a constant of each criterion, so taking it off leaves every optimum
where it was and changes what the values say: each criterion's normalising value (a
reference walk's, or its own alone) and its share in a combination.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

#: Efficiency of positive and negative work of an ideal actuator counted as muscle
#: (Umberger et al. 2003 take 0.25 as the efficiency of muscle in walking).
ACTUATOR_EFFICIENCY = 0.25

#: Weight of the fixed regularisation: mean over the cycle of Σ e² + Σ (q̈ / 100 s⁻²)² +
#: Σ (τ_act / τ_max)², plus the squared excitation changes between consecutive points,
#: each over its gap (:func:`solver.problem.excitation_chatter`), relative to the scaled
#: objective (Σ wᵢJᵢ / Σ wᵢsᵢ ≈ 1, see
#: :data:`TYPICAL`). It keeps redundant muscles and the torque actuator determinate when
#: the weighted criteria ignore them; it is reported in the objective's units.
REGULARISATION_WEIGHT = 1e-3

#: What a criterion's integral is divided by: the distance travelled, the half cycle's
#: duration, or nothing.
NORMALISATIONS = ("distance", "duration", "none")

#: The paper every criterion but ``cot``'s actuator term and ``tracking``'s targets follows.
VEERKAMP_2021 = "Veerkamp et al. 2021, J Biomech, §2.3"


@dataclass(frozen=True)
class PointInputs:
    """What the integrands read at the points, one column per point.

    Attributes
    ----------
    out : the node function's outputs (:func:`solver.node.node_function`).
    a : activations [n_m × n_points].
    actuator_effort : τ/τ_max of each actuator [n_act × n_points].
    tracked : the tracked quantities y [n_track × n_points].
    target_mean, target_weight : ȳ and W [n_track × n_points].
    body_mass : [kg].
    """

    out: dict[str, Any]
    a: Any
    actuator_effort: Any
    tracked: Any
    target_mean: Any
    target_weight: Any
    body_mass: float


@dataclass(frozen=True)
class Criterion:
    """One cost-function criterion, declared once.

    Attributes
    ----------
    key : its name in weights, studies and reports.
    integrand : its per-point row of values [1 × n_points] from the inputs and ε
        (:attr:`smoothing`); use :meth:`row`.
    normalisation : what its integral is divided by (:data:`NORMALISATIONS`).
    typical : its typical size in walking (the model's solutions at 1.2 m/s), in
        :attr:`unit`; used only to scale the NLP's objective to O(1): IPOPT minimises
        Σ wᵢJᵢ / Σ wᵢsᵢ.
    smoothing : ε of its smoothed absolute values (:func:`smooth_abs`), in the unit of the
        smoothed quantity; 0 when it smooths none.
    unit : the unit of its value.
    source : the paper that defines it (author, year, venue, section).
    """

    key: str
    integrand: Callable[[PointInputs, float], Any]
    normalisation: str
    typical: float
    smoothing: float
    unit: str
    source: str

    def __post_init__(self) -> None:
        if self.normalisation not in NORMALISATIONS:
            raise ValueError(f"normalisation must be one of {NORMALISATIONS}")

    def row(self, inputs: PointInputs) -> Any:
        """The integrand at every point [1 × n_points]."""
        return self.integrand(inputs, self.smoothing)


def smooth_abs(x: Any, eps: float) -> Any:
    """|x| smoothed without a floor: √(x² + ε²) − ε, zero at x = 0, |x| − ε far from it.

    Parameters
    ----------
    x : values (NumPy array or CasADi expression), in any unit.
    eps : ε, in the unit of ``x``: the half-width of the quadratic region around 0.
    """
    if isinstance(x, np.ndarray):
        return np.sqrt(x**2 + eps**2) - eps
    return ca.sqrt(x**2 + eps**2) - eps


def _colsum(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.sum(axis=0, keepdims=True)
    return ca.sum1(x)


def _cot(x: PointInputs, eps: float) -> Any:
    """Σ_m Ė_m + Σ |P_act| / efficiency, per body mass [W/kg]; ε in W."""
    return (
        _colsum(x.out["metabolic"])
        + _colsum(smooth_abs(x.out["actuator_power"], eps)) / ACTUATOR_EFFICIENCY
    ) / x.body_mass


def _muscle_activity(x: PointInputs, eps: float) -> Any:
    """Σ_m a_m² + Σ (τ/τ_max)² [-]."""
    return _colsum(x.a**2) + _colsum(x.actuator_effort**2)


def _head_stability(x: PointInputs, eps: float) -> Any:
    """|a_x| + |a_y| of the head point [m/s²]; ε in m/s²."""
    return _colsum(smooth_abs(x.out["head_acc"], eps))


def _impact(x: PointInputs, eps: float) -> Any:
    """Σ |dGRF/dt| over both feet's components [N/s]; ε in N/s."""
    return _colsum(smooth_abs(x.out["grf_rate"], eps))


def _knee_ligament(x: PointInputs, eps: float) -> Any:
    """|τ_limit,r| + |τ_limit,l| [N·m]; ε in N·m."""
    return _colsum(smooth_abs(x.out["knee_limit"], eps))


def _tracking(x: PointInputs, eps: float) -> Any:
    """Σ_v W_v (y_v − ȳ_v)² [-]."""
    return _colsum(x.target_weight * (x.tracked - x.target_mean) ** 2)


#: Every criterion, in the order of their weights in the NLP's parameters.
REGISTRY: tuple[Criterion, ...] = (
    Criterion(
        key="cot",
        integrand=_cot,
        normalisation="distance",
        typical=2.0,
        smoothing=0.1,
        unit="J/(kg·m)",
        source=f"{VEERKAMP_2021} (CoT); metabolic models: solver.metabolics",
    ),
    Criterion(
        key="muscle_activity",
        integrand=_muscle_activity,
        normalisation="distance",
        typical=0.1,
        smoothing=0.0,
        unit="s/m",
        source=f"{VEERKAMP_2021} (MusAct)",
    ),
    Criterion(
        key="head_stability",
        integrand=_head_stability,
        normalisation="distance",
        typical=3.0,
        smoothing=0.1,
        unit="1/s",
        source=f"{VEERKAMP_2021} (HeadStab)",
    ),
    Criterion(
        key="impact",
        integrand=_impact,
        normalisation="distance",
        typical=1e4,
        smoothing=1000.0,
        unit="N/m",
        source=f"{VEERKAMP_2021} (FGImpact)",
    ),
    Criterion(
        key="knee_ligament",
        integrand=_knee_ligament,
        normalisation="none",
        typical=1.0,
        # The knee limit torque changes sign only where its damper outweighs its spring:
        # a much smaller ε makes that a kink IPOPT cycles on.
        smoothing=0.1,
        unit="N·m·s",
        source=f"{VEERKAMP_2021} (KneeExt)",
    ),
    Criterion(
        key="tracking",
        integrand=_tracking,
        normalisation="duration",
        typical=1.0,
        smoothing=0.0,
        unit="-",
        source=f"{VEERKAMP_2021} (ExpTrack); SD-normalised errors: Ackermann and van den "
        "Bogert's group, *Simulation of gait using a 3D musculoskeletal model* (abstract), eq. 4",
    ),
)

CRITERIA: tuple[str, ...] = tuple(c.key for c in REGISTRY)
#: Typical size of each criterion (:attr:`Criterion.typical`).
TYPICAL: dict[str, float] = {c.key: c.typical for c in REGISTRY}
#: ε of each smoothing criterion's absolute values (:attr:`Criterion.smoothing`), in the
#: unit of the smoothed quantity (``cot``'s: the actuators' power).
SMOOTH_ABS: dict[str, float] = {c.key: c.smoothing for c in REGISTRY if c.smoothing > 0}


def typical_size(weights: Any) -> Any:
    """Σ wᵢ sᵢ over the criteria (``weights`` indexed in :data:`CRITERIA` order)."""
    return sum(weights[i] * TYPICAL[k] for i, k in enumerate(CRITERIA))


#: The largest weight: Σ wᵢsᵢ stays far from overflow (s up to 1e4), and only the
#: weights' ratios shape the optimum.
MAX_WEIGHT = 1e12


def validate_weights(weights: dict[str, float]) -> dict[str, float]:
    """Check a weight dictionary; returns it complete (missing criteria weigh 0).

    Raises
    ------
    ValueError
        Unknown criterion, a negative, non-finite or too large (over :data:`MAX_WEIGHT`)
        weight, or all weights zero.
    """
    unknown = sorted(set(weights) - set(CRITERIA))
    if unknown:
        raise ValueError(f"unknown criteria {unknown}; known: {', '.join(CRITERIA)}")
    out = {}
    for key in CRITERIA:
        w = float(weights.get(key, 0.0))
        if not np.isfinite(w) or w < 0:
            raise ValueError(f"weight of {key!r} must be finite and ≥ 0, got {weights.get(key)!r}")
        if w > MAX_WEIGHT:
            raise ValueError(
                f"weight of {key!r} is {w:g}, over {MAX_WEIGHT:g}: the objective's scale "
                "Σ wᵢsᵢ would overflow (only the weights' ratios matter: scale them down)"
            )
        out[key] = w
    if not any(out.values()):
        raise ValueError("at least one criterion needs a positive weight")
    return out


def integrands(
    out: dict[str, Any],
    a: Any,
    actuator_effort: Any,
    tracked: Any,
    target_mean: Any,
    target_weight: Any,
    body_mass: float,
) -> dict[str, Any]:
    """Per-point integrands of every criterion, each a row over the points.

    Parameters
    ----------
    out : the node function's outputs at every point (matrices, one column per point).
    a : activations [n_m × n_points].
    actuator_effort : τ/τ_max of each actuator [n_act × n_points].
    tracked : the tracked quantities y [n_track × n_points].
    target_mean, target_weight : ȳ and W [n_track × n_points].
    body_mass : [kg].
    """
    x = PointInputs(out, a, actuator_effort, tracked, target_mean, target_weight, body_mass)
    return {c.key: c.row(x) for c in REGISTRY}


def integral(row: Any, quadrature: np.ndarray, duration: Any) -> Any:
    """∫₀ᵀ f dt ≈ T Σ_k w_k f_k for a row of values at the points."""
    if isinstance(row, np.ndarray):
        return duration * float(row.ravel() @ quadrature)
    return duration * ca.mtimes(row, ca.DM(quadrature))


def normalised(value: Any, criterion: Criterion, duration: Any, distance: Any) -> Any:
    """A criterion's integral divided as its :attr:`Criterion.normalisation` says."""
    divisor = {"distance": distance, "duration": duration}.get(criterion.normalisation)
    return value if divisor is None else value / divisor


def criterion_values(
    rows: dict[str, Any], quadrature: np.ndarray, duration: Any, distance: Any
) -> dict[str, Any]:
    """Integrate the integrands and normalise as the paper does (see the module)."""
    return {
        c.key: normalised(integral(rows[c.key], quadrature, duration), c, duration, distance)
        for c in REGISTRY
    }
