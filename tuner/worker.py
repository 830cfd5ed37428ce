"""Workers: processes that take a study's trials from the shared storage until its
budget is met.

``gaittune tune STUDY.yaml --workers K`` creates (or resumes) the study and runs K
``gaittune worker`` processes; more can join from other terminals or machines. Each
worker loops: when the study has its budget of completed trials it stops; when the
trials that are running or waiting could meet it, it waits (and fails stale trials,
which their retry puts back in the queue); else it runs one trial. Creating a trial and
counting are not one transaction, so two workers can both start the budget's last trial:
the one of the higher number sees that and ends its trial at once as FAIL (never solved,
attribute ``gaittune:surplus``), so the study completes exactly its budget.

``gaittune worker`` without ``--study`` serves every study and job of the storage
(:func:`serve_all`: those the REST service creates, too), one trial at a time, and with
``--wait`` keeps looking for new ones. Before each trial a worker reads the study's
attributes: a cancelled study (:data:`tuner.storage.CANCELLED_ATTR`) gets no new trial
(one that was already running finishes and is kept).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import logging
import os
import resource
import signal
import socket
import subprocess
import sys
import tempfile
import time
import warnings
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna
from optuna.storages import fail_stale_trials
from optuna.trial import TrialState

from solver.criteria import CRITERIA, TYPICAL
from solver.export import export_grf, export_states
from solver.solution import save_solution
from tuner import space, storage
from tuner.definition import Budget, DefinitionError, JobDefinition, StudyDefinition
from tuner.evaluation import plot_evaluation
from tuner.inner import plot_solution
from tuner.objective import (
    StudyContext,
    TrialOutcome,
    WarmStart,
    build_context,
    run_trial,
)
from tuner.records import FailureClass

log = logging.getLogger("gaittune.worker")

#: Seconds between looks at the study while other workers' trials could meet its budget.
POLL_S = 2.0
#: A criterion whose normalising value is below this share of its typical size (e.g.
#: ``knee_ligament`` in a walk that never hyperextends the knee) is normalised by that
#: share of its typical size instead: dividing by ≈ 0 would make its weight meaningless.
SCALE_FLOOR = 1e-3


def peak_rss_mib() -> float:
    """This process's peak resident memory [MiB] (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def worker_id() -> str:
    """``host:pid`` of this process (which worker ran a trial)."""
    return f"{socket.gethostname()}:{os.getpid()}"


class ReferenceSolveError(ValueError):
    """A reference solve of the study's normalisation did not converge: the definition
    (its mesh, speed or reference weights) cannot be normalised as it stands."""


#: The environment variable that names the storage when ``--storage`` is not given.
STORAGE_ENV = "GAITTUNE_STORAGE"
#: A trial created beyond the budget because two workers took its last place at once.
SURPLUS_ATTR = "gaittune:surplus"


# --- normalisation -------------------------------------------------------------------


def reference_weight_sets(definition: StudyDefinition) -> dict[str, dict[str, float]]:
    """The reference solves of a normalisation, by label: the reference walk's weights,
    or each criterion alone; none without normalisation."""
    if definition.normalisation == "reference":
        return {"reference": dict(definition.reference_weights)}
    if definition.normalisation == "alone":
        return {key: {key: 1.0} for key in definition.criteria}
    return {}


def scales_from(
    definition: StudyDefinition, references: Mapping[str, Mapping[str, float]]
) -> tuple[dict[str, float], list[str]]:
    """Each criterion's normalising value from the reference solves' criteria (by label),
    and the caveats to show with them."""
    caveats: list[str] = []
    scales: dict[str, float] = {}
    for key in definition.criteria:
        if definition.normalisation == "none":
            scales[key] = 1.0
            continue
        label = "reference" if definition.normalisation == "reference" else key
        value = float(references[label][key])
        floor = SCALE_FLOOR * TYPICAL[key]
        if not value > floor:
            caveats.append(
                f"{key}: {value:.3g} in the {label} solve, below {floor:.3g}; normalised by "
                f"{floor:.3g} instead"
            )
            value = floor
        scales[key] = value
    return scales, [*caveats, *definition.caveats()]


