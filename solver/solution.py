"""Gait cycle data produced by the solver: a plain, numpy-only container.

A :class:`GaitCycle` holds trajectories sampled over a gait cycle (or, with
``half_cycle=True``, over the half cycle the symmetric optimal control problem solves;
Falisse et al. 2019, Moco's example2DWalking). :func:`assemble_full_cycle` builds the
full cycle from the half by left–right swap; :func:`save` and :func:`load` store a cycle
in a ``.npz`` file losslessly. Files are written whole or not at all (a temporary file in
the same folder, then renamed over the target): a reader, or a crash, never sees part of
one.

Conventions (OpenSim's, for the planar 2D_gait model): x anterior (the direction of
progression), y up, rotations about z counter-clockwise positive; coordinates in rad or
m, as the ``.osim`` CoordinateSet defines them.

Sampling: a full cycle runs from ``time[0]`` to ``time[-1]`` = ``time[0]`` + stride
duration, both ends included, so that its last sample repeats the first (with
``pelvis_tx`` advanced by the stride length). A half cycle likewise includes both ends;
its last sample is its first with the legs swapped and ``pelvis_tx`` advanced.
"""

from __future__ import annotations

import functools
import importlib.metadata
import json
import os
import secrets
import zipfile
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from solver.sides import SIDE_SUFFIXES, mirror_indices

FloatArray = npt.NDArray[np.float64]

#: Format version of the ``.npz`` files written by :func:`save`.
NPZ_FORMAT_VERSION = 1

#: Coordinate advanced by the distance travelled when the half cycle is repeated.
TRANSLATION_COORDINATE = "pelvis_tx"

#: Gravity for body weight [m/s²]; OpenSim's default, that of ``2D_gait.osim``.
STANDARD_GRAVITY = 9.80665

_ARRAY_FIELDS = (
    "time",
    "coordinates",
    "speeds",
    "grf_right",
    "grf_left",
    "joint_moments",
    "excitations",
)


@dataclass(frozen=True, eq=False)
class GaitCycle:
    """Trajectories of one gait cycle (or half cycle) of a planar model.

    Attributes
    ----------
    time : (N,) strictly increasing [s].
    coordinates : (N, n_q) generalised coordinates q in OpenSim units [rad or m], columns
        in the order of ``coordinate_names``.
    coordinate_names : (n_q,) OpenSim coordinate names.
    speeds : (N, n_q) generalised speeds q̇ [rad/s or m/s].
    grf_right, grf_left : (N, 2) ground reaction force on each foot, from the ground
        [N]; column 0 anterior (x), column 1 vertical (y, up).
    joint_moments : (N, n_q) generalised forces from inverse dynamics [N·m or N]: the
        moment (force) about each coordinate's positive axis that the muscles and other
        actuators exert — internal moments, OpenSim sign.
    excitations : (N, n_muscles) muscle excitations [0–1].
    muscle_names : (n_muscles,) muscle names.
    body_mass_kg : total model mass [kg].
    speed_m_s : walking speed of the solution [m/s] (imposed or achieved).
    half_cycle : ``True`` when the samples cover half a gait cycle (see
        :func:`assemble_full_cycle`).
    """

    time: FloatArray
    coordinates: FloatArray
    coordinate_names: tuple[str, ...]
    speeds: FloatArray
    grf_right: FloatArray
    grf_left: FloatArray
    joint_moments: FloatArray
    excitations: FloatArray
    muscle_names: tuple[str, ...]
    body_mass_kg: float
    speed_m_s: float
    half_cycle: bool = False

    def __post_init__(self) -> None:
        for name in _ARRAY_FIELDS:
            arr = np.array(getattr(self, name), dtype=np.float64)
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"GaitCycle.{name} has non-finite values")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "coordinate_names", tuple(str(n) for n in self.coordinate_names))
        object.__setattr__(self, "muscle_names", tuple(str(n) for n in self.muscle_names))
        object.__setattr__(self, "body_mass_kg", float(self.body_mass_kg))
        object.__setattr__(self, "speed_m_s", float(self.speed_m_s))
        object.__setattr__(self, "half_cycle", bool(self.half_cycle))
        n = self.time.shape[0]
        if self.time.ndim != 1 or n < 3:
            raise ValueError(f"GaitCycle.time must be 1-D with ≥ 3 samples, got {self.time.shape}")
        if np.any(np.diff(self.time) <= 0):
            raise ValueError("GaitCycle.time must be strictly increasing")
        n_q, n_m = len(self.coordinate_names), len(self.muscle_names)
        expected = {
            "coordinates": (n, n_q),
            "speeds": (n, n_q),
            "grf_right": (n, 2),
            "grf_left": (n, 2),
            "joint_moments": (n, n_q),
            "excitations": (n, n_m),
        }
        for name, shape in expected.items():
            got = getattr(self, name).shape
            if got != shape:
                raise ValueError(f"GaitCycle.{name}: shape {got}, expected {shape}")
        for label, names in (("coordinate", self.coordinate_names), ("muscle", self.muscle_names)):
            if len(set(names)) != len(names):
                raise ValueError(f"GaitCycle: duplicate {label} names")
        if not self.body_mass_kg > 0:
            raise ValueError(f"GaitCycle.body_mass_kg must be > 0, got {self.body_mass_kg}")

    @property
    def duration_s(self) -> float:
        """``time[-1] − time[0]`` [s]."""
        return float(self.time[-1] - self.time[0])

    def coordinate_index(self, name: str) -> int:
        try:
            return self.coordinate_names.index(name)
        except ValueError:
            raise ValueError(f"GaitCycle has no coordinate {name!r}") from None

    def muscle_index(self, name: str) -> int:
        try:
            return self.muscle_names.index(name)
        except ValueError:
            raise ValueError(f"GaitCycle has no muscle {name!r}") from None


