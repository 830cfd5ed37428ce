"""The tuner's pieces without solving: definitions, the search space, normalisation,
warm-start ranking, budgets."""

from __future__ import annotations

import importlib.util
import math
import socket
import subprocess
import sys
from pathlib import Path
from typing import get_args

import numpy as np
import optuna
import pytest
from gaits import solution_of

from solver.criteria import CRITERIA, TYPICAL
from solver.model import BUILTIN_MODELS, model_file
from solver.solution import STANDARD_GRAVITY, GaitCycle
from solver.transcription import SCHEMES, Transcription
from tuner import space, storage
from tuner.definition import CRITERIA as DEFINITION_CRITERIA
from tuner.definition import (
    HEAD_STABILITY_CAVEAT,
    MODELS,
    DefinitionError,
    ProblemDefinition,
    load_definition,
    parse_definition,
)
from tuner.objective import (
    build_context,
    classify,
    objective_values,
    walk_problems,
)
from tuner.records import PENALTY, FailureClass
from tuner.storage import Candidate, best_candidate, finite_attrs
from tuner.worker import make_sampler, scales_from, worker_seed

MINIMAL = """\
name: smoke
criteria: [cot, muscle_activity, head_stability]
mesh: 15
trials: 6
sampler: tpe
objective: r2
seed: 7
"""


def test_definition_keys_are_the_solvers() -> None:
    assert DEFINITION_CRITERIA == CRITERIA
    assert MODELS == tuple(BUILTIN_MODELS)
    assert get_args(ProblemDefinition.model_fields["scheme"].annotation) == SCHEMES
    for scheme in SCHEMES:
        tr = Transcription(scheme, 7)
        assert ProblemDefinition(mesh=7, scheme=scheme).points == tr.n_points
    for name in MODELS:
        assert model_file(name).is_file()


def test_the_issue_minimal_file_is_a_valid_study(tmp_path: Path) -> None:
    path = tmp_path / "smoke.yaml"
    path.write_text(MINIMAL)
    d = load_definition(path)
    assert (d.name, d.mesh, d.trials, d.sampler, d.objective, d.seed) == (
        "smoke",
        15,
        6,
        "tpe",
        "r2",
        7,
    )
    # One dimension fewer than criteria: the first is fixed.
    assert d.fixed_criterion == "cot"
    assert d.searched == ("muscle_activity", "head_stability")
    assert parse_definition(d.model_dump(mode="json")) == d