def ensure_references(study: optuna.Study, context: StudyContext) -> dict[str, float]:
    """The study's normalising values: read from the study, or solved and stored
    (reference solutions as study artifacts, their criteria as study user attributes).

    ``tune`` solves them before its workers start. Workers that join a study without them
    (one created elsewhere) solve them too; two that race solve the same problem from the
    same start on one thread, so they store the same values, and the first stored win.

    Raises
    ------
    ReferenceSolveError
        A reference solve did not converge: the study cannot be normalised.
    """
    stored = study.user_attrs.get(storage.SCALES_ATTR)
    if stored is not None:
        return {k: float(v) for k, v in stored.items()}
    definition = context.definition
    # The reference solves' weights are the solver's own, and their budget the solver's
    # default: they set the study up, they are not trials.
    unscaled = dataclasses.replace(
        context,
        scales=dict.fromkeys(CRITERIA, 1.0),
        definition=definition.model_copy(update={"budget": Budget()}),
    )
    references: dict[str, dict[str, float]] = {}
    records: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="gaittune-") as tmp:
        for label, weights in reference_weight_sets(definition).items():
            log.info(
                "reference solve %s (%s)",
                label,
                ", ".join(f"{k}={w:g}" for k, w in weights.items()),
            )
            outcome = run_trial(unscaled, weights)
            solution = outcome.solution
            if solution is None or not solution.success:
                raise ReferenceSolveError(
                    f"the {label} reference solve ({weights}) did not converge "
                    f"({outcome.status}): the study cannot be normalised; try another "
                    "normalisation or a finer mesh"
                )
            path = save_solution(solution, Path(tmp) / f"reference-{label}.npz")
            artifact = storage.upload(study, study, path, len(records))
            references[label] = dict(solution.criteria)
            records.append(
                {
                    "label": label,
                    "weights": dict(solution.weights),
                    "criteria": dict(solution.criteria),
                    "regularisation": solution.regularisation,
                    "artifact_id": artifact,
                    # The NLP that solved it: the smoothed counterpart's, where an
                    # epigraph cot failed, warm-starts no epigraph trial.
                    "nlp": outcome.nlp,
                    "success": True,
                }
            )
    scales, caveats = scales_from(definition, references)
    caveats += [
        f"the {r['label']} reference solve was solved by the smoothed counterpart of its "
        "epigraph cot: its normalising values are that model's optimum"
        for r in records
        if r["nlp"] != context.nlp
    ]
    for caveat in caveats:
        log.warning("normalisation: %s", caveat)
    # Another worker may have stored them meanwhile: the first stored values win, so
    # that every worker uses the same ones.
    if study.user_attrs.get(storage.SCALES_ATTR) is None:
        study.set_user_attr(storage.REFERENCES_ATTR, records)
        study.set_user_attr("gaittune:normalisation_caveats", caveats)
        study.set_user_attr(storage.SCALES_ATTR, scales)
        for key, value in scales.items():
            study.set_user_attr(f"normalisation/{key}", value)
    return {k: float(v) for k, v in study.user_attrs[storage.SCALES_ATTR].items()}


# --- one trial ------------------------------------------------------------------------


def trial_attrs(outcome: TrialOutcome) -> dict[str, float]:
    """A trial's user attributes: numbers only (the dashboard sorts numeric columns)."""
    attrs: dict[str, float] = {
        "failure_class": outcome.failure.value,
        "solver/iterations": outcome.iterations,
        "solver/wall_time_s": outcome.wall_time_s,
        "warm_start/attempted": int(outcome.warm_attempted),
        "warm_start/multipliers": int(outcome.warm_multipliers),
        "solver/fallback": int(outcome.fallback_used),
        "warm_start/used": int(outcome.warm_used),
    }
    if outcome.warm_source is not None:
        attrs["warm_start/source_trial"] = outcome.warm_source
    attrs |= {f"weight/{k}": w for k, w in outcome.weights.items()}
    attrs |= {f"solver_weight/{k}": w for k, w in outcome.solver_weights.items()}
    s = outcome.solution
    if s is not None:
        attrs["solver/success"] = int(s.success)
        attrs |= {f"criterion/{k}": v for k, v in s.criteria.items()}
        attrs["regularisation"] = s.regularisation
        attrs |= {f"walk/{k}": v for k, v in s.walk().items()}
    if outcome.metrics is not None:
        attrs |= outcome.metrics.as_flat_dict()
    return storage.finite_attrs(attrs)


