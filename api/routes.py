"""The endpoints. Reads are open; every request that writes needs a key
(``X-API-Key``)."""

from __future__ import annotations

import datetime
import hmac
import threading
from typing import Annotated, Any, Literal

import optuna
from fastapi import APIRouter, Depends, Path, Query, Request, Response
from fastapi.security import APIKeyHeader
from optuna.storages import BaseStorage
from optuna.trial import FrozenTrial

from api import schemas, views
from api.problems import Problem, StrictJSONResponse, invalid, log
from api.settings import Settings
from api.solution import solution_json
from tuner import storage
from tuner.definition import JobDefinition, ProblemDefinition, StudyDefinition

router = APIRouter()
#: A study's (or job's) id in a path: its name, whose pattern this is.
STUDY_ID = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$"
MAX_PAGE = 200
#: The key's OpenAPI scheme; a missing key is our own 401 (``auto_error`` off).
api_key_header = APIKeyHeader(name="X-API-Key", auto_error=False)
UNREACHABLE = "the study storage is not reachable; try again later"


class Backend:
    """The service's storage, opened by the first request that needs it and kept, so
    that the service starts (and ``/healthz`` answers) while the storage is down, and
    ``/readyz`` tells."""

    def __init__(self, url: str) -> None:
        self.url = url
        self._storage: BaseStorage | None = None
        self._lock = threading.Lock()

    def get(self) -> BaseStorage:
        with self._lock:
            if self._storage is None:
                try:
                    self._storage = storage.open_storage(self.url)
                except ValueError:
                    # The reason names the storage's address: the log has it, not the client.
                    log.exception("cannot open the storage")
                    raise Problem(503, UNREACHABLE) from None
            return self._storage


def get_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


def get_backend(request: Request) -> BaseStorage:
    backend: Backend = request.app.state.backend
    return backend.get()


def get_snapshots(request: Request) -> views.Snapshots:
    snapshots: views.Snapshots = request.app.state.snapshots
    return snapshots


def require_key(request: Request, key: Annotated[str | None, Depends(api_key_header)]) -> None:
    """A request that writes carries one of the keys: compared in constant time with
    every key (no early exit whose timing would tell which prefix matched)."""
    keys: tuple[str, ...] = request.app.state.api_keys
    given = (key or "").encode()
    matched = False
    for k in keys:
        matched |= hmac.compare_digest(given, k.encode())
    if not matched:
        raise Problem(
            401,
            "a valid key is required in the X-API-Key header",
            headers={"WWW-Authenticate": "X-API-Key"},
        )


SettingsDep = Annotated[Settings, Depends(get_settings)]
BackendDep = Annotated[BaseStorage, Depends(get_backend)]
KeyDep = Annotated[None, Depends(require_key)]
SnapshotsDep = Annotated[views.Snapshots, Depends(get_snapshots)]
StudyId = Annotated[str, Path(pattern=STUDY_ID, description="the study's name")]
JobId = Annotated[str, Path(pattern=STUDY_ID, description="the job's id")]
TrialNumber = Annotated[int, Path(ge=0, le=10**9, description="the trial's number")]
Offset = Annotated[int, Query(ge=0, le=10**9)]
Limit = Annotated[int, Query(ge=1, le=MAX_PAGE)]
Responses = dict[int | str, dict[str, Any]]
WRITE: Responses = {401: {"description": "no valid X-API-Key"}}
NOT_FOUND: Responses = {404: {"description": "no such study, job, trial or file"}}


def check_limits(problem: ProblemDefinition, settings: Settings, trials: int) -> None:
    """The operator's limits on a submission (a 422 naming the field)."""
    # The cap is on points, which a solve's cost grows with: max_mesh trapezoidal
    # intervals, fewer of a scheme with more points per interval.
    if problem.points > settings.max_mesh + 1:
        raise invalid(
            "mesh",
            f"at most {settings.max_mesh + 1} collocation points on this service "
            f"({settings.max_mesh} trapezoidal intervals); {problem.mesh} {problem.scheme} "
            f"intervals have {problem.points}",
        )
    if trials > settings.max_trials:
        raise invalid("trials", f"at most {settings.max_trials} trials on this service")


@router.get("/healthz", tags=["service"])
def healthz() -> schemas.Status:
    """The process is up."""
    return schemas.Status(status="ok")


@router.get("/readyz", tags=["service"], responses={503: {"description": "storage down"}})
def readyz(backend: BackendDep) -> schemas.Status:
    """The storage answers."""
    optuna.get_all_study_names(backend)
    return schemas.Status(status="ready")