BASE = {"name": "s", "criteria": ["cot", "impact"]}


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"criteria": ["cot", "walking_fast"]}, "criteria: unknown criteria ['walking_fast']"),
        ({"criteria": ["cot", "cot"]}, "criteria: a criterion is listed twice"),
        ({"criteria": []}, "criteria:"),
        ({"name": "a b"}, "name:"),
        ({"mesh": 2}, "mesh:"),
        ({"mesh": 5000}, "mesh:"),
        ({"trials": 0}, "trials:"),
        ({"ranges": {"impact": [10, 1]}}, "ranges.impact"),
        ({"ranges": {"impact": [0, 1]}}, "ranges.impact.low"),
        ({"ranges": {"cot": [0.1, 1]}}, "ranges.cot: not a searched criterion"),
        ({"sampler": "annealing"}, "sampler:"),
        ({"objective": "fastest"}, "objective:"),
        ({"normative": "nowhere"}, "normative: Value error, unknown normative set"),
        ({"normalisation": "max"}, "normalisation:"),
        ({"speed": 9.0}, "speed"),
        ({"scheme": "euler"}, "scheme:"),
        ({"budget": {"iterations": 0}}, "budget.iterations:"),
        ({"budget": {"wall_time_s": -1}}, "budget.wall_time_s:"),
        ({"budget": {"warm_iters": 5}}, "budget.warm_iters: Extra inputs"),
        ({"fixed": "knee_ligament"}, "fixed: 'knee_ligament' is not one of the study's criteria"),
        ({"parametrisation": "simplex", "ranges": {"impact": [1, 2]}}, "ranges: a simplex"),
        ({"sampler": "grid"}, "grid: the grid sampler needs"),
        ({"grid": {"impact": [1.0]}}, "grid: only the grid sampler"),
        ({"sampler": "grid", "grid": {"impact": [0.0]}}, "grid.impact: needs finite values > 0"),
        ({"enqueue": [{"cot": 1.0}]}, "enqueue[0]: needs exactly the searched criteria"),
        ({"sampler": "cmaes", "objective": "both"}, "sampler: cmaes searches one objective"),
        ({"sampler": "nsga2"}, "sampler: nsga2 needs objective 'both'"),
        ({"criteria": ["cot", "tracking"]}, "tracking_normative: the tracking criterion"),
        ({"reference_weights": {"cot": 0}}, "reference_weights:"),
        ({"criteria": ["cot"]}, "criteria: a study needs two criteria or more"),
        ({"sampler": "cmaes"}, "sampler: CMA-ES needs two search dimensions"),
        ({"speed": True}, "speed: Value error, an imposed speed in m/s"),
        ({"enqueue": [{"impact": 1e3}]}, "enqueue[0].impact: 1000.0 is outside its range"),
        (
            {"reference_weights": {"tracking": 1.0}},
            "reference_weights: tracking needs tracking_normative",
        ),
        ({"colour": "red"}, "colour: Extra inputs are not permitted"),
    ],
)
def test_each_bad_field_is_named(change: dict[str, object], field: str) -> None:
    with pytest.raises(DefinitionError) as info:
        parse_definition({**BASE, **change}, "s.yaml")
    assert field.replace("Value error, ", "") in str(info.value)
    assert str(info.value).startswith("s.yaml: ")


def test_unreadable_and_malformed_files_are_named(tmp_path: Path) -> None:
    with pytest.raises(DefinitionError, match="cannot read the study file"):
        load_definition(tmp_path / "missing.yaml")
    with pytest.raises(DefinitionError, match="cannot read the study file"):
        load_definition(tmp_path)
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(DefinitionError, match="not valid YAML"):
        load_definition(bad)
    bad.write_text("- just\n- a list\n")
    with pytest.raises(DefinitionError, match="expected a mapping"):
        load_definition(bad)


def test_fixed_parametrisation_samples_one_dimension_fewer() -> None:
    d = parse_definition({"name": "s", "criteria": ["cot", "impact", "head_stability"]})
    dists = space.distributions(d)
    assert list(dists) == ["impact", "head_stability"]
    assert all(getattr(x, "log", False) for x in dists.values())
    fixed = optuna.trial.FixedTrial({"impact": 0.5, "head_stability": 3.0})
    w = space.suggest(fixed, d)  # type: ignore[arg-type]
    assert w == {"cot": 1.0, "impact": 0.5, "head_stability": 3.0}
    assert space.params_from_weights(d, w) == {"impact": 0.5, "head_stability": 3.0}


