"""Export a solution to OpenSim files: states ``.sto`` and ground reaction forces ``.mot``.

The states file uses OpenSim 4's state-variable paths (``/jointset/<joint>/<coordinate>/
value`` and ``/speed``, ``/<muscle>/activation`` and, for a compliant tendon,
``/<muscle>/normalized_tendon_force`` for the top-level muscles of
``2D_gait.osim``), angles in radians, so it plays in the OpenSim GUI on the model it came
from. The GRF file follows OpenSim's ExternalLoads convention (force, point and torque
per foot, ``ground_force_r_vx`` …); the point is the centre of pressure on the floor
and the free torque is zero wherever the foot pushes on it (planar model). Force, point
and torque together have exactly the moment of the contact spheres' forces, so OpenSim's
inverse dynamics with the file as external loads gives the solution's joint moments.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from solver import contact, skeleton
from solver.model import Model
from solver.node import foot_of
from solver.solution import GaitSolution

#: Below this vertical force [N] a foot's centre of pressure is undefined: the export
#: holds the last one there and the free torque carries the rest of the moment.
_MIN_FORCE_N = 1e-9


def _write_table(
    path: Path, name: str, header: list[str], data: np.ndarray, in_degrees: bool = False
) -> Path:
    lines = [
        name,
        "version=1",
        f"nRows={data.shape[0]}",
        f"nColumns={data.shape[1]}",
        f"inDegrees={'yes' if in_degrees else 'no'}",
        "endheader",
        "\t".join(header),
    ]
    # 17 significant digits: every float64 round-trips, so OpenSim reads the solution's
    # own numbers (rounded states would move its inverse dynamics off the joint moments).
    lines += ["\t".join(f"{v:.17g}" for v in row) for row in data]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_states(
    model: Model,
    time: np.ndarray,
    q: np.ndarray,
    qdot: np.ndarray,
    activations: np.ndarray,
    path: str | Path,
    tendon_forces: np.ndarray | None = None,
) -> Path:
    """Write states (q, q̇ [n × n_q], activations [n × n_m] and the compliant tendons'
    normalised forces [n × n_ft], OpenSim's ``normalized_tendon_force``) as an OpenSim
    ``.sto`` file."""
    joint_of = {c: s.joint for s in model.segments for c in s.coordinates}
    header = ["time"]
    columns = [time]
    for j, name in enumerate(model.coordinate_names):
        header += [
            f"/jointset/{joint_of[name]}/{name}/value",
            f"/jointset/{joint_of[name]}/{name}/speed",
        ]
        columns += [q[:, j], qdot[:, j]]
    for k, name in enumerate(model.muscle_names):
        header.append(f"/{name}/activation")
        columns.append(activations[:, k])
    tendons = model.compliant_muscle_names
    forces = np.zeros((len(time), 0)) if tendon_forces is None else np.asarray(tendon_forces)
    if tendons and forces.shape != (len(time), len(tendons)):
        raise ValueError(
            f"tendon forces of shape {forces.shape}; the model has {len(tendons)} compliant "
            f"tendons over {len(time)} samples"
        )
    for k, name in enumerate(tendons):
        header.append(f"/{name}/normalized_tendon_force")
        columns.append(forces[:, k])
    return _write_table(Path(path), "states", header, np.column_stack(columns))


def export_states(model: Model, solution: GaitSolution, path: str | Path) -> Path:
    """Write the full cycle's q, q̇, activations and tendon forces as an OpenSim states
    ``.sto`` file."""
    c = solution.cycle
    return write_states(
        model, c.time, c.coordinates, c.speeds, solution.activations, path, solution.tendon_forces
    )


def floor_point_x(px: np.ndarray, py: np.ndarray, fx: np.ndarray, fy: np.ndarray) -> np.ndarray:
    """x [m] of the point on the floor (y = 0) where the summed force, with no free
    torque, has the same moment about the origin as forces (fx, fy) [N] applied at
    points (px, py) [m] (rows: the forces, columns: the samples).

    Mz = Σ (px·fy − py·fx) = x·Σfy: the planar centre of pressure. The force-weighted mean
    of px alone drops the −py·fx term, and the spheres' application points sit below the
    floor in stance (by half the sphere's indentation).
    """
    return np.asarray(np.sum(px * fy - py * fx, axis=0) / np.sum(fy, axis=0))


def _foot_forces(model: Model, solution: GaitSolution) -> dict[str, tuple[np.ndarray, ...]]:
    """(px, py, fx, fy) of each foot's spheres' forces over the full cycle, by side
    (rows: the spheres, columns: the samples) [m], [N]."""
    cycle = solution.cycle
    q, qdot = cycle.coordinates.T, cycle.speeds.T
    kin = skeleton.segment_kinematics(model, q, qdot)
    rows: dict[str, list[tuple[np.ndarray, ...]]] = {"r": [], "l": []}
    for sphere in model.contacts:
        pk = skeleton.point_kinematics(kin, sphere.segment, sphere.location)
        f = contact.contact_force(
            sphere, pk.pos[0], pk.pos[1], pk.vel[0], pk.vel[1], kin[sphere.segment].omega
        )
        side = "r" if foot_of(sphere.segment) == 0 else "l"
        rows[side].append(tuple(np.asarray(v, float) for v in (f.px, f.py, f.fx, f.fy)))
    return {
        side: tuple(np.array(c) for c in zip(*forces, strict=True)) for side, forces in rows.items()
    }


def _cop(px: np.ndarray, py: np.ndarray, fx: np.ndarray, fy: np.ndarray) -> np.ndarray:
    loaded = np.sum(fy, axis=0) > _MIN_FORCE_N
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(loaded, floor_point_x(px, py, fx, fy), np.nan)


def centre_of_pressure(model: Model, solution: GaitSolution) -> dict[str, np.ndarray]:
    """x of each foot's centre of pressure on the floor [m] (:func:`floor_point_x` of its
    spheres' forces); ``nan`` where the foot pushes on the floor with less than
    :data:`_MIN_FORCE_N` (in the air, or pulled down by the contact's damping as it
    lifts off)."""
    return {side: _cop(*f) for side, f in _foot_forces(model, solution).items()}


def export_grf(model: Model, solution: GaitSolution, path: str | Path) -> Path:
    """Write each foot's GRF, point and free torque as a ``.mot`` file.

    The point is the centre of pressure (:func:`centre_of_pressure`) with a zero free
    torque. Where that is undefined the point is interpolated between its neighbours
    (held at the ends; OpenSim needs finite numbers) and the free torque about z is the
    rest of the spheres' moment, Σ(px·fy − py·fx) − x·Σfy, so the loads stay exact.
    """
    cycle = solution.cycle
    header = ["time"]
    columns = [cycle.time]
    zeros = np.zeros_like(cycle.time)
    feet = _foot_forces(model, solution)
    for side, grf in (("r", cycle.grf_right), ("l", cycle.grf_left)):
        px, py, fx, fy = feet[side]
        x = _cop(px, py, fx, fy)
        valid = np.flatnonzero(np.isfinite(x))
        held = np.interp(np.arange(len(x)), valid, x[valid]) if valid.size else zeros
        moment = np.sum(px * fy - py * fx, axis=0)
        torque = np.where(np.isfinite(x), 0.0, moment - held * np.sum(fy, axis=0))
        header += [f"ground_force_{side}_v{a}" for a in "xyz"]
        header += [f"ground_force_{side}_p{a}" for a in "xyz"]
        header += [f"ground_torque_{side}_{a}" for a in "xyz"]
        columns += [grf[:, 0], grf[:, 1], zeros, held, zeros, zeros, zeros, zeros, torque]
    return _write_table(Path(path), "GRF", header, np.column_stack(columns))
