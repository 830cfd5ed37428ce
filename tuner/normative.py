"""Normative gait data: the built-in sets and user CSV files, loaded and validated.

A normative set is a table of mean and SD curves over the gait cycle, one per
biomechanical variable, in the tidy CSV format

``source, variable, category, percent_gait_cycle, mean, sd, unit``

optionally preceded by ``#`` comment lines; a ``# speed_m_s: <value>`` line gives the
walking speed of the set. The built-in sets (:data:`BUILTIN_SETS`) are written by
``studies/derive_normative.py`` into ``tuner/data/`` (see ``tuner/data/SOURCES.md``):
Schwartz et al. (2008), J Biomech 41:1639–1650, five speed groups, and the primary set
``recommended`` (Schwartz "Free" plus adult EMG of Santuz et al. 2020, iScience,
doi:10.1016/j.isci.2019.100796).

Conventions (the project's, for every set): the cycle runs from right heel strike
(0 %) to the next (100 %); the variables are of the right leg; signs are clinical —
flexion, dorsiflexion and anterior pelvis tilt positive, internal extensor (plantarflexor)
moments positive, generated power positive, GRF on the foot with upward and anterior
positive; units BW, deg, N·m/kg, W/kg, and excitations as a fraction of the peak of
their mean curve.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Category keys, in report order (Veerkamp et al. 2021, J Biomech, §2.4).
CATEGORIES: tuple[str, ...] = ("grf", "angles", "moments", "powers", "excitations")

#: Unit of each category, as the project spells it.
CATEGORY_UNITS: dict[str, str] = {
    "grf": "BW",
    "angles": "deg",
    "moments": "N·m/kg",
    "powers": "W/kg",
    "excitations": "fraction of peak of the mean curve",
}

#: Other spellings accepted in user files, mapped to the project's unit.
UNIT_ALIASES: dict[str, str] = {
    "bw": "BW",
    "body weight": "BW",
    "body weights": "BW",
    "deg": "deg",
    "degree": "deg",
    "degrees": "deg",
    "n·m/kg": "N·m/kg",
    "n*m/kg": "N·m/kg",
    "n.m/kg": "N·m/kg",
    "nm/kg": "N·m/kg",
    "n m/kg": "N·m/kg",
    "w/kg": "W/kg",
    "fraction of peak of the mean curve": "fraction of peak of the mean curve",
}

#: Every variable the project can score, with its category. One key per variable,
#: used in the data files, the metrics, the plots and the API.
VARIABLES: dict[str, str] = {
    "grf_vertical": "grf",
    "grf_anterior_posterior": "grf",
    "pelvis_tilt_anterior": "angles",
    "hip_flexion": "angles",
    "knee_flexion": "angles",
    "ankle_dorsiflexion": "angles",
    "hip_extension_moment": "moments",
    "knee_extension_moment": "moments",
    "ankle_plantarflexion_moment": "moments",
    "hip_power": "powers",
    "knee_power": "powers",
    "ankle_power": "powers",
    "gluteus_maximus": "excitations",
    "rectus_femoris": "excitations",
    "medial_hamstrings": "excitations",
    "lateral_hamstrings_biceps_femoris": "excitations",
    "vastus_medialis": "excitations",
    "vastus_lateralis": "excitations",
    "gastrocnemius_medialis": "excitations",
    "soleus": "excitations",
    "tibialis_anterior": "excitations",
}

#: Built-in set names (files ``tuner/data/<name>.csv``).
BUILTIN_SETS: tuple[str, ...] = (
    "recommended",
    "schwartz2008_very_slow",
    "schwartz2008_slow",
    "schwartz2008_free",
    "schwartz2008_fast",
    "schwartz2008_very_fast",
)
DEFAULT_SET = "recommended"

COLUMNS: tuple[str, ...] = (
    "source",
    "variable",
    "category",
    "percent_gait_cycle",
    "mean",
    "sd",
    "unit",
)

_GRID_RTOL = 1e-6


@dataclass(frozen=True, eq=False)
class NormativeSet:
    """Mean and SD curves of normative gait variables on one grid.

    Attributes
    ----------
    name : the built-in name or the file path it was read from.
    variables : variable keys (see :data:`VARIABLES`), in file order.
    categories : the category of each variable (see :data:`CATEGORIES`).
    units : the unit of each variable (see :data:`CATEGORY_UNITS`).
    sources : the ``source`` column of each variable (where its data come from).
    grid : percent of the gait cycle from right heel strike, (n_points,) [%];
        uniform, from 0 to 100.
    mean, sd : (n_variables, n_points) in each variable's unit; ``sd`` > 0.
    speed_m_s : walking speed of the set [m/s], ``None`` when the file gives none.
    notes : the file's header comment lines (citations, conversions).
    """

    name: str
    variables: tuple[str, ...]
    categories: tuple[str, ...]
    units: tuple[str, ...]
    sources: tuple[str, ...]
    grid: FloatArray
    mean: FloatArray
    sd: FloatArray
    speed_m_s: float | None
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n_var, n_pts = len(self.variables), self.grid.shape[0]
        for label, arr in (("mean", self.mean), ("sd", self.sd)):
            if arr.shape != (n_var, n_pts):
                raise ValueError(f"normative {label}: shape {arr.shape}, expected {(n_var, n_pts)}")
        for label, seq in (
            ("categories", self.categories),
            ("units", self.units),
            ("sources", self.sources),
        ):
            if len(seq) != n_var:
                raise ValueError(f"normative {label}: {len(seq)} entries for {n_var} variables")
        for label in ("grid", "mean", "sd"):
            # A private read-only copy: a set is shared by every trial of a study.
            arr = np.array(getattr(self, label), dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, label, arr)

    def index(self, variable: str) -> int:
        """Row of ``variable`` in :attr:`mean` and :attr:`sd`."""
        try:
            return self.variables.index(variable)
        except ValueError:
            raise ValueError(f"normative set {self.name!r} has no variable {variable!r}") from None

    def category_of(self, variable: str) -> str:
        return self.categories[self.index(variable)]

    def variables_in(self, category: str) -> tuple[str, ...]:
        """The set's variables of ``category``, in file order."""
        return tuple(
            v for v, c in zip(self.variables, self.categories, strict=True) if c == category
        )


