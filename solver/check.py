"""``gaittune check model``: the project's model against OpenSim's own numbers.

Each comparison evaluates one quantity at seeded random states, asks OpenSim for the same
quantity (in a separate process, see :mod:`solver.opensim_oracle`), and returns a
:class:`Row` with the max and RMS error and its tolerance.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from solver.model import Model, load_model

DEFAULT_OSIM_PATH = Path(__file__).parent / "models" / "2D_gait.osim"


@dataclass(frozen=True)
class Row:
    """One line of the check: a quantity, its errors and its tolerance.

    ``kind`` is ``"abs"`` (errors in ``unit``) or ``"rel"`` (relative errors, ``unit`` is
    ``"-"``). ``rms_tolerance`` is ``None`` where only the max is bounded.
    """

    quantity: str
    oracle: str
    unit: str
    kind: str
    max_error: float
    rms_error: float
    max_tolerance: float
    rms_tolerance: float | None
    samples: int

    @property
    def passed(self) -> bool:
        ok = bool(np.isfinite(self.max_error)) and self.max_error <= self.max_tolerance
        if self.rms_tolerance is not None:
            ok = ok and self.rms_error <= self.rms_tolerance
        return ok and self.samples > 0

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "passed": self.passed}


def error_row(
    quantity: str,
    oracle: str,
    ours: np.ndarray,
    theirs: np.ndarray,
    *,
    unit: str,
    max_tolerance: float,
    rms_tolerance: float | None = None,
    relative_floor: float | None = None,
) -> Row:
    """Compare two arrays of the same shape.

    With ``relative_floor`` set, errors are relative, ``|ours − theirs| / |theirs|``, and
    only entries with ``|theirs| > relative_floor`` count (e.g. contact forces above 1 N).
    """
    ours = np.asarray(ours, dtype=float)
    theirs = np.asarray(theirs, dtype=float)
    if ours.shape != theirs.shape:
        raise ValueError(f"{quantity}: shapes differ, ours {ours.shape}, OpenSim {theirs.shape}")
    err = np.abs(ours - theirs)
    kind = "abs"
    if relative_floor is not None:
        mask = np.abs(theirs) > relative_floor
        err = err[mask] / np.abs(theirs[mask])
        kind, unit = "rel", "-"
    err = err.ravel()
    return Row(
        quantity=quantity,
        oracle=oracle,
        unit=unit,
        kind=kind,
        max_error=float(err.max()) if err.size else float("nan"),
        rms_error=float(np.sqrt(np.mean(err**2))) if err.size else float("nan"),
        max_tolerance=max_tolerance,
        rms_tolerance=rms_tolerance,
        samples=int(err.size),
    )


def random_states(model: Model, n: int, seed: int) -> dict[str, np.ndarray]:
    """Seeded random states within the coordinates' working ranges.

    Returns ``q`` [n × n_q] uniform in each working range, ``qdot`` [n × n_q] uniform in
    ±(5 rad/s, 2 m/s), ``qddot`` [n × n_q] uniform in ±(50 rad/s², 10 m/s²), and
    ``activation`` [n × n_muscles] uniform in (0.01, 1).
    """
    rng = np.random.default_rng(seed)
    lo = np.array([c.working_range[0] for c in model.coordinates])
    hi = np.array([c.working_range[1] for c in model.coordinates])
    rot = np.array([c.kind == "rotational" for c in model.coordinates])
    vel = np.where(rot, 5.0, 2.0)
    acc = np.where(rot, 50.0, 10.0)
    nq = len(model.coordinates)
    return {
        "q": lo + (hi - lo) * rng.random((n, nq)),
        "qdot": vel * (2 * rng.random((n, nq)) - 1),
        "qddot": acc * (2 * rng.random((n, nq)) - 1),
        "activation": 0.01 + 0.99 * rng.random((n, len(model.muscles))),
    }


Comparison = Callable[[Model, Path, int, int], Row]


def comparisons(model: Model) -> list[Comparison]:
    """Every comparison of the check that applies to ``model``, in the order of the
    issue's table; the spring row only where the model has springs, the tendon
    equilibrium row only where it has compliant tendons."""
    from solver import check_forces, check_kinematics

    springs = [check_forces.compare_springs] if model.springs else []
    tendons = [check_forces.compare_equilibrium] if model.compliant_muscle_names else []
    return [*check_kinematics.COMPARISONS, *check_forces.COMPARISONS, *springs, *tendons]


def check_model(
    model_path: str | Path | None = None,
    osim_path: str | Path | None = None,
    n_states: int = 200,
    seed: int = 0,
) -> list[Row]:
    """Run every comparison and return the rows."""
    if n_states < 1:
        raise ValueError(f"--states must be at least 1, got {n_states}")
    model = load_model(model_path)
    osim = Path(osim_path) if osim_path is not None else DEFAULT_OSIM_PATH
    if not osim.is_file():
        raise ValueError(f"OpenSim model not found: {osim}")
    return [compare(model, osim, n_states, seed) for compare in comparisons(model)]


def format_rows(rows: list[Row]) -> str:
    head = (
        f"{'quantity':<44} {'max err':>10} {'rms err':>10} {'max tol':>9} {'rms tol':>9}  unit  ok"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        rms_tol = f"{r.rms_tolerance:9.1e}" if r.rms_tolerance is not None else f"{'-':>9}"
        lines.append(
            f"{r.quantity:<44} {r.max_error:10.2e} {r.rms_error:10.2e} {r.max_tolerance:9.1e} "
            f"{rms_tol}  {r.unit:<5} {'yes' if r.passed else 'NO'}"
        )
    return "\n".join(lines)


def cli_check_model(args: argparse.Namespace) -> int:
    rows = check_model(args.model, args.osim, args.states, args.seed)
    if args.json:
        print(
            json.dumps(
                {"passed": all(r.passed for r in rows), "rows": [r.as_dict() for r in rows]},
                indent=1,
            )
        )
    else:
        print(format_rows(rows))
    return 0 if all(r.passed for r in rows) else 1
