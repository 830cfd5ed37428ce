"""The tuner end to end: real worker processes on real storages (SQLite, and the
machine's PostgreSQL server), at a coarse mesh."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import optuna
import pytest
import yaml
from optuna.trial import FrozenTrial, TrialState
from servers import POSTGRES_URL, postgres_up

from solver.criteria import CRITERIA
from tuner import storage
from tuner.records import PENALTY, FailureClass

STUDY = {
    "criteria": ["cot", "muscle_activity", "head_stability"],
    "mesh": 15,
    "sampler": "tpe",
    "objective": "r2",
    "seed": 7,
}
# Short heartbeats, so that a killed worker's trial goes stale within seconds.
FAST_HEARTBEAT = ["--heartbeat-interval", "1", "--grace-period", "4"]

pytestmark = pytest.mark.slow


def write_study(folder: Path, name: str, trials: int, **changes: object) -> Path:
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"name": name, "trials": trials, **STUDY, **changes}))
    return path


def gaittune(*args: str, cwd: Path, timeout: float = 900) -> subprocess.CompletedProcess[str]:
    run = subprocess.run(
        [sys.executable, "-m", "tuner.cli", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert run.returncode == 0, f"gaittune {' '.join(args)} failed:\n{run.stdout}\n{run.stderr}"
    return run


def load(url: str, name: str) -> optuna.Study:
    return optuna.load_study(study_name=name, storage=storage.open_storage(url))


def complete(study: optuna.Study) -> list[FrozenTrial]:
    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))


def check_trials(study: optuna.Study, budget: int) -> None:
    """The budget met exactly; every completed trial with its numbers and artifacts."""
    trials = complete(study)
    assert len(trials) == budget
    for t in trials:
        attrs = t.user_attrs
        assert all(isinstance(v, (int, float)) for v in attrs.values()), t.number
        assert t.constraints in ({"not_a_walk": 0.0}, {"not_a_walk": 1.0})
        assert {f"criterion/{k}" for k in CRITERIA} <= set(attrs)
        if attrs["failure_class"] == FailureClass.WALKS.value:
            assert t.constraints == {"not_a_walk": 0.0}
            assert t.values[0] == pytest.approx(attrs["r2/overall"])
            assert 0.0 <= attrs["r2/overall"] <= 1.0
        figure = storage.artifact_id(t.system_attrs, storage.FIGURE_FILE)
        solution = storage.artifact_id(t.system_attrs, storage.SOLUTION_FILE)
        assert figure is not None and solution is not None
        gait = storage.fetch_solution(study, solution)
        assert gait.criteria == pytest.approx({k: attrs[f"criterion/{k}"] for k in CRITERIA})


@pytest.fixture
def postgres() -> Iterator[str]:
    if not postgres_up():
        if os.environ.get("GAITTUNE_REQUIRE_POSTGRES"):
            pytest.fail("PostgreSQL is required here but nothing answers on 127.0.0.1:5432")
        pytest.skip("no PostgreSQL on 127.0.0.1:5432")
    yield POSTGRES_URL


def test_two_workers_on_sqlite_meet_the_budget_exactly(tmp_path: Path) -> None:
    study_file = write_study(tmp_path, "two", 6)
    url = f"sqlite:///{tmp_path / 'two.db'}"
    run = gaittune("tune", str(study_file), "--workers", "2", "--storage", url, cwd=tmp_path)
    assert "best trial" in run.stdout and "ETA" in run.stdout
    study = load(url, "two")
    check_trials(study, 6)
    workers = {t.system_attrs[storage.WORKER_ATTR] for t in complete(study)}
    assert len(workers) == 2, "both workers ran trials"
    # The references were solved once and are stored on the study.
    assert set(study.user_attrs[storage.SCALES_ATTR]) == set(STUDY["criteria"])


#: A process that claims queued trials of a SQLite study as a worker does (``ask``), from
#: the moment a file appears, until the queue is empty, and prints the numbers it got.
CLAIMS = """
import sys, time
from pathlib import Path
import optuna
from tuner import storage
url, name, go, queued = sys.argv[1], sys.argv[2], Path(sys.argv[3]), int(sys.argv[4])
study = optuna.load_study(study_name=name, storage=storage.open_storage(url))
print("ready", flush=True)
while not go.exists():
    time.sleep(0.001)
