"""A study's definition: what is searched, against what, how, for how long.

The same fields come from a YAML file (``gaittune tune STUDY.yaml``) and, later, as JSON
over HTTP. They are validated here, at the edge, by pydantic: an unknown key, criterion,
sampler or normative set, a bad range or budget is a :class:`DefinitionError` that names
the field. The definition is stored on the Optuna study as JSON, so that any worker runs
the same study and the dashboard shows it.

The smallest valid study::

    name: smoke
    criteria: [cot, muscle_activity, head_stability]
    mesh: 15
    trials: 6
    sampler: tpe
    objective: r2
    seed: 7
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, get_args

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from tuner.normative import BUILTIN_SETS, DEFAULT_SET

#: The criteria a study may weigh (the keys of ``solver.criteria.CRITERIA``; a test keeps
#: the two equal, so that importing a definition does not load CasADi).
CRITERIA: tuple[str, ...] = (
    "cot",
    "muscle_activity",
    "head_stability",
    "impact",
    "knee_ligament",
    "tracking",
)
#: The built-in models' names (``solver.model.BUILTIN_MODELS``; a test keeps the two
#: equal, so that a definition is read without the solver).
ModelName = Literal[
    "gait2d",
    "gait2d_locked_lumbar",
    "gait2d_toes",
    "gait2d_achilles",
    "gait2d_achilles_locked_lumbar",
]
MODELS: tuple[str, ...] = get_args(ModelName)
#: Samplers that search one objective only, and those that need two.
SINGLE_OBJECTIVE_SAMPLERS = ("cmaes", "gp")
MULTI_OBJECTIVE_SAMPLERS = ("nsga2",)
HEAD_STABILITY_CAVEAT = (
    "head_stability optimised alone is ≈ 0 (the pelvis glides the head at constant "
    "velocity, no walk): normalising by its value alone divides by ≈ 0 (floored at 1e-3 of "
    "its typical size), not by a walk's value"
)
#: Weights of the reference walk that normalises every criterion by default: cost of
#: transport alone, the criterion that leads the gaits closest to normal walking.
DEFAULT_REFERENCE_WEIGHTS = {"cot": 1.0}
#: The default search box of each normalised weight (its reference value's multiples).
DEFAULT_RANGE = (1e-2, 1e2)
MESH_LIMITS = (5, 400)
#: Collocation points per mesh interval of each scheme (a problem of N intervals has
#: N times as many, plus one): :attr:`solver.transcription.Transcription.stages`' count,
#: which a test holds equal; here so that limits need no solver.
POINTS_PER_INTERVAL = {"trapezoidal": 1, "hermite_simpson": 2, "radau2": 2, "radau3": 3}

Name = Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$")]


class DefinitionError(ValueError):
    """An invalid study definition; the message names every offending field."""


class Range(BaseModel):
    """Search range of one normalised weight (low < high, both > 0 when ``log``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    low: float = Field(gt=0)
    high: float = Field(gt=0)
    log: bool = True

    @model_validator(mode="before")
    @classmethod
    def _from_pair(cls, value: Any) -> Any:
        if isinstance(value, (list, tuple)):
            if len(value) != 2:
                raise ValueError("a range is [low, high] or {low, high, log}")
            return {"low": value[0], "high": value[1]}
        return value

    @model_validator(mode="after")
    def _ordered(self) -> Range:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"needs finite low < high, got [{self.low}, {self.high}]")
        return self


