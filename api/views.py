"""Studies, trials and jobs as the service shows them, read from the Optuna storage and
the artifact store (never solved again)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import optuna
from fastapi import Response
from optuna.storages import BaseStorage
from optuna.trial import FrozenTrial, TrialState
from pydantic import BaseModel

from api import schemas
from api.problems import Problem, strict_json
from tuner import storage
from tuner.definition import JobDefinition, StudyDefinition
from tuner.records import FailureClass, directions

#: User-attribute prefixes of a trial's agreement with the normative set (the keys of
#: ``tuner.evaluation.Metrics.as_flat_dict``; a test keeps the two equal).
METRIC_PREFIXES = ("r2/", "r2_cod/", "rmse_sd/", "gait/", "normative/", "evaluation/")
OVERALL_SUFFIX = "/overall"


@dataclass(frozen=True)
class Snapshot:
    """A study (or job) as read once from the storage: its attributes and trials."""

    name: str
    study_id: int
    attrs: dict[str, Any]
    trials: list[FrozenTrial]
    #: Bodies rendered from this snapshot, by what they show: while the snapshot is
    #: kept, clients polling the same view cost one rendering.
    rendered: dict[tuple[object, ...], bytes] = field(default_factory=dict, compare=False)

    def render(self, key: tuple[object, ...], view: Callable[[], BaseModel]) -> Response:
        """The strict JSON response of ``view()``, rendered once per snapshot."""
        body = self.rendered.get(key)
        if body is None:
            body = strict_json(view().model_dump(mode="json"))
            self.rendered[key] = body
        return Response(body, media_type="application/json")

    @property
    def is_job(self) -> bool:
        return storage.JOB_ATTR in self.attrs

    @property
    def definition(self) -> StudyDefinition:
        return StudyDefinition.model_validate(self.attrs[storage.DEFINITION_ATTR])


def read(backend: BaseStorage, name: str) -> Snapshot | None:
    """Study ``name`` in three reads (``None`` when there is no such study)."""
    try:
        study_id = backend.get_study_id_from_name(name)
    except KeyError:
        return None
    return Snapshot(
        name,
        study_id,
        backend.get_study_user_attrs(study_id),
        backend.get_all_trials(study_id, deepcopy=False),
    )


class Snapshots:
    """Studies read at most once per ``max_age_s`` per process: many clients polling a
    study cost the storage one read per period, and see it at most that old. One thread
    reads a stale study while the others wait for its snapshot (no stampede). A write
    through the service drops its study's snapshot."""

    def __init__(self, max_age_s: float) -> None:
        self.max_age_s = max_age_s
        self._lock = threading.Lock()
        self._reading: dict[str, threading.Lock] = {}
        self._kept: dict[str, tuple[float, Snapshot | None]] = {}

    def _fresh(self, name: str) -> tuple[bool, Snapshot | None]:
        kept = self._kept.get(name)
        if kept is not None and time.monotonic() - kept[0] < self.max_age_s:
            return True, kept[1]
        return False, None

    def get(self, backend: BaseStorage, name: str, *, job: bool) -> Snapshot:
        """The gaittune study (or job) ``name``.

        Raises
        ------
        Problem
            404: no such study or job (a study of another kind, or one not created by
            gaittune, is not found either).
        """
        with self._lock:
            reading = self._reading.setdefault(name, threading.Lock())
        with reading:
            with self._lock:
                fresh, snapshot = self._fresh(name)
            if not fresh:
                snapshot = read(backend, name)
                with self._lock:
                    self._kept[name] = (time.monotonic(), snapshot)
        what = "job" if job else "study"
        if snapshot is None or storage.DEFINITION_ATTR not in snapshot.attrs:
            raise Problem(404, f"no {what} {name!r}")
        if snapshot.is_job != job:
            raise Problem(404, f"no {what} {name!r}")
        return snapshot

    def drop(self, name: str) -> None:
        with self._lock:
            self._kept.pop(name, None)


def _counts(snapshot: Snapshot) -> schemas.TrialCounts:
    by_state = dict.fromkeys(TrialState, 0)
    for t in snapshot.trials:
        by_state[t.state] += 1
    definition = snapshot.definition
    return schemas.TrialCounts(
        budget=storage.budget_of(definition, definition.trials),
        complete=by_state[TrialState.COMPLETE],
        running=by_state[TrialState.RUNNING],
        waiting=by_state[TrialState.WAITING],
        failed=by_state[TrialState.FAIL],
        pruned=by_state[TrialState.PRUNED],
    )


def state(attrs: Mapping[str, Any], counts: schemas.TrialCounts) -> schemas.StudyState:
    """Cancelled or failed when marked so; done when its budget is complete; queued
    before its first trial; else running."""
    if storage.CANCELLED_ATTR in attrs:
        return "cancelled"
    if storage.FAILED_ATTR in attrs:
        return "failed"
    if counts.complete >= counts.budget:
        return "done"
    if counts.complete + counts.running + counts.waiting + counts.failed + counts.pruned == 0:
        return "queued"
    return "running"


def _number(attrs: Mapping[str, Any], key: str) -> int | None:
    value = attrs.get(key)
    return None if value is None else int(value)