@router.post(
    "/studies",
    status_code=201,
    tags=["studies"],
    responses={
        **WRITE,
        200: {"description": "the study existed with this definition (budget updated)"},
        409: {"description": "a study of this name exists with another definition"},
    },
)
def create_study(
    definition: StudyDefinition,
    response: Response,
    settings: SettingsDep,
    backend: BackendDep,
    snapshots: SnapshotsDep,
    _: KeyDep,
) -> schemas.Study:
    """Create a study from the same definition as a study file (or resume it, with
    another budget): workers pick it up."""
    check_limits(definition, settings, definition.trials)
    if definition.name.startswith(storage.JOB_PREFIX):
        raise invalid("name", f"the prefix {storage.JOB_PREFIX!r} is kept for jobs")
    existed = definition.name in optuna.get_all_study_names(backend)
    try:
        study = storage.create_or_resume(backend, definition, settings.artifact_dir)
    except ValueError as exc:
        # Another definition under this name, or a study gaittune did not create.
        raise Problem(409, str(exc)) from None
    if existed:
        response.status_code = 200
    snapshots.drop(study.study_name)
    return views.study_view(snapshots.get(backend, study.study_name, job=False))


@router.get("/studies", tags=["studies"])
def list_studies(
    backend: BackendDep, snapshots: SnapshotsDep, offset: Offset = 0, limit: Limit = 50
) -> schemas.Page[schemas.Study]:
    """The studies (jobs are not listed), oldest first."""
    names = [
        s.study_name
        for s in backend.get_all_studies()
        if storage.DEFINITION_ATTR in s.user_attrs and storage.JOB_ATTR not in s.user_attrs
    ]
    items = [
        views.study_view(snapshots.get(backend, n, job=False))
        for n in names[offset : offset + limit]
    ]
    return schemas.Page[schemas.Study](items=items, offset=offset, limit=limit, total=len(names))


@router.get(
    "/studies/{study_id}", tags=["studies"], response_model=schemas.Study, responses=NOT_FOUND
)
def get_study(study_id: StudyId, backend: BackendDep, snapshots: SnapshotsDep) -> Response:
    """A study's state, definition, trials done of its budget and best trials."""
    snapshot = snapshots.get(backend, study_id, job=False)
    return snapshot.render(("study",), lambda: views.study_view(snapshot))


@router.post(
    "/studies/{study_id}/cancel",
    tags=["studies"],
    responses={**WRITE, **NOT_FOUND, 409: {"description": "the study is done or failed"}},
)
def cancel_study(
    study_id: StudyId, backend: BackendDep, snapshots: SnapshotsDep, _: KeyDep
) -> schemas.Study:
    """Workers take no more of its trials; finished trials stay, running ones finish."""
    snapshots.drop(study_id)
    study = snapshots.get(backend, study_id, job=False)
    shown = views.study_view(study)
    if shown.state in ("done", "failed"):
        raise Problem(409, f"study {study_id!r} is {shown.state}: nothing to cancel")
    if shown.state == "cancelled":
        return shown
    now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    backend.set_study_user_attr(study.study_id, storage.CANCELLED_ATTR, now)
    snapshots.drop(study_id)
    return views.study_view(snapshots.get(backend, study_id, job=False))


@router.get(
    "/studies/{study_id}/trials",
    tags=["trials"],
    response_model=schemas.Page[schemas.Trial],
    responses=NOT_FOUND,
)
def list_trials(
    study_id: StudyId,
    backend: BackendDep,
    snapshots: SnapshotsDep,
    offset: Offset = 0,
    limit: Limit = 50,
) -> Response:
    """A study's trials by number (metrics: the overall ones)."""
    study = snapshots.get(backend, study_id, job=False)
    trials = study.trials

    def page() -> schemas.Page[schemas.Trial]:
        items = [views.trial_view(study, t, full=False) for t in trials[offset : offset + limit]]
        return schemas.Page[schemas.Trial](
            items=items, offset=offset, limit=limit, total=len(trials)
        )

    return study.render(("trials", offset, limit), page)


@router.get("/studies/{study_id}/trials/{number}", tags=["trials"], responses=NOT_FOUND)
def get_trial(
    study_id: StudyId, number: TrialNumber, backend: BackendDep, snapshots: SnapshotsDep
) -> schemas.Trial:
    """A trial: weights, every metric, outcome class, solver status, timings, warm start."""
    study = snapshots.get(backend, study_id, job=False)
    return views.trial_view(study, views.trial_of(study, number), full=True)