def mirror(cycle: GaitCycle, suffixes: tuple[str, str] = SIDE_SUFFIXES) -> GaitCycle:
    """The same samples with the legs swapped (coordinates, speeds, moments, muscles, GRF).

    Unsided coordinates (``pelvis_tilt``, ``pelvis_tx``, ``pelvis_ty``, ``lumbar``) are
    unchanged: in a planar model a left–right swap does not change them.
    """
    pq = mirror_indices(cycle.coordinate_names, suffixes)
    pm = mirror_indices(cycle.muscle_names, suffixes)
    return replace(
        cycle,
        coordinates=cycle.coordinates[:, pq],
        speeds=cycle.speeds[:, pq],
        joint_moments=cycle.joint_moments[:, pq],
        excitations=cycle.excitations[:, pm],
        grf_right=cycle.grf_left,
        grf_left=cycle.grf_right,
    )


def assemble_full_cycle(
    half: GaitCycle,
    *,
    suffixes: tuple[str, str] = SIDE_SUFFIXES,
    translation: str = TRANSLATION_COORDINATE,
) -> GaitCycle:
    """Full gait cycle from a symmetric half cycle.

    The second half is the first with the legs swapped, shifted by the half-cycle
    duration in time and by the half-cycle distance in ``translation`` (Falisse et al.
    2019; the symmetry constraint of Moco's example2DWalking). The half cycle may start at
    any instant of the gait; its last sample (the first, mirrored and advanced) is
    replaced by the second half's first sample, so the result has ``2·N − 1`` samples,
    both ends included.

    Parameters
    ----------
    half : a cycle with ``half_cycle=True``.
    suffixes : right and left name suffixes.
    translation : the coordinate that advances (``pelvis_tx``) [m].

    Returns
    -------
    GaitCycle
        ``half_cycle=False``, duration twice the half's.
    """
    if not half.half_cycle:
        raise ValueError("assemble_full_cycle needs a half cycle (half_cycle=True)")
    ix = half.coordinate_index(translation)
    duration = half.duration_s
    distance = float(half.coordinates[-1, ix] - half.coordinates[0, ix])
    second = mirror(half, suffixes)
    q2 = second.coordinates.copy()
    q2[:, ix] += distance

    def join(a: FloatArray, b: FloatArray) -> FloatArray:
        return np.concatenate([a[:-1], b], axis=0)

    return replace(
        half,
        time=join(half.time, half.time + duration),
        coordinates=join(half.coordinates, q2),
        speeds=join(half.speeds, second.speeds),
        grf_right=join(half.grf_right, second.grf_right),
        grf_left=join(half.grf_left, second.grf_left),
        joint_moments=join(half.joint_moments, second.joint_moments),
        excitations=join(half.excitations, second.excitations),
        half_cycle=False,
    )


