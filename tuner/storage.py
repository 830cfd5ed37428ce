"""Where studies live: Optuna storage, the artifact store, and what a study keeps.

- ``sqlite:///FILE.db`` (the embedded default): one file; several local worker processes
  share it (a long busy timeout instead of failing on the file's lock, and every
  transaction immediate, so that two workers never both claim one queued trial).
- ``postgresql://…``: many workers on many machines — Optuna's documented pattern of
  workers sharing one RDB; no scheduler or queue of our own.
- a file path without ``://`` (``runs/study.log``): Optuna's journal file, for several
  processes on one machine. It has no heartbeat: a killed worker's trial is not retried.

On RDB storages workers beat a heartbeat; a trial whose worker died (SIGKILL, a lost
machine) goes stale after the grace period, is failed by the next worker that starts a
trial, and is retried with the same parameters (``RetryHeartbeatStaleTrialCallback``).

Three things here use Optuna's private names (checked against Optuna 5.1): an artifact's
metadata class and key prefix (``optuna.artifacts._upload``), and the trial and study ids
behind ``set_trial_system_attr`` / ``set_study_system_attr``, which Optuna 5 no longer
exposes on ``Trial`` and ``Study``.

Solutions and figures are Optuna artifacts in a file-system store whose folder is part
of the study (user attribute :data:`ARTIFACTS_ATTR`, default beside the SQLite file):
any trial can be plotted or warm-started from later, by any worker that sees the folder.
"""

from __future__ import annotations

import dataclasses
import json
import math
import mimetypes
import re
import statistics
import tempfile
import uuid
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import optuna
import sqlalchemy
import sqlalchemy.exc
from optuna.artifacts import FileSystemArtifactStore, download_artifact
from optuna.artifacts._upload import ARTIFACTS_ATTR_PREFIX, ArtifactMeta
from optuna.storages import BaseStorage, RDBStorage
from optuna.storages.journal import JournalFileBackend, JournalStorage
from optuna.trial import FrozenTrial, TrialState

from tuner.definition import (
    CRITERIA,
    DefinitionError,
    JobDefinition,
    StudyDefinition,
    parse_definition,
)
from tuner.records import FailureClass, directions, objective_names

if TYPE_CHECKING:
    from solver.solution import GaitSolution

#: Seconds between heartbeats and before a silent trial is stale (Optuna's defaults
#: are 60 and 120; a solve never blocks the heartbeat thread, so shorter is safe).
HEARTBEAT_INTERVAL_S = 10
GRACE_PERIOD_S = 60
#: SQLite: how long a process waits for another's write lock [s].
SQLITE_BUSY_TIMEOUT_S = 300
MAX_RETRIES = 3

DEFAULT_STORAGE = "sqlite:///gaittune.db"
DEFINITION_ATTR = "definition"
ARTIFACTS_ATTR = "gaittune:artifacts"
REFERENCES_ATTR = "gaittune:references"
SCALES_ATTR = "gaittune:scales"
NLP_ATTR = "gaittune:nlp"
WORKER_ATTR = "gaittune:worker"
#: Study user attributes of the service: set when a study is cancelled (the time, ISO
#: 8601), or when no worker can run it (why); workers read both before each trial.
CANCELLED_ATTR = "gaittune:cancelled"
FAILED_ATTR = "gaittune:failed"
#: A study whose trials a protocol's script runs with the weights it chooses (the
#: stepwise reproduction, ``studies/stepwise.py``), named by the protocol: workers
#: leave it alone.
PROTOCOL_ATTR = "gaittune:protocol"
#: A single solve submitted as a job is a study of one trial (see :func:`create_job`),
#: marked with its request.
JOB_ATTR = "gaittune:job"
JOB_PREFIX = "job-"
#: A trial's artifacts, uploaded in this order so that the dashboard shows the figure
#: first and compares trials by it; the REST service serves the rest as they are.
FIGURE_FILE = "gait.png"
SOLUTION_FILE = "solution.npz"
FIGURE_SVG_FILE = "gait.svg"
STATES_FILE = "states.sto"
GRF_FILE = "grf.mot"
TRIAL_FILES = (FIGURE_FILE, SOLUTION_FILE, FIGURE_SVG_FILE, STATES_FILE, GRF_FILE)


def is_journal(url: str) -> bool:
    """A journal file is named by its path; every other storage by a URL."""
    return "://" not in url


