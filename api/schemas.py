"""What the service's endpoints return (request bodies are :mod:`tuner.definition`'s
``StudyDefinition`` and ``JobDefinition``, the same as a study file)."""

from __future__ import annotations

from datetime import datetime
from typing import Generic, Literal, TypeVar

from pydantic import BaseModel, ConfigDict

from tuner.definition import JobDefinition, StudyDefinition

Item = TypeVar("Item")
StudyState = Literal["queued", "running", "done", "cancelled", "failed"]


class Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Failure(Model):
    """A trial's outcome class (:class:`tuner.records.FailureClass`): 0 is a scored walk."""

    value: int
    name: str
    description: str
    reasons: str | None = None


class Solver(Model):
    """IPOPT's side of a trial: the status of its kept solve, iterations and seconds of
    all its solves, and whether the kept solve is an epigraph ``cot``'s smoothed
    counterpart (``fallback``; ``None`` for trials recorded before gaittune kept it)."""

    status: str | None
    success: bool | None
    iterations: int | None
    wall_time_s: float | None
    fallback: bool | None


class WarmStartSource(Model):
    """Where the trial's solve started: warm from a stored gait (``source_trial``, or a
    reference solve when ``None``), whether with that solve's IPOPT multipliers
    (``multipliers``; ``None`` for trials recorded before gaittune kept it), and whether
    the warm solve was kept."""

    attempted: bool
    multipliers: bool | None
    used: bool
    source_trial: int | None


class Trial(Model):
    """One trial. ``metrics`` are the agreement with the normative set (``r2/…``,
    ``rmse_sd/…``, ``gait/…``; in lists only the overall ones); ``weights`` the
    normalised weights, ``solver_weights`` the NLP's."""

    number: int
    state: str
    values: list[float] | None
    weights: dict[str, float]
    solver_weights: dict[str, float]
    criteria: dict[str, float]
    metrics: dict[str, float]
    failure: Failure | None
    solver: Solver
    warm_start: WarmStartSource
    worker: str | None
    retry_of: int | None
    started: datetime | None
    completed: datetime | None
    duration_s: float | None
    files: list[str]
    url: str


class TrialCounts(Model):
    """Trials by state; ``budget`` is the completed trials the study runs to."""

    budget: int
    complete: int
    running: int
    waiting: int
    failed: int
    pruned: int


class Study(Model):
    """A study's state, definition, progress and best trials (the Pareto front of a
    two-objective study)."""

    id: str
    state: StudyState
    definition: StudyDefinition
    trials: TrialCounts
    best_value: list[float] | None
    best: list[Trial]
    cancelled_at: str | None
    failure: str | None
    urls: dict[str, str]


class Page(Model, Generic[Item]):
    """``limit`` items from ``offset`` of ``total``."""

    items: list[Item]
    offset: int
    limit: int
    total: int


class Job(Model):
    """A single solve: its state and, once solved, its trial."""

    id: str
    state: StudyState
    request: JobDefinition
    result: Trial | None
    failure: str | None
    url: str


class Status(Model):
    status: str
