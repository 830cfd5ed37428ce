"""Export a solution to OpenSim files: states ``.sto`` and ground reaction forces ``.mot``.

The states file uses OpenSim 4's state-variable paths (``/jointset/<joint>/<coordinate>/
value`` and ``/speed``, ``/<muscle>/activation`` for the top-level muscles of
``2D_gait.osim``), angles in radians, so it plays in the OpenSim GUI on the model it came
from. The GRF file follows OpenSim's ExternalLoads convention (force, point and torque
per foot, ``ground_force_r_vx`` …); the point is the centre of pressure on the ground,
where the vertical force is above 1 N, and the free torque is zero (planar model).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from solver import contact, skeleton
from solver.model import Model
from solver.node import foot_of
from solver.solution import GaitSolution

_MIN_FORCE_N = 1.0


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
    lines += ["\t".join(f"{v:.10g}" for v in row) for row in data]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_states(
    model: Model,
    time: np.ndarray,
    q: np.ndarray,
    qdot: np.ndarray,
    activations: np.ndarray,
    path: str | Path,
) -> Path:
    """Write states (q, q̇ [n × n_q], activations [n × n_m]) as an OpenSim ``.sto`` file."""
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
    return _write_table(Path(path), "states", header, np.column_stack(columns))


def export_states(model: Model, solution: GaitSolution, path: str | Path) -> Path:
    """Write the full cycle's q, q̇ and activations as an OpenSim states ``.sto`` file."""
    c = solution.cycle
    return write_states(model, c.time, c.coordinates, c.speeds, solution.activations, path)


def centre_of_pressure(model: Model, solution: GaitSolution) -> dict[str, np.ndarray]:
    """x of each foot's centre of pressure on the ground [m]: the force-weighted mean of its
    spheres' application points (``nan`` where the foot carries less than 1 N)."""
    cycle = solution.cycle
    q, qdot = cycle.coordinates.T, cycle.speeds.T
    kin = skeleton.segment_kinematics(model, q, qdot)
    moment = {"r": np.zeros(q.shape[1]), "l": np.zeros(q.shape[1])}
    force = {"r": np.zeros(q.shape[1]), "l": np.zeros(q.shape[1])}
    for sphere in model.contacts:
        pk = skeleton.point_kinematics(kin, sphere.segment, sphere.location)
        f = contact.contact_force(
            sphere, pk.pos[0], pk.pos[1], pk.vel[0], pk.vel[1], kin[sphere.segment].omega
        )
        side = "r" if foot_of(sphere.segment) == 0 else "l"
        moment[side] += np.asarray(f.px) * np.asarray(f.fy)
        force[side] += np.asarray(f.fy)
    return {
        side: np.where(
            force[side] > _MIN_FORCE_N, moment[side] / np.maximum(force[side], _MIN_FORCE_N), np.nan
        )
        for side in ("r", "l")
    }


def export_grf(model: Model, solution: GaitSolution, path: str | Path) -> Path:
    """Write each foot's GRF, centre of pressure and (zero) free torque as a ``.mot`` file.

    Where a foot is in the air its force is ~0 and its point is held at the last
    centre of pressure (OpenSim needs finite numbers).
    """
    cycle = solution.cycle
    cop = centre_of_pressure(model, solution)
    header = ["time"]
    columns = [cycle.time]
    zeros = np.zeros_like(cycle.time)
    for side, grf in (("r", cycle.grf_right), ("l", cycle.grf_left)):
        x = cop[side]
        valid = np.flatnonzero(np.isfinite(x))
        x = np.interp(np.arange(len(x)), valid, x[valid]) if valid.size else zeros
        header += [f"ground_force_{side}_v{a}" for a in "xyz"]
        header += [f"ground_force_{side}_p{a}" for a in "xyz"]
        header += [f"ground_torque_{side}_{a}" for a in "xyz"]
        columns += [grf[:, 0], grf[:, 1], zeros, x, zeros, zeros, zeros, zeros, zeros]
    return _write_table(Path(path), "GRF", header, np.column_stack(columns))
