"""Helpers shared by the oracle tasks (OpenSim side only)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import opensim as osim


def quiet() -> None:
    """Only errors on the console, and no ``opensim.log`` left in the working directory."""
    osim.Logger.setLevelString("error")
    osim.Logger.removeFileSink()


def load(osim_path: str) -> tuple[osim.Model, osim.State]:
    """Load a model quietly and initialise its system."""
    quiet()
    model = osim.Model(osim_path)
    state = model.initSystem()
    return model, state


def coordinate_set(model: osim.Model, names: Sequence[str]) -> list[osim.Coordinate]:
    cs = model.getCoordinateSet()
    return [cs.get(n) for n in names]


def set_coordinates(
    model: osim.Model,
    state: osim.State,
    coords: Sequence[osim.Coordinate],
    q: np.ndarray,
    qdot: np.ndarray | None = None,
) -> None:
    """Set q (and q̇) by coordinate, so the mobility order of the state never matters."""
    for i, c in enumerate(coords):
        c.setValue(state, float(q[i]), False)
        if qdot is not None:
            c.setSpeedValue(state, float(qdot[i]))
    model.realizePosition(state)


def mobility_order(
    model: osim.Model, state: osim.State, coords: Sequence[osim.Coordinate]
) -> list[int]:
    """Index in ``state.getU()`` of each coordinate's speed (found by setting it)."""
    order = []
    for c in coords:
        u0 = np.array([state.getU().get(i) for i in range(state.getNU())])
        c.setSpeedValue(state, c.getSpeedValue(state) + 1.0)
        u1 = np.array([state.getU().get(i) for i in range(state.getNU())])
        c.setSpeedValue(state, c.getSpeedValue(state) - 1.0)
        changed = np.flatnonzero(np.abs(u1 - u0) > 0.5)
        if len(changed) != 1:
            raise RuntimeError(f"cannot map the speed of {c.getName()} to one mobility")
        order.append(int(changed[0]))
    return order


def disable_forces(model: osim.Model) -> None:
    """Switch off every force of a model not yet initialised: muscles, contacts and
    actuators (top-level components in ``2D_gait.osim``, hence the component walk)."""
    model.finalizeConnections()
    for comp in model.getComponentsList():
        force = osim.Force.safeDownCast(comp)
        if force is not None:
            force.set_appliesForce(False)


def generalised_forces(
    solver: osim.InverseDynamicsSolver,
    state: osim.State,
    order: Sequence[int],
    qddot: np.ndarray,
) -> np.ndarray:
    """``solver.solve(state, q̈)`` by coordinate: q̈ and the result in the order of
    ``order`` (:func:`mobility_order`), whatever the state's mobility order."""
    udot = osim.Vector(state.getNU(), 0.0)
    for j, mob in enumerate(order):
        udot.set(mob, float(qddot[j]))
    result = solver.solve(state, udot)
    return np.array([result.get(mob) for mob in order])