class Budget(BaseModel):
    """What one trial may spend.

    Attributes
    ----------
    iterations : IPOPT iterations of a cold solve from the reference walk (and again of
        its retry; an epigraph ``cot``'s smoothed fallback is one), and of a start from a
        previous solve's gait without usable multipliers (not retried: the solve from
        the reference walk follows).
    wall_time_s : wall time of the whole trial [s], warm and cold solves together (each
        IPOPT run gets what is left); ``None`` for no limit.
    warm_iterations : iterations of a warm start (one with its source's multipliers:
        one without them has the cold budget) before it is abandoned for a cold solve
        from the reference walk (a warm start that wanders can cost several times a cold
        one: ``studies/benchmark_inner.py`` reports its worst case).
    warm_to_polish : a warm start solves straight to the polish tolerance instead of
        converging at IPOPT's ``tol`` and being polished
        (:attr:`solver.config.ProblemConfig.warm_to_polish`). Off by default: in the
        gait2d search it took fewer iterations when it converged, but more warm starts
        ran out of ``warm_iterations`` and were solved again cold
        (``studies/realism_search_gait2d_warm_direct.yaml``).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    iterations: int = Field(default=2000, ge=1, le=100_000)
    wall_time_s: float | None = Field(default=None, gt=0)
    warm_iterations: int = Field(default=300, ge=1, le=100_000)
    warm_to_polish: bool = False


def _check_weights(value: dict[str, float]) -> dict[str, float]:
    """Weights of known criteria, finite and ≥ 0, at least one positive."""
    unknown = sorted(set(value) - set(CRITERIA))
    if unknown:
        raise ValueError(f"unknown criteria {unknown}; known: {', '.join(CRITERIA)}")
    if any(not (math.isfinite(w) and w >= 0) for w in value.values()) or not any(value.values()):
        raise ValueError("needs finite weights ≥ 0, at least one positive")
    return value


class ProblemDefinition(BaseModel):
    """What every inner solve of a study (or a job) shares: the model, the normative set
    it is scored against, the speed, the transcription and each solve's budget."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    model: ModelName = "gait2d"
    normative: str = DEFAULT_SET
    tracking_normative: str | None = None
    speed: float | Literal["free"] | None = None
    mesh: int = Field(default=50, ge=MESH_LIMITS[0], le=MESH_LIMITS[1])
    scheme: Literal["trapezoidal", "hermite_simpson", "radau2", "radau3"] = "trapezoidal"
    # cot's formulation (solver.metabolics): OpenSim's smoothed switches, or their exact
    # maximum as an epigraph (far faster where cot leads, slower elsewhere: README,
    # "Measured"), or the model Veerkamp et al. (2021) used, Umberger's, smoothed (checked
    # against hand-derived rates, not against OpenSim).
    metabolic_model: Literal["bhargava2004", "bhargava2004_epigraph", "umberger2010"] = (
        "bhargava2004"
    )
    budget: Budget = Field(default_factory=Budget)

    @property
    def points(self) -> int:
        """The transcription's collocation points: what a solve's size grows with."""
        return self.mesh * POINTS_PER_INTERVAL[self.scheme] + 1

    @field_validator("normative", "tracking_normative")
    @classmethod
    def _known_set(cls, value: str | None) -> str | None:
        if value is not None and value not in BUILTIN_SETS:
            raise ValueError(f"unknown normative set {value!r}; known: {', '.join(BUILTIN_SETS)}")
        return value

    @field_validator("speed", mode="before")
    @classmethod
    def _not_a_flag(cls, value: Any) -> Any:
        if isinstance(value, bool):
            raise ValueError("an imposed speed in m/s, 'free', or nothing (the set's speed)")
        return value

    @field_validator("speed")
    @classmethod
    def _speed(cls, value: float | str | None) -> float | str | None:
        # The solver's bounds of an imposed speed (solver.problem.SPEED_BOUNDS_M_S).
        if isinstance(value, float) and not (0.4 <= value <= 2.5):
            raise ValueError(f"an imposed speed must be within 0.4–2.5 m/s, got {value}")
        return value


