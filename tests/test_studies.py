"""The stepwise protocol (``studies/stepwise.py --quick``) and the bilevel search
(``studies/bilevel.py``) end to end, as a user runs them: real solves at a coarse mesh,
real worker processes, a real SQLite storage. Each script's choices are checked against
the stored trials, recomputed here."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import pytest
from optuna.trial import FrozenTrial, TrialState

from solver.criteria import TYPICAL
from tuner import storage
from tuner.records import FailureClass
from tuner.worker import SCALE_FLOOR

ROOT = Path(__file__).resolve().parents[1]
SINGLES = ("cot", "muscle_activity", "head_stability", "impact")
QUICK_WEIGHTINGS = (0.3, 3.0)

pytestmark = pytest.mark.slow


def script(name: str, *args: str, timeout: float = 1500) -> subprocess.CompletedProcess[str]:
    run = subprocess.run(
        [sys.executable, str(ROOT / "studies" / name), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert run.returncode == 0, f"{name} failed:\n{run.stdout}\n{run.stderr}"
    return run


def assert_refused(name: str, args: tuple[str, ...], message: str) -> None:
    """The study script refuses ``args`` with argparse's exit code and a one-line
    ``message``, no traceback."""
    run = subprocess.run(
        [sys.executable, str(ROOT / "studies" / name), *args],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2, run.stderr
    assert "Traceback" not in run.stderr, run.stderr
    assert message in run.stderr.strip().splitlines()[-1], run.stderr


def trials_of(url: str, name: str) -> list[FrozenTrial]:
    study = optuna.load_study(study_name=name, storage=storage.open_storage(url, must_exist=True))
    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))


def walks(t: FrozenTrial) -> bool:
    return bool(t.user_attrs["failure_class"] == FailureClass.WALKS.value)


def rows(path: Path) -> list[dict[str, Any]]:
    with path.open() as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def stepwise(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("stepwise")
    script("stepwise.py", "--quick", "--out", str(out))
    return out, json.loads((out / "summary.json").read_text())


def stored(out: Path, summary: dict[str, Any]) -> dict[str, FrozenTrial]:
    """The protocol's completed trials by their weights' label."""
    trials = trials_of(f"sqlite:///{out / 'stepwise.db'}", summary["study"])
    return {str(t.user_attrs["stepwise/label"]): t for t in trials}


def test_stepwise_ranks_the_singles_by_their_stored_r2(
    stepwise: tuple[Path, dict[str, Any]],
) -> None:
    out, summary = stepwise
    trials = stored(out, summary)
    r2 = {
        c: trials[f"{c}=1"].user_attrs["r2/overall"] if walks(trials[f"{c}=1"]) else -math.inf
        for c in SINGLES
    }
    assert summary["ranked_alone"] == sorted(SINGLES, key=lambda c: -r2[c])
    # The paper's normalisation (the value alone), except where that value is ≈ 0 (the
    # criterion's floor): then the cot walk's value. head_stability alone glides the head.
    values = summary["normalising_values"]
    assert values["head_stability"]["from"] == "cot walk"
    for c in SINGLES:
        alone = trials[f"{c}=1"].user_attrs[f"criterion/{c}"]
        source = "alone" if alone > SCALE_FLOOR * TYPICAL[c] else "cot walk"
        expected = alone if source == "alone" else trials["cot=1"].user_attrs[f"criterion/{c}"]
        assert values[c] == {"value": pytest.approx(expected), "from": source}


def test_each_step_keeps_the_best_mean_rank_and_starts_from_the_step_before(
    stepwise: tuple[Path, dict[str, Any]],
) -> None:
    out, summary = stepwise
    trials = stored(out, summary)
    order = summary["ranked_alone"]
    kept = trials[f"{order[0]}=1"]
    steps = rows(out / "steps.csv")
    for added in order[1:]:
        tried = [r for r in steps if r["added"] == added]
        base = {
            k.removeprefix("weight/"): v
            for k, v in kept.user_attrs.items()
            if k.startswith("weight/")
        }
        # Every weighting of the added criterion on top of the kept weights, each
        # started from the kept step's gait.
        assert sorted(float(trials[r["weights"]].user_attrs[f"weight/{added}"]) for r in tried) == [
            pytest.approx(w) for w in QUICK_WEIGHTINGS
        ]
        for r in tried:
            attrs = trials[r["weights"]].user_attrs
            assert {k: attrs[f"weight/{k}"] for k in base} == pytest.approx(base)
            assert attrs["warm_start/source_trial"] == kept.number
        walking = [trials[r["weights"]] for r in tried if walks(trials[r["weights"]])]
        assert walking, f"no weighting of {added} walks at the quick mesh"
        by_r2 = sorted(walking, key=lambda t: -t.user_attrs["r2/overall"])
        by_rmse = sorted(walking, key=lambda t: t.user_attrs["rmse_sd/overall"])
        best = min(
            walking, key=lambda t: (by_r2.index(t) + by_rmse.index(t), -t.user_attrs["r2/overall"])
        )
        (chosen,) = [r for r in tried if r["kept"] == "True"]
        assert chosen["weights"] == best.user_attrs["stepwise/label"]
        kept = best
    assert summary["final"]["weights"] == kept.user_attrs["stepwise/label"]


def test_composition_is_the_final_gaits_weighted_criteria(
    stepwise: tuple[Path, dict[str, Any]],
) -> None:
    out, summary = stepwise
    final = stored(out, summary)[summary["final"]["weights"]].user_attrs
    table = summary["composition"]
    assert {r["criterion"] for r in table} >= set(SINGLES)
    for r in table:
        k = r["criterion"]
        # The NLP's weight is the normalised weight over the normalising value.
        assert final[f"solver_weight/{k}"] == pytest.approx(r["normalised weight"] / r["J_norm"])
        assert r["weighted score"] == pytest.approx(
            final[f"weight/{k}"] * final[f"criterion/{k}"] / r["J_norm"]
        )
    assert sum(r["share [%]"] for r in table) == pytest.approx(100)


def test_tracking_is_the_ceiling_on_what_it_tracks(stepwise: tuple[Path, dict[str, Any]]) -> None:
    out, summary = stepwise
    combined, tracking = summary["ceiling"]
    assert combined["cost function"].startswith("combined")
    assert tracking["R² (GRF, angles, excitations)"] > combined["R² (GRF, angles, excitations)"]
    assert tracking["RMSE (GRF, angles) [SD]"] < combined["RMSE (GRF, angles) [SD]"]
    for name in ("steps.png", "final_gait.png", "singles.md", "composition.md", "tracking.md"):
        assert (out / name).stat().st_size > 0


def test_stepwise_resumes_without_solving_again(stepwise: tuple[Path, dict[str, Any]]) -> None:
    out, summary = stepwise
    before = {t.number for t in stored(out, summary).values()}
    again = script("stepwise.py", "--quick", "--out", str(out))
    assert {t.number for t in stored(out, summary).values()} == before
    assert again.stdout.count("kept from trial") == summary["solves"]
    assert json.loads((out / "summary.json").read_text())["final"] == summary["final"]


def test_bilevel_reports_the_stored_runs_and_a_run_of_n_is_the_first_n(tmp_path: Path) -> None:
    common = ["--mesh", "15", "--samplers", "tpe", "--seeds", "1", "--budget", "2"]
    script(
        "bilevel.py",
        *common,
        "--trials",
        "4",
        "--objective",
        "both",
        "--out",
        str(tmp_path / "long"),
    )
    script("bilevel.py", *common, "--trials", "2", "--out", str(tmp_path / "short"))
    name = "bilevel-gait2d-recommended-m15-tpe-s1"
    long = trials_of(f"sqlite:///{tmp_path / 'long' / 'bilevel.db'}", name)
    short = trials_of(f"sqlite:///{tmp_path / 'short' / 'bilevel.db'}", name)
    # A seeded run with one worker proposes the same first points whatever its budget.
    assert [t.params for t in sorted(long, key=lambda t: t.number)[:2]] == [
        t.params for t in sorted(short, key=lambda t: t.number)
    ]
    summary = json.loads((tmp_path / "long" / "summary.json").read_text())
    (run,) = summary["runs"]
    values = [t.values[0] if walks(t) else 0.0 for t in sorted(long, key=lambda t: t.number)]
    assert run["best R² at 2"] == pytest.approx(max(values[:2]))
    assert run["best R² at 4"] == pytest.approx(max(values))
    assert summary["best_so_far"]["tpe seed 1"] == pytest.approx(
        [max(values[: i + 1]) for i in range(len(values))]
    )
    front = {p["trial"] for p in summary["pareto_front"]}
    pareto = trials_of(f"sqlite:///{tmp_path / 'long' / 'bilevel.db'}", f"{name}-pareto")
    scored = [t for t in pareto if walks(t)]
    dominated = {
        t.number
        for t in scored
        for o in scored
        if o.values[0] >= t.values[0] and o.values[1] <= t.values[1] and o.values != t.values
    }
    assert front == {t.number for t in scored} - dominated
    assert (tmp_path / "long" / "pareto.png").stat().st_size > 0


def test_a_step_keeps_the_least_rank_sum_or_the_best_r2() -> None:
    sys.path.insert(0, str(ROOT / "studies"))
    from stepwise import Result, select

    def result(trial: int, r2: float, rmse: float, failure: FailureClass) -> Result:
        return Result(f"t{trial}", 2, trial, {}, {}, failure, r2, rmse, {}, {}, {}, 0, 0.0, "")

    walk = FailureClass.WALKS
    tried = [
        result(0, 0.60, 1.70, walk),  # best R², third RMSE: ranks 0 + 2
        result(1, 0.55, 1.60, walk),  # second R², best RMSE: ranks 1 + 0 → kept by rank
        result(2, 0.50, 1.65, walk),  # ranks 2 + 1
        result(3, 0.90, 0.10, FailureClass.NOT_A_WALK),  # scores nothing: never kept
    ]
    assert select(tried, "rank") is tried[1]
    assert select(tried, "r2") is tried[0]
    # Equal rank sums go to the higher R².
    tie = [result(0, 0.60, 1.70, walk), result(1, 0.55, 1.60, walk)]
    assert select(tie, "rank") is tie[0]
    assert select([tried[3]], "rank") is None


#: IPOPT's iteration lines as it prints them at print level 6 (its line-search codes
#: after ls): the start, a step cut by the fraction-to-the-boundary rule, a backtracked
#: one, the line that starts the restoration phase (``r``, and no step: α 0, letter
#: ``R``), a cut restoration step with no space before its negative objective, one near
#: feasible but in the restoration phase, and, after it, a full step with ls ≥ 100 run
#: into α_pr.
IPOPT_LOG = """\
iter    objective    inf_pr   inf_du lg(mu)  ||d||  lg(rg) alpha_du alpha_pr  ls
   0  1.5111685e+00 8.81e+00 1.24e-03  -5.0 0.00e+00    -  0.00e+00 0.00e+00   0 y
   1  1.4960996e+00 7.36e+00 9.74e-01  -5.0 5.11e+00  -2.1 1.65e-02 3.92e-02h  1 Nhj
   2  1.4960996e+00 5.00e-02 9.74e-01  -5.0 5.11e+00    -  1.65e-02 5.00e-02h  2
   3r 1.4960996e+00 5.00e-02 9.74e-01  -5.0 5.11e+00  -2.1 0.00e+00 0.00e+00R  1
   4r-1.4960996e+00 4.00e-02 9.74e-01  -1.0 5.11e+00  -2.1 1.65e-02 1.00e-02f  1
   5r 1.4960996e+00 4.00e-03 9.74e-01  -1.0 5.11e+00  -2.1 1.65e-02 1.00e+00f  1
   6  1.4960996e+00 1.00e-03 9.74e-01  -7.0 5.11e+00  -2.1 1.65e-02 1.00e+00h100
