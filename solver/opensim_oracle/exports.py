"""OpenSim tasks that read the project's exported files (OpenSim side only)."""

from __future__ import annotations

from typing import Any

import numpy as np
import opensim as osim

from solver.opensim_oracle.common import (
    coordinate_set,
    disable_forces,
    generalised_forces,
    mobility_order,
    quiet,
)


def inverse_dynamics_external(request: dict[str, Any]) -> dict[str, np.ndarray]:
    """Generalised forces from ``InverseDynamicsSolver`` at the states of a states
    ``.sto`` with a GRF ``.mot`` as the only applied loads.

    Every force of the model (muscles, contacts, actuators) is switched off; each foot
    gets an ``ExternalForce`` from the GRF file (``ground_force_<side>_v``, ``_p``,
    ``ground_torque_<side>_``; force and point in ground) on its body. q and q̇ are the
    states file's (``StatesTrajectory``), q̈ the request's.

    Request: ``osim``, ``coordinates`` (the project's order), ``states`` and ``grf``
    (paths), ``feet`` ({side: body}, e.g. ``{"r": "calcn_r", "l": "calcn_l"}``), ``qddot``
    [n × n_q] (one row per row of the states file, the project's order).

    Returns ``time`` [n] (the states file's) and ``tau`` [n × n_q], the project's order.
    """
    quiet()
    model = osim.Model(request["osim"])
    disable_forces(model)
    # ExternalForce keeps a reference to its data source: it must outlive the solves.
    grf = osim.Storage(request["grf"])
    for side, body in request["feet"].items():
        force = osim.ExternalForce(
            grf,
            f"ground_force_{side}_v",
            f"ground_force_{side}_p",
            f"ground_torque_{side}_",
            body,
            "ground",
            "ground",
        )
        force.setName(f"grf_{side}")
        model.addForce(force)
    model.initSystem()
    table = osim.TimeSeriesTable(request["states"])
    # Missing columns allowed: the file has no state of the disabled forces' own (none
    # here, but a compliant tendon's fibre length would be one); extra columns are not.
    trajectory = osim.StatesTrajectory.createFromStatesTable(model, table, True, False, False)
    qddot = np.array(request["qddot"], dtype=float)
    if qddot.shape != (trajectory.getSize(), len(request["coordinates"])):
        raise ValueError(
            f"qddot has shape {qddot.shape}; the states file has {trajectory.getSize()} rows "
            f"of {len(request['coordinates'])} coordinates"
        )
    coords = coordinate_set(model, request["coordinates"])
    solver = osim.InverseDynamicsSolver(model)
    order: list[int] | None = None
    time = np.empty(len(qddot))
    tau = np.empty_like(qddot)
    for i in range(trajectory.getSize()):
        state = trajectory.get(i)
        if order is None:
            order = mobility_order(model, state, coords)
        model.realizeVelocity(state)
        time[i] = state.getTime()
        tau[i] = generalised_forces(solver, state, order, qddot[i])
    return {"time": time, "tau": tau}


def states_table(request: dict[str, Any]) -> dict[str, np.ndarray]:
    """A states ``.sto`` read strictly into the model's own states: every state variable of
    the model must be a column, and every column a state (``StatesTrajectory::
    createFromStatesTable`` raises otherwise). Then each named muscle's tendon force.

    Request: ``osim``, ``states`` (path), ``muscles`` (names). Returns ``tendon_force``
    [n × n_muscles] [N] (``getTendonForce`` after ``realizeDynamics``, the implicit
    tendon force rate at its default 0).
    """
    quiet()
    model = osim.Model(request["osim"])
    model.initSystem()
    table = osim.TimeSeriesTable(request["states"])
    trajectory = osim.StatesTrajectory.createFromStatesTable(model, table, False, False, False)
    muscles = [
        osim.DeGrooteFregly2016Muscle.safeDownCast(model.getComponent(f"/{n}"))
        for n in request["muscles"]
    ]
    force = np.empty((trajectory.getSize(), len(muscles)))
    for i in range(trajectory.getSize()):
        state = trajectory.get(i)
        model.realizeDynamics(state)
        force[i] = [m.getTendonForce(state) for m in muscles]
    return {"tendon_force": force}


TASKS = {"inverse_dynamics_external": inverse_dynamics_external, "states_table": states_table}
