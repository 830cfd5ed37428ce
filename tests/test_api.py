"""The REST service in process (``TestClient``): every endpoint on a storage seeded
without solving, and every 4xx and 5xx path, some through dependency overrides."""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import pytest
import sqlalchemy.exc
from fastapi import FastAPI
from fastapi.testclient import TestClient
from gaits import smallest_cycle, solution_of
from optuna.storages import BaseStorage, InMemoryStorage
from PIL import Image

from api import routes
from api.app import create_app
from api.settings import Settings
from api.solution import BY_ACTUATOR, BY_COORDINATE, BY_MUSCLE, BY_TENDON, FORCES, NOT_SHOWN
from api.views import METRIC_PREFIXES
from solver.solution import save_solution
from tuner import storage
from tuner.definition import parse_definition
from tuner.evaluation import Metrics

KEY = "test-key-0123456789abcdef"
OTHER_KEY = "test-key-fedcba9876543210"
WRITE = {"X-API-Key": KEY}
STUDY = {
    "name": "seeded",
    "criteria": ["cot", "muscle_activity", "head_stability"],
    "mesh": 10,
    "trials": 3,
    "sampler": "tpe",
    "objective": "r2",
    "seed": 7,
}
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass
class Service:
    client: TestClient
    backend: BaseStorage
    settings: Settings


def no_constants(name: str) -> float:
    raise AssertionError(f"non-strict JSON: {name}")


def strict(response: Any) -> Any:
    """The body parsed as strict JSON (NaN or Infinity fail)."""
    return json.loads(response.content, parse_constant=no_constants)


def seed(backend: BaseStorage, artifacts: Path, tmp: Path) -> optuna.Study:
    """A study of two finished trials (a scored walk with every file, a failed solve
    without files) and one running, as workers would leave it, without solving."""
    study = storage.create_or_resume(backend, parse_definition(STUDY), artifacts)
    walk = study.ask()
    for key, value in {
        "weight/cot": 1.0,
        "weight/muscle_activity": 0.5,
        "solver_weight/cot": 0.4,
        "criterion/cot": 2.0,
        "r2/overall": 0.61,
        "r2/angles": 0.7,
        "rmse_sd/overall": 1.5,
        "failure_class": 0,
        "solver/iterations": 42,
        "solver/wall_time_s": 1.25,
        "solver/success": 1,
        "warm_start/attempted": 1,
        "warm_start/multipliers": 0,
        "warm_start/used": 1,
        "solver/fallback": 1,
    }.items():
        walk.set_user_attr(key, value)
    storage.set_trial_system_attr(walk, "gaittune:status", "Solve_Succeeded")
    storage.set_trial_system_attr(walk, storage.WORKER_ATTR, "host:1")
    Image.new("RGB", (64, 48), "red").save(tmp / storage.FIGURE_FILE)
    (tmp / storage.FIGURE_SVG_FILE).write_text("<svg xmlns='http://www.w3.org/2000/svg'/>")
    (tmp / storage.STATES_FILE).write_text("states\nendheader\n")
    (tmp / storage.GRF_FILE).write_text("grf\nendheader\n")
    # A solution whose summary holds NaN (IPOPT's infeasibilities when unknown).
    save_solution(solution_of(smallest_cycle()), tmp / storage.SOLUTION_FILE)
    for order, name in enumerate(storage.TRIAL_FILES):
        storage.upload(study, walk, tmp / name, order)
    study.tell(walk, 0.61)
    failed = study.ask()
    failed.set_user_attr("failure_class", 2)
    storage.set_trial_system_attr(failed, "gaittune:reasons", "IPOPT: Infeasible")
    study.tell(failed, 0.0)
    study.ask()
    return study