Number of trial factorizations performed: 2
Number of trial factorizations performed: 1
"""


def test_inertia_reads_ipopts_log_and_names_what_ran_into_a_bound() -> None:
    sys.path.insert(0, str(ROOT / "studies"))
    from inertia import blocking_kinds, read_log

    log = read_log(IPOPT_LOG)
    assert log["iterations"] == 6 and log["restoration"] == 3 and log["perturbed"] == 5
    assert log["factorisations"] == 3 and log["histogram"] == {1: 1, 2: 1}
    # Steps 1 and 4 took α_pr < 0.1 at their first trial, at μ 1e-5 and 1e-1; step 2
    # backtracked and line 3 took no step.
    assert log["boundary_cut_steps"] == [(1, pytest.approx(1e-5)), (4, pytest.approx(0.1))]
    # Line 5 is near feasible but restoring: step 6 is the first outside it.
    assert log["near_feasible_at"] == 6 and log["boundary_cut_before"] == 2
    with pytest.raises(ValueError, match="no iteration lines"):
        read_log("EXIT: Optimal Solution Found.\n")

    names = ["e:soleus_r@0", "epi:soleus_r@0", "q:knee_angle_r@0", "duration"]
    lbx = np.array([0.01, 0.0, -1.0, 0.5])
    ubx = np.array([1.0, np.inf, 1.0, 0.5])
    iterates = [
        np.array([0.5, 1.0, 0.0, 0.5]),
        np.array([0.01 + 0.49e-5, 0.9, 0.0, 0.5]),  # the excitation to 1e-5 of its distance
        np.array([0.3, 0.9, 0.0, 0.5]),  # nothing nears a bound: a row's slack, if any
        np.array([0.3, 0.9e-5, 0.0, 0.5]),  # the slack to 1e-5 of its distance
        np.array([0.3, 0.9e-5, 1.0 - 1e-2, 0.5]),  # the knee to 1 % of its upper bound
    ]
    steps = [(1, 1e-5), (2, 1e-5), (3, 1e-5), (4, 0.1)]
    kinds = ["e lower", "row slack", "epi lower", "q upper"]
    assert blocking_kinds(iterates, lbx, ubx, names, steps) == kinds
    # At μ 1e-5 a variable 1 % from its bound has not run into it.
    assert blocking_kinds(iterates, lbx, ubx, names, [(4, 1e-5)]) == ["row slack"]
    with pytest.raises(ValueError, match="beyond"):
        blocking_kinds(iterates, lbx, ubx, names, [(5, 1e-5)])


def test_inertia_keeps_one_iterate_per_iteration_line(tmp_path: Path) -> None:
    sys.path.insert(0, str(ROOT / "studies"))
    import casadi as ca
    from inertia import Iterates, read_log

    # min (x − 2)² + (y − 2)² with x + y ≤ 1.5 and x ∈ [0, 1]: the optimum (0.75, 0.75),
    # on the row; no restoration phase.
    x = ca.MX.sym("x", 2)
    iterates = Iterates(2)
    log = tmp_path / "ipopt.txt"
    opts = {
        "iteration_callback": iterates,
        "ipopt.output_file": str(log),
        "ipopt.file_print_level": 6,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
    }
    nlp = {"x": x, "f": (x[0] - 2) ** 2 + (x[1] - 2) ** 2, "g": x[0] + x[1]}
    solved = ca.nlpsol("s", "ipopt", nlp, opts)(x0=[0.5, 0.5], lbx=[0, -10], ubx=[1, 10], ubg=1.5)
    assert np.allclose(np.array(solved["x"]).ravel(), [0.75, 0.75], atol=1e-6)
    read = read_log(log.read_text())
    assert read["restoration"] == 0
    assert len(iterates.x) == read["iterations"] + 1
    assert np.allclose(iterates.x[0], [0.5, 0.5], atol=0.02)  # the start, pushed inside
    assert np.allclose(iterates.x[-1], np.array(solved["x"]).ravel())


def test_realism_draws_the_lowest_optimum_one_weight_vector_reached() -> None:
    """With ``--starts`` the figure is of the converged, scored solve of lowest objective
    among Table 3 / cot_walk's cold solve and its starts; another vector's rows, failed
    solves and a solve that was not scored (no walk) are passed over. Without
    ``--starts``, or where none qualifies, the best-scoring normalisation's."""
    from types import SimpleNamespace

    sys.path.insert(0, str(ROOT / "studies"))
    from realism import figure_label

    def outcome(objective: float | None, success: bool = True, scored: bool = True) -> Any:
        solution = (
            None if objective is None else SimpleNamespace(objective=objective, success=success)
        )
        return SimpleNamespace(solution=solution, metrics=object() if scored else None)

    solved = {
        "table 3 / cot_walk": outcome(6.52),
        "table 3 / cot_walk from cot": outcome(6.40, success=False),
        "table 3 / cot_walk from muscle_activity": outcome(6.45, scored=False),
        "table 3 / cot_walk from head_stability": outcome(6.50),
        "table 3 / cot_walk from impact": outcome(None),
        "table 3 / tracking_walk": outcome(2.36),
        "alone cot": outcome(1.78),
    }
    best = "table 3 / tracking_walk"
    assert figure_label(solved, best, starts=True) == "table 3 / cot_walk from head_stability"
    assert figure_label(solved, best, starts=False) == best
    assert figure_label({"alone cot": outcome(1.78)}, best, starts=True) == best


