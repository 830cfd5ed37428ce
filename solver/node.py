"""The musculoskeletal model at one collocation point, as one named CasADi Function.

Implicit skeleton dynamics (Falisse et al. 2019, PLOS One; Falisse et al., *Computationally
efficient predictive muscle-driven simulations of 3D walking*, congress abstract): q̈ is a
control and the inverse-dynamics residual ``ID(q, q̇, q̈, F_contact) − τ_muscles −
τ_actuators − τ_springs − τ_knee_limit`` is a path constraint. A compliant tendon adds its
normalised force F̃_T as a state and its rate as a control, and the muscle's equilibrium
F̃_T − F_M cos α / F_max as another path constraint (De Groote et al. 2016, Ann Biomed Eng,
the implicit formulation). Everything a criterion or a
report needs at a node is an output of the same function, so the NLP evaluates the model
once per point.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca

from solver import contact, metabolics, muscles, paths, skeleton
from solver.model import Model
from solver.sides import LEFT, RIGHT, SIDE_SUFFIXES, side_of

INPUTS = ("q", "qdot", "qddot", "a", "e", "tau_act", "ft", "dft")
OUTPUTS = (
    "residual",
    "adot",
    "grf",
    "grf_rate",
    "head_acc",
    "metabolic",
    "knee_limit",
    "sphere_gap",
    "moments",
    "muscle_force",
    "actuator_power",
    "equilibrium",
    "metabolic_floors",
)


@dataclass(frozen=True)
class NodeLayout:
    """Sizes of the node function's inputs (``n_q``, ``n_m`` muscles, ``n_act`` actuators,
    ``n_ft`` compliant tendons)."""

    n_q: int
    n_m: int
    n_act: int
    n_ft: int

    def states(self, x: Any) -> dict[str, Any]:
        """The node's state inputs from a column (or matrix) of states (q, q̇, a, F̃_T)."""
        nq, nm = self.n_q, self.n_m
        return {
            "q": x[:nq],
            "qdot": x[nq : 2 * nq],
            "a": x[2 * nq : 2 * nq + nm],
            "ft": x[2 * nq + nm : 2 * nq + nm + self.n_ft],
        }

    def controls(self, u: Any) -> dict[str, Any]:
        """The node's control inputs from a column (or matrix) of controls
        (e, τ_act, q̈, dF̃_T/dt)."""
        nm, na, nq = self.n_m, self.n_act, self.n_q
        return {
            "e": u[:nm],
            "tau_act": u[nm : nm + na],
            "qddot": u[nm + na : nm + na + nq],
            "dft": u[nm + na + nq : nm + na + nq + self.n_ft],
        }


def node_layout(model: Model) -> NodeLayout:
    """The sizes of :func:`node_function`'s inputs for ``model``: its coordinates, muscles,
    actuators and compliant tendons."""
    return NodeLayout(
        len(model.coordinates),
        len(model.muscles),
        len(model.actuators),
        len(model.compliant_muscle_names),
    )


def foot_of(segment: str) -> int:
    """0 for the right foot, 1 for the left (by the segment name's suffix)."""
    side = side_of(segment)
    if side is None:
        raise ValueError(
            f"contact segment {segment!r} is neither right ({RIGHT}) nor left ({LEFT})"
        )
    return side


def knee_coordinates(model: Model) -> tuple[str, str]:
    """(right, left) knee coordinate names."""
    knees = tuple(f"knee_angle{side}" for side in SIDE_SUFFIXES)
    for name in knees:
        if name not in model.coordinate_names:
            raise ValueError(f"model has no coordinate {name} for the knee limit")
    return knees[0], knees[1]