def seeded_app(folder: Path) -> tuple[FastAPI, BaseStorage, Settings]:
    """The service on an in-memory storage (a dependency override: the settings' storage
    is never opened), seeded by :func:`seed`."""
    settings = Settings(
        storage=f"sqlite:///{folder / 'never-opened.db'}",
        artifacts=folder / "artifacts",
        api_keys=(KEY, OTHER_KEY),
        max_trials=20,
        max_mesh=30,
        max_body_bytes=4096,
        # The tests change the storage behind the service's back: no snapshot kept.
        read_cache_s=0,
    )
    backend = InMemoryStorage()
    files = folder / "files"
    files.mkdir()
    seed(backend, settings.artifact_dir, files)
    app = create_app(settings)
    app.dependency_overrides[routes.get_backend] = lambda: backend
    return app, backend, settings


@pytest.fixture
def service(tmp_path: Path) -> Iterator[Service]:
    app, backend, settings = seeded_app(tmp_path)
    with TestClient(app, raise_server_exceptions=False) as client:
        yield Service(client, backend, settings)
    assert not (tmp_path / "never-opened.db").exists()


def problem(response: Any, status: int) -> dict[str, Any]:
    """The problem detail of an error response (RFC 9457), checked."""
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == "application/problem+json"
    body: dict[str, Any] = strict(response)
    assert {"type", "title", "status", "detail"} <= set(body)
    assert body["status"] == status
    assert "Traceback" not in response.text
    return body


# --- reads -----------------------------------------------------------------------------


def test_health_and_readiness(service: Service) -> None:
    assert service.client.get("/healthz").json() == {"status": "ok"}
    assert service.client.get("/readyz").json() == {"status": "ready"}


def test_a_study_shows_state_progress_and_best_trial(service: Service) -> None:
    body = strict(service.client.get("/studies/seeded"))
    assert body["id"] == "seeded" and body["state"] == "running"
    assert {k: body["definition"][k] for k in STUDY} == STUDY
    assert body["trials"] == {
        "budget": 3,
        "complete": 2,
        "running": 1,
        "waiting": 0,
        "failed": 0,
        "pruned": 0,
    }
    assert body["best_value"] == [0.61]
    (best,) = body["best"]
    assert best["number"] == 0
    assert best["weights"] == {"cot": 1.0, "muscle_activity": 0.5}
    assert best["metrics"] == {"r2/overall": 0.61, "r2/angles": 0.7, "rmse_sd/overall": 1.5}
    listed = strict(service.client.get("/studies"))
    assert listed["total"] == 1 and listed["items"][0]["id"] == "seeded"


def test_trials_page_and_detail(service: Service) -> None:
    page = strict(service.client.get("/studies/seeded/trials", params={"limit": 2}))
    assert page["total"] == 3 and [t["number"] for t in page["items"]] == [0, 1]
    # A page carries the overall metrics only; a trial all of them.
    assert page["items"][0]["metrics"] == {"r2/overall": 0.61, "rmse_sd/overall": 1.5}
    rest = strict(service.client.get("/studies/seeded/trials", params={"offset": 2}))
    assert [t["state"] for t in rest["items"]] == ["running"]
    # A trial without the attributes (running, or recorded before): unknown, not false.
    assert rest["items"][0]["solver"]["fallback"] is None
    assert rest["items"][0]["warm_start"]["multipliers"] is None
    trial = strict(service.client.get("/studies/seeded/trials/0"))
    assert trial["failure"] == {
        "value": 0,
        "name": "WALKS",
        "description": "converged and walks",
        "reasons": None,
    }
    assert trial["solver"] == {
        "status": "Solve_Succeeded",
        "success": True,
        "iterations": 42,
        "wall_time_s": 1.25,
        "fallback": True,
    }
    assert trial["warm_start"] == {
        "attempted": True,
        "multipliers": False,
        "used": True,
        "source_trial": None,
    }
    assert trial["worker"] == "host:1" and trial["duration_s"] >= 0
    assert trial["files"] == list(storage.TRIAL_FILES)
    failed = strict(service.client.get("/studies/seeded/trials/1"))
    assert failed["failure"]["name"] == "SOLVER_FAILED"
    assert failed["failure"]["reasons"] == "IPOPT: Infeasible" and failed["files"] == []


