"""Gait cycles built by hand for tests that read only what they carry."""

from __future__ import annotations

import numpy as np

from solver.solution import GaitCycle


def smallest_cycle() -> GaitCycle:
    """Three samples of one coordinate: the least a GaitCycle accepts."""
    zeros = np.zeros((3, 1))
    return GaitCycle(
        time=np.array([0.0, 0.5, 1.0]),
        coordinates=zeros,
        coordinate_names=("pelvis_tx",),
        speeds=zeros,
        grf_right=np.zeros((3, 2)),
        grf_left=np.zeros((3, 2)),
        joint_moments=zeros,
        excitations=np.zeros((3, 0)),
        muscle_names=(),
        body_mass_kg=60.0,
        speed_m_s=1.2,
    )