def _write_npz(path: str | Path, payload: Mapping[str, Any]) -> Path:
    """Write arrays to an uncompressed ``.npz`` file, atomically.

    The archive goes to a new temporary file in the target's folder, is flushed to disk
    and renamed over the target (``os.replace``), so the target is always either the old
    file or the whole new one. ``.npz`` is appended to a name without it, as
    :func:`numpy.savez` would (it is given an open file here, and would not).

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    temporary = path.with_name(f".{path.name}.{secrets.token_hex(8)}.tmp")
    # O_EXCL: never write through a name that already exists (a planted link); mode 0o666
    # less the umask, as a plain open would give the file.
    fd = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as out:
            np.savez(out, **payload)
            out.flush()
            os.fsync(out.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    return path


def _cycle_payload(cycle: GaitCycle) -> dict[str, Any]:
    """The arrays :func:`save` writes for ``cycle``."""
    payload: dict[str, Any] = {name: np.asarray(getattr(cycle, name)) for name in _ARRAY_FIELDS}
    payload.update(
        format_version=np.int64(NPZ_FORMAT_VERSION),
        coordinate_names=np.array(cycle.coordinate_names, dtype=np.str_),
        muscle_names=np.array(cycle.muscle_names, dtype=np.str_),
        body_mass_kg=np.float64(cycle.body_mass_kg),
        speed_m_s=np.float64(cycle.speed_m_s),
        half_cycle=np.bool_(cycle.half_cycle),
    )
    return payload


def save(cycle: GaitCycle, path: str | Path) -> Path:
    """Write ``cycle`` to a ``.npz`` file (uncompressed, lossless float64, atomically:
    :func:`_write_npz`).

    Keys: ``format_version`` (int), ``time``, ``coordinates``, ``speeds``, ``grf_right``,
    ``grf_left``, ``joint_moments``, ``excitations`` (float64 arrays as in
    :class:`GaitCycle`), ``coordinate_names``, ``muscle_names`` (unicode string arrays),
    ``body_mass_kg``, ``speed_m_s`` (float scalars), ``half_cycle`` (bool scalar). No
    pickled objects: :func:`load` reads it with ``allow_pickle=False``.
    """
    return _write_npz(path, _cycle_payload(cycle))


def open_npz(path: Path, what: str) -> np.lib.npyio.NpzFile:
    """Open an ``.npz`` archive without pickles, or say in one line why it is not one.

    Raises
    ------
    ValueError
        Missing, a folder, empty, truncated or corrupt, a single ``.npy`` array, or not
        NumPy's format at all (numpy's own message for that case advises loading with
        ``allow_pickle``, unsafe for a file from elsewhere, so it is not passed on).
    """
    try:
        archive = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise ValueError(f"{what} file not found: {path}") from None
    except IsADirectoryError:
        raise ValueError(f"{path} is a folder, not a {what} file") from None
    except EOFError:
        raise ValueError(f"{path} is empty, not a {what} .npz file") from None
    except zipfile.BadZipFile:
        raise ValueError(f"{path} is a truncated or corrupt .npz archive") from None
    except (OSError, ValueError):
        raise ValueError(f"{path} is not a NumPy .npz archive (a {what} file)") from None
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise ValueError(f"{path} holds a single .npy array, not a {what} .npz archive")
    return archive


def load(path: str | Path) -> GaitCycle:
    """Read a :class:`GaitCycle` written by :func:`save`.

    Raises
    ------
    ValueError
        Missing file, not an ``.npz`` archive, wrong format version or missing keys.
    """
    path = Path(path)
    with open_npz(path, "gait cycle") as data:
        return _read_cycle(data, path)


def _read_cycle(data: np.lib.npyio.NpzFile, path: Path) -> GaitCycle:
    """The :class:`GaitCycle` in an open archive, for the loaders that read more from the
    same archive (one open of the file each).

    Raises
    ------
    ValueError
        Wrong format version or missing keys.
    """
    keys = set(data.files)
    needed = {f.name for f in fields(GaitCycle)} | {"format_version"}
    missing = sorted(needed - keys)
    if missing:
        raise ValueError(f"{path}: missing key(s) {', '.join(missing)}")
    version = int(data["format_version"])
    if version != NPZ_FORMAT_VERSION:
        raise ValueError(f"{path}: format_version {version}, expected {NPZ_FORMAT_VERSION}")
    return GaitCycle(
        time=data["time"],
        coordinates=data["coordinates"],
        coordinate_names=tuple(str(s) for s in data["coordinate_names"]),
        speeds=data["speeds"],
        grf_right=data["grf_right"],
        grf_left=data["grf_left"],
        joint_moments=data["joint_moments"],
        excitations=data["excitations"],
        muscle_names=tuple(str(s) for s in data["muscle_names"]),
        body_mass_kg=float(data["body_mass_kg"]),
        speed_m_s=float(data["speed_m_s"]),
        half_cycle=bool(data["half_cycle"]),
    )


#: What makes a gait a walk: each foot's stance fraction of the cycle, and how far the
#: mean vertical GRF may be from one body weight (a fraction of it).
WALK_STANCE_RANGE = (0.3, 0.9)
WALK_SUPPORT_TOLERANCE = 0.03

SOLUTION_FORMAT_VERSION = 3
#: Versions :func:`load_solution` reads (1 had no ``attempts``; 1 and 2 no ``model_hash``
#: or ``code_version``).
READABLE_SOLUTION_FORMATS = (1, 2, 3)


@functools.cache
def code_version() -> str:
    """The installed gaittune's version, ``unknown`` when it is not installed."""
    try:
        return importlib.metadata.version("gaittune")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


