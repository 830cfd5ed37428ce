"""OpenSim tasks for the force checks: contact, muscle fibre force, metabolics (OpenSim side).

Every task takes a JSON-able request with ``osim_path``, ``coordinates`` (the project's
order = the CoordinateSet order) and per-state arrays, and returns numpy arrays with the
state index first.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import opensim as osim

from solver.opensim_oracle.common import coordinate_set, load, set_coordinates

# Entries of ``SmoothSphereHalfSpaceForce::getRecordValues``: force on the sphere's body
# (x, y, z), then its torque about the body origin (x, y, z), then the same for the
# half-space's body; all in ground.
_RECORD_SPHERE_FORCE = slice(0, 3)
_RECORD_SPHERE_TORQUE = slice(3, 6)
_RECORD_HALF_SPACE_FORCE = slice(6, 9)


def _muscle(model: osim.Model, name: str) -> osim.DeGrooteFregly2016Muscle:
    muscle = osim.DeGrooteFregly2016Muscle.safeDownCast(model.getComponent(f"/{name}"))
    if muscle is None:
        raise ValueError(f"/{name} is not a DeGrooteFregly2016Muscle")
    return muscle


def _contact(
    model: osim.Model, name: str
) -> tuple[osim.SmoothSphereHalfSpaceForce, osim.ContactSphere]:
    force = osim.SmoothSphereHalfSpaceForce.safeDownCast(model.getComponent(f"/{name}"))
    if force is None:
        raise ValueError(f"/{name} is not a SmoothSphereHalfSpaceForce")
    sphere = osim.ContactSphere.safeDownCast(force.getConnectee("sphere"))
    return force, sphere


def _vec(v: Any, n: int = 3) -> np.ndarray:
    return np.array([v.get(i) for i in range(n)])


def _record(force: osim.Force, state: osim.State) -> np.ndarray:
    values = force.getRecordValues(state)
    return np.array([values.get(i) for i in range(values.getSize())])


def contact(request: dict[str, Any]) -> dict[str, np.ndarray]:
    """Contact forces of every sphere at the requested states.

    Request: ``q``, ``qdot`` [n × n_q], ``contacts`` (force names), and optionally
    ``targets`` [n × 2] = (sphere index, indentation [m]) per state: pelvis_ty is shifted
    so that that sphere's centre sits at height r − indentation (index −1: no shift).
    ``pelvis_ty`` is a translation along ground y, so the shift moves every point of the
    model by the same amount and leaves all velocities unchanged.

    Returns ``q`` (as used, after the shift), and per state and sphere: ``position``,
    ``velocity`` of the sphere centre in ground [n × n_s × 2], ``omega`` [n × n_s] (the
    angular velocity of the sphere's body), ``body_origin`` [n × n_s × 2], ``force``
    [n × n_s × 2] (record values: force on the sphere in ground), ``torque`` [n × n_s]
    (record values: torque on the sphere's body about its origin, z) and
    ``half_space_force`` [n × n_s × 2].
    """
    model, state = load(request["osim_path"])
    coords = coordinate_set(model, request["coordinates"])
    names: Sequence[str] = request["contacts"]
    contacts = [_contact(model, n) for n in names]
    q = np.array(request["q"], dtype=float)
    qdot = np.array(request["qdot"], dtype=float)
    targets = np.array(request.get("targets", [[-1, 0.0]] * len(q)), dtype=float)
    ty = [c.getName() for c in coords].index("pelvis_ty")
    n, ns = len(q), len(contacts)
    out = {
        "position": np.zeros((n, ns, 2)),
        "velocity": np.zeros((n, ns, 2)),
        "omega": np.zeros((n, ns)),
        "body_origin": np.zeros((n, ns, 2)),
        "force": np.zeros((n, ns, 2)),
        "torque": np.zeros((n, ns)),
        "half_space_force": np.zeros((n, ns, 2)),
    }
    for i in range(n):
        which = int(targets[i, 0])
        if which >= 0:
            set_coordinates(model, state, coords, q[i])
            _, sphere = contacts[which]
            centre = sphere.getFrame().findStationLocationInGround(state, sphere.get_location())
            q[i, ty] += sphere.getRadius() - targets[i, 1] - centre.get(1)
        set_coordinates(model, state, coords, q[i], qdot[i])
        model.realizeDynamics(state)
        for j, (force, sphere) in enumerate(contacts):
            frame = sphere.getFrame()
            loc = sphere.get_location()
            out["position"][i, j] = _vec(frame.findStationLocationInGround(state, loc))[:2]
            out["velocity"][i, j] = _vec(frame.findStationVelocityInGround(state, loc))[:2]
            out["omega"][i, j] = frame.getAngularVelocityInGround(state).get(2)
            out["body_origin"][i, j] = _vec(frame.findBaseFrame().getPositionInGround(state))[:2]
            rec = _record(force, state)
            out["force"][i, j] = rec[_RECORD_SPHERE_FORCE][:2]
            out["torque"][i, j] = rec[_RECORD_SPHERE_TORQUE][2]
            out["half_space_force"][i, j] = rec[_RECORD_HALF_SPACE_FORCE][:2]
        if which >= 0:
            depth = contacts[which][1].getRadius() - out["position"][i, which, 1]
            if abs(depth - targets[i, 1]) > 1e-9:
                raise RuntimeError(f"state {i}: indentation {depth} instead of {targets[i, 1]}")
    out["q"] = q
    return out


def _muscle_outputs(muscle: osim.DeGrooteFregly2016Muscle, state: osim.State) -> dict[str, float]:
    return {
        "length": muscle.getLength(state),
        "lengthening_speed": muscle.getLengtheningSpeed(state),
        "fiber_length": muscle.getFiberLength(state),
        "fiber_velocity": muscle.getFiberVelocity(state),
        "norm_fiber_length": muscle.getNormalizedFiberLength(state),
        "norm_fiber_velocity": muscle.getNormalizedFiberVelocity(state),
        "cos_pennation": muscle.getCosPennationAngle(state),
        "active_force_length_multiplier": muscle.getActiveForceLengthMultiplier(state),
        "passive_force_multiplier": muscle.getPassiveForceMultiplier(state),
        "force_velocity_multiplier": muscle.getForceVelocityMultiplier(state),
        "active_fiber_force": muscle.getActiveFiberForce(state),
        "passive_fiber_force": muscle.getPassiveFiberForce(state),
        "fiber_force": muscle.getFiberForce(state),
        "tendon_force": muscle.getTendonForce(state),
        "activation": muscle.getActivation(state),
        "excitation": muscle.getControl(state),
    }


def _set_state(
    model: osim.Model,
    state: osim.State,
    coords: Sequence[osim.Coordinate],
    muscles: Sequence[osim.DeGrooteFregly2016Muscle],
    q: np.ndarray,
    qdot: np.ndarray,
    activation: np.ndarray,
    excitation: np.ndarray | None,
    tendons: dict[str, tuple[float, float]] | None = None,
) -> None:
    """Set q, q̇, activations, (optionally) excitations and the compliant tendons'
    normalised forces and rates (``tendons``: muscle name → (F̃_T, dF̃_T/dt), the state
    ``normalized_tendon_force`` and the implicit mode's discrete variable
    ``implicitderiv_normalized_tendon_force``), then realize Dynamics.

    Excitations are the muscles' controls. With no controller, ``Model::getControls``
    would fill them with the default controls; instead the whole control vector is set
    with ``Model::setControls`` after realizing Velocity (the controls cache depends on
    Velocity, so setting q or q̇ later would discard it), each muscle writing its slot
    through ``Actuator::setControls``.
    """
    set_coordinates(model, state, coords, q, qdot)
    for muscle, a in zip(muscles, activation, strict=True):
        muscle.setActivation(state, float(a))
    for muscle in muscles:
        if tendons and muscle.getName() in tendons:
            force, rate = tendons[muscle.getName()]
            muscle.setStateVariableValue(state, "normalized_tendon_force", force)
            muscle.setDiscreteVariableValue(state, "implicitderiv_normalized_tendon_force", rate)
    model.realizeVelocity(state)
    if excitation is not None:
        controls = osim.Vector(model.getNumControls(), 0.0)
        for muscle, e in zip(muscles, excitation, strict=True):
            muscle.setControls(osim.Vector(1, float(e)), controls)
        model.setControls(state, controls)
    model.realizeDynamics(state)


def fiber_force(request: dict[str, Any]) -> dict[str, np.ndarray]:
    """Muscle outputs at OpenSim's own state.

    Request: ``q``, ``qdot`` [n × n_q], ``muscles`` (names), ``activation`` [n × n_m], and
    for models with compliant tendons ``compliant`` (names) with ``tendon_force`` and
    ``tendon_force_rate`` [n × n_compliant]. Returns [n × n_m] arrays: muscle–tendon
    ``length`` and ``lengthening_speed``, ``fiber_length``, ``fiber_velocity``, their
    normalised values, ``cos_pennation``, the three curve multipliers,
    ``active_fiber_force``, ``passive_fiber_force`` (elastic + damping), ``fiber_force``
    and ``tendon_force`` (the muscle's outputs after ``realizeDynamics``), the
    ``activation`` read back, and ``equilibrium`` [n × n_compliant], each compliant
    muscle's ``getEquilibriumResidual``.
    """
    model, state = load(request["osim_path"])
    coords = coordinate_set(model, request["coordinates"])
    muscles = [_muscle(model, n) for n in request["muscles"]]
    return _muscle_task(model, state, coords, muscles, request, None)


def _muscle_task(
    model: osim.Model,
    state: osim.State,
    coords: Sequence[osim.Coordinate],
    muscles: Sequence[osim.DeGrooteFregly2016Muscle],
    request: dict[str, Any],
    extra: Any,
) -> dict[str, np.ndarray]:
    q = np.array(request["q"], dtype=float)
    qdot = np.array(request["qdot"], dtype=float)
    act = np.array(request["activation"], dtype=float)
    exc = np.array(request["excitation"], dtype=float) if "excitation" in request else None
    compliant = list(request.get("compliant", []))
    forces = np.array(request.get("tendon_force", [[]] * len(q)), dtype=float)
    rates = np.array(request.get("tendon_force_rate", [[]] * len(q)), dtype=float)
    by_name = {m.getName(): m for m in muscles}
    rows: list[dict[str, list[float]]] = []
    for i in range(len(q)):
        tendons = {
            name: (float(forces[i, k]), float(rates[i, k])) for k, name in enumerate(compliant)
        }
        _set_state(
            model,
            state,
            coords,
            muscles,
            q[i],
            qdot[i],
            act[i],
            None if exc is None else exc[i],
            tendons,
        )
        per_muscle = [_muscle_outputs(m, state) for m in muscles]
        row = {k: [d[k] for d in per_muscle] for k in per_muscle[0]}
        row["equilibrium"] = [by_name[n].getEquilibriumResidual(state) for n in compliant]
        if extra is not None:
            row.update(extra(state))
        rows.append(row)
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def metabolics(request: dict[str, Any]) -> dict[str, np.ndarray]:
    """Per-muscle rates of a ``Bhargava2004SmoothedMuscleMetabolics`` added to the model.

    Every requested muscle is added with ``addMuscle(name, muscle)`` (default muscle
    parameters, mass from specific tension and density); ``use_smoothing`` is set to
    true, ``smoothing_type`` to the request's (``"tanh"``, OpenSim's default, when it has
    none), every other property is left at its default. Request as :func:`fiber_force`
    plus ``excitation`` [n × n_m] and optionally ``smoothing_type``.
    Returns the :func:`fiber_force` arrays (``excitation`` read back through
    ``Muscle::getControl``) plus ``metabolic_rate`` [n × n_m] [W] from
    ``getMuscleMetabolicRate`` and ``total_metabolic_rate`` [n] (with the basal rate).
    """
    osim.Logger.setLevelString("error")
    model = osim.Model(request["osim_path"])
    probe = osim.Bhargava2004SmoothedMuscleMetabolics()
    probe.setName("metabolics")
    probe.set_use_smoothing(True)
    probe.set_smoothing_type(request.get("smoothing_type", "tanh"))
    for name in request["muscles"]:
        probe.addMuscle(name, _muscle(model, name))
    model.addComponent(probe)
    model.finalizeConnections()
    state = model.initSystem()
    probe = osim.Bhargava2004SmoothedMuscleMetabolics.safeDownCast(
        model.getComponent("/metabolics")
    )
    coords = coordinate_set(model, request["coordinates"])
    muscles = [_muscle(model, n) for n in request["muscles"]]
    paths = [m.getAbsolutePathString() for m in muscles]

    def rates(s: osim.State) -> dict[str, Any]:
        return {
            "metabolic_rate": [probe.getMuscleMetabolicRate(s, p) for p in paths],
            "total_metabolic_rate": probe.getTotalMetabolicRate(s),
        }

    return _muscle_task(model, state, coords, muscles, request, rates)


def parameters(request: dict[str, Any]) -> dict[str, np.ndarray]:
    """Coordinate ranges, muscle and contact properties straight from the ``.osim`` file.

    Request: ``coordinates``, ``muscles``, ``contacts`` (names). Returns
    ``coordinate_range`` [n_q × 2] and, per muscle / contact, one array per property
    named ``muscle.<property>`` / ``contact.<property>`` (OpenSim's property names), plus
    ``contact.radius``, ``contact.location`` [n_s × 2] and ``contact.segment`` (body names).
    """
    model, _ = load(request["osim_path"])
    out: dict[str, np.ndarray] = {}
    coords = coordinate_set(model, request["coordinates"])
    out["coordinate_range"] = np.array([[c.getRangeMin(), c.getRangeMax()] for c in coords])
    muscles = [_muscle(model, n) for n in request.get("muscles", [])]
    for prop in (
        "max_isometric_force",
        "optimal_fiber_length",
        "tendon_slack_length",
        "pennation_angle_at_optimal",
        "max_contraction_velocity",
        "activation_time_constant",
        "deactivation_time_constant",
        "fiber_damping",
        "passive_fiber_strain_at_one_norm_force",
        "active_force_width_scale",
        "tendon_strain_at_one_norm_force",
        "activation_dynamics_smoothing",
        "ignore_tendon_compliance",
        "ignore_passive_fiber_force",
        "min_control",
        "max_control",
    ):
        out[f"muscle.{prop}"] = np.array([float(getattr(m, f"get_{prop}")()) for m in muscles])
    contacts = [_contact(model, n) for n in request.get("contacts", [])]
    for prop in (
        "stiffness",
        "dissipation",
        "static_friction",
        "dynamic_friction",
        "viscous_friction",
        "transition_velocity",
        "constant_contact_force",
        "hertz_smoothing",
        "hunt_crossley_smoothing",
    ):
        out[f"contact.{prop}"] = np.array([float(getattr(f, f"get_{prop}")()) for f, _ in contacts])
    out["contact.radius"] = np.array([s.getRadius() for _, s in contacts])
    out["contact.location"] = np.array([_vec(s.get_location())[:2] for _, s in contacts])
    out["contact.segment"] = np.array([s.getFrame().getName() for _, s in contacts])
    return out


def springs(request: dict[str, Any]) -> dict[str, np.ndarray]:
    """Generalised force of each named ``SpringGeneralizedForce`` at the requested states.

    Request: ``q``, ``qdot`` [n × n_q] and ``springs`` (force names). Returns ``torque``
    [n × n_springs] (the force's record value) [N·m].
    """
    model, state = load(request["osim_path"])
    coords = coordinate_set(model, request["coordinates"])
    forces = []
    for name in request["springs"]:
        force = osim.SpringGeneralizedForce.safeDownCast(model.getComponent(f"/{name}"))
        if force is None:
            raise ValueError(f"/{name} is not a SpringGeneralizedForce")
        forces.append(force)
    q = np.array(request["q"], dtype=float)
    qdot = np.array(request["qdot"], dtype=float)
    torque = np.zeros((len(q), len(forces)))
    for i in range(len(q)):
        set_coordinates(model, state, coords, q[i], qdot[i])
        model.realizeDynamics(state)
        for j, force in enumerate(forces):
            torque[i, j] = _record(force, state)[0]
    return {"torque": torque}


TASKS = {
    "contact": contact,
    "springs": springs,
    "fiber_force": fiber_force,
    "metabolics": metabolics,
    "force_parameters": parameters,
}