def test_solution_as_strict_json_and_opensim_files(service: Service) -> None:
    response = service.client.get("/studies/seeded/trials/0/solution")
    assert response.headers["content-type"] == "application/json"
    body = strict(response)
    # NaN in the stored summary leaves as null.
    assert body["summary"]["primal_infeasibility"] is None
    assert body["time"] == [0.0, 0.5, 1.0]
    assert body["coordinates"] == {"pelvis_tx": [0.0, 0.0, 0.0]}
    assert set(body["grf_right"]) == {"x", "y"}
    sto = service.client.get("/studies/seeded/trials/0/solution", params={"format": "sto"})
    assert sto.text == "states\nendheader\n"
    assert "states.sto" in sto.headers["content-disposition"]
    mot = service.client.get("/studies/seeded/trials/0/solution", params={"format": "mot"})
    assert mot.text == "grf\nendheader\n"


def test_plots_are_the_stored_figures(service: Service) -> None:
    png = service.client.get("/studies/seeded/trials/0/plot.png")
    assert png.headers["content-type"] == "image/png"
    assert png.content.startswith(PNG_SIGNATURE)
    assert Image.open(io.BytesIO(png.content)).size == (64, 48)
    svg = service.client.get("/studies/seeded/trials/0/plot.svg")
    assert svg.headers["content-type"].startswith("image/svg+xml")
    assert svg.text.startswith("<svg")


def test_the_solution_reader_covers_what_the_solver_writes(tmp_path: Path) -> None:
    path = save_solution(solution_of(smallest_cycle()), tmp_path / "s.npz")
    with np.load(path, allow_pickle=False) as npz:
        written = set(npz.files)
    read = {
        *BY_COORDINATE,
        *BY_MUSCLE,
        *BY_ACTUATOR,
        *BY_TENDON,
        *FORCES,
        "time",
        "solution_json",
    }
    metadata = {
        "format_version",
        "solution_format_version",
        "coordinate_names",
        "muscle_names",
        "actuator_names",
        "tendon_names",
        "body_mass_kg",
        "speed_m_s",
        "half_cycle",
    }
    assert written == read | metadata | set(NOT_SHOWN)


def test_metric_prefixes_are_the_evaluations_keys() -> None:
    keys = Metrics.as_flat_dict.__doc__ or ""
    for prefix in METRIC_PREFIXES:
        assert f"``{prefix}" in keys, prefix


# --- writes ----------------------------------------------------------------------------


def test_create_a_study_then_resume_it_with_another_budget(service: Service) -> None:
    definition = {**STUDY, "name": "fresh"}
    created = service.client.post("/studies", json=definition, headers=WRITE)
    assert created.status_code == 201, created.text
    body = strict(created)
    assert body["state"] == "queued" and body["urls"]["self"] == "/studies/fresh"
    study = optuna.load_study(study_name="fresh", storage=service.backend)
    assert study.user_attrs[storage.ARTIFACTS_ATTR] == str(service.settings.artifact_dir)
    again = service.client.post(
        "/studies", json={**definition, "trials": 5}, headers={"X-API-Key": OTHER_KEY}
    )
    assert again.status_code == 200 and strict(again)["trials"]["budget"] == 5


def test_cancel_a_study(service: Service) -> None:
    response = service.client.post("/studies/seeded/cancel", headers=WRITE)
    body = strict(response)
    assert body["state"] == "cancelled" and body["cancelled_at"]
    # Idempotent; the finished trials stay.
    again = strict(service.client.post("/studies/seeded/cancel", headers=WRITE))
    assert again["cancelled_at"] == body["cancelled_at"] and again["trials"]["complete"] == 2
    study = optuna.load_study(study_name="seeded", storage=service.backend)
    assert storage.CANCELLED_ATTR in study.user_attrs


def test_submit_a_job(service: Service) -> None:
    response = service.client.post(
        "/solve", json={"weights": {"cot": 1.0, "impact": 0.1}, "mesh": 10}, headers=WRITE
    )
    assert response.status_code == 202, response.text
    job = strict(response)
    assert job["state"] == "queued" and job["result"] is None
    assert job["request"]["weights"] == {"cot": 1.0, "impact": 0.1}
    assert strict(service.client.get(job["url"]))["id"] == job["id"]
    # A job is not a study of the list; it is a study of one trial in the storage.
    assert strict(service.client.get("/studies"))["total"] == 1
    study = optuna.load_study(study_name=job["id"], storage=service.backend)
    assert study.user_attrs[storage.DEFINITION_ATTR]["trials"] == 1
    assert study.user_attrs[storage.DEFINITION_ATTR]["normalisation"] == "none"
    problem(service.client.get(f"{job['url']}/solution"), 404)