def test_benchmark_pairs_each_solve_with_its_beside_solve() -> None:
    """``--beside``'s ratios are medians over the vectors solved both ways, each ratio of
    one vector's two solves; a solve without its pair, or that failed, does not count."""
    sys.path.insert(0, str(ROOT / "studies"))
    from benchmark_inner import Run, paired_ratios

    def run(label: str, start: str, seconds: float, iterations: int) -> Run:
        return Run(label, start, True, "Solve_Succeeded", iterations, seconds, 1.0, True, 1.8)

    runs = [
        run("cot-led 0", "cold", 10.0, 100),
        run("cot-led 0", "cold*", 8.0, 100),
        run("cot-led 1", "cold", 20.0, 200),
        run("cot-led 1", "cold*", 30.0, 250),
        run("cot-led 2", "cold", 5.0, 50),
        run("cot-led 2", "cold*", 4.5, 60),
        run("cot-led 3", "cold", 7.0, 70),
        run("cot-led 4", "cold", 7.0, 70),
        dataclasses.replace(run("cot-led 4", "cold*", 70.0, 2000), success=False),
    ]
    ratios = paired_ratios(runs, "cold")
    assert ratios["pairs"] == 3
    assert ratios["median_time_ratio"] == pytest.approx(0.9)  # of 0.8, 1.5, 0.9
    assert ratios["median_iteration_ratio"] == pytest.approx(1.2)  # of 1, 1.25, 1.2
    # Seconds per iteration: 0.08/0.1, 0.12/0.1, 0.075/0.1.
    assert ratios["median_time_per_iteration_ratio"] == pytest.approx(0.8)
    assert paired_ratios(runs, "warm") == {}
    # Another start named (--gait-start's 'gait' against 'warm'): the same pairing.
    renamed = [
        dataclasses.replace(r, start="gait" if r.start == "cold*" else r.start) for r in runs
    ]
    assert paired_ratios(renamed, "cold", "gait") == ratios