@dataclass(frozen=True)
class Violation:
    """A constraint that the returned point violates: block, row and point, by how much."""

    constraint: str
    point: int
    amount: float

    def __str__(self) -> str:
        return f"{self.constraint} at point {self.point}: {self.amount:.3g}"


@dataclass(frozen=True)
class Attempt:
    """One IPOPT run of a solve: its strategy (``adaptive``, ``monotone``, ``warm``), status,
    iterations and wall time [s]."""

    strategy: str
    status: str
    iterations: int
    wall_time_s: float

    def __str__(self) -> str:
        return (
            f"{self.strategy}: {self.status}, {self.iterations} iterations, "
            f"{self.wall_time_s:.1f} s"
        )


@dataclass(frozen=True, eq=False)
class GaitSolution:
    """The result of one inner solve (:func:`solver.problem.solve`).

    Attributes
    ----------
    cycle : the full gait cycle (half cycle mirrored), see :class:`GaitCycle`.
    activations : (N, n_m) muscle activations over the full cycle [-].
    tendon_forces : (N, n_ft) normalised forces F̃_T of the compliant tendons over the full
        cycle [-]; no columns for rigid tendons.
    tendon_names : the muscles of those columns (``Model.compliant_muscle_names``).
    actuator_torques : (N, n_act) ideal actuator torques (lumbar) [N·m].
    actuator_names : names of the actuators.
    success : IPOPT converged to its tolerance.
    status : IPOPT's return status (``Solve_Succeeded``, ``Maximum_Iterations_Exceeded``…)
        of the last attempt.
    iterations : IPOPT iterations, all attempts.
    wall_time_s : wall time of the solve [s], all attempts (not counting the build).
    objective : Σ wᵢ Jᵢ + regularisation at the solution, what IPOPT minimised; with an
        epigraph ``cot`` its ``cot`` is the slacks' (within the switches' smoothing of
        ``criteria["cot"]`` where cot weighs enough to hold them on their floors).
    criteria : every criterion's unweighted value, by key (see :mod:`solver.criteria`).
    weights : the weights of the solve, by key.
    regularisation : the fixed regularisation term.
    stride_length_m, stride_duration_s : of the full cycle [m], [s].
    config : the problem configuration (a plain dict).
    variables, lam_x, lam_g : the NLP's scaled variables and multipliers (warm starts).
    violations : the largest constraint violations (empty when within tolerance).
    at_bounds : variables pinned at a bound (name@point and which bound).
    primal_infeasibility, dual_infeasibility : IPOPT's at the last iterate (scaled NLP).
    attempts : every IPOPT run, in order (a failed first run is retried once).
    model_hash : SHA-256 of the model file's content
        (:func:`solver.model.model_content_hash`); ``None`` when not known (older files).
    code_version : the gaittune version that solved it (:func:`code_version`); ``None``
        when not known (older files).
    """

    cycle: GaitCycle
    activations: FloatArray
    actuator_torques: FloatArray
    actuator_names: tuple[str, ...]
    success: bool
    status: str
    iterations: int
    wall_time_s: float
    objective: float
    criteria: dict[str, float]
    weights: dict[str, float]
    regularisation: float
    stride_length_m: float
    stride_duration_s: float
    config: dict[str, Any]
    variables: FloatArray
    lam_x: FloatArray
    lam_g: FloatArray
    violations: tuple[Violation, ...] = ()
    at_bounds: tuple[str, ...] = ()
    primal_infeasibility: float = float("nan")
    dual_infeasibility: float = float("nan")
    attempts: tuple[Attempt, ...] = ()
    model_hash: str | None = None
    code_version: str | None = None
    tendon_forces: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    tendon_names: tuple[str, ...] = ()

    @property
    def weighted(self) -> dict[str, float]:
        """wᵢ Jᵢ by criterion key."""
        return {k: self.weights[k] * v for k, v in self.criteria.items()}

    @property
    def speed_m_s(self) -> float:
        return self.cycle.speed_m_s

    @property
    def joint_powers(self) -> FloatArray:
        """(N, n_q) joint powers τ·q̇ [W] (positive: generated)."""
        return np.asarray(self.cycle.joint_moments * self.cycle.speeds, dtype=np.float64)

    def diagnosis(self) -> str:
        """Why a solve failed, in terms a user can act on (empty when it succeeded)."""
        if self.success:
            return ""
        lines = [
            f"IPOPT ended with {self.status} after {self.iterations} iterations "
            f"(constraint violation {self.primal_infeasibility:.2g}, dual infeasibility "
            f"{self.dual_infeasibility:.2g})."
        ]
        if len(self.attempts) > 1:
            lines.append("Attempts: " + "; ".join(str(a) for a in self.attempts) + ".")
        if not self.violations:
            lines.append(
                "The last point satisfies the constraints: it is a walk, but not proven "
                "optimal; a warm start from it, or another guess, usually finishes it."
            )
        if self.violations:
            lines.append(
                "Largest constraint violations (scaled: dynamics residuals in 100 N·m or body "
                "weights, defects in each state's typical size, gaps in m):"
            )
            lines += [f"  {v}" for v in self.violations]
        if self.at_bounds:
            lines.append("Variables pinned at their bounds:")
            lines += [f"  {b}" for b in self.at_bounds[:10]]
            if len(self.at_bounds) > 10:
                lines.append(f"  … and {len(self.at_bounds) - 10} more")
        return "\n".join(lines)

    def walk(self) -> dict[str, float]:
        """What makes the solution a walk: each foot's stance fraction (vertical GRF above
        5 % of body weight) over the full cycle and the cycle's mean vertical GRF over body
        weight (1 when the feet carry the body: no pelvis residual)."""
        weight = self.cycle.body_mass_kg * STANDARD_GRAVITY
        time = self.cycle.time
        vertical = self.cycle.grf_right[:, 1] + self.cycle.grf_left[:, 1]
        return {
            "stance_right": float(np.mean(self.cycle.grf_right[:, 1] > 0.05 * weight)),
            "stance_left": float(np.mean(self.cycle.grf_left[:, 1] > 0.05 * weight)),
            "support": float(np.trapezoid(vertical, time) / (time[-1] - time[0]) / weight),
        }

    def is_walk(self) -> bool:
        """Converged, both feet in stance and swing (:data:`WALK_STANCE_RANGE`), and the
        mean vertical GRF within :data:`WALK_SUPPORT_TOLERANCE` of body weight."""
        w = self.walk()
        lo, hi = WALK_STANCE_RANGE
        return (
            self.success
            and all(lo < w[k] < hi for k in ("stance_right", "stance_left"))
            and abs(w["support"] - 1.0) < WALK_SUPPORT_TOLERANCE
        )

    def summary(self) -> dict[str, Any]:
        """Everything but the arrays, JSON-ready."""
        return {
            "success": self.success,
            "status": self.status,
            "iterations": self.iterations,
            "wall_time_s": self.wall_time_s,
            "objective": self.objective,
            "criteria": dict(self.criteria),
            "weighted": self.weighted,
            "weights": dict(self.weights),
            "regularisation": self.regularisation,
            "speed_m_s": self.speed_m_s,
            "stride_length_m": self.stride_length_m,
            "stride_duration_s": self.stride_duration_s,
            "config": dict(self.config),
            "violations": [asdict(v) for v in self.violations],
            "at_bounds": list(self.at_bounds),
            "primal_infeasibility": self.primal_infeasibility,
            "dual_infeasibility": self.dual_infeasibility,
            "attempts": [asdict(a) for a in self.attempts],
            "model_hash": self.model_hash,
            "code_version": self.code_version,
        }


