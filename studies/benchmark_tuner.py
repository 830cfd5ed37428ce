"""Benchmark of the tuner: trials per hour, warm-start savings, memory, a full study.

    python studies/benchmark_tuner.py --mesh 50 --short 30 --trials 200 \
        --json studies/results/benchmark_tuner.json

1. Throughput: the same 5-criterion study (TPE, seed 0) with 1 and with 2 workers on a
   fresh SQLite file, ``--short`` trials each: completed trials per hour of wall time,
   after the study's reference solve; trials by how their solve started
   (``tuner.storage.TRIAL_STARTS``) and how many the smoothed fallback solved.
2. Warm starts: ``--cold`` of the 2-worker study's trials solved again cold from the
   reference walk, side by side in one process: median wall time and iterations, warm
   (as the study ran them) against cold, and the share saved; each row with its trial's
   start and whether the trial, or its cold re-solve, took the smoothed fallback.
3. Memory: each worker's peak RSS after each of its trials (``worker/peak_rss_mib``):
   first, last and the largest step between consecutive trials.
4. The full study: ``--trials`` trials (the issue's 200) of the 5 criteria with 2 workers:
   wall time, trials by class and by start, best overall R² and RMSE.

Every run uses `gaittune tune` as a user would (real worker processes). Figures are for
this machine at the time; compare peers (a commit, a machine) by running this script on
each, nothing else running.
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import optuna
import yaml
from optuna.trial import TrialState
from provenance import git_commit

from tuner import storage
from tuner.objective import build_context, run_trial
from tuner.records import FailureClass
from tuner.report import weights_of

CRITERIA = ["cot", "muscle_activity", "head_stability", "impact", "knee_ligament"]


def study_file(folder: Path, name: str, mesh: int, trials: int) -> Path:
    path = folder / f"{name}.yaml"
    definition = {
        "name": name,
        "criteria": CRITERIA,
        "mesh": mesh,
        "trials": trials,
        "sampler": "tpe",
        "objective": "r2",
        "seed": 0,
    }
    path.write_text(yaml.safe_dump(definition))
    return path


def tune(path: Path, url: str, workers: int) -> float:
    """Run ``gaittune tune`` on a prepared study; returns the workers' wall time [s]."""
    base = [sys.executable, "-m", "tuner.cli", "tune", str(path), "--storage", url]
    # The reference solve runs once per study, before the workers: timed apart.
    subprocess.run([*base, "--workers", "0"], check=True, capture_output=True)
    t0 = time.perf_counter()
    subprocess.run([*base, "--workers", str(workers)], check=True)
    return time.perf_counter() - t0


def trials_of(url: str, name: str) -> list[optuna.trial.FrozenTrial]:
    study = optuna.load_study(study_name=name, storage=storage.open_storage(url))
    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))