def test_inertia_warm_mu_list_takes_positive_values_only() -> None:
    sys.path.insert(0, str(ROOT / "studies"))
    from inertia import mus

    assert mus("1e-7,1e-6,1e-5") == [1e-7, 1e-6, 1e-5]
    for bad in ("1e-7,0", "-1e-6", "1e-7,x", "1e-7,1e-7"):
        with pytest.raises(ValueError):
            mus(bad)


def test_table3_weights_divide_each_by_its_walks_value() -> None:
    sys.path.insert(0, str(ROOT / "studies"))
    from records import table3_weights

    walk = {"impact": 2.0, "head_stability": 3.0, "cot": 5.0, "muscle_activity": 0.5, "x": 0.0}
    # Veerkamp et al.'s 1, 1.5, 5, 0.1 over 2, 3, 5, 0.5; knee ligament absolute.
    assert table3_weights(walk) == pytest.approx(
        {
            "impact": 0.5,
            "head_stability": 0.5,
            "cot": 1.0,
            "muscle_activity": 0.2,
            "knee_ligament": 0.25,
        }
    )
    with pytest.raises(ValueError, match="impact: normalising value 0 is not positive"):
        table3_weights({**walk, "impact": 0.0})


def test_warm_paired_counts_the_starts_that_converged_under_every_mu() -> None:
    sys.path.insert(0, str(ROOT / "studies"))
    from warm_paired import paired_summary

    def start(a: int, b: int, b_converged: bool = True) -> dict[str, Any]:
        # Wall times of 0.1 s per iteration under a, 0.05 s under b.
        return {
            "a": {"iterations": a, "wall_time_s": a / 10, "success": True},
            "b": {"iterations": b, "wall_time_s": b / 20, "success": b_converged},
        }

    # The last start fails sooner under b: not a start b served better.
    rows = [start(10, 12), start(20, 20), start(30, 24), start(300, 120, b_converged=False)]
    summary = paired_summary(rows, ["a", "b"])
    assert summary["starts"] == 4 and summary["converged_by_all"] == 3
    # Over the three that converged under both: a 10, 20, 30; b 12, 20, 24.
    assert summary["a"] == {
        "converged": 4,
        "median_iterations": 20,
        "mean_iterations": 20.0,
        "median_wall_time_s": 2.0,
    }
    assert summary["b"] == {
        "converged": 3,
        "median_iterations": 20,
        "mean_iterations": 56 / 3,
        "median_wall_time_s": 1.0,
    }
    assert summary["b against a"] == {"fewer": 1, "more": 1, "same": 1}
    # The totals (say a gait start's cold attempt and polish against a warm attempt's).
    for row in rows:
        for label, extra in (("a", 5), ("b", 40)):
            total = row[label]["iterations"] + extra
            row[label].update(total_iterations=total, total_wall_time_s=total / 10)
    totals = paired_summary(rows, ["a", "b"], total=True)
    # a 15, 25, 35; b 52, 60, 64.
    assert totals["a"]["median_iterations"] == 25 and totals["a"]["median_wall_time_s"] == 2.5
    assert totals["b"]["mean_iterations"] == 176 / 3
    assert totals["b"]["median_wall_time_s"] == 6.0
    assert totals["b against a"] == {"fewer": 0, "more": 3, "same": 0}