def save_solution(solution: GaitSolution, path: str | Path) -> Path:
    """Write a solution to ``.npz``, once and atomically (:func:`_write_npz`): the cycle's
    keys (so :func:`load` reads it as a :class:`GaitCycle`), plus ``solution_json`` (the
    :meth:`GaitSolution.summary`, with ``model_hash`` and ``code_version``),
    ``solution_format_version``, ``activations``, ``tendon_forces``, ``tendon_names``,
    ``actuator_torques``, ``actuator_names``, ``variables``, ``lam_x``, ``lam_g``.
    Lossless (float64, JSON floats round-trip exactly)."""
    payload = _cycle_payload(solution.cycle)
    payload.update(
        solution_format_version=np.int64(SOLUTION_FORMAT_VERSION),
        solution_json=np.array(json.dumps(solution.summary())),
        activations=np.asarray(solution.activations, dtype=np.float64),
        tendon_forces=np.asarray(solution.tendon_forces, dtype=np.float64),
        tendon_names=np.array(solution.tendon_names, dtype=np.str_),
        actuator_torques=np.asarray(solution.actuator_torques, dtype=np.float64),
        actuator_names=np.array(solution.actuator_names, dtype=np.str_),
        variables=np.asarray(solution.variables, dtype=np.float64),
        lam_x=np.asarray(solution.lam_x, dtype=np.float64),
        lam_g=np.asarray(solution.lam_g, dtype=np.float64),
    )
    return _write_npz(path, payload)