def test_simplex_round_trip_and_uniformity() -> None:
    d = parse_definition(
        {"name": "s", "criteria": ["cot", "impact", "head_stability"], "parametrisation": "simplex"}
    )
    assert list(space.distributions(d)) == ["stick/cot", "stick/impact"]
    weights = {"cot": 2.0, "impact": 1.0, "head_stability": 1.0}
    params = space.params_from_weights(d, weights)
    back = space.weights_from_params(d, params)
    assert back == pytest.approx({"cot": 0.5, "impact": 0.25, "head_stability": 0.25}, rel=1e-12)
    # Uniform stick fractions give Dirichlet(1, 1, 1): each share has mean 1/3 and
    # variance (1·2)/(3²·4) = 1/18.
    rng = np.random.default_rng(0)
    samples = np.array(
        [
            list(space.weights_from_params(d, {"stick/cot": u, "stick/impact": v}).values())
            for u, v in rng.uniform(size=(20000, 2))
        ]
    )
    np.testing.assert_allclose(samples.sum(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(samples.mean(axis=0), 1 / 3, atol=0.01)
    np.testing.assert_allclose(samples.var(axis=0), 1 / 18, atol=0.003)


def test_solver_weights_divide_by_the_normalising_values() -> None:
    assert space.solver_weights({"cot": 1.0, "impact": 2.0}, {"cot": 4.0, "impact": 8e3}) == {
        "cot": 0.25,
        "impact": 2.5e-4,
    }
    with pytest.raises(ValueError, match="'impact' has no positive normalising value"):
        space.solver_weights({"impact": 1.0}, {"impact": 0.0})


def test_scales_from_references_floor_and_caveats() -> None:
    d = parse_definition({"name": "s", "criteria": ["cot", "knee_ligament"]})
    scales, caveats = scales_from(d, {"reference": {"cot": 3.2, "knee_ligament": 0.0}})
    assert scales == {"cot": 3.2, "knee_ligament": 1e-3 * TYPICAL["knee_ligament"]}
    assert len(caveats) == 1 and caveats[0].startswith("knee_ligament: 0 in the reference solve")
    alone = parse_definition(
        {"name": "s", "criteria": ["cot", "head_stability"], "normalisation": "alone"}
    )
    scales, caveats = scales_from(
        alone,
        {"cot": {"cot": 3.0, "head_stability": 9.0}, "head_stability": {"head_stability": 0.17}},
    )
    assert scales == {"cot": 3.0, "head_stability": 0.17}
    assert HEAD_STABILITY_CAVEAT in caveats
    none = parse_definition({"name": "s", "criteria": ["cot", "impact"], "normalisation": "none"})
    assert scales_from(none, {}) == ({"cot": 1.0, "impact": 1.0}, [])


def test_best_candidate_ranks_in_the_new_weights_units() -> None:
    # Two solved gaits; their objective under new weights w = (cot 1, impact 1e-4) by hand:
    # A: 1·2.0 + 1e-4·5000 + reg 0.1 / (Σ w_old·s = 1·2 + 0·1e4 = 2) · (Σ w·s = 2 + 1) = 2.65
    # B: 1·2.4 + 1e-4·1000 + reg 0.02 / (0·2 + 1e-4·1e4 = 1) · 3 = 2.56
    a = Candidate(0, {"cot": 2.0, "impact": 5000.0}, {"cot": 1.0}, 0.1, "a")
    b = Candidate(1, {"cot": 2.4, "impact": 1000.0}, {"impact": 1e-4}, 0.02, "b")
    new = {"cot": 1.0, "impact": 1e-4}
    assert best_candidate([a, b], new) is b
    # Scaling every new weight leaves the choice unchanged.
    assert best_candidate([a, b], {k: 1e3 * w for k, w in new.items()}) is b
    assert best_candidate([], new) is None


def test_candidates_are_the_converged_solves_of_the_study_nlp() -> None:
    """A warm start's pool: the study's reference solves and completed trials whose stored
    NLP is the study's, whose solve converged, with every criterion's value and their
    solution stored. A solve that the smoothed counterpart made stores that NLP (the
    worker records ``outcome.nlp``), so it is not in an epigraph study's pool."""
    import json

    import optuna
    from optuna.artifacts._upload import ARTIFACTS_ATTR_PREFIX
    from optuna.trial import TrialState, create_trial

    from solver.criteria import CRITERIA
    from tuner.storage import NLP_ATTR, REFERENCES_ATTR, SOLUTION_FILE, candidates

    study = optuna.create_study()

    def add(
        nlp: str,
        success: int = 1,
        solution: bool = True,
        state: TrialState = TrialState.COMPLETE,
        criteria: tuple[str, ...] = CRITERIA,
    ) -> None:
        artifact = f"a{len(study.trials)}"
        system = {NLP_ATTR: nlp}
        if solution:
            meta = {"filename": SOLUTION_FILE, "artifact_id": artifact}
            system[ARTIFACTS_ATTR_PREFIX + artifact] = json.dumps(meta)
        attrs = {f"criterion/{k}": 1.0 for k in criteria}
        attrs.update({"solver/success": success, "solver_weight/cot": 1.0, "regularisation": 0.1})
        value = 0.5 if state is TrialState.COMPLETE else None
        study.add_trial(
            create_trial(state=state, value=value, user_attrs=attrs, system_attrs=system)
        )

    add("epigraph")  # 0: kept
    add("smoothed")  # 1: the smoothed fallback's solve
    add("epigraph", success=0)  # 2: did not converge
    add("epigraph", solution=False)  # 3: nothing to start from
    add("epigraph", state=TrialState.FAIL)  # 4: the trial raised
    add("epigraph", criteria=CRITERIA[:-1])  # 5: a criterion's value missing
    add("epigraph")  # 6: kept

    def reference(label: str, nlp: str, success: bool) -> dict[str, object]:
        return {
            "label": label,
            "criteria": dict.fromkeys(CRITERIA, 2.0),
            "weights": {"cot": 1.0},
            "regularisation": 0.2,
            "artifact_id": f"ref-{label}",
            "nlp": nlp,
            "success": success,
        }

    study.set_user_attr(
        REFERENCES_ATTR,
        [
            reference("cot", "epigraph", True),
            reference("impact", "epigraph", False),
            reference("head", "smoothed", True),
        ],
    )
    pool = candidates(study, "epigraph")
    assert [(c.source_trial, c.artifact_id) for c in pool] == [
        (None, "ref-cot"),
        (0, "a0"),
        (6, "a6"),
    ]
    assert pool[1].criteria == dict.fromkeys(CRITERIA, 1.0) and pool[1].regularisation == 0.1
    assert [c.source_trial for c in candidates(study, "smoothed")] == [None, 1]


def test_objective_values_and_penalties() -> None:
    assert objective_values("r2", None) == (PENALTY["r2"],)
    assert objective_values("both", None) == (PENALTY["r2"], PENALTY["rmse"])
    assert [f.value for f in FailureClass] == [0, 1, 2, 3, 4]


def test_user_attributes_are_finite_numbers() -> None:
    assert finite_attrs({"a": 1.0, "b": math.nan, "c": math.inf, "d": 2}) == {"a": 1.0, "d": 2.0}


def test_worker_seeds_differ_per_worker_and_restart() -> None:
    d = parse_definition({**BASE, "seed": 7})
    seeds = {worker_seed(d, i, n) for i in range(3) for n in (0, 5)}
    assert len(seeds) == 6
    assert worker_seed(parse_definition(BASE), 0, 0) is None


def _stance_cycle(stance: float, speed_m_s: float = 1.2, mass: float = 60.0) -> GaitCycle:
    """A full cycle whose feet carry the body in turn: each foot loaded over ``stance``
    of the cycle (the left half a cycle later) by 1 / (2·stance) body weights, so that
    the mean vertical force is one body weight whatever the stance."""
    n = 201
    time = np.linspace(0.0, 1.0, n)
    phase = time[:-1]
    weight = mass * STANDARD_GRAVITY

    def foot(shift: float) -> np.ndarray:
        on = ((phase - shift) % 1.0) < stance
        fy = np.where(on, weight / (2 * stance), 0.0)
        return np.column_stack([np.zeros(n), np.append(fy, fy[0])])

    tx = speed_m_s * time
    coords = np.column_stack([tx])
    return GaitCycle(
        time=time,
        coordinates=coords,
        coordinate_names=("pelvis_tx",),
        speeds=np.full((n, 1), speed_m_s),
        grf_right=foot(0.0),
        grf_left=foot(0.5),
        joint_moments=np.zeros((n, 1)),
        excitations=np.zeros((n, 0)),
        muscle_names=(),
        body_mass_kg=mass,
        speed_m_s=speed_m_s,
    )


def test_walk_checks_name_what_is_not_a_walk() -> None:
    # 60 % stance: 10 % double support twice, no flight, one body weight carried.
    assert walk_problems(solution_of(_stance_cycle(0.6)), 1.2) == ()
    # 40 % stance: both feet off the ground for 10 % twice (a run, not a walk).
    problems = walk_problems(solution_of(_stance_cycle(0.4)), 1.2)
    assert len(problems) == 1 and problems[0].startswith("a flight phase: 0.00 BW")
    # 95 % stance: hardly any swing.
    problems = walk_problems(solution_of(_stance_cycle(0.95)), 1.2)
    assert [p.split(":")[0] for p in problems] == ["no alternating stance"] * 2
    problems = walk_problems(solution_of(_stance_cycle(0.6, speed_m_s=1.0)), 1.2)
    assert problems == ("speed 1.000 m/s off its target 1.200 m/s",)
    # A free speed has no target.
    assert walk_problems(solution_of(_stance_cycle(0.6, speed_m_s=1.0)), None) == ()


def test_unconverged_solves_are_classified_by_their_status() -> None:
    context = build_context(parse_definition(BASE), {"cot": 1.0, "impact": 1.0})
    over = solution_of(_stance_cycle(0.6), False, "Maximum_WallTime_Exceeded")
    failed = solution_of(_stance_cycle(0.6), False, "Restoration_Failed")
    flight = solution_of(_stance_cycle(0.4))
    assert classify(over, context)[0] is FailureClass.OVER_BUDGET
    assert classify(failed, context)[0] is FailureClass.SOLVER_FAILED
    failure, reasons, metrics = classify(flight, context)
    assert failure is FailureClass.NOT_A_WALK and metrics is None
    assert reasons[0].startswith("a flight phase")


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "tuner.cli", *args], cwd=cwd, capture_output=True, text=True
    )