def test_warm_paired_refuses_a_missing_storage_and_a_bad_mu(tmp_path: Path) -> None:
    missing = f"sqlite:///{tmp_path / 'typo.db'}"
    for args, message in (
        (("--storage", missing), "no such file"),
        (("--storage", missing, "--mu", "1e-7,0"), "--mu: comma-separated first μ > 0"),
        (("--storage", missing, "--mu", "1e-7,1e-7"), "--mu: comma-separated first μ > 0"),
        (("--storage", missing, "--beside", "mu_max"), "--beside wants NAME=VALUE"),
        (("--storage", missing, "--beside", "mu_init=3e-7"), "--beside: each option once"),
        (("--storage", missing, "--limit", "0"), "--limit: at least 1 start"),
        (("--storage", missing, "--json", str(tmp_path / "no" / "s.json")), "--json: "),
    ):
        assert_refused("warm_paired.py", args, message)
    # The benchmark refuses a --json it could not write before its long run, not after.
    for args, message in (
        (("--json", str(ROOT / "studies")), "--json: "),
        (("--speed", "0"), "--speed: "),
        (("--only-moco", "--scheme", "radau2"), "--scheme: the Moco comparison solves"),
    ):
        assert_refused("benchmark_inner.py", args, message)
    assert not (tmp_path / "typo.db").exists(), "no storage is created"


