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