SOLUTION_RESPONSES: Responses = {
    **NOT_FOUND,
    200: {
        "description": "JSON, or with ?format=sto|mot the OpenSim file",
        "content": {"application/json": {}, "text/plain": {}},
    },
}
PLOT_RESPONSES: Responses = {
    **NOT_FOUND,
    200: {"description": "the figure", "content": {"image/png": {}, "image/svg+xml": {}}},
}
Format = Literal["json", "sto", "mot"]
PlotKind = Literal["png", "svg"]


def solution_response(study: views.Snapshot, trial: FrozenTrial, format: Format) -> Response:
    """A trial's stored gait as JSON, or one of its OpenSim files."""
    if format == "json":
        return StrictJSONResponse(
            solution_json(views.artifact(study, trial, storage.SOLUTION_FILE))
        )
    filename = storage.STATES_FILE if format == "sto" else storage.GRF_FILE
    return Response(
        views.artifact(study, trial, filename),
        media_type="text/plain; charset=utf-8",
        headers={
            "Content-Disposition": f'attachment; filename="{study.name}-{trial.number}-{filename}"'
        },
    )


def plot_response(study: views.Snapshot, trial: FrozenTrial, kind: PlotKind) -> Response:
    """A trial's figure, as the worker drew it from its solution."""
    filename = storage.FIGURE_FILE if kind == "png" else storage.FIGURE_SVG_FILE
    media = "image/png" if kind == "png" else "image/svg+xml"
    return Response(views.artifact(study, trial, filename), media_type=media)


@router.get(
    "/studies/{study_id}/trials/{number}/solution", tags=["trials"], responses=SOLUTION_RESPONSES
)
def get_solution(
    study_id: StudyId,
    number: TrialNumber,
    backend: BackendDep,
    snapshots: SnapshotsDep,
    format: Format = "json",
) -> Response:
    """The trial's stored gait: its summary and trajectories over the full cycle (JSON),
    or OpenSim's states (``sto``: q, q̇, activations) or external loads (``mot``)."""
    study = snapshots.get(backend, study_id, job=False)
    return solution_response(study, views.trial_of(study, number), format)


@router.get(
    "/studies/{study_id}/trials/{number}/plot.{kind}", tags=["trials"], responses=PLOT_RESPONSES
)
def get_plot(
    study_id: StudyId,
    number: TrialNumber,
    kind: PlotKind,
    backend: BackendDep,
    snapshots: SnapshotsDep,
) -> Response:
    """The trial's predicted curves over the normative mean ± SD, drawn by the worker
    from its solution (nothing is solved again)."""
    study = snapshots.get(backend, study_id, job=False)
    return plot_response(study, views.trial_of(study, number), kind)


@router.post("/solve", status_code=202, tags=["jobs"], responses=WRITE)
def submit_job(
    job: JobDefinition,
    settings: SettingsDep,
    backend: BackendDep,
    snapshots: SnapshotsDep,
    _: KeyDep,
) -> schemas.Job:
    """One inner solve with the given solver weights, as a job that a worker runs."""
    check_limits(job, settings, 1)
    study = storage.create_job(backend, job, settings.artifact_dir)
    return views.job_view(snapshots.get(backend, study.study_name, job=True))


@router.get("/jobs/{job_id}", tags=["jobs"], response_model=schemas.Job, responses=NOT_FOUND)
def get_job(job_id: JobId, backend: BackendDep, snapshots: SnapshotsDep) -> Response:
    """A job's state and, once solved, its trial (weights, metrics, class, status)."""
    snapshot = snapshots.get(backend, job_id, job=True)
    return snapshot.render(("job",), lambda: views.job_view(snapshot))


@router.get("/jobs/{job_id}/solution", tags=["jobs"], responses=SOLUTION_RESPONSES)
def get_job_solution(
    job_id: JobId, backend: BackendDep, snapshots: SnapshotsDep, format: Format = "json"
) -> Response:
    """The job's solved gait (as a study trial's ``solution``)."""
    study = snapshots.get(backend, job_id, job=True)
    return solution_response(study, views.job_trial(study), format)


@router.get("/jobs/{job_id}/plot.{kind}", tags=["jobs"], responses=PLOT_RESPONSES)
def get_job_plot(
    job_id: JobId, kind: PlotKind, backend: BackendDep, snapshots: SnapshotsDep
) -> Response:
    """The job's figure (as a study trial's ``plot``)."""
    study = snapshots.get(backend, job_id, job=True)
    return plot_response(study, views.job_trial(study), kind)