def save_artifacts(
    study: optuna.Study, trial: optuna.Trial, outcome: TrialOutcome, context: StudyContext
) -> None:
    """The gait figure, then the solution: the dashboard previews the first. Then what
    the REST service serves without the solver: the figure as SVG, and the OpenSim
    states and ground reaction forces (``?format=sto|mot``)."""
    solution = outcome.solution
    if solution is None:
        return
    with tempfile.TemporaryDirectory(prefix="gaittune-") as tmp:
        figures = [Path(tmp) / storage.FIGURE_FILE, Path(tmp) / storage.FIGURE_SVG_FILE]
        if outcome.metrics is not None:
            plot_evaluation(
                solution.cycle, context.normative, outcome.metrics, figures[0], also=figures[1:]
            )
        else:
            plot_solution(solution, figures[0], also=figures[1:])
        model = context.problem.model
        files = [
            figures[0],
            save_solution(solution, Path(tmp) / storage.SOLUTION_FILE),
            figures[1],
            export_states(model, solution, Path(tmp) / storage.STATES_FILE),
            export_grf(model, solution, Path(tmp) / storage.GRF_FILE),
        ]
        for order, path in enumerate(files):
            storage.upload(study, trial, path, order)


def budget_rank(study: optuna.Study, trial: optuna.Trial) -> int:
    """How many live trials (complete, running, waiting) come before ``trial``."""
    live = study.get_trials(
        deepcopy=False, states=(TrialState.COMPLETE, TrialState.RUNNING, TrialState.WAITING)
    )
    return sum(1 for t in live if t.number < trial.number)


def warm_start(
    study: optuna.Study, context: StudyContext, weights: Mapping[str, float]
) -> WarmStart | None:
    """The study's solved gait that scores best under ``weights``, from the storage."""
    best = storage.best_candidate(storage.candidates(study, context.nlp), weights)
    if best is None:
        return None
    return WarmStart(storage.fetch_solution(study, best.artifact_id), best.source_trial)


def make_objective(
    study: optuna.Study,
    context: StudyContext,
    weights: Mapping[str, float] | None = None,
    start: Callable[[Mapping[str, float]], WarmStart | None] | None = None,
) -> Callable[[optuna.Trial], float | tuple[float, ...]]:
    """The Optuna objective of a study: the trial contract (:func:`run_trial`) with its
    warm start from the storage, its attributes, artifacts and constraint recorded.

    ``weights``: a job's or a protocol's fixed normalised weights (else each trial
    samples its own). ``start``: the warm start for a trial's solver weights (default
    :func:`warm_start`, the study's best-scoring solved gait; a protocol that prescribes
    its starts gives its own, ``None`` for a cold solve)."""
    definition = context.definition
    if start is None:
        start = functools.partial(warm_start, study, context)

    def objective(trial: optuna.Trial) -> float | tuple[float, ...]:
        if budget_rank(study, trial) >= storage.effective_budget(study, definition):
            # Pruned, not failed: it never ran, and Optuna logs a failure's traceback.
            storage.set_trial_system_attr(trial, SURPLUS_ATTR, True)
            raise optuna.TrialPruned(f"trial {trial.number}: the study's budget is met")
        storage.beat_now(trial)
        storage.set_trial_system_attr(trial, storage.WORKER_ATTR, worker_id())
        normalised = space.suggest(trial, definition) if weights is None else dict(weights)
        warm = start(space.solver_weights(normalised, context.scales))
        outcome = run_trial(context, normalised, warm)
        for key, value in trial_attrs(outcome).items():
            trial.set_user_attr(key, value)
        # Peak resident memory of this worker so far: flat over a study when nothing
        # accumulates per trial.
        trial.set_user_attr("worker/peak_rss_mib", peak_rss_mib())
        storage.set_trial_system_attr(trial, storage.NLP_ATTR, outcome.nlp)
        storage.set_trial_system_attr(trial, "gaittune:failure", outcome.failure.name)
        storage.set_trial_system_attr(trial, "gaittune:status", outcome.status)
        if outcome.reasons:
            storage.set_trial_system_attr(trial, "gaittune:reasons", "; ".join(outcome.reasons))
        save_artifacts(study, trial, outcome, context)
        trial.set_constraint("not_a_walk", 0.0 if outcome.failure is FailureClass.WALKS else 1.0)
        return outcome.values[0] if len(outcome.values) == 1 else outcome.values

    return objective