def test_iteration_spread_summarises_the_perturbed_starts_beside_the_unperturbed() -> None:
    sys.path.insert(0, str(ROOT / "studies"))
    from iteration_spread import spread

    def run(seed: int | None, iterations: int, objective: float, success: bool = True) -> Any:
        return {
            "seed": seed,
            "iterations": iterations,
            "wall_time_s": iterations / 20,
            "objective": objective,
            "success": success,
        }

    # Perturbed: 90, 120, 150, 200, 400 iterations (90 and 400 not converged);
    # unperturbed 184.
    runs = [
        run(None, 184, 1.77),
        run(0, 200, 1.78),
        run(1, 120, 1.76),
        run(2, 400, 9.0, success=False),
        run(3, 150, 1.77),
        run(4, 90, 5.0, success=False),
    ]
    row = spread(runs)
    assert row["unperturbed_iterations"] == 184 and row["starts"] == 5
    # 120 and 150 converged within 150; 90 did not converge.
    assert row["converged"] == 3 and row["within_target"] == 2
    assert row["median_iterations"] == 150
    # Inclusive quartiles of 90, 120, 150, 200, 400: 120 and 200.
    assert row["quartile_iterations"] == [120.0, 200.0]
    assert (row["min_iterations"], row["max_iterations"]) == (90, 400)
    assert row["median_wall_time_s"] == 7.5
    assert row["objective_range"] == [1.76, 1.78], "the failed starts' objectives are left out"