def test_bad_command_line_input_is_one_line_and_exit_2(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 's.db'}"
    study = tmp_path / "s.yaml"
    study.write_text(MINIMAL)
    backend = storage.open_storage(url)
    storage.create_or_resume(backend, load_definition(study), tmp_path / "artifacts")
    changed = tmp_path / "changed.yaml"
    changed.write_text(MINIMAL.replace("mesh: 15", "mesh: 20").replace("seed: 7", "seed: 8"))
    cases = [
        (("tune", str(tmp_path / "missing.yaml")), "cannot read the study file"),
        (("tune", str(changed), "--storage", url), "(mesh, seed differ)"),
        (("tune", str(study), "--workers", "-1", "--storage", url), "--workers must be ≥ 0"),
        (("worker", "--storage", url, "--study", "nope"), "--study 'nope': no such study"),
        (("report", "--storage", "nosuchdb://x"), "Optuna cannot open it"),
        (("report", "--storage", str(tmp_path)), "a folder, not a storage file"),
        (("report", "--storage", "sqlite:/s.db"), "a URL needs '://'"),
        (("report", "--storage", f"sqlite:///{tmp_path / 'typo.db'}"), "no such file"),
        (("dashboard", "--storage", str(tmp_path / "typo.log")), "no such file"),
    ]
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    port = str(busy.getsockname()[1])
    for args, message in cases:
        run = _cli(*args, cwd=tmp_path)
        assert run.returncode == 2, (args, run.stderr)
        assert run.stderr.startswith("gaittune: error: ") and message in run.stderr, run.stderr
        assert "Traceback" not in run.stderr
    # Bottle announces the server before it binds: the error is the last line.
    run = _cli("dashboard", "--storage", url, "--port", port, cwd=tmp_path)
    busy.close()
    assert run.returncode == 2 and "Traceback" not in run.stderr, run.stderr
    last = run.stderr.strip().splitlines()[-1]
    assert last == f"gaittune: error: --host 127.0.0.1 --port {port}: cannot serve there " + (
        "(Address already in use)"
    )
    assert not (tmp_path / "typo.db").exists() and not (tmp_path / "typo.log").exists()