def shown(url: str) -> str:
    """``url`` with its password masked, for messages."""
    if is_journal(url):
        return url
    try:
        return sqlalchemy.engine.make_url(url).render_as_string(hide_password=True)
    except sqlalchemy.exc.ArgumentError:
        return url


def _storage_file(url: str) -> Path | None:
    """The file of a journal or SQLite storage (``None`` for a server or in memory)."""
    if is_journal(url):
        return Path(url)
    if url.startswith("sqlite:///") and ":memory:" not in url:
        return Path(url.removeprefix("sqlite:///"))
    return None


def retry_stale_trial(study: optuna.Study, trial: FrozenTrial) -> None:
    """Queue a stale trial's weights again, up to :data:`MAX_RETRIES` times.

    Optuna's ``RetryHeartbeatStaleTrialCallback`` copies the dead trial's user and system
    attributes, so a trial that died after recording its metrics or artifacts would be
    retried with them (and offered as a warm start). Only the parameters and the retry
    history (``failed_trial``, ``retry_history``, the names Optuna's callback uses) go.
    """
    history = [*trial.system_attrs.get("retry_history", []), trial.number]
    if len(history) > MAX_RETRIES:
        return
    study.add_trial(
        optuna.trial.create_trial(
            state=TrialState.WAITING,
            params=trial.params,
            distributions=trial.distributions,
            system_attrs={
                "failed_trial": trial.system_attrs.get("failed_trial", trial.number),
                "retry_history": history,
            },
        )
    )


def open_storage(
    url: str,
    *,
    heartbeat_interval_s: int = HEARTBEAT_INTERVAL_S,
    grace_period_s: int = GRACE_PERIOD_S,
    must_exist: bool = False,
) -> BaseStorage:
    """The Optuna storage of ``url`` (see the module docstring).

    ``must_exist``: a storage file that does not exist is an error (commands that only
    read a study must not create an empty storage on a typo).

    Raises
    ------
    ValueError
        A URL Optuna cannot open (unknown scheme, unreachable server), named.
    """
    if is_journal(url) and re.match(r"^[A-Za-z][A-Za-z0-9+.-]+:", url):
        raise ValueError(f"--storage {url}: a URL needs '://' (e.g. sqlite:///study.db)")
    file = _storage_file(url)
    if file is not None:
        if file.is_dir():
            raise ValueError(f"--storage {url}: a folder, not a storage file")
        if must_exist and not file.exists():
            raise ValueError(f"--storage {url}: no such file")
        file.parent.mkdir(parents=True, exist_ok=True)
    if is_journal(url):
        return JournalStorage(JournalFileBackend(url))
    engine: dict[str, Any] = (
        {"connect_args": {"timeout": SQLITE_BUSY_TIMEOUT_S}}
        if url.startswith("sqlite:")
        else {"pool_pre_ping": True}
    )
    try:
        with warnings.catch_warnings():
            # Heartbeats are marked experimental; they are what this module relies on.
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            rdb = RDBStorage(
                url,
                engine_kwargs=engine,
                heartbeat_interval=heartbeat_interval_s,
                grace_period=grace_period_s,
                heartbeat_stale_trial_callback=retry_stale_trial,
            )
        if _storage_file(url) is not None and rdb.engine.dialect.name == "sqlite":
            # Shared by processes; an in-memory database lives on one connection that
            # dispose() would close.
            _immediate_transactions(rdb.engine)
        return rdb
    except (ImportError, ValueError, sqlalchemy.exc.SQLAlchemyError) as exc:
        # SQLAlchemy's errors carry the driver's or the server's own reason.
        reason = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        raise ValueError(
            f"--storage {shown(url)}: Optuna cannot open it ({exc.__class__.__name__}: {reason})"
        ) from None


def _immediate_transactions(engine: sqlalchemy.Engine) -> None:
    """Begin every transaction on a SQLite file with ``BEGIN IMMEDIATE``.

    Optuna claims a queued trial by reading it as waiting and writing it as running in
    one transaction, under ``SELECT … FOR UPDATE``, which SQLite ignores: two processes
    could both read it as waiting, both run it, and the second fail to tell it. An
    immediate transaction takes the file's write lock before it reads, so the second
    reads the trial as running and takes another (``tests/test_tuner_e2e.py``). This is
    SQLAlchemy's documented pattern for pysqlite: the driver's own implicit ``BEGIN``
    off, ours on each transaction. Readers (report, dashboard, the API) then take the
    lock too, each for a transaction's length, within the busy timeout. A storage
    rebuilt from a pickle (Optuna's ``__setstate__``) would lose the listeners; nothing
    here pickles one.
    """

    @sqlalchemy.event.listens_for(engine, "connect")
    def _driver_begins_nothing(dbapi_connection: Any, _record: Any) -> None:
        dbapi_connection.isolation_level = None

    @sqlalchemy.event.listens_for(engine, "begin")
    def _begin_immediate(connection: sqlalchemy.Connection) -> None:
        connection.exec_driver_sql("BEGIN IMMEDIATE")

    # Connections opened while Optuna created the tables predate the listeners.
    engine.dispose()


