"""What the solving studies share: Veerkamp et al.'s Table 3 weights and their
normalisation, a run's GRF peaks and its JSON file, and the ``--metabolic`` option.

One definition of each, so that the figures of ``realism.py``, ``ankle.py`` and the
benchmarks compare (the same weights, the same peak in the same body weights) and their
files share one layout.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, get_args

import numpy as np
from provenance import git_commit

from solver.solution import STANDARD_GRAVITY, FloatArray, GaitCycle
from tuner.definition import StudyDefinition

#: Veerkamp et al. 2021 (J Biomech), Table 3: the final weights of the normalised criteria.
TABLE3 = {"impact": 1.0, "head_stability": 1.5, "cot": 5.0, "muscle_activity": 0.10}
#: ... and the absolute weight of the knee ligament term.
TABLE3_KNEE_LIGAMENT = 0.25


def normalised_weights(
    weights: Mapping[str, float], scales: Mapping[str, float], knee_ligament: float | None
) -> dict[str, float]:
    """wᵢ = w̃ᵢ / sᵢ, plus ``knee_ligament``'s absolute weight when given.

    Raises
    ------
    ValueError
        A criterion whose normalising value is not positive (the normalisation is
        undefined for it).
    """
    out = {}
    for key, w in weights.items():
        if not scales[key] > 0:
            raise ValueError(f"{key}: normalising value {scales[key]:.3g} is not positive")
        out[key] = w / scales[key]
    if knee_ligament is not None:
        out["knee_ligament"] = knee_ligament
    return out


def table3_weights(walk: Mapping[str, float]) -> dict[str, float]:
    """Table 3's weights in the NLP's units, each normalised by its criterion's value in
    ``walk`` (the criteria of a walk: the ``cot`` walk's for Veerkamp et al.'s
    normalisation), and the knee ligament's absolute weight (:func:`normalised_weights`)."""
    return normalised_weights(TABLE3, walk, TABLE3_KNEE_LIGAMENT)


def add_metabolic_argument(parser: argparse.ArgumentParser) -> None:
    """``--metabolic``: how ``cot`` enters the NLP, one of a study's ``metabolic_model``s."""
    parser.add_argument(
        "--metabolic",
        default=StudyDefinition.model_fields["metabolic_model"].default,
        choices=get_args(StudyDefinition.model_fields["metabolic_model"].annotation),
        help="how cot enters the NLP (a study's metabolic_model; default %(default)s)",
    )


def _both_feet_bw(cycle: GaitCycle, column: int) -> FloatArray:
    """One GRF component of both feet over the cycle [BW], (N, 2): right, left."""
    weight = cycle.body_mass_kg * STANDARD_GRAVITY
    return np.column_stack([cycle.grf_right[:, column], cycle.grf_left[:, column]]) / weight


def vertical_grf_peak_bw(cycle: GaitCycle) -> float:
    """The highest vertical GRF of either foot over the cycle [BW]."""
    return float(_both_feet_bw(cycle, 1).max())


def braking_grf_peak_bw(cycle: GaitCycle) -> float:
    """The strongest braking (most negative anterior) GRF of either foot over the cycle
    [BW]."""
    return float(_both_feet_bw(cycle, 0).min())


def write_record(
    path: Path,
    rows_key: str,
    rows: Sequence[Mapping[str, Any]],
    *,
    mesh: int,
    model: str,
    speed_m_s: float,
    wall_time_s: float,
    **context: Any,
) -> None:
    """Write a study's run as JSON: the commit (:func:`provenance.git_commit`), the problem
    it solved, the script's own ``context``, the wall time, then its per-solve ``rows``.

    Parameters
    ----------
    path : the file written.
    rows_key : the key of the rows (each script keeps its own, which its readers know).
    rows : one record per solve.
    mesh, model, speed_m_s : the problem solved: intervals, model name, speed [m/s].
    wall_time_s : the whole run's wall time [s].
    **context : further keys, in the order given, between the problem and the wall time.

    Raises
    ------
    ValueError
        A NaN or infinity in the record (strict JSON has none).
    """
    record = {
        "commit": git_commit(),
        "mesh": mesh,
        "model": model,
        "speed_m_s": speed_m_s,
        **context,
        "wall_time_s": wall_time_s,
        rows_key: list(rows),
    }
    path.write_text(json.dumps(record, indent=1, allow_nan=False) + "\n")


def study_of(url: str, definition: Any, script: str) -> Any:
    """Create or resume ``definition``'s study in the storage ``url`` (its artifacts beside
    it). A storage that cannot be opened, or a study stored there with another definition,
    ends the script with one line naming it."""
    from tuner import storage

    try:
        backend = storage.open_storage(url)
        return storage.create_or_resume(backend, definition, storage.default_artifact_dir(url))
    except ValueError as exc:  # DefinitionError included: bad input, not a bug
        raise SystemExit(f"{script}: {exc}") from None
