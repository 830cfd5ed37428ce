"""The force rows of ``gaittune check model``: contact, muscle fibre force, metabolics.

Each comparison evaluates our force law (:mod:`solver.contact`, :mod:`solver.muscles`,
:mod:`solver.metabolics`) on inputs taken from OpenSim's own state, so that a row
isolates one law; the kinematics that produce those inputs (sphere positions and
velocities, muscle–tendon lengths and speeds) are checked by the kinematics rows.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from solver.check import Row, error_row, random_states
from solver.contact import contact_force
from solver.metabolics import Bhargava2004Options, bhargava2004_terms
from solver.model import Model
from solver.muscles import muscle_tendon_force
from solver.opensim_oracle.client import run_oracle
from solver.skeleton import spring_torque

# Relative errors count only where OpenSim's value exceeds these floors (the 1 N
# for contact; the same for muscle forces; metabolic rates can cancel to exactly 0 W in
# eccentric contractions, where a relative error is meaningless).
CONTACT_FLOOR = 1.0  # [N]
MUSCLE_FORCE_FLOOR = 1.0  # [N]
METABOLIC_FLOOR = 1e-3  # [W]

CONTACT_TOLERANCE = 1e-6
FIBER_FORCE_TOLERANCE = 1e-6
METABOLIC_TOLERANCE = 1e-4
SPRING_TOLERANCE = 1e-9  # [N·m]
EQUILIBRIUM_TOLERANCE = 1e-9  # [-]

# Compliant tendons' states in the muscle rows: F̃_T uniform in this range [-], its rate
# uniform in ±TENDON_FORCE_RATE_DRAWN [1/s].
TENDON_FORCE_RANGE = (0.0, 1.0)
TENDON_FORCE_RATE_DRAWN = 10.0

# Contact states: in every state but each fifth, pelvis_ty is shifted so that one sphere
# (taking turns) is indented by a depth drawn in this range [m]; every third state has
# its speeds scaled down so that slip speeds fall around the friction transition velocity.
CONTACT_DEPTH_RANGE = (0.5e-3, 8e-3)
SLOW_SPEED_SCALE = 0.05


def _request(model: Model, osim_path: Path, states: dict[str, np.ndarray]) -> dict[str, Any]:
    return {
        "osim_path": str(Path(osim_path).resolve()),
        "coordinates": list(model.coordinate_names),
        "q": states["q"].tolist(),
        "qdot": states["qdot"].tolist(),
    }


def contact_states(model: Model, n_states: int, seed: int) -> dict[str, np.ndarray]:
    """Random states for the contact row, with their indentation targets.

    Returns ``q``, ``qdot`` [n × n_q] and ``targets`` [n × 2] = (sphere index or −1,
    indentation [m]) as the ``contact`` oracle task takes them.
    """
    states = random_states(model, n_states, seed)
    rng = np.random.default_rng([seed, 1])
    n_spheres = len(model.contacts)
    idx = np.arange(n_states)
    which = np.where(idx % 5 == 4, -1, idx % n_spheres)
    depth = rng.uniform(*CONTACT_DEPTH_RANGE, n_states)
    qdot = states["qdot"] * np.where(idx % 3 == 2, SLOW_SPEED_SCALE, 1.0)[:, None]
    return {"q": states["q"], "qdot": qdot, "targets": np.column_stack([which, depth])}


def contact_arrays(
    model: Model, osim_path: Path, n_states: int, seed: int
) -> dict[str, np.ndarray]:
    """Our contact forces and OpenSim's at the same sphere states.

    The sphere centre positions and velocities and the segments' angular velocities are
    OpenSim's (returned by the oracle): this isolates the force law from the skeleton's
    kinematics, which the inverse-dynamics row checks.

    Returns ``ours``/``theirs`` forces [n × n_s × 2] (on the sphere, in ground),
    ``ours_moment``/``theirs_moment`` [n × n_s] (about the sphere body's origin, which
    checks the application point), and the oracle's raw arrays under ``oracle.*``.
    """
    states = contact_states(model, n_states, seed)
    request = {
        **_request(model, osim_path, states),
        "contacts": [c.name for c in model.contacts],
        "targets": states["targets"].tolist(),
    }
    res = run_oracle("contact", request)
    pos, vel, omega = res["position"], res["velocity"], res["omega"]
    ours = np.zeros_like(res["force"])
    moment = np.zeros_like(res["torque"])
    for j, sphere in enumerate(model.contacts):
        f = contact_force(
            sphere, pos[:, j, 0], pos[:, j, 1], vel[:, j, 0], vel[:, j, 1], omega[:, j]
        )
        ours[:, j, 0], ours[:, j, 1] = f.fx, f.fy
        moment[:, j] = f.moment_about(res["body_origin"][:, j, 0], res["body_origin"][:, j, 1])
    return {
        "ours": ours,
        "theirs": res["force"],
        "ours_moment": moment,
        "theirs_moment": res["torque"],
        **{f"oracle.{k}": v for k, v in res.items()},
    }


def compare_contact(model: Model, osim_path: Path, n_states: int, seed: int) -> Row:
    """Contact force of each sphere (x, y), feet in and out of contact, vs OpenSim."""
    a = contact_arrays(model, osim_path, n_states, seed)
    return error_row(
        "contact force per sphere (x, y) > 1 N",
        "OpenSim SmoothSphereHalfSpaceForce record",
        a["ours"],
        a["theirs"],
        unit="N",
        max_tolerance=CONTACT_TOLERANCE,
        relative_floor=CONTACT_FLOOR,
    )


def _muscle_request(
    model: Model, osim_path: Path, n_states: int, seed: int, excitation: bool
) -> dict[str, Any]:
    states = random_states(model, n_states, seed)
    # Compliant tendons: normalised forces and rates drawn from their own stream, so that
    # a model without them gets the same request as before.
    tendon_rng = np.random.default_rng([seed, 2])
    n_ft = len(model.compliant_muscle_names)
    request = {
        **_request(model, osim_path, states),
        "muscles": list(model.muscle_names),
        "activation": states["activation"].tolist(),
        "compliant": list(model.compliant_muscle_names),
        "tendon_force": np.interp(
            tendon_rng.random((n_states, n_ft)), (0.0, 1.0), TENDON_FORCE_RANGE
        ).tolist(),
        "tendon_force_rate": (
            TENDON_FORCE_RATE_DRAWN * (2 * tendon_rng.random((n_states, n_ft)) - 1)
        ).tolist(),
    }
    if excitation:
        # A second seeded draw in the same range as the activations.
        request["excitation"] = random_states(model, n_states, seed + 1)["activation"].tolist()
    return request


def _our_muscles(model: Model, res: dict[str, np.ndarray], request: dict[str, Any]) -> list[Any]:
    """Our muscle states at OpenSim's muscle–tendon lengths and lengthening speeds (and,
    for a compliant tendon, at the request's tendon force and rate)."""
    compliant = request["compliant"]
    shape = (len(res["activation"]), len(compliant))
    forces = np.array(request["tendon_force"], float).reshape(shape)
    rates = np.array(request["tendon_force_rate"], float).reshape(shape)
    out = []
    for j, m in enumerate(model.muscles):
        tendon: tuple[np.ndarray, ...] = ()
        if m.name in compliant:
            k = compliant.index(m.name)
            tendon = (forces[:, k], rates[:, k])
        out.append(
            muscle_tendon_force(
                m,
                res["activation"][:, j],
                res["length"][:, j],
                res["lengthening_speed"][:, j],
                *tendon,
            )
        )
    return out