def load_named_study(backend: BaseStorage, url: str, name: str | None) -> optuna.Study:
    """The study ``name`` of a storage, or its only study when ``name`` is None.

    Raises
    ------
    ValueError
        No such study, or several and none named.
    """
    names = optuna.get_all_study_names(backend)
    listed = ", ".join(names) or "none"
    if name is None:
        if len(names) != 1:
            raise ValueError(
                f"--study: {shown(url)} holds {len(names)} studies ({listed}); name one"
            )
        name = names[0]
    if name not in names:
        raise ValueError(f"--study {name!r}: no such study in {shown(url)} (studies: {listed})")
    return optuna.load_study(study_name=name, storage=backend)


def default_artifact_dir(url: str) -> Path:
    """Beside the storage file (``study.db`` → ``study-artifacts/``), else in the current
    folder (a server storage: give a folder every worker sees)."""
    file = _storage_file(url)
    if file is None:
        return Path("gaittune-artifacts").resolve()
    return file.with_name(file.stem + "-artifacts").resolve()


def stored_definition(study: optuna.Study) -> StudyDefinition:
    """The definition stored on ``study``."""
    data = study.user_attrs.get(DEFINITION_ATTR)
    if data is None:
        raise ValueError(f"study {study.study_name!r} was not created by gaittune (no definition)")
    return parse_definition(data, f"study {study.study_name!r}")


def artifact_store(study: optuna.Study) -> FileSystemArtifactStore:
    """The study's artifact store (:func:`artifact_store_of` its attributes)."""
    return artifact_store_of(study.study_name, study.user_attrs)


def artifact_store_of(name: str, user_attrs: Mapping[str, Any]) -> FileSystemArtifactStore:
    """The artifact store of the study ``name`` with these user attributes.

    Raises
    ------
    ValueError
        Its folder is missing on this machine (a worker elsewhere must see the folder the
        study was created with, e.g. on a shared file system; it never makes a private one,
        whose artifacts no other worker could read).
    """
    folder = Path(str(user_attrs[ARTIFACTS_ATTR]))
    if not folder.is_dir():
        raise ValueError(
            f"study {name!r} keeps its artifacts in {folder}, which this machine "
            "does not have: mount the study's shared folder there"
        )
    return FileSystemArtifactStore(folder)


def _differences(a: StudyDefinition, b: StudyDefinition) -> list[str]:
    da, db = a.model_dump(mode="json"), b.model_dump(mode="json")
    return sorted(k for k in da if k != "trials" and da[k] != db[k])


def study_note(definition: StudyDefinition) -> str:
    """The dashboard note: the definition and how to read the trials."""
    classes = ", ".join(f"{c.value} {c.description}" for c in FailureClass)
    return "\n".join(
        [
            f"# gaittune study `{definition.name}`",
            "",
            "Normalised weights w̃ (parameters and `weight/<criterion>`) multiply each "
            f"criterion's value divided by its normalising value ({definition.normalisation}).",
            f"`failure_class`: {classes}. A trial that is not a scored walk has the "
            "penalty value and a violated constraint.",
            "",
            *[f"Caveat: {c}." for c in definition.caveats()],
            "",
            "```json",
            json.dumps(definition.model_dump(mode="json"), indent=1, sort_keys=True),
            "```",
        ]
    )