def memory(trials: list[optuna.trial.FrozenTrial]) -> dict[str, Any]:
    by_worker: dict[str, list[float]] = {}
    for t in sorted(trials, key=lambda t: t.number):
        by_worker.setdefault(str(t.system_attrs[storage.WORKER_ATTR]), []).append(
            float(t.user_attrs["worker/peak_rss_mib"])
        )
    return {
        w: {
            "trials": len(v),
            "first_mib": v[0],
            "last_mib": v[-1],
            "largest_step_mib": max((b - a for a, b in itertools.pairwise(v)), default=0.0),
            "growth_over_last_half_mib": v[-1] - v[len(v) // 2],
        }
        for w, v in by_worker.items()
    }


def starts(trials: list[optuna.trial.FrozenTrial]) -> dict[str, Any]:
    """Trials by how their solve started (:data:`tuner.storage.TRIAL_STARTS`, summing to
    the trials) and, apart, how many the smoothed fallback solved."""
    by_start = dict.fromkeys(storage.TRIAL_STARTS, 0)
    for t in trials:
        by_start[storage.trial_start(t.user_attrs)] += 1
    fallback = sum(bool(t.user_attrs.get("solver/fallback", 0)) for t in trials)
    return {"by_start": by_start, "fallback": fallback}


def classes(trials: list[optuna.trial.FrozenTrial]) -> dict[str, int]:
    out = {f.name: 0 for f in FailureClass}
    for t in trials:
        out[FailureClass(int(t.user_attrs["failure_class"])).name] += 1
    return out


def best(trials: list[optuna.trial.FrozenTrial]) -> dict[str, Any]:
    walks = [t for t in trials if t.user_attrs["failure_class"] == FailureClass.WALKS.value]
    if not walks:
        return {}
    top = max(walks, key=lambda t: float(t.values[0]))
    return {
        "trial": top.number,
        "r2_overall": top.user_attrs["r2/overall"],
        "rmse_sd_overall": top.user_attrs["rmse_sd/overall"],
        "weights": weights_of(top),
    }


def cold_comparison(url: str, name: str, n: int) -> dict[str, Any]:
    """The first ``n`` completed trials solved again cold, in this process."""
    study = optuna.load_study(study_name=name, storage=storage.open_storage(url))
    definition = storage.stored_definition(study)
    scales = {k: float(v) for k, v in study.user_attrs[storage.SCALES_ATTR].items()}
    context = build_context(definition, scales)
    rows = []
    for t in sorted(trials_of(url, name), key=lambda t: t.number)[:n]:
        cold = run_trial(context, weights_of(t))
        rows.append(
            {
                "trial": t.number,
                "warm_attempted": t.user_attrs["warm_start/attempted"],
                # How the trial's own solve started (cold, warm, gait, … →cold) and
                # whether it, or its cold re-solve, took the smoothed fallback.
                "start": storage.trial_start(t.user_attrs),
                "fallback": bool(t.user_attrs.get("solver/fallback", 0)),
                "cold_fallback": cold.fallback_used,
                "warm_s": t.user_attrs["solver/wall_time_s"],
                "warm_iterations": t.user_attrs["solver/iterations"],
                "cold_s": cold.wall_time_s,
                "cold_iterations": cold.iterations,
                "cold_class": cold.failure.name,
            }
        )
        print(f"cold re-solve of trial {t.number}: {cold.wall_time_s:.1f} s", flush=True)
    warm_s = statistics.median(r["warm_s"] for r in rows)
    cold_s = statistics.median(r["cold_s"] for r in rows)
    return {
        "rows": rows,
        "median_warm_s": warm_s,
        "median_cold_s": cold_s,
        "median_warm_iterations": statistics.median(r["warm_iterations"] for r in rows),
        "median_cold_iterations": statistics.median(r["cold_iterations"] for r in rows),
        "total_warm_s": sum(r["warm_s"] for r in rows),
        "total_cold_s": sum(r["cold_s"] for r in rows),
        "share_saved": 1.0 - sum(r["warm_s"] for r in rows) / sum(r["cold_s"] for r in rows),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mesh", type=int, default=50)
    parser.add_argument("--short", type=int, default=30, help="trials of the throughput runs")
    parser.add_argument("--cold", type=int, default=10, help="trials re-solved cold")
    parser.add_argument("--trials", type=int, default=200, help="trials of the full study")
    parser.add_argument("--json", default=None, help="write the results here")
    args = parser.parse_args(argv)
    results: dict[str, Any] = {"commit": git_commit(), "mesh": args.mesh, "criteria": CRITERIA}
    with tempfile.TemporaryDirectory(prefix="gaittune-bench-") as tmp:
        folder = Path(tmp)
        throughput = {}
        for workers in (1, 2):
            name = f"throughput-{workers}"
            url = f"sqlite:///{folder / name}.db"
            wall = tune(study_file(folder, name, args.mesh, args.short), url, workers)
            trials = trials_of(url, name)
            throughput[workers] = {
                "trials": len(trials),
                "wall_s": wall,
                "trials_per_hour": 3600.0 * len(trials) / wall,
                "classes": classes(trials),
                "starts": starts(trials),
                "memory": memory(trials),
            }
            print(json.dumps({f"{workers} worker(s)": throughput[workers]}, indent=1), flush=True)
        results["throughput"] = throughput
        results["speedup_2_workers"] = (
            throughput[2]["trials_per_hour"] / throughput[1]["trials_per_hour"]
        )
        results["warm_vs_cold"] = cold_comparison(
            f"sqlite:///{folder / 'throughput-2'}.db", "throughput-2", args.cold
        )
        print(json.dumps({"warm_vs_cold": results["warm_vs_cold"]}, indent=1), flush=True)
        name = f"full-{args.trials}"
        url = f"sqlite:///{folder / name}.db"
        wall = tune(study_file(folder, name, args.mesh, args.trials), url, 2)
        trials = trials_of(url, name)
        results["full_study"] = {
            "trials": len(trials),
            "workers": 2,
            "wall_s": wall,
            "wall_min": wall / 60.0,
            "classes": classes(trials),
            "starts": starts(trials),
            "best": best(trials),
            "memory": memory(trials),
        }
        print(json.dumps({"full_study": results["full_study"]}, indent=1), flush=True)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