class StudyDefinition(ProblemDefinition):
    """A study of cost-function weights (see the module docstring and the README).

    Weights are *normalised*: the weight a user reads, w̃ᵢ, multiplies Jᵢ / Jᵢ,ref, where
    Jᵢ,ref is criterion i's value in the normalisation's reference solve(s); the solver's
    weight is w̃ᵢ / Jᵢ,ref. Σ wᵢJᵢ is invariant to scaling every weight, so one criterion
    (``fixed``) keeps w̃ = 1 and the others are searched, or all lie on a simplex.
    """

    name: Name
    criteria: tuple[str, ...] = Field(min_length=1)
    parametrisation: Literal["fixed", "simplex"] = "fixed"
    fixed: str | None = None
    ranges: dict[str, Range] = Field(default_factory=dict)
    normalisation: Literal["reference", "alone", "none"] = "reference"
    reference_weights: dict[str, float] = Field(
        default_factory=lambda: dict(DEFAULT_REFERENCE_WEIGHTS)
    )
    objective: Literal["r2", "rmse", "both"] = "r2"
    sampler: Literal["tpe", "cmaes", "gp", "nsga2", "random", "grid"] = "tpe"
    grid: dict[str, tuple[float, ...]] = Field(default_factory=dict)
    enqueue: tuple[dict[str, float], ...] = ()
    trials: int = Field(default=50, ge=1, le=100_000)
    seed: int | None = None

    @field_validator("criteria")
    @classmethod
    def _known_criteria(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        unknown = [c for c in value if c not in CRITERIA]
        if unknown:
            raise ValueError(f"unknown criteria {unknown}; known: {', '.join(CRITERIA)}")
        if len(set(value)) != len(value):
            raise ValueError("a criterion is listed twice")
        return value

    @field_validator("reference_weights")
    @classmethod
    def _reference(cls, value: dict[str, float]) -> dict[str, float]:
        return _check_weights(value)

    @model_validator(mode="after")
    def _consistent(self) -> StudyDefinition:
        chosen = set(self.criteria)
        if self.parametrisation == "fixed":
            if self.fixed is not None and self.fixed not in chosen:
                raise ValueError(f"fixed: {self.fixed!r} is not one of the study's criteria")
        elif self.fixed is not None:
            raise ValueError("fixed: a simplex fixes no criterion")
        elif self.ranges:
            raise ValueError("ranges: a simplex searches the weights' shares, without ranges")
        for field, keys in (("ranges", self.ranges), ("grid", self.grid)):
            for key in keys:
                if key not in self.searched:
                    raise ValueError(
                        f"{field}.{key}: not a searched criterion of this study "
                        f"(searched: {', '.join(self.searched)})"
                    )
        if self.sampler == "grid":
            missing = [k for k in self.searched if k not in self.grid]
            if self.parametrisation != "fixed" or missing:
                raise ValueError(
                    "grid: the grid sampler needs parametrisation 'fixed' and values for "
                    f"every searched criterion (missing: {', '.join(missing) or 'none'})"
                )
            for key, values in self.grid.items():
                if not values or any(not (math.isfinite(v) and v > 0) for v in values):
                    raise ValueError(f"grid.{key}: needs finite values > 0")
        elif self.grid:
            raise ValueError("grid: only the grid sampler takes grid values")
        for i, point in enumerate(self.enqueue):
            extra = sorted(set(point) - set(self.searched))
            if extra or set(point) != set(self.searched):
                raise ValueError(
                    f"enqueue[{i}]: needs exactly the searched criteria "
                    f"({', '.join(self.searched)}), got {sorted(point)}"
                )
            for key, v in point.items():
                if not (math.isfinite(v) and v > 0):
                    raise ValueError(f"enqueue[{i}].{key}: needs a finite weight > 0")
        if self.objective == "both" and self.sampler in SINGLE_OBJECTIVE_SAMPLERS:
            raise ValueError(f"sampler: {self.sampler} searches one objective, not 'both'")
        if self.objective != "both" and self.sampler in MULTI_OBJECTIVE_SAMPLERS:
            raise ValueError(f"sampler: {self.sampler} needs objective 'both'")
        if "tracking" in chosen and self.tracking_normative is None:
            # Tracking the set that scores the gait is circular (the score then rewards
            # copying the targets, not predicting a gait): the targets must be named, and
            # may equal the set only when asked for.
            raise ValueError(
                "tracking_normative: the tracking criterion needs its target set named "
                "(tracking the scoring set itself is circular; name it to do so anyway)"
            )
        if len(self.criteria) < 2:
            raise ValueError(
                "criteria: a study needs two criteria or more (one weight is fixed, or all "
                "lie on a simplex: one criterion alone has nothing to search)"
            )
        if self.sampler == "cmaes" and len(space_dimensions(self)) < 2:
            raise ValueError("sampler: CMA-ES needs two search dimensions or more (3 criteria)")
        if "tracking" in self.reference_weights and self.tracking_normative is None:
            raise ValueError("reference_weights: tracking needs tracking_normative")
        if self.parametrisation == "fixed":
            for i, point in enumerate(self.enqueue):
                for key, w in point.items():
                    r = self.range_of(key)
                    if not r.low <= w <= r.high:
                        raise ValueError(
                            f"enqueue[{i}].{key}: {w} is outside its range [{r.low}, {r.high}]"
                        )
        return self

    def caveats(self) -> list[str]:
        """What a user should know about this definition's normalisation."""
        if self.normalisation == "alone" and "head_stability" in self.criteria:
            return [HEAD_STABILITY_CAVEAT]
        return []

    @property
    def fixed_criterion(self) -> str | None:
        """The criterion held at w̃ = 1 (``fixed``, by default the first one); ``None`` on
        a simplex."""
        if self.parametrisation == "simplex":
            return None
        return self.fixed if self.fixed is not None else self.criteria[0]

    @property
    def searched(self) -> tuple[str, ...]:
        """The criteria whose weight is a search dimension (all but the fixed one)."""
        return tuple(c for c in self.criteria if c != self.fixed_criterion)

    def range_of(self, criterion: str) -> Range:
        """The search range of ``criterion``'s normalised weight."""
        return self.ranges.get(criterion, Range(low=DEFAULT_RANGE[0], high=DEFAULT_RANGE[1]))

    def as_json(self) -> str:
        """The definition as canonical JSON (what the study stores)."""
        return json.dumps(self.model_dump(mode="json"), sort_keys=True)


def space_dimensions(definition: StudyDefinition) -> tuple[str, ...]:
    """The search dimensions: the searched criteria, or k − 1 shares of a simplex."""
    if definition.parametrisation == "simplex":
        return definition.criteria[:-1]
    return definition.searched


class JobDefinition(ProblemDefinition):
    """One inner solve with given solver weights, submitted as a job (``POST /solve``).

    The weights are the solver's own (as ``gaittune solve --weights``): a job has no
    reference solve to normalise by.
    """

    weights: dict[str, float] = Field(min_length=1)

    @field_validator("weights")
    @classmethod
    def _weights(cls, value: dict[str, float]) -> dict[str, float]:
        return _check_weights(value)

    @model_validator(mode="after")
    def _tracking(self) -> JobDefinition:
        if self.weights.get("tracking", 0.0) > 0 and self.tracking_normative is None:
            raise ValueError("tracking_normative: the tracking criterion needs its target set")
        return self

    def study_definition(self, name: str) -> StudyDefinition:
        """The job as a study of one trial: every criterion the problem can weigh (those
        not in ``weights`` weigh 0), no normalisation, the job's problem."""
        criteria = tuple(c for c in CRITERIA if c != "tracking" or self.tracking_normative)
        return StudyDefinition(
            name=name,
            criteria=criteria,
            normalisation="none",
            sampler="random",
            trials=1,
            **self.model_dump(exclude={"weights"}),
        )


def field_errors(errors: Iterable[Mapping[str, Any]]) -> list[tuple[str, str]]:
    """(field, message) of each of pydantic's errors: the field dotted
    (``budget.iterations``); a check across fields names its field at the start of its
    message (``ranges.impact: …``), which becomes the field."""
    out = []
    for e in errors:
        message = str(e["msg"]).removeprefix("Value error, ")
        where = ".".join(str(p) for p in e["loc"])
        if not where:
            named = re.match(r"^([A-Za-z_][\w.\[\]]*): ", message)
            if named:
                where, message = named.group(1), message[named.end() :]
        out.append((where, message))
    return out


def _describe(error: ValidationError) -> str:
    """One line per problem, each naming its field (``budget.iterations: …``)."""
    return "; ".join(
        f"{where}: {message}" if where else message
        for where, message in field_errors(error.errors())
    )


def parse_definition(data: Any, source: str = "study definition") -> StudyDefinition:
    """Validate plain data (from YAML or JSON) as a :class:`StudyDefinition`.

    Raises
    ------
    DefinitionError
        Naming each invalid field.
    """
    if not isinstance(data, dict):
        raise DefinitionError(f"{source}: expected a mapping of fields, got {type(data).__name__}")
    try:
        return StudyDefinition.model_validate(data)
    except ValidationError as exc:
        raise DefinitionError(f"{source}: {_describe(exc)}") from None


def load_definition(path: str | Path) -> StudyDefinition:
    """Read and validate a YAML study file.

    Raises
    ------
    DefinitionError
        A missing or unreadable file, malformed YAML, or an invalid field (named).
    """
    import yaml

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DefinitionError(f"{path}: cannot read the study file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise DefinitionError(f"{path}: not a text file (UTF-8)") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise DefinitionError(f"{path}: not valid YAML ({exc})") from None
    return parse_definition(data, str(path))


def with_trials(definition: StudyDefinition, trials: int) -> StudyDefinition:
    """The same definition with another trial budget (validated)."""
    return parse_definition({**definition.model_dump(mode="json"), "trials": trials})