def test_without_keys_a_key_is_generated_and_printed_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    app = create_app(Settings(storage=f"sqlite:///{tmp_path / 'k.db'}"))
    printed = capsys.readouterr().err
    key = printed.strip().rsplit(" ", 1)[-1]
    assert "GAITTUNE_API_KEYS" in printed and len(key) >= 32
    client = TestClient(app)
    problem(client.post("/studies", json={**STUDY, "name": "k"}), 401)
    assert client.post(
        "/studies", json={**STUDY, "name": "k"}, headers={"X-API-Key": key}
    ).is_success
    assert capsys.readouterr().err == ""


def test_settings_from_the_environment_name_the_bad_variable() -> None:
    env = {"GAITTUNE_API_KEYS": f" {KEY}, ,{OTHER_KEY}", "GAITTUNE_MAX_MESH": "40"}
    settings = Settings.from_env(env, storage="sqlite:///x.db")
    assert settings.api_keys == (KEY, OTHER_KEY) and settings.max_mesh == 40
    with pytest.raises(ValueError, match=r"^GAITTUNE_API_KEYS: each key needs 16"):
        Settings.from_env({"GAITTUNE_API_KEYS": "short"})
    with pytest.raises(ValueError, match=r"^GAITTUNE_MAX_TRIALS: "):
        Settings.from_env({"GAITTUNE_MAX_TRIALS": "many"})


# --- 4xx and 5xx -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("method", "path", "body"),
    [
        ("post", "/studies", {**STUDY, "name": "nokey"}),
        ("post", "/studies/seeded/cancel", None),
        ("post", "/solve", {"weights": {"cot": 1.0}, "mesh": 10}),
    ],
)
@pytest.mark.parametrize("key", [None, "", "wrong-key-0123456789", KEY[:-1]])
def test_writes_need_a_valid_key(
    service: Service, method: str, path: str, body: Any, key: str | None
) -> None:
    headers = {} if key is None else {"X-API-Key": key}
    response = service.client.request(method, path, json=body, headers=headers)
    problem(response, 401)
    assert response.headers["www-authenticate"] == "X-API-Key"
    # Nothing was written.
    assert optuna.get_all_study_names(service.backend) == ["seeded"]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"criteria": ["cot", "walking_fast"]}, "criteria"),
        ({"ranges": {"muscle_activity": [5, 1]}}, "ranges.muscle_activity"),
        ({"ranges": {"tracking": [1, 2]}}, "ranges.tracking"),
        ({"mesh": 31}, "mesh"),
        # The cap (30 trapezoidal intervals) is on points: 31, which 16 radau2 intervals
        # exceed (33).
        ({"mesh": 16, "scheme": "radau2"}, "mesh"),
        ({"mesh": 401}, "mesh"),
        ({"trials": 21}, "trials"),
        ({"sampler": "annealing"}, "sampler"),
        ({"normative": "martians"}, "normative"),
        ({"name": "job-mine"}, "name"),
        ({"name": "../etc"}, "name"),
        ({"storage": "sqlite:////tmp/x.db"}, "storage"),
        ({"budget": {"iterations": 0}}, "budget.iterations"),
    ],
)
def test_a_bad_study_is_a_422_naming_the_field(
    service: Service, change: dict[str, Any], field: str
) -> None:
    response = service.client.post(
        "/studies", json={**STUDY, "name": "bad", **change}, headers=WRITE
    )
    body = problem(response, 422)
    assert field in [e["field"] for e in body["errors"]], body
    assert body["detail"].startswith(field) or f"; {field}" in body["detail"]
    assert "bad" not in optuna.get_all_study_names(service.backend)


