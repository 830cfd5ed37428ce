"""Comparisons of the skeleton and the muscle paths with OpenSim (see :mod:`solver.check`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from solver import paths, skeleton
from solver.check import Row, error_row, random_states
from solver.model import Model
from solver.node import foot_of
from solver.opensim_oracle.client import run_oracle


def _request(model: Model, osim: Path, states: dict[str, np.ndarray]) -> dict[str, object]:
    return {
        "osim": str(osim.resolve()),
        "coordinates": list(model.coordinate_names),
        "muscles": list(model.muscle_names),
        **{k: v.tolist() for k, v in states.items()},
    }


def compare_inverse_dynamics(model: Model, osim: Path, n_states: int, seed: int) -> Row:
    """τ = ID(q, q̇, q̈) for all coordinates against OpenSim's ``InverseDynamicsSolver``."""
    states = random_states(model, n_states, seed)
    theirs = run_oracle("inverse_dynamics", _request(model, osim, states))["tau"]
    ours = skeleton.stack(
        skeleton.inverse_dynamics(model, states["q"].T, states["qdot"].T, states["qddot"].T)
    ).T
    return error_row(
        "inverse dynamics, all coordinates",
        "InverseDynamicsSolver",
        ours,
        theirs,
        unit="N·m|N",
        max_tolerance=1e-6,
    )


def _geometry(
    model: Model, osim: Path, n_states: int, seed: int
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    states = random_states(model, n_states, seed)
    return run_oracle("muscle_geometry", _request(model, osim, states)), states["q"]


def compare_lengths(model: Model, osim: Path, n_states: int, seed: int) -> Row:
    """Fitted l_MT against ``Muscle.getLength`` at random states in the working ranges."""
    theirs, q = _geometry(model, osim, n_states, seed)
    ours = np.stack([paths.muscle_tendon_length(model, m, q.T) for m in model.muscles], axis=1)
    return error_row(
        "muscle-tendon length",
        "Muscle.getLength",
        ours,
        theirs["length"],
        unit="m",
        max_tolerance=2e-3,
        rms_tolerance=0.5e-3,
    )


def compare_moment_arms(model: Model, osim: Path, n_states: int, seed: int) -> Row:
    """Moment arms about every crossed coordinate against ``Muscle.computeMomentArm``.

    Pairs the fit does not cross must have no moment arm in OpenSim either; such a pair
    with one larger than 0.1 mm makes the row fail (its error is set to infinity).
    """
    theirs, q = _geometry(model, osim, n_states, seed)
    arm = theirs["moment_arm"]
    ours_list, theirs_list = [], []
    for k, m in enumerate(model.muscles):
        arms = paths.moment_arms(model, m, q.T)
        for j, name in enumerate(model.coordinate_names):
            if name in arms:
                ours_list.append(np.asarray(arms[name]))
                theirs_list.append(arm[:, k, j])
            elif np.abs(arm[:, k, j]).max() > 1e-4:
                ours_list.append(np.full(len(q), np.inf))
                theirs_list.append(arm[:, k, j])
    return error_row(
        "moment arms (crossed coordinates)",
        "Muscle.computeMomentArm",
        np.stack(ours_list),
        np.stack(theirs_list),
        unit="m",
        max_tolerance=3e-3,
        rms_tolerance=1e-3,
    )


COMPARISONS = [compare_inverse_dynamics, compare_lengths, compare_moment_arms]


def exported_inverse_dynamics(
    model: Model, osim: Path, states: Path, grf: Path, qddot: np.ndarray
) -> dict[str, np.ndarray]:
    """OpenSim's ``InverseDynamicsSolver`` on the exported files: q, q̇ from ``states``
    (:func:`solver.export.export_states`), the feet's loads from ``grf``
    (:func:`solver.export.export_grf`) as ``ExternalForce``\\ s and no other force,
    q̈ [n × n_q] given. ``time`` [n] and ``tau`` [n × n_q] (``model``'s coordinate order).
    """
    feet: dict[str, str] = {}
    for sphere in model.contacts:
        side = "r" if foot_of(sphere.segment) == 0 else "l"
        if feet.setdefault(side, sphere.segment) != sphere.segment:
            raise ValueError(
                f"the {side} foot's contact spheres are on {feet[side]} and {sphere.segment}: "
                "one ExternalForce per foot cannot carry them"
            )
    request = {
        "osim": str(osim.resolve()),
        "coordinates": list(model.coordinate_names),
        "states": str(Path(states).resolve()),
        "grf": str(Path(grf).resolve()),
        "feet": feet,
        "qddot": np.asarray(qddot, dtype=float).tolist(),
    }
    return run_oracle("inverse_dynamics_external", request)