def test_iteration_spread_perturbs_every_entry_by_its_own_seed_and_refuses_bad_input() -> None:
    sys.path.insert(0, str(ROOT / "studies"))
    from iteration_spread import perturbed

    from solver.problem import Guess

    guess = Guess(np.full((3, 4), 2.0), np.full((2, 4), -1.0), 0.5, 1.2)
    same = perturbed(guess, 0.0, 7)
    np.testing.assert_array_equal(same.states, guess.states)
    np.testing.assert_array_equal(same.controls, guess.controls)
    a, b, again = perturbed(guess, 1e-6, 1), perturbed(guess, 1e-6, 2), perturbed(guess, 1e-6, 1)
    np.testing.assert_array_equal(a.states, again.states)
    assert not np.array_equal(a.states, b.states)
    assert np.all(a.states != guess.states) and np.all(a.controls != guess.controls)
    # Relative: each entry within a few ε of its own value, its sign kept.
    assert np.all(np.abs(a.states / guess.states - 1.0) < 1e-5)
    assert np.all(np.abs(a.controls / guess.controls - 1.0) < 1e-5)
    assert (a.duration_s, a.speed_m_s) == (0.5, 1.2)
    for args, message in (
        (("--starts", "1"), "--starts: at least 2"),
        (("--eps=-1e-6",), "--eps: a finite ε ≥ 0"),
        (("--eps", "nan"), "--eps: a finite ε ≥ 0"),
        (("--eps", "inf"), "--eps: a finite ε ≥ 0"),
        (("--mesh", "1"), "--mesh: at least 2"),
        (("--cot-led", "3", "--cot-led", "3"), "--cot-led: vector numbers ≥ 0, each once"),
        (("--cot-led=-1",), "--cot-led: vector numbers ≥ 0, each once"),
        (("--ipopt", "mumps_pivtol"), "--ipopt wants NAME=VALUE"),
        (("--ipopt", "tol=1e-6", "--ipopt", "tol=1e-7"), "--ipopt: each option once"),
        (("--speed", "0"), "--speed: "),
        (("--json", str(ROOT / "studies")), "--json: "),
        (("--mesh", "4", "--ipopt", "no_such_option=1"), "--ipopt: "),
    ):
        assert_refused("iteration_spread.py", args, message)