# --- samplers -------------------------------------------------------------------------


def make_sampler(
    definition: StudyDefinition, worker_seed: int | None
) -> optuna.samplers.BaseSampler:
    """The definition's sampler, seeded for this worker.

    Each worker (and each restart) needs its own seed: workers seeded alike would propose
    the same points, and a resumed study would repeat its first ones.
    """
    name = definition.sampler
    if name == "tpe":
        # The constant liar keeps parallel workers from proposing the same point while
        # their trials run.
        return optuna.samplers.TPESampler(seed=worker_seed, multivariate=True, constant_liar=True)
    if name == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=worker_seed)
    if name == "gp":
        try:
            import torch  # noqa: F401
        except ImportError:
            raise ValueError("sampler gp needs PyTorch: pip install 'gaittune[gp]'") from None
        return optuna.samplers.GPSampler(seed=worker_seed)
    if name == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=worker_seed)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=worker_seed)
    return optuna.samplers.GridSampler(space.grid_space(definition), seed=worker_seed)


def worker_seed(definition: StudyDefinition, worker: int | str, trials_so_far: int) -> int | None:
    """A sampler seed of this worker: from the study's seed, the worker (its index among
    ``tune``'s workers, or its ``host:pid`` when it joined on its own, so that workers on
    other machines differ too) and the trials the study had when it started."""
    if definition.seed is None:
        return None
    tag = worker if isinstance(worker, int) else zlib.crc32(worker.encode())
    return (definition.seed * 1_000_003 + tag * 10_007 + trials_so_far) % 2**31


# --- the loop -------------------------------------------------------------------------


@dataclass(frozen=True)
class WorkerSummary:
    trials: int
    complete: int
    budget: int
    best: str


def best_line(study: optuna.Study) -> str:
    """The best trial so far, in words."""
    best = storage.best_walks(study)
    if not best:
        return "no walk yet"
    if len(study.directions) > 1:
        return f"{len(best)} on the Pareto front"
    return f"best {best[0].values[0]:.4f} (trial {best[0].number})"


def progress_line(
    study: optuna.Study, trial: optuna.trial.FrozenTrial, started: float, done_here: int
) -> str:
    """One line per finished trial: number, weights, value, class, best so far, ETA."""
    c = storage.counts(study)
    budget = storage.current_budget(study)
    complete = c[TrialState.COMPLETE]
    attrs = trial.user_attrs
    weights = storage.format_weights(attrs)
    failure = FailureClass(int(attrs.get("failure_class", 0)))
    value = ", ".join(f"{v:.4f}" for v in trial.values or [])
    source = attrs.get("warm_start/source_trial")
    start = kind = storage.trial_start(attrs)
    if kind != "cold":
        start += f" from #{int(source)}" if source is not None else " from a reference"
    elapsed = time.monotonic() - started
    running = max(1, c[TrialState.RUNNING])
    per_trial = elapsed / max(1, done_here)
    eta_s = max(0, budget - complete) * per_trial / running
    return (
        f"trial {trial.number} [{complete}/{budget}] {weights} → {value} "
        f"({failure.description}; {start}, {int(attrs.get('solver/iterations', 0))} it, "
        f"{attrs.get('solver/wall_time_s', 0.0):.1f} s) | {best_line(study)} | "
        f"ETA {eta_s / 60:.1f} min"
    )


class Step(enum.Enum):
    """What one look at a study came to."""

    RAN = "a trial ran here"
    WAITING = "others' trials could meet the budget"
    DONE = "the budget is met"
    STOPPED = "cancelled, or no worker can run it"