def load_with_at_bounds(path: str | Path) -> tuple[GaitCycle, tuple[str, ...]]:
    """Read the :class:`GaitCycle` in a gait cycle or solution file and the variables it
    records as pinned at their bounds (none for a bare gait cycle, which records none).

    Returns
    -------
    cycle : GaitCycle
        As :func:`load` reads it.
    at_bounds : tuple of str
        :attr:`GaitSolution.at_bounds` as saved, empty for a bare gait cycle.

    Raises
    ------
    ValueError
        As :func:`load`.
    """
    path = Path(path)
    with open_npz(path, "gait cycle") as data:
        cycle = _read_cycle(data, path)
        if "solution_json" not in data.files:
            return cycle, ()
        return cycle, tuple(json.loads(str(data["solution_json"])).get("at_bounds", ()))


def load_solution(path: str | Path) -> GaitSolution:
    """Read a :class:`GaitSolution` written by :func:`save_solution`.

    Raises
    ------
    ValueError
        Not a solution file (a bare gait cycle, a wrong version, missing keys).
    """
    # The cycle is read first, so a file that holds no gait cycle is told as load() tells it.
    with open_npz(Path(path), "gait cycle") as data:
        cycle = _read_cycle(data, Path(path))
        if "solution_json" not in data.files:
            raise ValueError(f"{path} holds a gait cycle, not a solution")
        if "solution_format_version" not in data.files:
            raise ValueError(f"{path}: a solution without its format version")
        version = int(data["solution_format_version"])
        if version not in READABLE_SOLUTION_FORMATS:
            raise ValueError(
                f"{path}: solution format {version}, expected one of {READABLE_SOLUTION_FORMATS}"
            )
        meta = json.loads(str(data["solution_json"]))
        arrays = {
            k: np.array(data[k])
            for k in ("activations", "actuator_torques", "variables", "lam_x", "lam_g")
        }
        names = tuple(str(s) for s in data["actuator_names"])
        # Files from before compliant tendons carry none.
        kept = "tendon_forces" in data.files
        tendons = np.array(data["tendon_forces"]) if kept else np.zeros((len(cycle.time), 0))
        tendon_names = tuple(str(n) for n in data["tendon_names"]) if kept else ()
    return GaitSolution(
        cycle=cycle,
        activations=arrays["activations"],
        actuator_torques=arrays["actuator_torques"],
        actuator_names=names,
        success=bool(meta["success"]),
        status=str(meta["status"]),
        iterations=int(meta["iterations"]),
        wall_time_s=float(meta["wall_time_s"]),
        objective=float(meta["objective"]),
        criteria={k: float(v) for k, v in meta["criteria"].items()},
        weights={k: float(v) for k, v in meta["weights"].items()},
        regularisation=float(meta["regularisation"]),
        stride_length_m=float(meta["stride_length_m"]),
        stride_duration_s=float(meta["stride_duration_s"]),
        config=dict(meta["config"]),
        variables=arrays["variables"],
        lam_x=arrays["lam_x"],
        lam_g=arrays["lam_g"],
        violations=tuple(Violation(**v) for v in meta["violations"]),
        at_bounds=tuple(meta["at_bounds"]),
        primal_infeasibility=float(meta["primal_infeasibility"]),
        dual_infeasibility=float(meta["dual_infeasibility"]),
        attempts=tuple(Attempt(**a) for a in meta.get("attempts", [])),
        model_hash=meta.get("model_hash"),
        code_version=meta.get("code_version"),
        tendon_forces=tendons,
        tendon_names=tendon_names,
    )