def muscle_arrays(model: Model, osim_path: Path, n_states: int, seed: int) -> dict[str, np.ndarray]:
    """Our muscle quantities and OpenSim's outputs [n × n_m], at OpenSim's l_MT and v_MT.

    Keys ``ours.<name>`` and ``theirs.<name>`` for ``fiber_length``, ``fiber_velocity``,
    ``active_fiber_force``, ``passive_fiber_force``, ``fiber_force``, ``tendon_force``, and
    ``equilibrium`` [n × n_compliant] (the compliant tendons' residuals).
    """
    request = _muscle_request(model, osim_path, n_states, seed, False)
    res = run_oracle("fiber_force", request)
    mts = _our_muscles(model, res, request)
    ours = {
        "fiber_length": [s.fiber_length for s in mts],
        "fiber_velocity": [s.fiber_velocity for s in mts],
        "active_fiber_force": [s.fiber.active for s in mts],
        "passive_fiber_force": [s.fiber.passive for s in mts],
        "fiber_force": [s.fiber.total for s in mts],
        "tendon_force": [s.tendon_force for s in mts],
    }
    by_name = dict(zip(model.muscle_names, mts, strict=True))
    ours["equilibrium"] = [by_name[n].equilibrium for n in model.compliant_muscle_names]
    out = {
        f"ours.{k}": np.column_stack(v) if v else np.zeros((n_states, 0)) for k, v in ours.items()
    }
    out.update({f"theirs.{k}": res[k] for k in ours})
    return out