def node_function(model: Model, metabolic_model: str = "bhargava2004") -> ca.Function:
    """Named CasADi Function ``node(q, qdot, qddot, a, e, tau_act, ft, dft) -> (...)``.

    ``ft`` and ``dft`` are the compliant tendons' normalised forces F̃_T [-] and their
    rates [1/s] (``Model.compliant_muscle_names``; empty for a model of rigid tendons).

    Outputs
    -------
    residual : [n_q] inverse-dynamics residual [N·m | N] (zero when the dynamics hold).
    adot : [n_m] activation rates [1/s] (De Groote et al. 2016).
    grf : [4] ground reaction force (right x, right y, left x, left y) [N].
    grf_rate : [4] its exact time derivative ∂F/∂q·q̇ + ∂F/∂q̇·q̈ [N/s].
    head_acc : [2] head point acceleration (x, y) [m/s²].
    metabolic : [n_m] metabolic rate per muscle [W] (``metabolic_model``).
    knee_limit : [2] knee limit torque (right, left) [N·m].
    sphere_gap : [n_contacts] height of each sphere's bottom above ground [m].
    moments : [n_q] net generalised force of muscles, actuators, springs and limits
        [N·m | N].
    muscle_force : [n_m] tendon forces [N].
    actuator_power : [n_act] mechanical power of each actuator, τ·q̇ [W].
    equilibrium : [n_ft] each compliant tendon's F̃_T − F_M cos α / F_max [-].
    metabolic_floors : [2 n_m] for an epigraph ``metabolic_model``
        (:data:`solver.metabolics.EPIGRAPH_MODELS`) each muscle's E, then each muscle's
        m · 1 W/kg + Ẇ [W] (:func:`solver.metabolics.bhargava2004_epigraph_floors`);
        empty for the other models.
    """
    lay = node_layout(model)
    rate_fn = metabolics.metabolic_model(metabolic_model)
    floors_fn = metabolics.EPIGRAPH_MODELS.get(metabolic_model)
    q = ca.SX.sym("q", lay.n_q)
    qdot = ca.SX.sym("qdot", lay.n_q)
    qddot = ca.SX.sym("qddot", lay.n_q)
    a = ca.SX.sym("a", lay.n_m)
    e = ca.SX.sym("e", lay.n_m)
    tau_act = ca.SX.sym("tau_act", lay.n_act)
    ft = ca.SX.sym("ft", lay.n_ft)
    dft = ca.SX.sym("dft", lay.n_ft)
    tendon = {name: k for k, name in enumerate(model.compliant_muscle_names)}

    kin = skeleton.segment_kinematics(model, q, qdot, qddot)
    external, grf_parts, gaps = [], [[0, 0], [0, 0]], []
    for sphere in model.contacts:
        pk = skeleton.point_kinematics(kin, sphere.segment, sphere.location)
        f = contact.contact_force(
            sphere, pk.pos[0], pk.pos[1], pk.vel[0], pk.vel[1], kin[sphere.segment].omega
        )
        external.append(skeleton.ExternalForce(sphere.segment, (f.px, f.py), (f.fx, f.fy)))
        side = foot_of(sphere.segment)
        grf_parts[side][0] += f.fx
        grf_parts[side][1] += f.fy
        gaps.append(pk.pos[1] - sphere.radius)
    grf = ca.vertcat(grf_parts[0][0], grf_parts[0][1], grf_parts[1][0], grf_parts[1][1])
    grf_rate = ca.jtimes(grf, ca.vertcat(q, qdot), ca.vertcat(qdot, qddot))

    tau_id = ca.vertcat(*skeleton.inverse_dynamics(model, q, qdot, qddot, external))

    moments = [ca.SX(0)] * lay.n_q
    forces, rates, equilibrium = [], [], []
    totals, heat_floors = [], []
    for i, m in enumerate(model.muscles):
        l_mt = paths.muscle_tendon_length(model, m, q)
        v_mt = paths.lengthening_speed(model, m, q, qdot)
        k = tendon.get(m.name)
        state = () if k is None else (ft[k], dft[k])
        st = muscles.muscle_tendon_force(m, a[i], l_mt, v_mt, *state)
        if k is not None:
            equilibrium.append(st.equilibrium)
        for name, r in paths.moment_arms(model, m, q).items():
            j = model.coordinate_index(name)
            moments[j] = moments[j] + r * st.tendon_force
        forces.append(st.tendon_force)
        fibre = (st.fiber_length, st.fiber_velocity, st.fiber.active, st.fiber.total)
        rates.append(rate_fn(m, e[i], a[i], *fibre))
        if floors_fn is not None:
            total, heat_floor = floors_fn(m, e[i], a[i], *fibre)
            totals.append(total)
            heat_floors.append(heat_floor)
    act_power = []
    for k, act in enumerate(model.actuators):
        j = model.coordinate_index(act.coordinate)
        moments[j] = moments[j] + tau_act[k]
        act_power.append(tau_act[k] * qdot[j])
    for spring in model.springs:
        j = model.coordinate_index(spring.coordinate)
        moments[j] = moments[j] + skeleton.spring_torque(spring, q[j], qdot[j])
    limits = []
    for name in knee_coordinates(model):
        j = model.coordinate_index(name)
        t = skeleton.knee_limit_torque(model, q[j], qdot[j])
        moments[j] = moments[j] + t
        limits.append(t)
    moments_v = ca.vertcat(*moments)
    adot = ca.vertcat(
        *(muscles.muscle_activation_rate(m, e[i], a[i]) for i, m in enumerate(model.muscles))
    )
    head = skeleton.point_kinematics(kin, model.head.segment, model.head.location)

    return ca.Function(
        "node",
        [q, qdot, qddot, a, e, tau_act, ft, dft],
        [
            tau_id - moments_v,
            adot,
            grf,
            grf_rate,
            ca.vertcat(*head.acc),
            ca.vertcat(*rates),
            ca.vertcat(*limits),
            ca.vertcat(*gaps),
            moments_v,
            ca.vertcat(*forces),
            ca.vertcat(*act_power),
            ca.vertcat(*equilibrium) if equilibrium else ca.SX(0, 1),
            ca.vertcat(*totals, *heat_floors) if totals else ca.SX(0, 1),
        ],
        list(INPUTS),
        list(OUTPUTS),
    )