@pytest.mark.parametrize(
    ("job", "field"),
    [
        ({"weights": {}}, "weights"),
        ({"weights": {"cot": -1.0}}, "weights"),
        ({"weights": {"flying": 1.0}}, "weights"),
        ({"weights": {"tracking": 1.0}}, "tracking_normative"),
        ({"weights": {"cot": 1.0}, "mesh": 31}, "mesh"),
        ({"weights": {"cot": 1.0}, "mesh": 11, "scheme": "radau3"}, "mesh"),
        ({"weights": {"cot": 1.0}, "speed": True}, "speed"),
        ({"weights": {"cot": 1.0}, "model": "/etc/passwd"}, "model"),
    ],
)
def test_a_bad_job_is_a_422_naming_the_field(
    service: Service, job: dict[str, Any], field: str
) -> None:
    body = problem(service.client.post("/solve", json=job, headers=WRITE), 422)
    assert field in [e["field"] for e in body["errors"]], body


def test_malformed_json_and_bad_queries_are_422(service: Service) -> None:
    response = service.client.post(
        "/studies", content=b"{not json", headers={**WRITE, "Content-Type": "application/json"}
    )
    problem(response, 422)
    for params in ({"limit": 0}, {"limit": 201}, {"offset": -1}, {"limit": "x"}):
        body = problem(service.client.get("/studies", params=params), 422)
        assert body["errors"][0]["field"].startswith("query."), body
    body = problem(service.client.get("/studies/seeded/trials/0/solution?format=csv"), 422)
    assert body["errors"][0]["field"] == "query.format"


@pytest.mark.parametrize(
    "path",
    [
        "/studies/nothing",
        "/studies/nothing/trials",
        "/studies/seeded/trials/9",
        "/studies/seeded/trials/1/solution",
        "/studies/seeded/trials/1/plot.png",
        "/studies/seeded/trials/2/plot.svg",
        "/jobs/seeded",
        "/jobs/job-0000",
        "/no/such/route",
    ],
)
def test_what_is_not_there_is_a_404(service: Service, path: str) -> None:
    problem(service.client.get(path), 404)


def test_a_job_is_not_a_study(service: Service) -> None:
    job = {"weights": {"cot": 1.0}, "mesh": 10}
    job = strict(service.client.post("/solve", json=job, headers=WRITE))
    problem(service.client.get(f"/studies/{job['id']}"), 404)
    problem(service.client.post(f"/studies/{job['id']}/cancel", headers=WRITE), 404)


def test_conflicts_are_409(service: Service) -> None:
    body = problem(service.client.post("/studies", json={**STUDY, "mesh": 12}, headers=WRITE), 409)
    assert "mesh" in body["detail"]
    optuna.create_study(study_name="foreign", storage=service.backend)
    problem(service.client.post("/studies", json={**STUDY, "name": "foreign"}, headers=WRITE), 409)
    study = optuna.load_study(study_name="seeded", storage=service.backend)
    study.tell(study.get_trials(states=(optuna.trial.TrialState.RUNNING,))[0].number, 0.1)
    assert strict(service.client.get("/studies/seeded"))["state"] == "done"
    problem(service.client.post("/studies/seeded/cancel", headers=WRITE), 409)


def test_wrong_methods_are_405(service: Service) -> None:
    problem(service.client.delete("/studies/seeded"), 405)
    problem(service.client.get("/solve"), 405)


def test_bodies_over_the_limit_are_413(service: Service) -> None:
    big = {**STUDY, "name": "big", "enqueue": [{"muscle_activity": 1.0}] * 400}
    problem(service.client.post("/studies", json=big, headers=WRITE), 413)

    def chunks() -> Iterator[bytes]:
        # Streamed without a Content-Length: counted as it arrives.
        yield b'{"name": "big", "criteria": ["cot", "impact"], "x": "'
        for _ in range(10):
            yield b"x" * 1000
        yield b'"}'

    response = service.client.post(
        "/studies", content=chunks(), headers={**WRITE, "Content-Type": "application/json"}
    )
    problem(response, 413)
    assert "big" not in optuna.get_all_study_names(service.backend)