def create_or_resume(
    storage: BaseStorage,
    definition: StudyDefinition,
    artifact_dir: Path,
) -> optuna.Study:
    """Create the study of ``definition``, or load it when it exists with the same
    definition (its trial budget may change).

    Raises
    ------
    DefinitionError
        The study exists with another definition (the differing fields are named).
    """
    import optuna_dashboard

    from tuner.space import params_from_weights

    try:
        study = optuna.load_study(study_name=definition.name, storage=storage)
    except KeyError:
        study = None
    if study is not None:
        old = stored_definition(study)
        differ = _differences(old, definition)
        if differ:
            raise DefinitionError(
                f"study {definition.name!r} exists with another definition "
                f"({', '.join(differ)} differ); give the study another name"
            )
        if old.trials != definition.trials:
            study.set_user_attr(DEFINITION_ATTR, definition.model_dump(mode="json"))
            optuna_dashboard.save_note(study, study_note(definition))
        return study
    study = optuna.create_study(
        study_name=definition.name,
        storage=storage,
        directions=[optuna.study.StudyDirection[d] for d in directions(definition.objective)],
        load_if_exists=True,
    )
    study.set_user_attr(DEFINITION_ATTR, definition.model_dump(mode="json"))
    artifact_dir.mkdir(parents=True, exist_ok=True)
    study.set_user_attr(ARTIFACTS_ATTR, str(artifact_dir.resolve()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        study.set_metric_names(list(objective_names(definition.objective)))
    optuna_dashboard.save_note(study, study_note(definition))
    for point in definition.enqueue:
        study.enqueue_trial(params_from_weights(definition, point), skip_if_exists=True)
    return study


def create_job(storage: BaseStorage, job: JobDefinition, artifact_dir: Path) -> optuna.Study:
    """A new job: a study of one trial with the job's weights, under a fresh name.

    A job is a study so that it needs nothing Optuna does not have: workers find it like
    any study, its trial beats the heartbeat and is retried when its worker dies, and its
    solution and figures are the trial's artifacts.
    """
    name = f"{JOB_PREFIX}{uuid.uuid4().hex[:16]}"
    study = create_or_resume(storage, job.study_definition(name), artifact_dir)
    study.set_user_attr(JOB_ATTR, job.model_dump(mode="json"))
    return study


def current_budget(study: optuna.Study) -> int:
    """The study's trial budget (read each time: ``tune --trials`` may change it)."""
    return int(study.user_attrs[DEFINITION_ATTR]["trials"])


def grid_size(definition: StudyDefinition) -> int | None:
    """Points of a grid study's grid (``None`` for other samplers)."""
    if definition.sampler != "grid":
        return None
    return math.prod(len(v) for v in definition.grid.values())


def effective_budget(study: optuna.Study, definition: StudyDefinition) -> int:
    """The trials the study completes: its budget, or fewer when its grid is smaller."""
    return budget_of(definition, current_budget(study))


def budget_of(definition: StudyDefinition, budget: int) -> int:
    """The trials a study of ``definition`` completes under a ``budget``: the budget, or
    fewer when its grid is smaller."""
    size = grid_size(definition)
    return budget if size is None else min(budget, size + len(definition.enqueue))


def counts(study: optuna.Study) -> dict[TrialState, int]:
    """The study's trials by state."""
    out = dict.fromkeys(TrialState, 0)
    for t in study.get_trials(deepcopy=False):
        out[t.state] += 1
    return out


# --- what a trial keeps ---------------------------------------------------------------


def set_trial_system_attr(trial: optuna.Trial, key: str, value: Any) -> None:
    """A trial's text attribute (class, status, NLP key): kept out of the user attributes,
    which stay numeric so that the dashboard sorts their columns (Optuna 5 has no public
    setter for a trial's system attributes)."""
    trial.storage.set_trial_system_attr(trial._trial_id, key, value)


def finite_attrs(values: Mapping[str, float]) -> dict[str, float]:
    """The finite numbers of ``values`` (user attributes are JSON: no NaN)."""
    return {k: float(v) for k, v in values.items() if math.isfinite(float(v))}


def upload(study: optuna.Study, target: optuna.Trial | optuna.Study, path: Path, order: int) -> str:
    """Upload ``path`` as an artifact of ``target`` (a trial or the study).

    Optuna's ``upload_artifact`` names an artifact by a random UUID, and optuna-dashboard
    lists a trial's artifacts in the order its storage returns their attributes (SQLite:
    by key, so by that UUID). The id here starts with ``order``, so that the listing —
    and the dashboard's side-by-side comparison, which picks artifacts by position — is
    the upload order on every storage. The metadata is Optuna's own (``ArtifactMeta``
    under ``artifacts:<id>``), so Optuna and the dashboard read it as theirs.
    """
    artifact = f"{order:02d}-{uuid.uuid4()}"
    mimetype, encoding = mimetypes.guess_type(path.name)
    meta = ArtifactMeta(
        artifact_id=artifact,
        filename=path.name,
        mimetype=mimetype or "application/octet-stream",
        encoding=encoding,
    )
    with path.open("rb") as f:
        artifact_store(study).write(artifact, f)
    key, value = ARTIFACTS_ATTR_PREFIX + artifact, json.dumps(dataclasses.asdict(meta))
    if isinstance(target, optuna.Trial):
        target.storage.set_trial_system_attr(target._trial_id, key, value)
    else:
        study._storage.set_study_system_attr(study._study_id, key, value)
    return artifact


def beat_now(trial: optuna.Trial) -> None:
    """Record ``trial``'s heartbeat at once, where its storage keeps heartbeats.

    Optuna's heartbeat thread records the first beat when it first runs, which a trial
    busy sampling its weights and building its solve may not let it do for a while; a
    trial whose worker dies before any beat is never found stale, so the workers waiting
    for it to meet the budget would wait for ever.
    """
    backend: Any = trial.storage
    if getattr(backend, "get_heartbeat_interval", lambda: None)() is not None:
        backend.record_heartbeat(trial._trial_id)


def artifact_id(system_attrs: Mapping[str, Any], filename: str) -> str | None:
    """The id of the artifact named ``filename`` among a trial's or study's system
    attributes (Optuna keeps each artifact's metadata there as JSON), the newest if
    several."""
    found = None
    for key, value in system_attrs.items():
        if key.startswith(ARTIFACTS_ATTR_PREFIX) and json.loads(value)["filename"] == filename:
            found = key.removeprefix(ARTIFACTS_ATTR_PREFIX)
    return found


def fetch_solution(study: optuna.Study, artifact_id: str) -> GaitSolution:
    """A stored solution, read back from the artifact store."""
    # Imported here: the REST service uses this module and never loads the solver.
    from solver.solution import load_solution

    with tempfile.TemporaryDirectory(prefix="gaittune-") as tmp:
        path = Path(tmp) / "solution.npz"
        download_artifact(
            artifact_store=artifact_store(study), file_path=str(path), artifact_id=artifact_id
        )
        return load_solution(path)


@dataclass(frozen=True)
class Candidate:
    """A solved gait of the study that a new trial may warm-start from.

    ``source_trial`` is its trial number (``None`` for a reference solve); ``weights``
    the solver weights it was solved with; ``criteria`` its unweighted values.
    """

    source_trial: int | None
    criteria: dict[str, float]
    weights: dict[str, float]
    regularisation: float
    artifact_id: str


def prefixed(attrs: Mapping[str, Any], prefix: str) -> dict[str, float]:
    return {k.removeprefix(prefix): float(v) for k, v in attrs.items() if k.startswith(prefix)}


def candidates(study: optuna.Study, nlp: str) -> list[Candidate]:
    """Converged solves of the study's NLP: its completed trials and reference solves."""
    out = [
        Candidate(
            None,
            dict(r["criteria"]),
            dict(r["weights"]),
            float(r["regularisation"]),
            str(r["artifact_id"]),
        )
        for r in study.user_attrs.get(REFERENCES_ATTR, [])
        if r["nlp"] == nlp and r["success"]
    ]
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        if t.system_attrs.get(NLP_ATTR) != nlp or t.user_attrs.get("solver/success") != 1:
            continue
        artifact = artifact_id(t.system_attrs, SOLUTION_FILE)
        if artifact is None:
            continue
        criteria = prefixed(t.user_attrs, "criterion/")
        weights = prefixed(t.user_attrs, "solver_weight/")
        if set(criteria) != set(CRITERIA):
            continue
        out.append(
            Candidate(
                t.number, criteria, weights, float(t.user_attrs["regularisation"]), str(artifact)
            )
        )
    return out


def best_candidate(pool: list[Candidate], weights: Mapping[str, float]) -> Candidate | None:
    """The candidate whose solution scores lowest under ``weights`` (solver weights): the
    nearest to the new optimum in the measure IPOPT descends."""
    if not pool:
        return None
    # Imported here: the REST service uses this module and never loads the solver.
    from solver.guess import objective_under

    return min(
        pool, key=lambda c: objective_under(c.criteria, c.regularisation, c.weights, weights)
    )


def ranked_walks(study: optuna.Study) -> list[FrozenTrial]:
    """The completed trials that are scored walks, best first by the first objective
    (penalised trials never rank, whatever their value)."""
    return ranked(study.get_trials(deepcopy=False), study.directions)


def ranked(
    trials: list[FrozenTrial], directions: list[optuna.study.StudyDirection]
) -> list[FrozenTrial]:
    """:func:`ranked_walks` of a study's ``trials`` and ``directions``, read already."""
    walks = [
        t
        for t in trials
        if t.state is TrialState.COMPLETE
        and t.user_attrs.get("failure_class") == FailureClass.WALKS.value
    ]
    maximise = directions[0] == optuna.study.StudyDirection.MAXIMIZE
    return sorted(walks, key=lambda t: float(t.values[0]), reverse=maximise)


def best_walks(study: optuna.Study) -> list[FrozenTrial]:
    """The best scored walk, or a two-objective study's Pareto front among the walks."""
    return best_of(study.get_trials(deepcopy=False), study.directions)


def best_of(
    trials: list[FrozenTrial], directions: list[optuna.study.StudyDirection]
) -> list[FrozenTrial]:
    """:func:`best_walks` of a study's ``trials`` and ``directions``, read already."""
    walks = ranked(trials, directions)
    if len(directions) == 1 or not walks:
        return walks[:1]
    signs = [1.0 if d == optuna.study.StudyDirection.MAXIMIZE else -1.0 for d in directions]

    def dominated(t: FrozenTrial) -> bool:
        mine = [s * v for s, v in zip(signs, t.values, strict=True)]
        for other in walks:
            theirs = [s * v for s, v in zip(signs, other.values, strict=True)]
            if all(b >= a for a, b in zip(mine, theirs, strict=True)) and theirs != mine:
                return True
        return False

    return [t for t in walks if not dominated(t)]


def trials_by_class(study: optuna.Study) -> dict[str, int]:
    """Completed trials per outcome class (by name, in the class order)."""
    out = {f.name: 0 for f in FailureClass}
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        out[FailureClass(int(t.user_attrs["failure_class"])).name] += 1
    return out


#: How a trial's solve started: cold, warm (the warm start used), a warm start that
#: failed and was followed by a cold solve, or the same two from a source's gait without
#: its multipliers (a cold solve from that gait, with the cold budget:
#: ``warm_start/multipliers`` 0).
TRIAL_STARTS = ("cold", "warm", "warm→cold", "gait", "gait→cold")


def trial_start(attrs: Mapping[str, Any]) -> str:
    """The :data:`TRIAL_STARTS` entry of a trial, from its user attributes (a trial
    recorded before ``warm_start/multipliers`` counts as one with them)."""
    if not attrs.get("warm_start/attempted"):
        return "cold"
    kind = "gait" if attrs.get("warm_start/multipliers", 1) == 0 else "warm"
    return kind if attrs.get("warm_start/used") else f"{kind}→cold"


def solve_statistics(study: optuna.Study) -> dict[str, dict[str, float]]:
    """The inner solves of a study's completed trials, cold and warm apart.

    For each start of :func:`trial_start` with at least one solve: ``solves``, the median
    and maximum IPOPT iterations (all attempts, the failed warm ones included), and the
    median, 90th percentile and maximum solve wall time [s], as the trials recorded them
    (``solver/iterations``, ``solver/wall_time_s``).
    """
    by_start: dict[str, list[tuple[float, float]]] = {k: [] for k in TRIAL_STARTS}
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        attrs = t.user_attrs
        if "solver/iterations" not in attrs:
            continue
        by_start[trial_start(attrs)].append(
            (attrs["solver/iterations"], attrs["solver/wall_time_s"])
        )
    out: dict[str, dict[str, float]] = {}
    for start, solves in by_start.items():
        if not solves:
            continue
        iterations = [i for i, _ in solves]
        seconds = [w for _, w in solves]
        out[start] = {
            "solves": len(solves),
            "median_iterations": statistics.median(iterations),
            "max_iterations": max(iterations),
            "median_s": statistics.median(seconds),
            "p90_s": statistics.quantiles(seconds, n=10, method="inclusive")[-1]
            if len(seconds) > 1
            else seconds[0],
            "max_s": max(seconds),
        }
    return out


def format_weights(attrs: Mapping[str, Any]) -> str:
    """A trial's normalised weights, ``cot=1 impact=0.3``, in criterion order."""
    return " ".join(f"{k}={attrs[f'weight/{k}']:.4g}" for k in CRITERIA if f"weight/{k}" in attrs)
