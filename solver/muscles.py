"""DeGroote–Fregly 2016 muscle model, rigid or compliant tendon, as OpenSim computes it.

Every function works on floats, numpy arrays and CasADi SX/MX alike (elementary functions
come from :mod:`solver.backend`; there is no Python branching on values), so the same code
serves the numerical checks and the optimal control problem.

The curves are those of OpenSim's ``DeGrooteFregly2016Muscle`` (OpenSim 4.6), which is the
oracle of ``gaittune check model``. Where OpenSim departs from the paper,

    De Groote F, Kinney AL, Rao AV, Fregly BJ (2016). Evaluation of direct collocation
    optimal control problem formulations for solving the muscle redundancy problem.
    Ann Biomed Eng 44(10):2922–2936. doi:10.1007/s10439-016-1591-9

we follow OpenSim and say so in the docstring. Sign conventions are OpenSim's: fibre and
muscle–tendon velocities are positive when lengthening; forces are positive in tension.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from solver import backend as bk
from solver.model import Muscle

# Active force–length curve: three Gaussian-like terms (b1, b2, b3, b4) each. OpenSim takes
# the values of the authors' code (simtk.org/projects/optcntrlmuscle), not the paper's
# supplement, with b11 adjusted so that the curve passes through (1, 1).
_ACTIVE_FL_TERMS = (
    (0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465),
    (0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188),
    (0.1, 1.0, 0.353553390593274, 0.0),
)
# Force–velocity curve. OpenSim re-solved d1 and d4 so that the curve passes exactly
# through (−1, 0) and (0, 1); the paper's rounded values miss both points slightly.
_FV_D1 = -0.3211346127989808
_FV_D2 = -8.149
_FV_D3 = -0.374
_FV_D4 = 0.8825327733249912
# Passive force–length exponential shape factor and the normalised fibre length at which
# OpenSim's shifted curve is zero.
_PASSIVE_KPE = 4.0
_MIN_NORM_FIBER_LENGTH = 0.2

# De Groote et al. (2016) and OpenSim's default (``activation_dynamics_smoothing``).
DEFAULT_ACTIVATION_SMOOTHING = 0.1


def active_force_length(norm_fiber_length: Any, width_scale: float = 1.0) -> Any:
    """Active force–length multiplier f_L(l̃) [-] (De Groote et al. 2016, supplement).

    A sum of three Gaussian-like terms ``b1·exp(−½ (x − b2)² / (b3 + b4·x)²)``. The
    supplement omits the square of the denominator; OpenSim (and this function) square
    it. ``width_scale`` (OpenSim's ``active_force_width_scale``, ≥ 1) widens the curve
    about its peak: ``x = (l̃ − 1)/width_scale + 1``.

    Parameters
    ----------
    norm_fiber_length : fibre length over optimal fibre length, l̃ = l_M / l_opt [-].
    width_scale : horizontal scale of the curve about l̃ = 1 [-].

    Returns
    -------
    f_L [-], 1 at l̃ = 1 (to 1e-12: OpenSim's b11 makes it so).
    """
    x = (norm_fiber_length - 1.0) / width_scale + 1.0
    total: Any = 0.0
    for b1, b2, b3, b4 in _ACTIVE_FL_TERMS:
        total = total + b1 * bk.exp(-0.5 * (x - b2) ** 2 / (b3 + b4 * x) ** 2)
    return total


def passive_force_length(norm_fiber_length: Any, strain_at_one_norm_force: float = 0.6) -> Any:
    """Passive force–length multiplier f_PE(l̃) [-], as OpenSim's ``DeGrooteFregly2016Muscle``.

    ``(exp(k_PE (l̃ − 1)/e0) − c) / (exp(k_PE) − c)`` with ``c = exp(k_PE (0.2 − 1)/e0)``,
    k_PE = 4 and e0 = ``strain_at_one_norm_force``. The paper (and Thelen 2003) uses
    ``c = 1``, which passes through zero at l̃ = 1 and goes negative below; OpenSim shifts
    the curve to pass through zero at l̃ = 0.2 (its minimum fibre length), so the curve is
    positive (and ≈ 0.018 at l̃ = 1) over the whole allowed range. It equals 1 at
    l̃ = 1 + e0.

    Parameters
    ----------
    norm_fiber_length : l̃ = l_M / l_opt [-].
    strain_at_one_norm_force : OpenSim's ``passive_fiber_strain_at_one_norm_force`` [-].
    """
    e0 = strain_at_one_norm_force
    offset = float(bk.exp(_PASSIVE_KPE * (_MIN_NORM_FIBER_LENGTH - 1.0) / e0))
    denom = float(bk.exp(_PASSIVE_KPE)) - offset
    return (bk.exp(_PASSIVE_KPE * (norm_fiber_length - 1.0) / e0) - offset) / denom


def force_velocity(norm_fiber_velocity: Any) -> Any:
    """Force–velocity multiplier f_V(ṽ) [-] (De Groote et al. 2016, supplement).

    ``d1·log(d2 ṽ + d3 + sqrt((d2 ṽ + d3)² + 1)) + d4`` with OpenSim's d1, d4 (see the
    module constants), so f_V(0) = 1 and f_V(−1) = 0; ≈ 1.79 at ṽ = 1.

    Parameters
    ----------
    norm_fiber_velocity : ṽ = v_M / (v_max · l_opt), positive lengthening [-].
    """
    t = _FV_D2 * norm_fiber_velocity + _FV_D3
    return _FV_D1 * bk.log(t + bk.sqrt(t**2 + 1.0)) + _FV_D4


# Tendon force–length curve constants, as OpenSim's DeGrooteFregly2016Muscle sets them
# (the paper's supplement has c2 = 0.995, c3 = 0.250; OpenSim makes the curve zero at the
# slack length).
_TENDON_C1 = 0.2
_TENDON_C2 = 1.0
_TENDON_C3 = 0.2


def tendon_stiffness(strain_at_one_norm_force: float) -> float:
    """Shape factor k_T of the tendon force–length curve [-].

    ``k_T = ln((1 + c3)/c1) / ε₀``, so that the normalised tendon force is 1 at the strain
    ε₀ (OpenSim's ``tendon_strain_at_one_norm_force``; De Groote et al. 2016, Ann Biomed
    Eng, supplement, with OpenSim's constants).
    """
    if not strain_at_one_norm_force > 0:
        raise ValueError(
            f"tendon strain at one normalised force must be positive, got "
            f"{strain_at_one_norm_force!r}"
        )
    return float(bk.log((1.0 + _TENDON_C3) / _TENDON_C1)) / strain_at_one_norm_force


def tendon_force_length(norm_tendon_length: Any, strain_at_one_norm_force: float) -> Any:
    """Normalised tendon force f_T(l̃_T) = c1 exp(k_T (l̃_T − c2)) − c3 [-]
    (:func:`tendon_stiffness`); 0 at the slack length, 1 at strain ε₀."""
    k = tendon_stiffness(strain_at_one_norm_force)
    return _TENDON_C1 * bk.exp(k * (norm_tendon_length - _TENDON_C2)) - _TENDON_C3


def tendon_kinematics(
    norm_tendon_force: Any,
    norm_tendon_force_rate: Any,
    tendon_slack_length: float,
    strain_at_one_norm_force: float,
) -> tuple[Any, Any]:
    """Tendon length and lengthening speed of a compliant tendon from its normalised force.

    The inverse of :func:`tendon_force_length`, ``l̃_T = ln((F̃_T + c3)/c1)/k_T + c2``, and
    its time derivative ``dl̃_T/dt = (dF̃_T/dt) / (k_T (F̃_T + c3))``: the implicit
    formulation of De Groote et al. (2016, Ann Biomed Eng), whose states are F̃_T and
    whose controls are its rate.

    Parameters
    ----------
    norm_tendon_force : F̃_T = F_T / F_max [-], > −c3.
    norm_tendon_force_rate : dF̃_T/dt [1/s].
    tendon_slack_length : l_TS [m].
    strain_at_one_norm_force : ε₀ [-].

    Returns
    -------
    (tendon_length [m], tendon_lengthening_speed [m/s])
    """
    k = tendon_stiffness(strain_at_one_norm_force)
    norm_length = bk.log((norm_tendon_force + _TENDON_C3) / _TENDON_C1) / k + _TENDON_C2
    speed = norm_tendon_force_rate / (k * (norm_tendon_force + _TENDON_C3))
    return tendon_slack_length * norm_length, tendon_slack_length * speed


def fiber_kinematics(
    l_mt: Any,
    v_mt: Any,
    optimal_fiber_length: float,
    tendon_length: Any,
    tendon_speed: Any,
    pennation_angle_at_optimal: float,
) -> tuple[Any, Any, Any]:
    """Fibre length and velocity with constant-thickness pennation, from the tendon's.

    The fibre's projection on the tendon line is ``l_MT − l_T``; the fibre's width
    ``w = l_opt sin(α_opt)`` is constant, so ``l_M = sqrt((l_MT − l_T)² + w²)``,
    ``cos α = (l_MT − l_T)/l_M`` and ``v_M = (v_MT − v_T) cos α`` (the time derivative of
    l_M). As OpenSim computes it in ``calcMuscleLengthInfoHelper``/
    ``calcFiberVelocityInfoHelper``. A rigid tendon has ``l_T = l_TS`` and ``v_T = 0``.

    Parameters
    ----------
    l_mt : muscle–tendon length [m].
    v_mt : muscle–tendon lengthening speed [m/s].
    optimal_fiber_length : [m].
    tendon_length, tendon_speed : l_T [m] and its lengthening speed v_T [m/s].
    pennation_angle_at_optimal : [rad].

    Returns
    -------
    (fiber_length [m], fiber_velocity [m/s], cos_pennation [-])
    """
    width = optimal_fiber_length * float(bk.sin(pennation_angle_at_optimal))
    along = l_mt - tendon_length
    fiber_length = bk.sqrt(along**2 + width**2)
    cos_pennation = along / fiber_length
    return fiber_length, (v_mt - tendon_speed) * cos_pennation, cos_pennation


class FiberForces(NamedTuple):
    """Fibre force and its parts [N], as OpenSim's ``MuscleDynamicsInfo`` splits them."""

    active: Any
    """Active fibre force F_max · a · f_L · f_V."""
    passive_elastic: Any
    """Conservative passive force F_max · f_PE."""
    damping: Any
    """Non-conservative passive force F_max · β · ṽ (β = ``fiber_damping``)."""
    total: Any
    """Their sum, the fibre force along the fibre."""

    @property
    def passive(self) -> Any:
        """Passive fibre force as OpenSim's ``getPassiveFiberForce``: elastic + damping."""
        return self.passive_elastic + self.damping


def fiber_forces(
    activation: Any,
    norm_fiber_length: Any,
    norm_fiber_velocity: Any,
    max_isometric_force: float,
    fiber_damping: float,
    active_force_width_scale: float = 1.0,
    passive_fiber_strain_at_one_norm_force: float = 0.6,
    ignore_passive_fiber_force: bool = False,
) -> FiberForces:
    """Fibre force [N] of a DeGroote–Fregly muscle (De Groote et al. 2016, eq. 4).

    ``F_M = F_max (a f_L(l̃) f_V(ṽ) + f_PE(l̃) + β ṽ)``. The linear damping term ``β ṽ``
    is OpenSim's addition to the paper (``fiber_damping``, scaled by F_max and by the
    fibre velocity normalised by v_max·l_opt); it is included in OpenSim's passive fibre
    force and in its total fibre force, and we do the same.

    Parameters
    ----------
    activation : a [-].
    norm_fiber_length : l̃ [-].
    norm_fiber_velocity : ṽ = v_M/(v_max l_opt) [-].
    max_isometric_force : F_max [N].
    fiber_damping : β [-].
    active_force_width_scale, passive_fiber_strain_at_one_norm_force : curve parameters.
    ignore_passive_fiber_force : when true the elastic passive force is zero (damping stays).
    """
    active = max_isometric_force * (
        activation
        * active_force_length(norm_fiber_length, active_force_width_scale)
        * force_velocity(norm_fiber_velocity)
    )
    if ignore_passive_fiber_force:
        elastic: Any = 0.0 * norm_fiber_length
    else:
        elastic = max_isometric_force * passive_force_length(
            norm_fiber_length, passive_fiber_strain_at_one_norm_force
        )
    damping = max_isometric_force * fiber_damping * norm_fiber_velocity
    return FiberForces(active, elastic, damping, active + elastic + damping)


class MuscleTendonState(NamedTuple):
    """Everything :func:`muscle_tendon_force` computes for one muscle."""

    tendon_force: Any
    """Force along the tendon (the muscle–tendon force on the path) [N]."""
    fiber: FiberForces
    """Fibre force and its parts, along the fibre [N]."""
    fiber_length: Any
    """l_M [m]."""
    fiber_velocity: Any
    """v_M [m/s], positive lengthening."""
    norm_fiber_length: Any
    """l̃ = l_M / l_opt [-]."""
    norm_fiber_velocity: Any
    """ṽ = v_M / (v_max l_opt) [-]."""
    cos_pennation: Any
    """cos α [-]."""
    equilibrium: Any
    """F̃_T − F_M cos α / F_max [-], OpenSim's ``calcEquilibriumResidual``: zero when the
    fibre and the tendon carry the same force; identically zero for a rigid tendon."""


def muscle_tendon_force(
    muscle: Muscle,
    activation: Any,
    l_mt: Any,
    v_mt: Any,
    norm_tendon_force: Any = None,
    norm_tendon_force_rate: Any = None,
) -> MuscleTendonState:
    """Tendon force of a DeGroote–Fregly 2016 muscle, with its fibre state.

    Rigid tendon (``ignore_tendon_compliance``): the tendon keeps its slack length and
    carries the fibre force projected on it, ``F_T = F_M cos α`` (OpenSim's
    ``tendonForce = fiberForceAlongTendon``). Compliant tendon: the implicit formulation
    of De Groote et al. (2016, Ann Biomed Eng) — the tendon's normalised force F̃_T and its
    rate are given (a state and a control of the optimal control problem), the tendon
    force is ``F_max F̃_T``, the tendon's length follows from its force–length curve and
    the fibre's from the path, and :attr:`MuscleTendonState.equilibrium` is the residual
    the problem constrains to zero.

    Parameters
    ----------
    muscle : the muscle's parameters.
    activation : a [-].
    l_mt : muscle–tendon length [m].
    v_mt : muscle–tendon lengthening speed [m/s].
    norm_tendon_force, norm_tendon_force_rate : F̃_T [-] and dF̃_T/dt [1/s]; required for
        a compliant tendon, refused for a rigid one.

    Raises
    ------
    ValueError
        A compliant tendon without F̃_T and its rate, or a rigid one with them.
    """
    given = norm_tendon_force is not None and norm_tendon_force_rate is not None
    if muscle.ignore_tendon_compliance:
        if norm_tendon_force is not None or norm_tendon_force_rate is not None:
            raise ValueError(f"muscle {muscle.name!r} has a rigid tendon: no tendon force state")
        l_t, v_t = muscle.tendon_slack_length, 0.0
    elif not given:
        raise ValueError(
            f"muscle {muscle.name!r} has a compliant tendon: its normalised tendon force "
            "and its rate are required"
        )
    else:
        l_t, v_t = tendon_kinematics(
            norm_tendon_force,
            norm_tendon_force_rate,
            muscle.tendon_slack_length,
            muscle.tendon_strain_at_one_norm_force,
        )
    l_m, v_m, cos_a = fiber_kinematics(
        l_mt,
        v_mt,
        muscle.optimal_fiber_length,
        l_t,
        v_t,
        muscle.pennation_angle_at_optimal,
    )
    norm_l = l_m / muscle.optimal_fiber_length
    norm_v = v_m / (muscle.max_contraction_velocity * muscle.optimal_fiber_length)
    forces = fiber_forces(
        activation,
        norm_l,
        norm_v,
        muscle.max_isometric_force,
        muscle.fiber_damping,
        muscle.active_force_width_scale,
        muscle.passive_fiber_strain_at_one_norm_force,
        muscle.ignore_passive_fiber_force,
    )
    along = forces.total * cos_a
    if muscle.ignore_tendon_compliance:
        return MuscleTendonState(along, forces, l_m, v_m, norm_l, norm_v, cos_a, 0.0 * along)
    tendon = muscle.max_isometric_force * norm_tendon_force
    residual = norm_tendon_force - along / muscle.max_isometric_force
    return MuscleTendonState(tendon, forces, l_m, v_m, norm_l, norm_v, cos_a, residual)


def activation_rate(
    excitation: Any,
    activation: Any,
    activation_time_constant: float = 0.015,
    deactivation_time_constant: float = 0.060,
    smoothing: float = DEFAULT_ACTIVATION_SMOOTHING,
) -> Any:
    """Smooth first-order activation dynamics ȧ(e, a) [1/s] (De Groote et al. 2016, eq. 1–2).

    ``ȧ = [ (f + ½) / (τ_a (½ + 1.5a)) + (½ − f)(½ + 1.5a)/τ_d ] (e − a)`` with
    ``f = ½ tanh(b (e − a))``: the activation time constant applies when e > a, the
    deactivation one when e < a, both scaled by activation (Raasch et al. 1997), and the
    switch is a tanh of steepness ``b``.

    ``b`` defaults to 0.1, the paper's value and OpenSim's default
    (``activation_dynamics_smoothing``). With b = 0.1 the switch is very soft (for
    |e − a| ≤ 1, f stays within ±0.05), so both directions run at nearly the mean of the
    two time constants; OpenSim recommends b = 10 for speeds closer to τ_a and τ_d.

    Note that OpenSim 4.6 reads τ_a, τ_d and b into function-``static`` variables in
    ``DeGrooteFregly2016Muscle::computeStateVariableDerivatives``, so in a forward
    simulation every muscle of a process uses the first muscle's values; this function
    uses the values it is given (identical for all muscles of ``2D_gait.osim``).

    Parameters
    ----------
    excitation, activation : e, a [-].
    activation_time_constant, deactivation_time_constant : τ_a, τ_d [s].
    smoothing : b [-].
    """
    f = 0.5 * bk.tanh(smoothing * (excitation - activation))
    z = 0.5 + 1.5 * activation
    rate = (f + 0.5) / (activation_time_constant * z) + (0.5 - f) * z / deactivation_time_constant
    return rate * (excitation - activation)


def muscle_activation_rate(muscle: Muscle, excitation: Any, activation: Any) -> Any:
    """:func:`activation_rate` with the muscle's time constants and smoothing [1/s]."""
    return activation_rate(
        excitation,
        activation,
        muscle.activation_time_constant,
        muscle.deactivation_time_constant,
        muscle.activation_dynamics_smoothing,
    )


def joint_torques(forces: Any, moment_arms: Any) -> Any:
    """Joint torques of muscle forces, ``τ_j = Σ_i r_ij F_i`` [N·m].

    Parameters
    ----------
    forces : tendon forces [N], shape (n_muscles,) or a CasADi column.
    moment_arms : r_ij = −∂l_MT,i/∂q_j [m], shape (n_muscles, n_q) (numpy or CasADi).

    Returns
    -------
    τ, shape (n_q,) for numpy input, a CasADi column otherwise.
    """
    return moment_arms.T @ forces