def builtin_path(name: str) -> Path:
    """Path of the built-in set ``name`` (see :data:`BUILTIN_SETS`)."""
    if name not in BUILTIN_SETS:
        raise ValueError(
            f"unknown normative set {name!r}; built-in sets: {', '.join(BUILTIN_SETS)}, "
            "or give a CSV file"
        )
    return Path(str(resources.files("tuner.data").joinpath(f"{name}.csv")))


def load_normative(name_or_path: str | Path | None = None) -> NormativeSet:
    """Load a built-in set by name, or a user CSV file by path.

    Parameters
    ----------
    name_or_path : a name from :data:`BUILTIN_SETS` (default :data:`DEFAULT_SET`) or the
        path of a CSV file in the tidy format (see the module docstring).

    Raises
    ------
    ValueError
        Unknown name, missing file, or a malformed file (the message names the row).
    """
    if name_or_path is None:
        name_or_path = DEFAULT_SET
    if isinstance(name_or_path, str) and name_or_path in BUILTIN_SETS:
        path = builtin_path(name_or_path)
        return read_normative_csv(path.read_text(encoding="utf-8"), name=name_or_path)
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        builtin_path(str(name_or_path))  # raises with the list of names
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"normative file not found: {path}") from None
    except IsADirectoryError:
        raise ValueError(f"normative set {path} is a folder, not a CSV file") from None
    except UnicodeDecodeError:
        raise ValueError(f"normative file {path} is not a text (UTF-8) CSV file") from None
    except OSError as exc:
        raise ValueError(f"normative file {path} cannot be read ({exc.strerror})") from None
    return read_normative_csv(text, name=str(path))


def _canonical_unit(unit: str, category: str, where: str) -> str:
    canonical = UNIT_ALIASES.get(unit.strip().lower())
    expected = CATEGORY_UNITS[category]
    if canonical != expected:
        raise ValueError(f"{where}: unit {unit!r} is not valid for {category} (use {expected!r})")
    return canonical