claimed = []
while (number := study.ask().number) < queued:
    claimed.append(number)
print(" ".join(map(str, claimed)), flush=True)
"""


def test_queued_trials_on_sqlite_go_to_one_worker_each(tmp_path: Path) -> None:
    """SQLite ignores SELECT … FOR UPDATE, so two workers could both read a queued trial
    as waiting and both run it (the second then could not tell it: "Cannot tell a
    COMPLETE trial"); every transaction is immediate, so they take turns."""
    url, name, queued = f"sqlite:///{tmp_path / 'queue.db'}", "queue", 40
    study = optuna.create_study(study_name=name, storage=storage.open_storage(url))
    for i in range(queued):
        study.enqueue_trial({"x": float(i)})
    go = tmp_path / "go"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", CLAIMS, url, name, str(go), str(queued)],
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in range(4)
    ]
    try:
        for p in procs:
            assert p.stdout is not None and p.stdout.readline().strip() == "ready"
        go.touch()
        claims = [p.communicate(timeout=120)[0].split() for p in procs]
    finally:
        for p in procs:
            p.kill()
    assert all(p.returncode == 0 for p in procs)
    numbers = sorted(int(n) for c in claims for n in c)
    assert numbers == list(range(queued)), f"claimed: {claims}"


def test_two_workers_on_a_journal_file(tmp_path: Path) -> None:
    study_file = write_study(tmp_path, "journal", 4)
    url = str(tmp_path / "journal.log")
    gaittune("tune", str(study_file), "--workers", "2", "--storage", url, cwd=tmp_path)
    study = load(url, "journal")
    check_trials(study, 4)
    assert len({t.system_attrs[storage.WORKER_ATTR] for t in complete(study)}) == 2


def test_two_workers_on_postgresql(tmp_path: Path, postgres: str) -> None:
    name = f"pg-{uuid.uuid4().hex[:8]}"
    study_file = write_study(tmp_path, name, 4)
    try:
        gaittune(
            "tune", str(study_file), "--workers", "2", "--storage", postgres,
            "--artifacts", str(tmp_path / "artifacts"), cwd=tmp_path,
        )  # fmt: skip
        study = load(postgres, name)
        check_trials(study, 4)
        assert len({t.system_attrs[storage.WORKER_ATTR] for t in complete(study)}) == 2
    finally:
        optuna.delete_study(study_name=name, storage=postgres)


@pytest.mark.parametrize("kind", ["sqlite", "journal"])
def test_a_killed_worker_trial_is_retried_and_the_budget_met(tmp_path: Path, kind: str) -> None:
    # SQLite: the heartbeat finds the trial stale; a journal file has no heartbeat, so a
    # worker of the same host finds the trial's process gone.
    study_file = write_study(tmp_path, "kill", 6)
    url = f"sqlite:///{tmp_path / 'kill.db'}" if kind == "sqlite" else str(tmp_path / "kill.log")
    gaittune("tune", str(study_file), "--workers", "0", "--storage", url, cwd=tmp_path)
    command = [sys.executable, "-m", "tuner.cli", "worker", "--storage", url, *FAST_HEARTBEAT]
    victim = subprocess.Popen([*command, "--index", "0"], cwd=tmp_path, stdout=subprocess.DEVNULL)
    survivor = subprocess.Popen(
        [*command, "--index", "1"], cwd=tmp_path, stdout=subprocess.PIPE, text=True
    )
    study = load(url, "kill")
    killed: int | None = None
    before: set[int] = set()
    deadline = time.monotonic() + 600
    while killed is None and time.monotonic() < deadline:
        for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
            # Mid-trial: its weights all sampled (so the retry must carry them all), solving.
            mine = t.system_attrs.get(storage.WORKER_ATTR, "").endswith(f":{victim.pid}")
            if mine and len(t.params) == len(STUDY["criteria"]) - 1:
                os.kill(victim.pid, signal.SIGKILL)
                killed = t.number
                before = {x.number for x in complete(study)}
                break
        time.sleep(0.05)
    assert killed is not None, "the victim never ran a trial"
    victim.wait(timeout=30)
    out, _ = survivor.communicate(timeout=900)
    assert survivor.returncode == 0, out
    check_trials(study, 6)
    trials = {t.number: t for t in study.get_trials(deepcopy=False)}
    assert trials[killed].state is TrialState.FAIL
    retries = [t for t in trials.values() if t.system_attrs.get("failed_trial") == killed]
    assert len(retries) == 1 and retries[0].state is TrialState.COMPLETE
    assert retries[0].params == trials[killed].params
    # The retry carries none of the dead attempt's records: its own artifacts only.
    artifacts = sum(k.startswith("artifacts:") for k in retries[0].system_attrs)
    assert artifacts == len(storage.TRIAL_FILES)
    assert retries[0].system_attrs[storage.WORKER_ATTR].endswith(f":{survivor.pid}")
    # Nothing finished before the kill was lost.
    assert before <= {t.number for t in complete(study)}