def test_ringing_index_by_hand_and_acceleration_chatter_refuses_bad_input() -> None:
    sys.path.insert(0, str(ROOT / "studies"))
    from acceleration_chatter import accelerations, ringing_index, sign_change_share

    assert ringing_index(np.array([3.0, -3.0] * 10)) == pytest.approx(1.0)
    assert ringing_index(np.linspace(-2.0, 5.0, 17)) == pytest.approx(0.0, abs=1e-12)
    assert ringing_index(np.full(9, 4.0)) == 0.0
    # A sine of ω sampled every h over whole periods: about h ω / 2 (mean |sin| = mean
    # |cos|; exactly sin(h ω / 2) for the means over all the points, within the ends).
    h, omega = 0.01, 2 * np.pi
    assert ringing_index(np.sin(omega * np.arange(0.0, 3.0, h))) == pytest.approx(
        h * omega / 2, rel=1e-2
    )
    # Uncorrelated noise: Δv and Δ²v have variances 2σ² and 6σ², so the index is √3/2; the
    # middle of three independent values is their extreme with probability 2/3.
    noise = np.random.default_rng(3).standard_normal(200_000)
    assert ringing_index(noise) == pytest.approx(np.sqrt(3) / 2, rel=1e-2)
    assert sign_change_share(noise) == pytest.approx(2 / 3, rel=1e-2)
    assert sign_change_share(np.array([3.0, -3.0] * 10)) == 1.0
    assert sign_change_share(np.linspace(-2.0, 5.0, 17)) == 0.0
    # A sine over 3 periods changes direction 6 times in its 298 pairs of changes.
    assert sign_change_share(np.sin(omega * np.arange(0.0, 3.0, h) + 0.1)) == 6 / 298
    assert np.isnan(sign_change_share(np.array([1.0, 2.0])))
    controls = np.arange(12.0).reshape(3, 4)
    rows = accelerations(controls, ("e:soleus_r", "qddot:hip", "qddot:knee"))
    assert list(rows) == ["hip", "knee"]
    np.testing.assert_array_equal(rows["knee"], controls[2])
    for args, message in (
        (("--config", "euler:50"), "'euler:50': SCHEME:INTERVALS"),
        (("--config", "trapezoidal"), "'trapezoidal': SCHEME:INTERVALS"),
        (("--config", "trapezoidal:0"), "'trapezoidal:0': SCHEME:INTERVALS"),
        (("--config", "trapezoidal:9", "--config", "trapezoidal:9"), "--config: each scheme"),
        (("--speed", "0"), "--speed: "),
        (("--json", str(ROOT / "studies")), "--json: "),
    ):
        assert_refused("acceleration_chatter.py", args, message)


def test_transcription_error_refuses_bad_input_before_any_solve() -> None:
    for args, message in (
        (("--mesh", "25,5x"), "--mesh: comma-separated interval counts, got '25,5x'"),
        (("--mesh", ""), "--mesh: at least one interval count"),
        (("--mesh", "25,1"), "--mesh: mesh intervals must be an integer ≥ 2, got 1"),
        (("--scheme", "euler"), "--scheme: among trapezoidal, hermite_simpson"),
        (("--speed", "0"), "--speed: "),
        (("--json", str(ROOT / "studies")), "--json: "),
    ):
        assert_refused("transcription_error.py", args, message)