@pytest.mark.skipif(importlib.util.find_spec("torch") is not None, reason="PyTorch is installed")
def test_the_gp_sampler_without_pytorch_says_how_to_get_it() -> None:
    with pytest.raises(ValueError, match=r"sampler gp needs PyTorch: pip install 'gaittune\[gp\]'"):
        make_sampler(parse_definition({**BASE, "sampler": "gp"}), None)


def test_the_command_line_defaults_are_the_tuners() -> None:
    from tuner import cli, worker

    assert cli.DEFAULT_STORAGE == storage.DEFAULT_STORAGE
    assert cli.HEARTBEAT_INTERVAL_S == storage.HEARTBEAT_INTERVAL_S
    assert cli.GRACE_PERIOD_S == storage.GRACE_PERIOD_S
    assert cli.STORAGE_ENV == worker.STORAGE_ENV


def test_a_tracking_reference_walk_gets_its_targets() -> None:
    """Normalising by the walk that tracks a set (normal walking) loads that set's targets
    even when tracking is not searched; without tracking anywhere, none are loaded."""
    tracks = parse_definition(
        {**BASE, "reference_weights": {"tracking": 1.0}, "tracking_normative": "recommended"}
    )
    context = build_context(tracks, {"cot": 1.0, "impact": 1.0})
    assert context.tracking is not None and context.tracking.name == "recommended"
    assert build_context(parse_definition(BASE), {"cot": 1.0, "impact": 1.0}).tracking is None


