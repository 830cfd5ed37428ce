"""A stored solution (``solution.npz``) as JSON, read with numpy alone.

The file is ``solver.solution.save_solution``'s: the full gait cycle's arrays, its
names, and ``solution_json`` (the solve's summary). Reading it here, without
``solver``, keeps the service free of CasADi; a test keeps the keys read here equal to
those the solver writes.
"""

from __future__ import annotations

import io
import json
from typing import Any

import numpy as np

#: Arrays of the cycle with one column per coordinate, per muscle, per actuator, per
#: compliant tendon (files from before compliant tendons have no tendon arrays).
BY_COORDINATE = ("coordinates", "speeds", "joint_moments")
BY_MUSCLE = ("excitations", "activations")
BY_ACTUATOR = ("actuator_torques",)
BY_TENDON = ("tendon_forces",)
#: Ground reaction forces on each foot: anterior (x) and vertical (y) [N].
FORCES = ("grf_right", "grf_left")
#: The NLP's variables and multipliers, kept for warm starts: not the gait.
NOT_SHOWN = ("variables", "lam_x", "lam_g")


def _columns(names: np.ndarray, values: np.ndarray) -> dict[str, list[float]]:
    return {str(n): values[:, i].tolist() for i, n in enumerate(names)}


def solution_json(data: bytes) -> dict[str, Any]:
    """The gait of a stored solution: its summary and every trajectory over the full
    cycle, by name (non-finite numbers are left to the strict JSON response).

    Raises
    ------
    ValueError
        Not a solution file.
    """
    try:
        npz = np.load(io.BytesIO(data), allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ValueError(f"not a solution file ({exc})") from None
    with npz:
        if "solution_json" not in npz.files:
            raise ValueError("not a solution file (no summary)")
        names = {
            "coordinates": npz["coordinate_names"],
            "muscles": npz["muscle_names"],
            "actuators": npz["actuator_names"],
        }
        out: dict[str, Any] = {
            "summary": json.loads(str(npz["solution_json"])),
            "time": npz["time"].tolist(),
            "body_mass_kg": float(npz["body_mass_kg"]),
            "speed_m_s": float(npz["speed_m_s"]),
        }
        for key in BY_COORDINATE:
            out[key] = _columns(names["coordinates"], npz[key])
        for key in BY_MUSCLE:
            out[key] = _columns(names["muscles"], npz[key])
        for key in BY_ACTUATOR:
            out[key] = _columns(names["actuators"], npz[key])
        tendons = npz["tendon_names"] if "tendon_names" in npz.files else np.array([])
        for key in BY_TENDON:
            out[key] = _columns(tendons, npz[key]) if key in npz.files else {}
        for key in FORCES:
            out[key] = {"x": npz[key][:, 0].tolist(), "y": npz[key][:, 1].tolist()}
    return out