def _flag(attrs: Mapping[str, Any], key: str) -> bool | None:
    """A 0/1 attribute as a bool; ``None`` where the trial does not have it (not yet
    finished, or recorded before gaittune kept it)."""
    value = attrs.get(key)
    return None if value is None else bool(value)


def trial_view(snapshot: Snapshot, t: FrozenTrial, *, full: bool) -> schemas.Trial:
    """A trial as the service shows it; ``full`` with every metric (else the overall
    ones). Its URL is a study's trial, or a job's result."""
    name = snapshot.name
    url = f"/jobs/{name}" if snapshot.is_job else f"/studies/{name}/trials/{t.number}"
    attrs, system = t.user_attrs, t.system_attrs
    metrics = {
        k: float(v)
        for k, v in attrs.items()
        if k.startswith(METRIC_PREFIXES) and (full or k.endswith(OVERALL_SUFFIX))
    }
    failure = None
    if "failure_class" in attrs:
        kind = FailureClass(int(attrs["failure_class"]))
        failure = schemas.Failure(
            value=kind.value,
            name=kind.name,
            description=kind.description,
            reasons=system.get("gaittune:reasons"),
        )
    completed, started = t.datetime_complete, t.datetime_start
    return schemas.Trial(
        number=t.number,
        state=t.state.name.lower(),
        values=None if t.values is None else list(t.values),
        weights=storage.prefixed(attrs, "weight/"),
        solver_weights=storage.prefixed(attrs, "solver_weight/"),
        criteria=storage.prefixed(attrs, "criterion/"),
        metrics=metrics,
        failure=failure,
        solver=schemas.Solver(
            status=system.get("gaittune:status"),
            success=_flag(attrs, "solver/success"),
            iterations=_number(attrs, "solver/iterations"),
            wall_time_s=attrs.get("solver/wall_time_s"),
            fallback=_flag(attrs, "solver/fallback"),
        ),
        warm_start=schemas.WarmStartSource(
            attempted=bool(attrs.get("warm_start/attempted", 0)),
            multipliers=_flag(attrs, "warm_start/multipliers"),
            used=bool(attrs.get("warm_start/used", 0)),
            source_trial=_number(attrs, "warm_start/source_trial"),
        ),
        worker=system.get(storage.WORKER_ATTR),
        retry_of=system.get("failed_trial"),
        started=started,
        completed=completed,
        duration_s=None
        if completed is None or started is None
        else (completed - started).total_seconds(),
        files=[f for f in storage.TRIAL_FILES if storage.artifact_id(system, f) is not None],
        url=url,
    )


def study_view(snapshot: Snapshot) -> schemas.Study:
    """A study's state, definition, progress and best trials."""
    name = snapshot.name
    base = f"/studies/{name}"
    counts = _counts(snapshot)
    attrs = snapshot.attrs
    definition = snapshot.definition
    best = storage.best_of(
        snapshot.trials,
        [optuna.study.StudyDirection[d] for d in directions(definition.objective)],
    )
    return schemas.Study(
        id=name,
        state=state(attrs, counts),
        definition=definition,
        trials=counts,
        best_value=list(best[0].values) if best else None,
        best=[trial_view(snapshot, t, full=True) for t in best],
        cancelled_at=attrs.get(storage.CANCELLED_ATTR),
        failure=attrs.get(storage.FAILED_ATTR),
        urls={"self": base, "trials": f"{base}/trials", "cancel": f"{base}/cancel"},
    )


def job_view(snapshot: Snapshot) -> schemas.Job:
    """A job's state and, once solved, its trial."""
    name = snapshot.name
    attrs = snapshot.attrs
    done = [t for t in snapshot.trials if t.state is TrialState.COMPLETE]
    return schemas.Job(
        id=name,
        state=state(attrs, _counts(snapshot)),
        request=JobDefinition.model_validate(attrs[storage.JOB_ATTR]),
        result=trial_view(snapshot, done[0], full=True) if done else None,
        failure=attrs.get(storage.FAILED_ATTR),
        url=f"/jobs/{name}",
    )


def trial_of(snapshot: Snapshot, number: int) -> FrozenTrial:
    """Trial ``number`` of a study.

    Raises
    ------
    Problem
        404: no such trial.
    """
    for t in snapshot.trials:
        if t.number == number:
            return t
    raise Problem(404, f"study {snapshot.name!r} has no trial {number}")


def job_trial(snapshot: Snapshot) -> FrozenTrial:
    """A job's solved trial.

    Raises
    ------
    Problem
        404: not solved yet.
    """
    for t in snapshot.trials:
        if t.state is TrialState.COMPLETE:
            return t
    raise Problem(404, f"job {snapshot.name!r} is not solved yet")


def artifact(snapshot: Snapshot, trial: FrozenTrial, filename: str) -> bytes:
    """A stored artifact of a trial, read whole (a trial's files are small).

    Raises
    ------
    Problem
        404: the trial has no such file (it did not finish, or was stored before the
        file was); 503: the study's artifact folder is missing on this machine.
    """
    found = storage.artifact_id(trial.system_attrs, filename)
    if found is None:
        raise Problem(404, f"trial {trial.number} has no stored {filename}")
    try:
        store = storage.artifact_store_of(snapshot.name, snapshot.attrs)
    except ValueError:
        raise Problem(503, "the study's artifact store is not reachable from the service") from None
    with store.open_reader(found) as reader:
        return bytes(reader.read())