def test_solve_statistics_split_cold_and_warm_starts() -> None:
    """Medians, 90th percentiles and maxima of hand-made trials, computed by hand."""
    study = optuna.create_study()
    solves = [(False, 400, 20.0), (False, 600, 40.0), (True, 10, 0.5), (True, 30, 1.5)]
    solves += [(True, 20, 1.0), (True, 200, 9.0), (True, 12, 0.6), (None, 900, 45.0)]
    # From a source's gait without its multipliers: cold from that gait.
    solves += [("gait", 250, 11.0), ("gait", 350, 13.0)]
    for used, iterations, seconds in solves:
        trial = study.ask()
        # None: a warm start attempted, not used (a cold solve followed it).
        trial.set_user_attr("warm_start/attempted", used is not False)
        trial.set_user_attr("warm_start/used", bool(used))
        if used == "gait":
            trial.set_user_attr("warm_start/multipliers", 0)
        trial.set_user_attr("solver/iterations", iterations)
        trial.set_user_attr("solver/wall_time_s", seconds)
        study.tell(trial, 0.5)
    study.tell(study.ask(), 0.1)  # a trial that never solved is not counted
    stats = storage.solve_statistics(study)
    assert stats["cold"] == {
        "solves": 2,
        "median_iterations": 500,
        "max_iterations": 600,
        "median_s": 30.0,
        "p90_s": pytest.approx(38.0),
        "max_s": 40.0,
    }
    warm = stats["warm"]
    assert (warm["solves"], warm["median_iterations"], warm["median_s"]) == (5, 20, 1.0)
    # Sorted 0.5, 0.6, 1.0, 1.5, 9.0: the 90th percentile lies 60 % of the way 1.5 → 9.0.
    assert warm["p90_s"] == pytest.approx(1.5 + 0.6 * 7.5)
    assert stats["warm→cold"] == {
        "solves": 1,
        "median_iterations": 900,
        "max_iterations": 900,
        "median_s": 45.0,
        "p90_s": 45.0,
        "max_s": 45.0,
    }
    gait = stats["gait"]
    assert (gait["solves"], gait["median_iterations"], gait["max_s"]) == (2, 300, 13.0)
    assert "gait→cold" not in stats