def test_resume_continues_without_repeating_trials(tmp_path: Path) -> None:
    study_file = write_study(tmp_path, "resume", 3)
    url = f"sqlite:///{tmp_path / 'resume.db'}"
    gaittune("tune", str(study_file), "--storage", url, cwd=tmp_path)
    first = {t.number: t.params for t in complete(load(url, "resume"))}
    assert len(first) == 3
    run = gaittune("tune", str(study_file), "--trials", "6", "--storage", url, cwd=tmp_path)
    assert "3 of 6 trials complete" in run.stdout
    study = load(url, "resume")
    check_trials(study, 6)
    params = {t.number: t.params for t in complete(study)}
    assert sorted(params) == list(range(6))
    assert {n: params[n] for n in first} == first
    values = [tuple(sorted(p.items())) for p in params.values()]
    assert len(set(values)) == 6, "a resumed study proposed a point again"


def test_ctrl_c_stops_the_workers_and_the_study_resumes(tmp_path: Path) -> None:
    trials = 8
    study_file = write_study(tmp_path, "stop", trials)
    url = f"sqlite:///{tmp_path / 'stop.db'}"
    command = [sys.executable, "-m", "tuner.cli", "tune", str(study_file), "--storage", url]
    # As in a terminal: a test run started in the background by a shell without job
    # control inherits SIGINT ignored, and so would `tune`, which would then finish.
    tune = subprocess.Popen(
        [*command, "--workers", "2"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    study: optuna.Study | None = None
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline:
        time.sleep(0.2)
        try:
            study = load(url, "stop")
        except KeyError:
            continue
        if len(complete(study)) >= 2:
            break
    assert study is not None
    tune.send_signal(signal.SIGINT)  # what Ctrl-C sends
    tune.communicate(timeout=120)
    assert tune.returncode == 130
    finished = {t.number: t.params for t in complete(study)}
    assert 2 <= len(finished) < trials
    assert not study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    gaittune("tune", str(study_file), "--workers", "2", "--storage", url, cwd=tmp_path)
    check_trials(study, trials)
    # Nothing finished was lost or solved again.
    assert {n: p for n, p in ((t.number, t.params) for t in complete(study)) if n in finished} == (
        finished
    )


def test_a_trial_over_its_budget_is_completed_penalised_and_constrained(tmp_path: Path) -> None:
    study_file = write_study(tmp_path, "budget", 2, budget={"iterations": 1, "warm_iterations": 1})
    url = f"sqlite:///{tmp_path / 'budget.db'}"
    gaittune("tune", str(study_file), "--storage", url, cwd=tmp_path)
    study = load(url, "budget")
    check_trials(study, 2)
    for t in complete(study):
        assert t.user_attrs["failure_class"] == FailureClass.OVER_BUDGET.value
        assert t.system_attrs["gaittune:failure"] == "OVER_BUDGET"
        assert t.system_attrs["gaittune:status"] == "Maximum_Iterations_Exceeded"
        assert t.values == [PENALTY["r2"]]
        assert t.constraints == {"not_a_walk": 1.0}
        # Warm for one iteration, then cold for one (and its retry).
        assert t.user_attrs["solver/iterations"] <= 3


def test_a_warm_start_crosses_processes_through_the_storage(tmp_path: Path) -> None:
    # Without normalisation there is no reference solve: the first trial starts cold.
    study_file = write_study(tmp_path, "warm", 1, normalisation="none")
    url = f"sqlite:///{tmp_path / 'warm.db'}"
    gaittune("tune", str(study_file), "--storage", url, cwd=tmp_path)
    gaittune("tune", str(study_file), "--trials", "2", "--storage", url, cwd=tmp_path)
    first, second = sorted(complete(load(url, "warm")), key=lambda t: t.number)
    assert first.user_attrs["warm_start/attempted"] == 0
    assert second.user_attrs["warm_start/attempted"] == 1
    assert second.user_attrs["warm_start/multipliers"] == 1
    assert second.user_attrs["warm_start/source_trial"] == first.number


def test_report_writes_its_files_from_the_storage(tmp_path: Path) -> None:
    study_file = write_study(tmp_path, "rep", 3)
    url = f"sqlite:///{tmp_path / 'rep.db'}"
    gaittune("tune", str(study_file), "--storage", url, cwd=tmp_path)
    out = tmp_path / "report"
    gaittune("report", "--storage", url, "--out", str(out), "--resolve", "1", cwd=tmp_path)
    names = {p.name for p in out.iterdir()}
    assert {
        "summary.json",
        "trials.csv",
        "best_metrics.csv",
        "best_metrics.md",
        "best_gait.png",
        "history.png",
        "importances.json",
        "resolve.csv",
    } <= names
    rows = (out / "resolve.csv").read_text().splitlines()
    assert len(rows) == 3  # header, cold, warm from the best
    summary = json.loads((out / "summary.json").read_text())
    best = load(url, "rep").best_trial
    assert summary["best"][0]["trial"] == best.number
    assert summary["best"][0]["r2_overall"] == pytest.approx(best.user_attrs["r2/overall"])
    # Every trial of this study solved: the cold and warm solves add up to them all.
    assert sum(s["solves"] for s in summary["solves"].values()) == summary["trials_complete"] == 3
    # The best trial re-solved warm from its own gait is the same gait: its R² again, and
    # the objective the report rebuilds from the stored criteria is the re-solve's.
    warm = next(r for r in csv.DictReader(rows) if r["start"] != "cold")
    assert float(warm["r2_overall"]) == pytest.approx(best.user_attrs["r2/overall"], abs=1e-3)
    assert float(warm["objective"]) == pytest.approx(float(warm["stored_objective"]), rel=1e-4)


def test_the_five_criterion_study_is_normalised_at_the_study_mesh(tmp_path: Path) -> None:
    """The reference solve a study at 50 intervals needs (cot alone, at the default set's
    1.26 m/s) converges, as ``tune`` runs it: no coarse test can see this, and a change of
    IPOPT's strategy once made it fail (issue 10)."""
    study_file = write_study(
        tmp_path,
        "fifty",
        1,
        criteria=["cot", "muscle_activity", "head_stability", "impact", "knee_ligament"],
        mesh=50,
    )
    url = f"sqlite:///{tmp_path / 'fifty.db'}"
    run = gaittune("tune", str(study_file), "--storage", url, "--workers", "0", cwd=tmp_path)
    assert "study fifty is ready" in run.stdout
    study = load(url, "fifty")
    scales = study.user_attrs[storage.SCALES_ATTR]
    assert set(scales) == {"cot", "muscle_activity", "head_stability", "impact", "knee_ligament"}
    # A walking cot optimum costs a few J/(kg·m) in this model (1.8 in the README's table).
    assert 1.0 < scales["cot"] < 3.0
    assert study.user_attrs["gaittune:normalisation_caveats"] == []