@dataclass
class Progress:
    """This worker's finished trials, for the progress lines."""

    echo: Callable[[str], None]
    started: float = dataclasses.field(default_factory=time.monotonic)
    done: int = 0

    def __call__(self, study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
        if trial.state is TrialState.COMPLETE:
            self.done += 1
            self.echo(progress_line(study, trial, self.started, self.done))


@dataclass(frozen=True)
class Served:
    """A study as this worker serves it: loaded with this worker's sampler, its
    objective (and so its NLP) built once."""

    study: optuna.Study
    definition: StudyDefinition
    objective: Callable[[optuna.Trial], float | tuple[float, ...]]


def serve(backend: optuna.storages.BaseStorage, name: str, worker: int | str) -> Served:
    """Prepare study ``name`` for this worker: its context, normalising values (solved
    when missing), sampler and objective; a job's trial takes the job's weights.

    Raises
    ------
    ValueError
        The study cannot be run here (its definition, its reference solves, or its
        artifact folder missing on this machine).
    """
    study = optuna.load_study(study_name=name, storage=backend)
    definition = storage.stored_definition(study)
    # Before any solve: a worker that cannot store a trial's artifacts must not run it.
    storage.artifact_store(study)
    context = build_context(definition, {})
    scales = ensure_references(study, context)
    context = dataclasses.replace(context, scales=scales)
    sampler = make_sampler(definition, worker_seed(definition, worker, len(study.trials)))
    study = optuna.load_study(study_name=name, storage=backend, sampler=sampler)
    job = study.user_attrs.get(storage.JOB_ATTR)
    weights = None if job is None else JobDefinition.model_validate(job).weights
    return Served(study, definition, make_objective(study, context, weights))


def step(served: Served, backend: optuna.storages.BaseStorage, progress: Progress) -> Step:
    """Look at a study once: run one of its trials when the budget needs one."""
    study = served.study
    # Read afresh before each trial: the service cancels a study by this attribute.
    attrs = study.user_attrs
    if storage.CANCELLED_ATTR in attrs or storage.FAILED_ATTR in attrs:
        return Step.STOPPED
    c = storage.counts(study)
    complete = c[TrialState.COMPLETE]
    budget = storage.effective_budget(study, served.definition)
    if complete >= budget:
        return Step.DONE
    claimed = complete + c[TrialState.RUNNING] + c[TrialState.WAITING]
    if claimed >= budget and c[TrialState.WAITING] == 0:
        # Others' trials could meet the budget: wait, unless their workers are gone.
        with warnings.catch_warnings():
            # Optuna marks it experimental; it is its documented way to fail stale
            # trials outside optimize().
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            fail_stale_trials(study)
        fail_dead_local_trials(study, backend)
        return Step.WAITING
    study.optimize(served.objective, n_trials=1, callbacks=[progress])
    return Step.RAN


def _backend(
    storage_url: str, heartbeat_interval_s: int, grace_period_s: int
) -> optuna.storages.BaseStorage:
    return storage.open_storage(
        storage_url, heartbeat_interval_s=heartbeat_interval_s, grace_period_s=grace_period_s
    )


def run_worker(
    storage_url: str,
    study_name: str | None,
    *,
    worker_index: int | None = 0,
    heartbeat_interval_s: int = storage.HEARTBEAT_INTERVAL_S,
    grace_period_s: int = storage.GRACE_PERIOD_S,
    echo: Callable[[str], None] | None = None,
) -> WorkerSummary:
    """Work a study until its budget of completed trials is met (across all workers),
    or it is cancelled.

    ``worker_index``: this worker's number among ``tune``'s workers (``None`` for one
    that joined on its own: its seed then comes from its host and pid). ``echo`` receives
    a progress line per finished trial (default: printed at once, so that a log file
    follows the study as it runs).
    """
    progress = Progress(echo or functools.partial(print, flush=True))
    backend = _backend(storage_url, heartbeat_interval_s, grace_period_s)
    name = storage.load_named_study(backend, storage_url, study_name).study_name
    served = serve(backend, name, worker_id() if worker_index is None else worker_index)
    while (state := step(served, backend, progress)) not in (Step.DONE, Step.STOPPED):
        if state is Step.WAITING:
            time.sleep(POLL_S)
    study = served.study
    return WorkerSummary(
        progress.done,
        storage.counts(study)[TrialState.COMPLETE],
        storage.current_budget(study),
        best_line(study),
    )


def runnable(backend: optuna.storages.BaseStorage) -> list[str]:
    """The studies a worker may take a trial of, first to serve first: jobs (a person
    waits for each), then the studies with the fewest running trials (so that every
    study moves), the oldest first. Cancelled and failed studies, studies that gaittune
    did not create and those with their budget complete are left out."""
    rows = []
    for s in backend.get_all_studies():
        attrs = s.user_attrs
        if storage.DEFINITION_ATTR not in attrs:
            continue
        if storage.CANCELLED_ATTR in attrs or storage.FAILED_ATTR in attrs:
            continue
        if storage.PROTOCOL_ATTR in attrs:
            # A protocol's script chooses every trial's weights: nothing to sample.
            continue
        study_id = s._study_id
        if backend.get_n_trials(study_id, TrialState.COMPLETE) >= int(
            attrs[storage.DEFINITION_ATTR]["trials"]
        ):
            continue
        running = backend.get_n_trials(study_id, TrialState.RUNNING)
        rows.append((storage.JOB_ATTR not in attrs, running, study_id, s.study_name))
    return [name for *_, name in sorted(rows)]


def serve_all(
    storage_url: str,
    *,
    wait: bool,
    heartbeat_interval_s: int = storage.HEARTBEAT_INTERVAL_S,
    grace_period_s: int = storage.GRACE_PERIOD_S,
    echo: Callable[[str], None] | None = None,
) -> int:
    """Serve every runnable study and job of a storage (:func:`runnable`), one trial at a
    time, choosing again after each; return the trials run here.

    Without ``wait`` it returns when no study needs a trial (nor waits for others'); with
    ``wait`` it keeps looking for new studies (a service's worker). A study whose
    definition or reference solves fail is marked failed (no worker takes it again); one
    that only this machine cannot run (its artifact folder is missing here) is skipped.
    """
    progress = Progress(echo or functools.partial(print, flush=True))
    backend = _backend(storage_url, heartbeat_interval_s, grace_period_s)
    served: dict[str, Served] = {}
    skipped: set[str] = set()
    worker = worker_id()
    while True:
        ran = waiting = False
        for name in runnable(backend):
            if name in skipped:
                continue
            if name not in served:
                try:
                    served[name] = serve(backend, name, worker)
                except (ReferenceSolveError, DefinitionError) as exc:
                    log.warning("study %s failed: %s", name, exc)
                    optuna.load_study(study_name=name, storage=backend).set_user_attr(
                        storage.FAILED_ATTR, str(exc)
                    )
                    continue
                except ValueError as exc:
                    log.warning("study %s skipped on this machine: %s", name, exc)
                    skipped.add(name)
                    continue
            state = step(served[name], backend, progress)
            if state is Step.RAN:
                ran = True
                break
            waiting |= state is Step.WAITING
        if ran:
            continue
        if not (wait or waiting):
            return progress.done
        time.sleep(POLL_S)


def _dead(pid: int) -> bool:
    """Whether process ``pid`` of this host has ended (a zombie has)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return True
    except OSError:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:
            return False
        return False
    return state in ("Z", "X")


def fail_dead_local_trials(study: optuna.Study, backend: optuna.storages.BaseStorage) -> None:
    """On a storage without heartbeats (a journal file), fail the running trials whose
    worker was a process of this host that has ended, and queue their weights again, as
    heartbeats do on an RDB."""
    if isinstance(backend, optuna.storages.RDBStorage):
        return
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if ended_here(t):
            log.warning(
                "trial %d: its worker %s has ended; retrying it",
                t.number,
                t.system_attrs[storage.WORKER_ATTR],
            )
            study.tell(t.number, state=TrialState.FAIL)
            storage.retry_stale_trial(study, t)


def ended_here(trial: optuna.trial.FrozenTrial) -> bool:
    """Whether a running trial's worker was a process of this host that has ended."""
    owner = str(trial.system_attrs.get(storage.WORKER_ATTR, ""))
    name, _, pid = owner.rpartition(":")
    return name == socket.gethostname() and pid.isdigit() and _dead(int(pid))


# --- several workers ------------------------------------------------------------------


def worker_command(study_name: str, index: int, heartbeat: int, grace: int) -> list[str]:
    """The command line of ``tune``'s worker ``index`` (the storage URL travels in the
    environment, where other users cannot read a password in it)."""
    return [
        sys.executable,
        "-m",
        "tuner.cli",
        "worker",
        "--study",
        study_name,
        "--index",
        str(index),
        "--heartbeat-interval",
        str(heartbeat),
        "--grace-period",
        str(grace),
    ]


def run_workers(
    storage_url: str,
    study_name: str,
    workers: int,
    *,
    heartbeat_interval_s: int = storage.HEARTBEAT_INTERVAL_S,
    grace_period_s: int = storage.GRACE_PERIOD_S,
) -> int:
    """Run ``workers`` worker processes on a study and wait for them; their progress
    lines are passed through. Ctrl-C stops them: finished trials are kept.

    Returns the exit status (non-zero when a worker failed).
    """
    env = {**os.environ, "PYTHONUNBUFFERED": "1", STORAGE_ENV: storage_url}
    # Each worker in its own session: a Ctrl-C reaches this process only, which passes it
    # on once (a second signal could land in a worker's tell and strand its trial).
    procs = [
        subprocess.Popen(
            worker_command(study_name, i, heartbeat_interval_s, grace_period_s),
            env=env,
            start_new_session=True,
        )
        for i in range(workers)
    ]
    try:
        codes = [p.wait() for p in procs]
    except KeyboardInterrupt:
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            p.wait()
        return 130
    return max(codes, default=0)


# --- command line ---------------------------------------------------------------------


def summary_lines(study: optuna.Study) -> list[str]:
    """The closing summary: trials by class, the best weights and their agreement."""
    by_class = storage.trials_by_class(study)
    lines = [
        f"study {study.study_name}: {sum(by_class.values())} of "
        f"{storage.current_budget(study)} trials complete ("
        + ", ".join(f"{n} {FailureClass[f].description}" for f, n in by_class.items() if n)
        + ")"
    ]
    for t in storage.best_walks(study)[:5]:
        lines.append(
            f"best trial {t.number}: {storage.format_weights(t.user_attrs)}: overall R² "
            f"{t.user_attrs['r2/overall']:.3f}, RMSE {t.user_attrs['rmse_sd/overall']:.2f} SD"
        )
    return lines


def _storage_args(args: Any) -> dict[str, Any]:
    return {"heartbeat_interval_s": args.heartbeat_interval, "grace_period_s": args.grace_period}


def cli_tune(args: Any) -> int:
    """``gaittune tune STUDY.yaml [--trials N] [--workers K] [--storage URL]``."""
    from tuner.definition import load_definition, with_trials

    definition = load_definition(args.study)
    if args.trials is not None:
        definition = with_trials(definition, args.trials)
    if args.workers < 0:
        raise ValueError(f"--workers must be ≥ 0, got {args.workers}")
    # A sampler that cannot run here (gp without PyTorch) fails before the study exists.
    make_sampler(definition, None)
    url = args.storage
    shown = storage.shown(url)
    artifacts = Path(args.artifacts) if args.artifacts else storage.default_artifact_dir(url)
    backend = storage.open_storage(url, **_storage_args(args))
    study = storage.create_or_resume(backend, definition, artifacts)
    done = storage.counts(study)[TrialState.COMPLETE]
    print(
        f"study {definition.name} in {shown}: {done} of {definition.trials} trials complete; "
        f"artifacts in {study.user_attrs[storage.ARTIFACTS_ATTR]}",
        flush=True,
    )
    try:
        if args.workers == 1:
            run_worker(url, definition.name, **_storage_args(args))
            code = 0
        else:
            # The references are solved once, here, before any worker starts.
            ensure_references(study, build_context(definition, {}))
            if args.workers == 0:
                print(f"study {definition.name} is ready: start workers with")
                print(f"  gaittune worker --storage {shown} --study {definition.name}")
                return 0
            code = run_workers(url, definition.name, args.workers, **_storage_args(args))
    except KeyboardInterrupt:
        print(
            "interrupted: finished trials are kept; run the same command to resume", file=sys.stderr
        )
        return 130
    for line in summary_lines(study):
        print(line)
    print(f"report:    gaittune report --storage {shown} --study {definition.name}")
    print(f"dashboard: gaittune dashboard --storage {shown}")
    return code


def cli_worker(args: Any) -> int:
    """``gaittune worker --storage URL [--study NAME] [--wait]``."""
    try:
        if args.study is None:
            done = serve_all(args.storage, wait=args.wait, **_storage_args(args))
            print(f"worker done: {done} trials here; no study needs a trial")
            return 0
        summary = run_worker(
            args.storage, args.study, worker_index=args.index, **_storage_args(args)
        )
    except KeyboardInterrupt:
        print("worker interrupted: finished trials are kept", file=sys.stderr)
        return 130
    print(
        f"worker done: {summary.trials} trials here; {summary.complete} of {summary.budget} "
        f"complete; {summary.best}"
    )
    return 0