STUDIES = Path(__file__).resolve().parents[1] / "studies"


@pytest.mark.parametrize("path", sorted(STUDIES.glob("*.yaml")), ids=lambda p: p.name)
def test_every_committed_study_definition_loads(path: Path) -> None:
    definition = load_definition(path)
    assert definition.name and definition.criteria


def test_a_study_budget_sets_how_warm_starts_end() -> None:
    from tuner.objective import budget_config

    direct = load_definition(STUDIES / "realism_search_gait2d_warm_direct.yaml")
    polished = load_definition(STUDIES / "realism_search_gait2d.yaml")
    for definition, expected in ((direct, True), (polished, False)):
        context = build_context(definition, {})
        warm = budget_config(context, start="warm", wall_time_left_s=None)
        assert warm.warm_to_polish is expected
        assert warm.max_iterations == definition.budget.warm_iterations and not warm.retry
        # A start from a gait without multipliers: the cold budget, and the solve from
        # the reference walk after it is its retry.
        gait = budget_config(context, start="gait", wall_time_left_s=None)
        assert gait.max_iterations == definition.budget.iterations and not gait.retry
        reference = budget_config(context, start="reference", wall_time_left_s=12.0)
        assert reference.max_iterations == definition.budget.iterations and reference.retry
        assert reference.max_wall_time_s == 12.0
        with pytest.raises(ValueError, match="unknown start 'cold'"):
            budget_config(context, start="cold", wall_time_left_s=None)  # type: ignore[arg-type]


def test_a_study_chooses_cots_formulation() -> None:
    epigraph = load_definition(STUDIES / "realism_search_gait2d_epigraph.yaml")
    assert build_context(epigraph, {}).config.metabolic_model == "bhargava2004_epigraph"
    plain = load_definition(STUDIES / "realism_search_gait2d.yaml")
    assert build_context(plain, {}).config.metabolic_model == "bhargava2004"
    umberger = build_context(
        parse_definition(
            {"name": "x", "criteria": ["cot", "impact"], "metabolic_model": "umberger2010"},
            "a study",
        ),
        {},
    )
    # The paper's model: a smooth NLP of its own, so no smoothed fallback.
    assert umberger.config.metabolic_model == "umberger2010" and umberger.fallback is None
    with pytest.raises(DefinitionError, match="metabolic_model"):
        parse_definition(
            {"name": "x", "criteria": ["cot"], "metabolic_model": "umberger"}, "a study"
        )


def test_a_trial_beats_before_it_samples_so_its_death_is_found(tmp_path: Path) -> None:
    """Optuna finds a trial stale only from its heartbeats: one killed before its first
    beat stays running for ever. ``beat_now`` (the objective's first step) records one at
    once, so that a trial killed while it samples is found stale after the grace period.
    Optuna's own stale-trial check is the oracle; a storage without heartbeats is left
    alone."""
    import time

    from optuna.trial import TrialState

    backend = optuna.storages.RDBStorage(
        f"sqlite:///{tmp_path / 'beat.db'}", heartbeat_interval=1, grace_period=1
    )
    study = optuna.create_study(storage=backend)
    silent, beaten = study.ask(), study.ask()
    storage.beat_now(beaten)
    time.sleep(2.5)
    optuna.storages.fail_stale_trials(study)
    states = {t.number: t.state for t in study.get_trials(deepcopy=False)}
    assert states == {silent.number: TrialState.RUNNING, beaten.number: TrialState.FAIL}
    plain = optuna.create_study(storage=optuna.storages.InMemoryStorage())
    storage.beat_now(plain.ask())  # no heartbeats there: nothing to record, no error