class DownStorage(InMemoryStorage):
    """A storage whose server has gone away."""

    def get_all_studies(self) -> list[optuna.study.FrozenStudy]:
        raise sqlalchemy.exc.OperationalError("SELECT", {}, Exception("password=secret"))


def test_an_unreachable_storage_is_a_503_without_its_reason(service: Service) -> None:
    service.client.app.dependency_overrides[routes.get_backend] = DownStorage  # type: ignore[attr-defined]
    for path in ("/readyz", "/studies"):
        body = problem(service.client.get(path), 503)
        assert "secret" not in body["detail"]
    assert service.client.get("/healthz").status_code == 200


def test_a_storage_that_cannot_be_opened_is_a_503(tmp_path: Path) -> None:
    settings = Settings(storage="postgresql://nobody@127.0.0.1:9/none", api_keys=(KEY,))
    client = TestClient(create_app(settings))
    assert client.get("/healthz").status_code == 200
    body = problem(client.get("/readyz"), 503)
    assert "nobody" not in body["detail"]
    problem(client.post("/studies", json=STUDY, headers=WRITE), 503)


def test_limits_come_from_the_settings_dependency(service: Service) -> None:
    strict_limits = service.settings.model_copy(update={"max_trials": 2})
    service.client.app.dependency_overrides[routes.get_settings] = lambda: strict_limits  # type: ignore[attr-defined]
    body = problem(service.client.post("/studies", json={**STUDY, "name": "t"}, headers=WRITE), 422)
    assert body["errors"] == [{"field": "trials", "message": "at most 2 trials on this service"}]


def test_the_mesh_cap_counts_points(service: Service) -> None:
    # 30 trapezoidal intervals are 31 points: so are 10 radau3 intervals, accepted; 11
    # are 34, refused with what they have.
    at_cap = {"weights": {"cot": 1.0}, "mesh": 10, "scheme": "radau3"}
    response = service.client.post("/solve", json=at_cap, headers=WRITE)
    assert response.status_code == 202, response.text
    body = problem(service.client.post("/solve", json={**at_cap, "mesh": 11}, headers=WRITE), 422)
    assert body["errors"] == [
        {
            "field": "mesh",
            "message": "at most 31 collocation points on this service (30 trapezoidal "
            "intervals); 11 radau3 intervals have 34",
        }
    ]


def test_a_bug_is_a_500_without_a_traceback(service: Service) -> None:
    def broken() -> BaseStorage:
        raise RuntimeError("a bug with a secret in it")

    service.client.app.dependency_overrides[routes.get_backend] = broken  # type: ignore[attr-defined]
    body = problem(service.client.get("/studies"), 500)
    assert "secret" not in json.dumps(body)


def test_the_api_never_loads_the_solver(tmp_path: Path) -> None:
    # A fresh interpreter: this one has loaded the solver for the other tests.
    script = textwrap.dedent(
        f"""
        import sys
        from fastapi.testclient import TestClient
        from api.app import create_app
        from api.settings import Settings
        key = {KEY!r}
        app = create_app(Settings(storage="sqlite:///{tmp_path / "fresh.db"}", api_keys=(key,)))
        client = TestClient(app)
        study = {json.dumps(STUDY)}
        assert client.post("/studies", json=study, headers={{"X-API-Key": key}}).status_code == 201
        job = client.post("/solve", json={{"weights": {{"cot": 1}}}}, headers={{"X-API-Key": key}})
        assert job.status_code == 202
        for path in ("/studies", "/studies/seeded", "/studies/seeded/trials", job.json()["url"]):
            assert client.get(path).status_code == 200, path
        client.post("/studies/seeded/cancel", headers={{"X-API-Key": key}})
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("casadi", "solver"))
        print(loaded)
        """
    )
    run = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "[]"


def test_no_nan_in_any_float_of_the_study(service: Service) -> None:
    study = optuna.load_study(study_name="seeded", storage=service.backend)
    study.set_user_attr(storage.FAILED_ATTR, "x")
    body = strict(service.client.get("/studies/seeded"))
    assert body["state"] == "failed" and body["failure"] == "x"
    assert all(math.isfinite(v) for v in body["best_value"])