def compare_fiber_force(model: Model, osim_path: Path, n_states: int, seed: int) -> Row:
    """Fibre and tendon force of each muscle at OpenSim's own length and velocity."""
    a = muscle_arrays(model, osim_path, n_states, seed)
    keys = ("fiber_force", "tendon_force")
    return error_row(
        "muscle fibre & tendon force at OpenSim's l, v",
        "OpenSim DeGrooteFregly2016Muscle outputs",
        np.stack([a[f"ours.{k}"] for k in keys]),
        np.stack([a[f"theirs.{k}"] for k in keys]),
        unit="N",
        max_tolerance=FIBER_FORCE_TOLERANCE,
        relative_floor=MUSCLE_FORCE_FLOOR,
    )


def metabolic_arrays(
    model: Model, osim_path: Path, n_states: int, seed: int, smoothing_type: str = "tanh"
) -> dict[str, np.ndarray]:
    """Our smoothed Bhargava rates and OpenSim's, per muscle [n × n_m] [W].

    Ours are computed end to end from OpenSim's muscle–tendon length and speed and the
    requested activation and excitation (our fibre state, our fibre forces, our rate), so
    the row covers the chain the optimal control problem uses. ``smoothing_type`` is
    OpenSim's (``"tanh"`` or ``"huber"``), set on both sides.
    """
    options = Bhargava2004Options(smoothing_type=smoothing_type)
    request = _muscle_request(model, osim_path, n_states, seed, True)
    res = run_oracle("metabolics", {**request, "smoothing_type": smoothing_type})
    mts = _our_muscles(model, res, request)
    rates = [
        bhargava2004_terms(
            m,
            res["excitation"][:, j],
            res["activation"][:, j],
            s.fiber_length,
            s.fiber_velocity,
            s.fiber.active,
            s.fiber.total,
            options,
        ).total
        for j, (m, s) in enumerate(zip(model.muscles, mts, strict=True))
    ]
    return {"ours": np.column_stack(rates), "theirs": res["metabolic_rate"]}


def compare_metabolics(
    model: Model, osim_path: Path, n_states: int, seed: int, smoothing_type: str = "tanh"
) -> Row:
    """Smoothed Bhargava 2004 metabolic rate of each muscle vs OpenSim."""
    a = metabolic_arrays(model, osim_path, n_states, seed, smoothing_type)
    tanh = smoothing_type == "tanh"
    per_muscle = "smoothed rate per muscle" if tanh else f"rate per muscle, {smoothing_type}"
    return error_row(
        f"Bhargava 2004 {per_muscle}",
        f"OpenSim Bhargava2004SmoothedMuscleMetabolics, smoothing_type {smoothing_type}",
        a["ours"],
        a["theirs"],
        unit="W",
        max_tolerance=METABOLIC_TOLERANCE,
        relative_floor=METABOLIC_FLOOR,
    )


def compare_metabolics_huber(model: Model, osim_path: Path, n_states: int, seed: int) -> Row:
    """:func:`compare_metabolics` with OpenSim's Huber switches (``bhargava2004_huber``)."""
    return compare_metabolics(model, osim_path, n_states, seed, "huber")


def compare_equilibrium(model: Model, osim_path: Path, n_states: int, seed: int) -> Row:
    """Each compliant tendon's equilibrium residual F̃_T − F_M cos α / F_max vs OpenSim's
    ``getEquilibriumResidual`` (implicit tendon dynamics), at OpenSim's l and v and the
    drawn tendon forces and rates; the fibre and tendon force row covers the forces."""
    a = muscle_arrays(model, osim_path, n_states, seed)
    return error_row(
        "compliant tendon equilibrium residual",
        "OpenSim DeGrooteFregly2016Muscle getEquilibriumResidual",
        a["ours.equilibrium"],
        a["theirs.equilibrium"],
        unit="-",
        max_tolerance=EQUILIBRIUM_TOLERANCE,
    )


def compare_springs(model: Model, osim_path: Path, n_states: int, seed: int) -> Row:
    """Passive coordinate springs (``SpringGeneralizedForce``, e.g. the toes') vs OpenSim,
    at random states."""
    states = random_states(model, n_states, seed)
    request = {**_request(model, osim_path, states), "springs": [k.name for k in model.springs]}
    theirs = run_oracle("springs", request)["torque"]
    ours = np.column_stack(
        [
            spring_torque(
                k,
                states["q"][:, model.coordinate_index(k.coordinate)],
                states["qdot"][:, model.coordinate_index(k.coordinate)],
            )
            for k in model.springs
        ]
    )
    return error_row(
        "coordinate spring torque",
        "OpenSim SpringGeneralizedForce record value",
        ours,
        theirs,
        unit="N·m",
        max_tolerance=SPRING_TOLERANCE,
    )


COMPARISONS = [compare_contact, compare_fiber_force, compare_metabolics, compare_metabolics_huber]