def _float(text: str, column: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{where}: {column} {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{where}: {column} {text!r} is not finite")
    return value


def _check_grid(grid: list[float], variable: str, lines: list[int], name: str) -> None:
    for k in range(1, len(grid)):
        if grid[k] <= grid[k - 1]:
            raise ValueError(
                f"{name} line {lines[k]}: {variable} percent_gait_cycle {grid[k]:g} does not "
                f"increase (previous {grid[k - 1]:g}); rows of a variable must be in order"
            )
    if len(grid) < 3:
        raise ValueError(f"{name} line {lines[0]}: {variable} has fewer than 3 points")
    step = (grid[-1] - grid[0]) / (len(grid) - 1)
    for k in range(1, len(grid)):
        if abs(grid[k] - grid[k - 1] - step) > _GRID_RTOL * 100.0:
            raise ValueError(
                f"{name} line {lines[k]}: {variable} percent_gait_cycle {grid[k]:g} breaks the "
                f"uniform step {step:g} %"
            )
    if abs(grid[0]) > _GRID_RTOL or abs(grid[-1] - 100.0) > _GRID_RTOL * 100.0:
        raise ValueError(
            f"{name} line {lines[0]}: {variable} grid runs {grid[0]:g}–{grid[-1]:g} %, "
            "expected 0–100 %"
        )


def read_normative_csv(text: str, name: str = "<csv>") -> NormativeSet:
    """Parse and validate a normative set from CSV text.

    Rejected, with a message naming the line: missing columns, unknown variables, a
    category or unit that does not match the variable, non-numeric or non-finite values,
    SD ≤ 0, percentages that do not increase, are not uniform or do not span 0–100 %,
    variables on different grids, duplicate rows across sources.

    Parameters
    ----------
    text : the file's content.
    name : used in messages and as :attr:`NormativeSet.name`.
    """
    speed: float | None = None
    notes: list[str] = []
    body_lines: list[str] = []
    first_body_line = 0
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not body_lines and (stripped.startswith("#") or not stripped):
            comment = stripped.lstrip("#").strip()
            if comment:
                notes.append(comment)
            key, sep, value = comment.partition(":")
            if sep and key.strip() == "speed_m_s":
                speed = _float(value.strip(), "speed_m_s", f"{name} line {number}")
                if speed <= 0:
                    raise ValueError(f"{name} line {number}: speed_m_s must be > 0")
            continue
        if not body_lines:
            first_body_line = number
        body_lines.append(line)
    if not body_lines:
        raise ValueError(f"{name}: no header row and no data")
    reader = csv.reader(io.StringIO("\n".join(body_lines)))
    header = [h.strip() for h in next(reader)]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise ValueError(
            f"{name} line {first_body_line}: missing column(s) {', '.join(missing)}; "
            f"expected {', '.join(COLUMNS)}"
        )
    col = {c: header.index(c) for c in COLUMNS}

    order: list[str] = []
    meta: dict[str, tuple[str, str, str]] = {}
    data: dict[str, list[tuple[float, float, float, int]]] = {}
    for offset, row in enumerate(reader, start=1):
        number = first_body_line + offset
        where = f"{name} line {number}"
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise ValueError(f"{where}: {len(row)} fields, expected {len(header)}")
        variable = row[col["variable"]].strip()
        if variable not in VARIABLES:
            raise ValueError(
                f"{where}: unknown variable {variable!r}; known: {', '.join(VARIABLES)}"
            )
        category = row[col["category"]].strip()
        if category != VARIABLES[variable]:
            raise ValueError(
                f"{where}: category {category!r} for {variable}, expected {VARIABLES[variable]!r}"
            )
        unit = _canonical_unit(row[col["unit"]], category, where)
        source = row[col["source"]].strip()
        pct = _float(row[col["percent_gait_cycle"]], "percent_gait_cycle", where)
        mean = _float(row[col["mean"]], "mean", where)
        sd = _float(row[col["sd"]], "sd", where)
        if sd <= 0:
            raise ValueError(f"{where}: sd {sd:g} of {variable} must be > 0")
        if variable not in data:
            order.append(variable)
            meta[variable] = (category, unit, source)
            data[variable] = []
        elif meta[variable][2] != source:
            raise ValueError(
                f"{where}: {variable} from source {source!r} after {meta[variable][2]!r}; "
                "one source per variable"
            )
        data[variable].append((pct, mean, sd, number))

    if not order:
        raise ValueError(f"{name}: no data rows")
    grid: list[float] | None = None
    for variable in order:
        rows = data[variable]
        pcts = [r[0] for r in rows]
        lines = [r[3] for r in rows]
        _check_grid(pcts, variable, lines, name)
        if grid is None:
            grid = pcts
        elif len(pcts) != len(grid) or any(
            abs(a - b) > _GRID_RTOL * 100.0 for a, b in zip(pcts, grid, strict=True)
        ):
            raise ValueError(
                f"{name} line {lines[0]}: {variable} is on a different grid from {order[0]}"
            )
    assert grid is not None
    return NormativeSet(
        name=name,
        variables=tuple(order),
        categories=tuple(meta[v][0] for v in order),
        units=tuple(meta[v][1] for v in order),
        sources=tuple(meta[v][2] for v in order),
        grid=np.asarray(grid, dtype=np.float64),
        mean=np.array([[r[1] for r in data[v]] for v in order], dtype=np.float64),
        sd=np.array([[r[2] for r in data[v]] for v in order], dtype=np.float64),
        speed_m_s=speed,
        notes=tuple(notes),
    )
