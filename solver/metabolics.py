"""Muscle metabolic energy rates [W], smooth, for one muscle at a time.

Two models, under string keys in :data:`METABOLIC_MODELS`:

``"bhargava2004"``
    Bhargava LJ, Pandy MG, Anderson FC (2004). A phenomenological model for estimating
    metabolic energy consumption in muscle contraction. J Biomech 37(1):81–88.
    doi:10.1016/S0021-9290(03)00239-2 — exactly as OpenSim 4.6's
    ``Bhargava2004SmoothedMuscleMetabolics`` computes it with ``use_smoothing = true``
    (tanh) and every other property at its default (:class:`Bhargava2004Options`).

``"bhargava2004_epigraph"``
    The same model, rates and reports, but in the NLP ``cot`` minimises a slack per
    muscle and point bounded below by 0 and by the two floors of
    :func:`bhargava2004_epigraph_floors` (an epigraph of the exact switches' maximum,
    :data:`EPIGRAPH_MODELS`): the concave curvature of the smoothed switches leaves the
    objective.

``"umberger2010"``
    Umberger BR, Gerritsen KGM, Martin PE (2003). A model of human muscle energy
    expenditure. Comput Methods Biomech Biomed Engin 6(2):99–111, with the changes of
    Umberger BR (2010). Stance and swing phase costs in human walking. J R Soc Interface
    7(50):1329–1340 (lengthening heat coefficient 0.3 α_S,ST instead of 4 α_S,ST;
    negative mechanical work excluded), smoothed with tanh switches as in PredSim
    (Falisse A et al. 2019, J R Soc Interface 16:20190402) (:class:`Umberger2010Options`).

Every rate function shares one signature (:class:`MetabolicModel`), works on floats,
numpy arrays and CasADi SX/MX, and returns the muscle's rate in W (basal rate excluded).
Fibre velocity is positive when lengthening (OpenSim's convention). Divide the integral
of the summed rates by body mass and distance for a cost of transport [J/(kg·m)].
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

from solver import backend as bk
from solver.model import Muscle
from solver.muscles import active_force_length

# Muscle mass from PCSA = F_max / σ and volume PCSA·l_opt (OpenSim's defaults for both
# metabolic models): σ = 0.25 MPa, ρ = 1059.7 kg/m³.
DEFAULT_SPECIFIC_TENSION = 0.25e6
DEFAULT_DENSITY = 1059.7


def muscle_mass(
    muscle: Muscle,
    specific_tension: float = DEFAULT_SPECIFIC_TENSION,
    density: float = DEFAULT_DENSITY,
) -> float:
    """Muscle mass [kg]: ``(F_max / σ) · ρ · l_opt`` (OpenSim's estimate for both models)."""
    return muscle.max_isometric_force / specific_tension * density * muscle.optimal_fiber_length


class MetabolicTerms(NamedTuple):
    """A muscle's metabolic rate and its parts [W].

    ``total`` is not always the sum of the parts: the total heat rate may have been raised
    to its minimum (1 W/kg), as in OpenSim.
    """

    activation: Any
    maintenance: Any
    shortening: Any
    mechanical_work: Any
    total: Any


class MetabolicModel(Protocol):
    """Signature of a per-muscle metabolic rate [W]."""

    def __call__(
        self,
        muscle: Muscle,
        excitation: Any,
        activation: Any,
        fiber_length: Any,
        fiber_velocity: Any,
        active_fiber_force: Any,
        fiber_force: Any,
    ) -> Any: ...


# --------------------------------------------------------------------------------------
# Bhargava et al. (2004), OpenSim's smoothed implementation
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Bhargava2004Options:
    """Properties of OpenSim's ``Bhargava2004SmoothedMuscleMetabolics``; defaults are OpenSim's.

    The one exception is ``use_smoothing``: OpenSim's default is false; the smooth model
    is what an optimal control problem needs, and what the oracle enables. With
    ``use_smoothing = False`` the switches are OpenSim's exact ``if``s (not
    differentiable; for checks only).

    ``smoothing_type`` is OpenSim's: ``"tanh"`` (its default) blends the two sides of
    each switch with ½ + ½ tanh(b x); ``"huber"`` turns the shortening heat, the clamp of
    negative total power and the minimum heat rate into convex ramps
    (:func:`solver.backend.huber_ramp`), so that the rate is convex in each switched
    quantity, where the tanh blend x·σ(x) is concave beyond |x| > 1.2/b. Convexity there
    does not make ``cot`` easier to solve: with ``"huber"`` IPOPT reached no optimum of
    ``cot`` alone at 50 intervals (``studies/results/benchmark_inner_huber.json``). The
    force-dependent shortening constant keeps its tanh switch under ``"huber"``, as in
    OpenSim.

    Per-muscle parameters (OpenSim's ``Bhargava2004SmoothedMuscleMetabolics_MuscleParameters``
    defaults) are the same for every muscle here: 50 % slow-twitch fibres, activation
    constants 40 / 133 W/kg and maintenance constants 74 / 111 W/kg (slow / fast twitch,
    Bhargava et al. 2004), σ = 0.25 MPa, ρ = 1059.7 kg/m³.
    """

    use_smoothing: bool = True
    smoothing_type: str = "tanh"
    velocity_smoothing: float = 10.0  # [s/m]
    power_smoothing: float = 10.0  # [1/W]
    heat_rate_smoothing: float = 10.0  # [1/W]
    enforce_minimum_heat_rate_per_muscle: bool = True
    use_force_dependent_shortening_prop_constant: bool = False
    include_negative_mechanical_work: bool = True
    forbid_negative_total_power: bool = True
    muscle_effort_scaling_factor: float = 1.0
    ratio_slow_twitch_fibers: float = 0.5
    specific_tension: float = DEFAULT_SPECIFIC_TENSION  # [Pa]
    density: float = DEFAULT_DENSITY  # [kg/m³]
    activation_constant_slow_twitch: float = 40.0  # [W/kg]
    activation_constant_fast_twitch: float = 133.0  # [W/kg]
    maintenance_constant_slow_twitch: float = 74.0  # [W/kg]
    maintenance_constant_fast_twitch: float = 111.0  # [W/kg]

    def __post_init__(self) -> None:
        if self.smoothing_type not in SMOOTHING_TYPES:
            raise ValueError(
                f"smoothing_type must be one of {SMOOTHING_TYPES}, got {self.smoothing_type!r}"
            )


#: OpenSim's ``smoothing_type`` values of ``Bhargava2004SmoothedMuscleMetabolics``.
SMOOTHING_TYPES = ("tanh", "huber")

# OpenSim adds this to the fibre velocity inside the contraction-type switches (against a
# division by zero in its Huber variant); kept so that the numbers match to the last digit.
_BHARGAVA_VELOCITY_EPS = 1e-16


def bhargava_fiber_length_dependence(norm_fiber_length: Any) -> Any:
    """Maintenance heat's fibre-length factor [-] (Bhargava et al. 2004, fig. 2).

    OpenSim's piecewise-linear curve through (0, 0.5), (0.5, 0.5), (1, 1), (1.5, 0),
    (10, 0), constant outside: written as a sum of ramps. Continuous, with kinks (OpenSim
    uses the same non-smooth curve in its "smoothed" model).
    """
    x = norm_fiber_length
    return 0.5 + bk.fmax(x - 0.5, 0.0) - 3.0 * bk.fmax(x - 1.0, 0.0) + 2.0 * bk.fmax(x - 1.5, 0.0)


def bhargava2004_terms(
    muscle: Muscle,
    excitation: Any,
    activation: Any,
    fiber_length: Any,
    fiber_velocity: Any,
    active_fiber_force: Any,
    fiber_force: Any,
    options: Bhargava2004Options = Bhargava2004Options(),
) -> MetabolicTerms:
    """Bhargava et al. (2004) metabolic rate of one muscle [W], as OpenSim computes it.

    With m the muscle mass, r the slow-twitch ratio, u_s = r sin(πe/2) and
    u_f = (1 − r)(1 − cos(πe/2)) (Bhargava's recruitment), and σ_b(x) = ½ + ½ tanh(b x):

    * activation heat ``Ȧ = m (40 u_s + 133 u_f)`` (decay function fixed at 1, as OpenSim);
    * maintenance heat ``Ṁ = m g(l̃) (74 u_s + 111 u_f)``, g the piecewise-linear curve
      of :func:`bhargava_fiber_length_dependence`;
    * shortening heat ``Ṡ = −α (v + ε)`` with ``α = 0.25 F_M (1 − σ_b(v + ε))`` (Anderson
      1999; 0.25 F_M when shortening, 0 when lengthening) or, with the force-dependent
      constant, ``α = 0.16 F_iso + 0.18 F_M`` shortening and ``0.157 F_M`` lengthening,
      F_iso = a f_L F_max; b = ``velocity_smoothing``, ε = 1e-16;
    * mechanical work rate ``Ẇ = −F_act v`` (also negative, by default);
    * forbid negative total power: ``Ṡ −= E σ_p(−E)`` with ``E = Ȧ + Ṁ + Ṡ + Ẇ``;
    * minimum heat: ``H = Ȧ + Ṁ + Ṡ`` raised smoothly to ``m · 1 W/kg``:
      ``H + (m − H) σ_h(m − H)``;
    * total ``Ė = H + Ẇ``.

    With ``smoothing_type = "huber"`` the three switches are convex ramps ρ_b (OpenSim's
    Huber variant, :func:`solver.backend.huber_ramp`): ``Ṡ = 0.25 F_M ρ_b(−v − ε)``,
    ``Ṡ += ρ_p(−E)`` and ``H += ρ_h(m − H)``.

    F_M here is OpenSim's total fibre force: active + passive elastic + damping.

    Parameters
    ----------
    muscle : the muscle (F_max, l_opt and the force–length width are used).
    excitation, activation : e, a [-].
    fiber_length : l_M [m].
    fiber_velocity : v_M [m/s], positive lengthening.
    active_fiber_force : F_act = a f_L f_V F_max [N].
    fiber_force : total fibre force F_M [N].
    options : model properties.

    Returns
    -------
    :class:`MetabolicTerms` [W].
    """
    o = options
    mass = muscle_mass(muscle, o.specific_tension, o.density)
    scale = o.muscle_effort_scaling_factor
    exc = scale * excitation
    act = scale * activation
    f_act = scale * active_fiber_force
    # OpenSim rebuilds the total as scaled active + passive (elastic + damping).
    f_total = f_act + (fiber_force - active_fiber_force)
    norm_length = fiber_length / muscle.optimal_fiber_length
    v = fiber_velocity
    v_eps = v + _BHARGAVA_VELOCITY_EPS

    huber = o.use_smoothing and o.smoothing_type == "huber"

    def conditional(cond: Any, left: Any, right: Any, steepness: float) -> Any:
        # OpenSim's switch: ``left`` where cond ≤ 0, ``right`` where cond > 0.
        if o.use_smoothing:
            return left + (right - left) * bk.smooth_step(cond, steepness)
        return bk.where_positive(cond, right, left)

    r = o.ratio_slow_twitch_fibers
    slow = r * bk.sin(0.5 * math.pi * exc)
    fast = (1.0 - r) * (1.0 - bk.cos(0.5 * math.pi * exc))

    activation_heat = mass * (
        o.activation_constant_slow_twitch * slow + o.activation_constant_fast_twitch * fast
    )
    maintenance_heat = (
        mass
        * bhargava_fiber_length_dependence(norm_length)
        * (o.maintenance_constant_slow_twitch * slow + o.maintenance_constant_fast_twitch * fast)
    )

    if o.use_force_dependent_shortening_prop_constant:
        f_iso = (
            act
            * active_force_length(norm_length, muscle.active_force_width_scale)
            * muscle.max_isometric_force
        )
        alpha = conditional(
            v_eps, 0.16 * f_iso + 0.18 * f_total, 0.157 * f_total, o.velocity_smoothing
        )
        shortening_heat = -alpha * v_eps
    elif huber:
        shortening_heat = 0.25 * f_total * bk.huber_ramp(-v_eps, o.velocity_smoothing)
    else:
        alpha = conditional(v_eps, 0.25 * f_total, 0.0, o.velocity_smoothing)
        shortening_heat = -alpha * v_eps

    if o.include_negative_mechanical_work:
        work = -f_act * v
    elif huber:
        # OpenSim multiplies this by v / (v + 1e-16): 1 but at v = 0 exactly, where it is 0.
        work = f_act * bk.huber_ramp(-v_eps, o.velocity_smoothing)
    else:
        work = conditional(v_eps, -f_act * v, 0.0, o.velocity_smoothing)

    if o.forbid_negative_total_power:
        before = activation_heat + maintenance_heat + shortening_heat + work
        if huber:
            shortening_heat = shortening_heat + bk.huber_ramp(-before, o.power_smoothing)
        else:
            shortening_heat = shortening_heat - conditional(-before, 0.0, before, o.power_smoothing)

    heat = activation_heat + maintenance_heat + shortening_heat
    if o.enforce_minimum_heat_rate_per_muscle:
        if huber:
            heat = heat + bk.huber_ramp(mass * 1.0 - heat, o.heat_rate_smoothing)
        else:
            heat = conditional(-heat + mass, heat, mass * 1.0, o.heat_rate_smoothing)

    return MetabolicTerms(activation_heat, maintenance_heat, shortening_heat, work, heat + work)


# --------------------------------------------------------------------------------------
# Umberger et al. (2003) with Umberger (2010)'s changes, smoothed
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Umberger2010Options:
    """Constants of the smoothed Umberger (2010) model.

    ``aerobic_factor`` S = 1.5 (aerobic activity, Umberger et al. 2003); 50 % slow-twitch
    fibres, constant (the paper's model; OpenSim's ``Umberger2010MuscleMetabolicsProbe``
    by default makes the recruited ratio depend on excitation instead); the fast-twitch
    maximum shortening velocity is the muscle's ``max_contraction_velocity`` and the
    slow-twitch one 2.5 times lower (Umberger et al. 2003). ``smoothing`` b = 100 is the
    steepness of every tanh switch (PredSim's value, Falisse et al. 2019); its unit is
    that of the switched variable's inverse (1/[-], s/l_opt, kg/W).
    """

    aerobic_factor: float = 1.5
    ratio_slow_twitch_fibers: float = 0.5
    specific_tension: float = DEFAULT_SPECIFIC_TENSION  # [Pa]
    density: float = DEFAULT_DENSITY  # [kg/m³]
    lengthening_heat_factor: float = 0.3  # α_L / α_S,ST; 4.0 in Umberger et al. (2003)
    minimum_heat_rate: float = 1.0  # [W/kg]
    smoothing: float = 100.0


def umberger2010_terms(
    muscle: Muscle,
    excitation: Any,
    activation: Any,
    fiber_length: Any,
    fiber_velocity: Any,
    active_fiber_force: Any,
    fiber_force: Any = None,
    options: Umberger2010Options = Umberger2010Options(),
) -> MetabolicTerms:
    """Smoothed Umberger (2010) metabolic rate of one muscle [W].

    Per unit muscle mass [W/kg], with r the slow-twitch ratio, ṽ = v_M/l_opt [l_opt/s],
    F_iso = f_L(l̃), S the aerobic factor and every switch a tanh step σ(x) = ½ + ½ tanh(b x):

    * ``A = e`` if e > a else ``(e + a)/2``  →  ``A = e + ½(a − e) σ(a − e)``;
    * activation–maintenance ``ḣ_AM = (128 (1 − r) + 25) A^0.6 S``, times
      ``0.4 + 0.6 F_iso`` on the descending limb (l̃ > 1, switched by σ(l̃ − 1));
    * shortening (ṽ ≤ 0): ``ḣ_S = −(α_S,ST r + α_S,FT (1 − r)) ṽ A² S`` with
      ``α_S,ST = 100 / v_max,ST``, ``α_S,FT = 153 / v_max,FT``; lengthening (ṽ > 0):
      ``ḣ_L = α_L ṽ A S`` with ``α_L = 0.3 α_S,ST`` (Umberger 2010); both times F_iso on
      the descending limb. (Umberger et al. 2003 also cap the slow-twitch shortening heat
      at 100 W/kg, reached only beyond the slow-twitch maximum velocity; omitted, as
      in PredSim.)
    * mechanical work ``ẇ = −F_act v_M / m`` when shortening only (Umberger 2010);
    * the heat rate ``ḣ_AM + ḣ_SL`` is raised smoothly to at least 1 W/kg;
    * total ``Ė = m (ḣ + ẇ)``.

    Parameters
    ----------
    muscle, excitation, activation, fiber_length, fiber_velocity, active_fiber_force :
        as :func:`bhargava2004_terms`. ``active_fiber_force`` is the contractile-element
        force F_CE.
    fiber_force : unused (the signature is shared with the other models).
    options : model constants.

    Returns
    -------
    :class:`MetabolicTerms` [W]; ``activation`` holds the activation–maintenance heat and
    ``maintenance`` is zero (the model lumps them).
    """
    o = options
    b = o.smoothing
    mass = muscle_mass(muscle, o.specific_tension, o.density)
    norm_length = fiber_length / muscle.optimal_fiber_length
    v_tilde = fiber_velocity / muscle.optimal_fiber_length
    f_iso = active_force_length(norm_length, muscle.active_force_width_scale)
    r = o.ratio_slow_twitch_fibers
    s = o.aerobic_factor

    a_dep = excitation + 0.5 * (activation - excitation) * bk.smooth_step(
        activation - excitation, b
    )
    descending = bk.smooth_step(norm_length - 1.0, b)
    length_factor_am = 1.0 + (-0.6 + 0.6 * f_iso) * descending
    length_factor_sl = 1.0 + (f_iso - 1.0) * descending

    h_am = (128.0 * (1.0 - r) + 25.0) * a_dep**0.6 * s * length_factor_am

    v_max_fast = muscle.max_contraction_velocity
    v_max_slow = v_max_fast / 2.5
    alpha_slow = 100.0 / v_max_slow
    alpha_fast = 153.0 / v_max_fast
    alpha_lengthening = o.lengthening_heat_factor * alpha_slow
    lengthening = bk.smooth_step(v_tilde, b)
    h_shortening = -(alpha_slow * r + alpha_fast * (1.0 - r)) * v_tilde * a_dep**2 * s
    h_lengthening = alpha_lengthening * v_tilde * a_dep * s
    h_sl = (h_shortening + (h_lengthening - h_shortening) * lengthening) * length_factor_sl

    w = -active_fiber_force * fiber_velocity * (1.0 - lengthening) / mass

    heat = h_am + h_sl
    heat = heat + (o.minimum_heat_rate - heat) * bk.smooth_step(o.minimum_heat_rate - heat, b)
    zero = 0.0 * h_am
    return MetabolicTerms(mass * h_am, zero, mass * h_sl, mass * w, mass * (heat + w))


def _total_of(terms: Callable[..., MetabolicTerms], options: Any = None) -> MetabolicModel:
    """The per-muscle rate [W] of a ``*_terms`` function with ``options`` (its defaults
    when ``None``)."""
    extra = () if options is None else (options,)

    def rate(
        muscle: Muscle,
        excitation: Any,
        activation: Any,
        fiber_length: Any,
        fiber_velocity: Any,
        active_fiber_force: Any,
        fiber_force: Any,
    ) -> Any:
        return terms(
            muscle,
            excitation,
            activation,
            fiber_length,
            fiber_velocity,
            active_fiber_force,
            fiber_force,
            *extra,
        ).total

    which = "the default options" if options is None else repr(options)
    rate.__doc__ = f"Total of :func:`{terms.__name__}` with {which} [W]."
    return rate


bhargava2004_rate = _total_of(bhargava2004_terms)
bhargava2004_huber_rate = _total_of(bhargava2004_terms, Bhargava2004Options(smoothing_type="huber"))
umberger2010_rate = _total_of(umberger2010_terms)

#: Bhargava's model with neither of the two switches on the total: E = Ȧ + Ṁ + Ṡ + Ẇ.
_BHARGAVA_UNCLAMPED = Bhargava2004Options(
    forbid_negative_total_power=False, enforce_minimum_heat_rate_per_muscle=False
)


def bhargava2004_epigraph_floors(
    muscle: Muscle,
    excitation: Any,
    activation: Any,
    fiber_length: Any,
    fiber_velocity: Any,
    active_fiber_force: Any,
    fiber_force: Any,
) -> tuple[Any, Any]:
    """The two nonzero floors of Bhargava's total rate written as a maximum [W]:
    ``(E, m · 1 W/kg + Ẇ)``.

    With h0 = Ȧ + Ṁ + Ṡ and E = h0 + Ẇ, OpenSim's two switches with exact ``if``s give
    the heat H = h0 + max(0, −E) = max(h0, −Ẇ) (forbid negative total power), then
    H' = max(H, m · 1 W/kg) (minimum heat rate), and the total
    H' + Ẇ = max(E, 0, m · 1 W/kg + Ẇ). The shortening heat's velocity switch stays
    OpenSim's tanh blend. An epigraph slack t ≥ 0 with t ≥ E and t ≥ m + Ẇ, minimised,
    is this maximum (``"bhargava2004_epigraph"``, :data:`EPIGRAPH_MODELS`); the smoothed
    total differs from it by the two switches' smoothing only.

    Parameters
    ----------
    muscle, excitation, activation, fiber_length, fiber_velocity, active_fiber_force,
    fiber_force : as :func:`bhargava2004_terms` (SI units).

    Returns
    -------
    (E, m · 1 W/kg + Ẇ) [W].
    """
    terms = bhargava2004_terms(
        muscle,
        excitation,
        activation,
        fiber_length,
        fiber_velocity,
        active_fiber_force,
        fiber_force,
        _BHARGAVA_UNCLAMPED,
    )
    return terms.total, muscle_mass(muscle) * 1.0 + terms.mechanical_work


METABOLIC_MODELS: dict[str, MetabolicModel] = {
    "bhargava2004": bhargava2004_rate,
    "bhargava2004_huber": bhargava2004_huber_rate,
    # The epigraph formulation reports (and its node outputs) OpenSim's smoothed rate;
    # its NLP minimises the slacks of :data:`EPIGRAPH_MODELS` instead.
    "bhargava2004_epigraph": bhargava2004_rate,
    "umberger2010": umberger2010_rate,
}
"""Per-muscle metabolic rate [W] by model key (what a solution reports)."""

#: The models whose ``cot`` is an epigraph: a slack per muscle and point, bounded below by
#: each floor the function returns and by 0, stands in for the muscle's rate in ``cot``'s
#: objective (:func:`bhargava2004_epigraph_floors`).
EPIGRAPH_MODELS: dict[str, Callable[..., tuple[Any, Any]]] = {
    "bhargava2004_epigraph": bhargava2004_epigraph_floors,
}


#: Each epigraph model's smoothed counterpart: the model whose rate it reports, as an NLP
#: of its own (where an epigraph solve fails, a tuner's trial solves that one).
SMOOTHED_COUNTERPARTS: dict[str, str] = {"bhargava2004_epigraph": "bhargava2004"}


def is_epigraph(key: str) -> bool:
    """Whether the metabolic model ``key`` is an epigraph formulation."""
    return key in EPIGRAPH_MODELS


def metabolic_model(key: str) -> MetabolicModel:
    """The rate function of a model key.

    Raises
    ------
    ValueError
        For an unknown key (the message lists the known ones).
    """
    try:
        return METABOLIC_MODELS[key]
    except KeyError:
        raise ValueError(
            f"unknown metabolic model {key!r}; known: {', '.join(sorted(METABOLIC_MODELS))}"
        ) from None
