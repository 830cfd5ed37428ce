"""Benchmark of the inner solver: convergence, wall time and iterations, memory.

On one process, at 1.2 m/s (``--speed``): every single criterion alone
(``knee_ligament`` excepted, as in the paper), then seeded random weight vectors, each
weight log-uniform over 1e-2…1e2 times the inverse of its criterion's value when
optimised alone (the tuner's search box), solved cold (default guess) and warm (with its
IPOPT multipliers, from the solved gait that scores best under the new weights — of the
single criteria and the vectors solved so far —, as the tuner will). Then the region
where gaits agree with normative data: Veerkamp et al.'s (2021, J Biomech) Table 3
combination (impact 1.0, head_stability 1.5, cot 5.0, muscle_activity 0.10, each divided
by its value in the ``cot``-alone walk; knee_ligament 0.25 absolute), cold, and seeded
``cot``-led vectors normalised as Table 3 is (by each criterion's value in the
``cot``-alone walk): ``cot`` takes a share uniform over 0.5…1 of the normalised total
and the other criteria split the rest in proportion to log-uniform draws over 1e-2…1e2;
solved cold and warm as the random ones. Prints convergence rate, median and max wall
time and iterations of each set, cold and warm, and the peak resident memory.

    python studies/benchmark_inner.py --mesh 50 --vectors 20 --cot-led 10 [--json FILE]
    python studies/benchmark_inner.py --vectors 0 --cot-led 8 --metabolic bhargava2004_huber
    python studies/benchmark_inner.py --vectors 10 --cot-led 8 --both-warm   # warm strategies
    python studies/benchmark_inner.py --vectors 0 --cot-led 8 --metabolic bhargava2004
    python studies/benchmark_inner.py --vectors 0 --cot-led 8 --speed 1.26   # the tuner's speed
    python studies/benchmark_inner.py --vectors 0 --cot-led 8 --beside mumps_scaling=0
    python studies/benchmark_inner.py --vectors 6 --cot-led 24 --beside-unshifted
    python studies/benchmark_inner.py --vectors 6 --cot-led 8 --gait-start   # no multipliers
    python studies/benchmark_inner.py --only-moco --json FILE   # Moco's prediction, ~1 h

With an epigraph ``cot`` (:data:`solver.metabolics.EPIGRAPH_MODELS`: a slack per muscle
and point above the exact switches' floors), each solve where ``cot`` weighs also
records how far the slacks are from max(E, 0, m · 1 W/kg + Ẇ) and the ``cot`` of the
slacks beside the reported (smoothed) one.

A figure for a machine is a median over solves measured side by side in one run; compare
peers (another commit, another machine) by running this script on each. With ``--beside
NAME=VALUE`` every solve of the vectors and Table 3 is solved again at once with those
IPOPT options too, from the same start (recorded as start ``cold*`` or ``warm*``), and the
summary gives the medians of the paired ratios (beside over default): each compares two
solves run one after the other, not two runs that may be many minutes apart on a machine
whose speed drifts. ``--beside-unshifted`` does the same for the cold solves with IPOPT's
own inertia correction, which factorises the unshifted KKT matrix first in every
iteration (``ProblemConfig.shift_first`` off; warm starts use it either way, so they are
not solved twice). With ``--gait-start`` every warm start that keeps
multipliers is solved again from the same gait without them (start ``gait``, as the tuner solves a
``gait`` start: the cold strategy from that point, no retry), and ``gait_over_warm`` gives
the paired ratios.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from provenance import git_commit, header, write_summary
from records import table3_weights

from solver import guess as guesses
from solver.bounds import check_speed
from solver.criteria import ACTUATOR_EFFICIENCY, SMOOTH_ABS, smooth_abs
from solver.metabolics import METABOLIC_MODELS
from solver.problem import (
    MUMPS_MEM_PERCENT,
    BuiltProblem,
    Guess,
    ProblemConfig,
    evaluate_points,
    get_problem,
    solve,
)
from solver.solution import GaitSolution
from solver.solving import epigraph_floor, takes_multipliers
from solver.transcription import SCHEMES
from tuner.inner import targets
from tuner.normative import load_normative

SINGLE = ("cot", "muscle_activity", "head_stability", "impact", "tracking")
RANDOM_CRITERIA = ("cot", "muscle_activity", "head_stability", "impact", "knee_ligament")
SPEED = 1.2


@dataclass(frozen=True)
class Run:
    label: str
    start: str
    success: bool
    status: str
    iterations: int
    wall_time_s: float
    objective: float
    walk: bool
    cot: float
    #: An epigraph ``cot`` that weighs: ``cot`` with the slacks in place of the rates, and
    #: the largest |t − max(E, 0, m · 1 W/kg + Ẇ)| over muscles and points [W].
    cot_slacks: float | None = None
    slack_gap_w: float | None = None
    #: IPOPT's runs of the solve (its first attempt, a retry, the polish), in order.
    attempts: tuple[dict[str, Any], ...] = ()
    #: The process's minor page faults and system CPU time [s] during the solve.
    page_faults: int | None = None
    system_time_s: float | None = None


def cot_led_weights(rng: np.random.Generator, scale: dict[str, float]) -> dict[str, float]:
    """A ``cot``-led weight vector: ``cot``'s normalised weight (weight × ``scale``) is a
    share uniform over 0.5…1 of the normalised total; the other criteria of
    :data:`RANDOM_CRITERIA` split the rest in proportion to log-uniform draws over
    1e-2…1e2. Returns the weights in the NLP's units (normalised weight / ``scale``, each
    criterion's normalising value: a walk's criteria, other keys passed over)."""
    others = [k for k in RANDOM_CRITERIA if k != "cot"]
    draws = {k: 10.0 ** rng.uniform(-2, 2) for k in others}
    share = rng.uniform(0.5, 1.0)
    normalised = {k: (1.0 - share) * d / sum(draws.values()) for k, d in draws.items()}
    normalised["cot"] = share
    return {k: float(v / scale[k]) for k, v in normalised.items()}


def cot_led_draws(cot_walk: dict[str, float], n: int, seed: int = 0) -> list[dict[str, float]]:
    """The benchmark's first ``n`` cot-led vectors (:func:`cot_led_weights`), normalised by
    the ``cot`` walk's criteria, from ``seed``'s own stream (the random set's does not
    move them)."""
    rng = np.random.default_rng([seed, 1])
    return [cot_led_weights(rng, cot_walk) for _ in range(n)]


def ipopt_options(
    pairs: list[str], flag: str = "--ipopt"
) -> tuple[tuple[str, str | float | int], ...]:
    """IPOPT options from ``NAME=VALUE`` strings; a number's value is passed as one.

    Raises
    ------
    ValueError
        For a string without ``=``, with an empty name, or a name given twice.
    """
    options: list[tuple[str, str | float | int]] = []
    for pair in pairs:
        name, sep, value = pair.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"{flag} wants NAME=VALUE, got {pair!r}")
        number: str | float | int = value
        for kind in (int, float):
            try:
                number = kind(value)
                break
            except ValueError:
                continue
        if any(known == name.strip() for known, _ in options):
            raise ValueError(f"{flag}: each option once, {name.strip()!r} given twice")
        options.append((name.strip(), number))
    return tuple(options)


def refuse_bad_options(parser: argparse.ArgumentParser, built: BuiltProblem, flag: str) -> None:
    """Build ``built``'s cold solver, where CasADi checks the options' names and IPOPT
    their values, before any solve: a refusal is ``parser``'s one-line error naming
    ``flag``."""
    try:
        built.solver("adaptive")
    except ValueError as exc:
        parser.error(f"{flag}: {exc}")


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def epigraph_check(problem: BuiltProblem, s: GaitSolution) -> tuple[float, float] | None:
    """For an epigraph ``cot`` that weighs in ``s``: (``cot`` of the slacks [J/(kg·m)], the
    largest |t − max(E, 0, m · 1 W/kg + Ẇ)| over muscles and points [W]); else ``None``."""
    rows = problem.layout.epigraph_rows
    if not rows or not s.weights.get("cot"):
        return None
    _, speed, x, u = problem.unpack(s.variables, s.cycle.speed_m_s)
    out = evaluate_points(problem, x, u)
    top = epigraph_floor(problem, x, u)
    slacks = u[rows]
    actuators = smooth_abs(out["actuator_power"], SMOOTH_ABS["cot"]) / ACTUATOR_EFFICIENCY
    rate = (slacks.sum(axis=0) + actuators.sum(axis=0)) / problem.model.mass
    cot = float(rate @ problem.transcription.quadrature) / speed
    return cot, float(np.max(np.abs(slacks - top)))


def solved(
    label: str,
    start: str,
    problem: BuiltProblem,
    weights: dict[str, float],
    guess: Guess,
    speed: float,
    target: tuple[np.ndarray, np.ndarray],
    runs: list[Run],
) -> GaitSolution:
    """Solve ``weights`` from ``guess`` (tracking ``target``: mean and weight) and
    :func:`record` the solve, with the page faults and system time it took."""
    before = resource.getrusage(resource.RUSAGE_SELF)
    s = solve(problem, weights, guess, speed, *target)
    after = resource.getrusage(resource.RUSAGE_SELF)
    usage = (after.ru_minflt - before.ru_minflt, after.ru_stime - before.ru_stime)
    record(label, start, s, runs, problem, usage)
    return s


def record(
    label: str,
    start: str,
    s: GaitSolution,
    runs: list[Run],
    problem: BuiltProblem,
    usage: tuple[int, float],
) -> None:
    """Keep and print one solve; ``usage``: its minor page faults and system time [s]."""
    check = epigraph_check(problem, s)
    runs.append(
        Run(
            label,
            start,
            s.success,
            s.status,
            s.iterations,
            s.wall_time_s,
            s.objective,
            s.is_walk(),
            s.criteria["cot"],
            cot_slacks=None if check is None else check[0],
            slack_gap_w=None if check is None else check[1],
            attempts=tuple(dataclasses.asdict(a) for a in s.attempts),
            page_faults=usage[0],
            system_time_s=usage[1],
        )
    )
    slack = "" if check is None else f"  cot(t) {check[0]:.5f}  |t - max| {check[1]:.1e} W"
    print(
        f"{label:<34} {start:<5} {s.status:<28} it {s.iterations:5d}  {s.wall_time_s:7.1f} s  "
        f"RSS {peak_rss_mib():6.0f} MiB  obj {s.objective:.6g}  cot {s.criteria['cot']:.5f}"
        f"{slack}  ({'; '.join(f'{a.strategy} {a.iterations}' for a in s.attempts)})",
        flush=True,
    )


def without_multipliers(guess: Guess) -> Guess:
    """``guess``'s point without its IPOPT multipliers: a cold start from it (what the
    tuner calls a ``gait`` start)."""
    return dataclasses.replace(guess, lam_x=None, lam_g=None)


def paired_ratios(runs: list[Run], start: str, other: str | None = None) -> dict[str, float]:
    """Medians over the vectors solved both ways, converged both times (in one iteration
    or more), of ``other``'s (default ``start*``) over ``start``'s wall time, iterations
    and time per iteration (the two solves of a vector matched by its label)."""
    other = other or f"{start}*"
    counted = [r for r in runs if r.success and r.iterations > 0]
    base = {r.label: r for r in counted if r.start == start}
    pairs = [(base[r.label], r) for r in counted if r.start == other and r.label in base]
    if not pairs:
        return {}
    return {
        "pairs": len(pairs),
        "median_time_ratio": statistics.median(b.wall_time_s / a.wall_time_s for a, b in pairs),
        "median_iteration_ratio": statistics.median(b.iterations / a.iterations for a, b in pairs),
        "median_time_per_iteration_ratio": statistics.median(
            (b.wall_time_s / b.iterations) / (a.wall_time_s / a.iterations) for a, b in pairs
        ),
    }


def summarise(runs: list[Run], start: str) -> dict[str, Any]:
    sel = [r for r in runs if r.start == start]
    if not sel:
        return {}
    ok = [r for r in sel if r.success]
    times = [r.wall_time_s for r in sel]
    its = [r.iterations for r in sel]
    return {
        "solves": len(sel),
        "converged": len(ok),
        "walks": sum(r.walk for r in sel),
        "median_s": statistics.median(times),
        "max_s": max(times),
        "median_iterations": statistics.median(its),
        "max_iterations": max(its),
        "median_page_faults": median_of([r.page_faults for r in sel]),
        "median_system_time_s": median_of([r.system_time_s for r in sel]),
    }


def median_of(values: list[int | None] | list[float | None]) -> float | None:
    """The median of the values measured (``None`` where none was)."""
    known = [v for v in values if v is not None]
    return statistics.median(known) if known else None


def moco_comparison(mesh: int) -> dict[str, Any]:
    """Moco's example prediction and ours, equivalent effort problem, same guess, one core.

    Ours: ``muscle_activity`` (activations squared; Moco's effort is controls cubed) from
    the reference walk. The ratio is Moco's wall time over ours.
    """
    import tempfile

    from solver.export import write_states
    from solver.node import node_layout
    from solver.opensim_oracle.client import run_oracle

    problem = get_problem(ProblemConfig(intervals=mesh))
    start = guesses.from_reference(problem, SPEED)
    ours = solve(problem, {"muscle_activity": 1.0}, start, SPEED)
    osim = Path(__file__).resolve().parents[1] / "solver" / "models" / "2D_gait.osim"
    x = node_layout(problem.model).states(start.states)
    with tempfile.TemporaryDirectory() as tmp:
        half = write_states(
            problem.model,
            problem.transcription.tau * start.duration_s,
            x["q"].T,
            x["qdot"].T,
            x["a"].T,
            Path(tmp) / "guess.sto",
        )
        moco = run_oracle(
            "moco_predict",
            {"osim": str(osim), "guess_sto": str(half), "intervals": mesh, "threads": 1},
        )
    result = {
        "ours_s": ours.wall_time_s,
        "ours_iterations": ours.iterations,
        "ours_success": ours.success,
        "moco_s": float(moco["wall_time_s"]),
        "moco_iterations": int(moco["iterations"]),
        "moco_success": bool(moco["success"]),
    }
    result["ratio"] = result["moco_s"] / result["ours_s"]
    return result


def add_scheme_argument(parser: argparse.ArgumentParser) -> None:
    """``--scheme``: the transcription, the solver's default unless given."""
    parser.add_argument(
        "--scheme",
        default=ProblemConfig().scheme,
        choices=SCHEMES,
        help="the transcription (default: %(default)s)",
    )


def add_metabolic_argument(parser: argparse.ArgumentParser) -> None:
    """``--metabolic``: ``cot``'s metabolic model, the solver's default unless given."""
    parser.add_argument(
        "--metabolic",
        default=ProblemConfig().metabolic_model,
        choices=sorted(METABOLIC_MODELS),
        help="cot's metabolic model (default: %(default)s)",
    )


def checked_json(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse a ``--json`` that is a folder or in a missing one, with one line and
    argparse's exit code, before any solve (not after a long run, losing it)."""
    if args.json and (Path(args.json).is_dir() or not Path(args.json).parent.is_dir()):
        parser.error(f"--json: {args.json} is a folder or its folder does not exist")


def checked_speed_and_json(parser: argparse.ArgumentParser, args: argparse.Namespace) -> float:
    """The ``--speed`` [m/s] the solver takes; a speed it refuses, or a bad ``--json``
    (:func:`checked_json`), refused with one line and argparse's exit code."""
    checked_json(parser, args)
    try:
        return check_speed(args.speed)
    except ValueError as exc:
        parser.error(f"--speed: {exc}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mesh", type=int, default=50)
    add_scheme_argument(parser)
    parser.add_argument("--vectors", type=int, default=20)
    parser.add_argument("--cot-led", type=int, default=10, help="cot-led weight vectors")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--speed",
        type=float,
        default=SPEED,
        help="imposed speed [m/s] (default %(default)s; the normative set's is 1.2602)",
    )
    parser.add_argument("--json", default=None, help="write the runs and summary to this file")
    parser.add_argument(
        "--moco",
        action="store_true",
        help="also solve Moco's 2-D predictive walking problem (needs the opensim extra; ~1 h)",
    )
    parser.add_argument("--only-moco", action="store_true", help="just the Moco comparison")
    add_metabolic_argument(parser)
    parser.add_argument(
        "--warm-to-polish",
        action="store_true",
        help="warm starts solve straight to the polish tolerance (ProblemConfig.warm_to_polish)",
    )
    parser.add_argument(
        "--both-warm",
        action="store_true",
        help="also solve each warm start with the other warm strategy, from the same start "
        "(recorded as start 'warm*')",
    )
    parser.add_argument(
        "--gait-start",
        action="store_true",
        help="also solve each warm start that keeps multipliers from the same gait without "
        "them (a cold start from that point without a retry, as the tuner solves a 'gait' "
        "start; recorded as start 'gait')",
    )
    parser.add_argument(
        "--ipopt",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="an IPOPT option over the defaults (repeatable), e.g. mu_strategy=monotone",
    )
    parser.add_argument(
        "--beside",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="solve every vector again with this IPOPT option too, side by side "
        "(repeatable; recorded as start 'cold*' or 'warm*')",
    )
    parser.add_argument(
        "--beside-unshifted",
        action="store_true",
        help="solve every vector's cold start again with IPOPT's unshifted first "
        "factorisation (ProblemConfig.shift_first off), side by side (recorded as 'cold*')",
    )
    args = parser.parse_args(argv)
    if (args.moco or args.only_moco) and args.speed != SPEED:
        parser.error(f"--speed: the Moco comparison walks at its example's {SPEED} m/s")
    if (args.moco or args.only_moco) and args.scheme != ProblemConfig().scheme:
        parser.error(
            f"--scheme: the Moco comparison solves with the {ProblemConfig().scheme} scheme"
        )
    if args.beside and args.beside_unshifted:
        parser.error(
            "--beside and --beside-unshifted both record their solves as 'cold*': pick one"
        )
    if (args.beside or args.beside_unshifted) and args.both_warm:
        parser.error(
            "--beside (or --beside-unshifted) and --both-warm each solve again with settings "
            "of their own: pick one"
        )
    try:
        ipopt = ipopt_options(args.ipopt)
        beside = ipopt_options(args.beside, "--beside")
    except ValueError as exc:
        parser.error(str(exc))

    speed = checked_speed_and_json(parser, args)
    commit = git_commit()
    if args.only_moco:
        result = {**header(commit), "mesh": args.mesh, "moco": moco_comparison(args.mesh)}
        print(json.dumps(result, indent=1))
        if args.json:
            write_summary(Path(args.json), result)
        return 0
    normative = load_normative()
    t0 = time.perf_counter()
    problem = get_problem(
        ProblemConfig(
            intervals=args.mesh,
            scheme=args.scheme,
            metabolic_model=args.metabolic,
            ipopt_options=ipopt,
            warm_to_polish=args.warm_to_polish,
        )
    )
    # The same NLP with the other warm strategy or the --beside options (no rebuild), for
    # side-by-side solves.
    other = problem
    if args.both_warm:
        other = get_problem(
            dataclasses.replace(problem.config, warm_to_polish=not problem.config.warm_to_polish)
        )
    if beside:
        other = get_problem(dataclasses.replace(problem.config, ipopt_options=ipopt + beside))
    if args.beside_unshifted:
        other = get_problem(dataclasses.replace(problem.config, shift_first=False))
    side = bool(beside) or args.beside_unshifted
    # Under --beside-unshifted a warm start is shifted as the default's is (not at all,
    # solver.solving.SHIFTED_STRATEGIES): the same solve, not solved again.
    shifts_differ = other.shifted("warm") != problem.shifted("warm")
    warm_differs = args.both_warm or bool(beside) or shifts_differ
    # The tuner's gait start: no retry (a study falls back to the reference walk).
    gait = None
    if args.gait_start:
        gait = get_problem(dataclasses.replace(problem.config, retry=False))
    for built, flag in ((problem, "--ipopt"), (other, "--beside")):
        refuse_bad_options(parser, built, flag)

    print(
        f"built {args.mesh} intervals ({args.scheme}) in {time.perf_counter() - t0:.1f} s; "
        f"{problem.lbx.size} variables, {problem.lbg.size} constraints",
        flush=True,
    )
    target = targets(problem, normative)
    default = guesses.from_reference(problem, speed)
    runs: list[Run] = []

    alone: dict[str, GaitSolution] = {}
    for key in SINGLE:
        s = solved(f"alone {key}", "cold", problem, {key: 1.0}, default, speed, target, runs)
        alone[key] = s
    scale = {k: alone[k].criteria[k] for k in RANDOM_CRITERIA if k in alone}
    knee = alone["cot"].criteria["knee_ligament"]
    scale["knee_ligament"] = knee if knee > 0 else 1.0

    rng = np.random.default_rng(args.seed)
    pool = [s for s in alone.values() if s.success]

    def cold_and_warm(label: str, w: dict[str, float]) -> None:
        cold = solved(label, "cold", problem, w, default, speed, target, runs)
        if side:
            solved(label, "cold*", other, w, default, speed, target, runs)
        seed = guesses.closest_solution(pool, w)
        start = guesses.from_solution(problem, seed)
        warm = solved(label, "warm", problem, w, start, speed, target, runs)
        if warm_differs:
            solved(label, "warm*", other, w, start, speed, target, runs)
        # Only where the warm start keeps multipliers: else it is a gait start already.
        if gait is not None and takes_multipliers(problem, w, start):
            solved(label, "gait", gait, w, without_multipliers(start), speed, target, runs)
        # Only the default strategy's solves seed later ones: the sequence stays the same.
        pool.extend(s for s in (cold, warm) if s.success)

    for i in range(args.vectors):
        w = {k: float(10.0 ** rng.uniform(-2, 2) / scale[k]) for k in RANDOM_CRITERIA}
        cold_and_warm(f"random {i:2d}", w)

    cot_walk = alone["cot"].criteria
    table3 = table3_weights(cot_walk)
    solved("table 3 / cot_walk", "cold", problem, table3, default, speed, target, runs)
    if side:
        solved("table 3 / cot_walk", "cold*", other, table3, default, speed, target, runs)
    for i, w in enumerate(cot_led_draws(cot_walk, args.cot_led, args.seed)):
        cold_and_warm(f"cot-led {i:2d}", w)

    led = [r for r in runs if r.label.startswith("cot-led")]
    rnd = [r for r in runs if r.label.startswith("random")]
    summary = {
        **header(commit),
        "mesh": args.mesh,
        "speed_m_s": speed,
        "scheme": args.scheme,
        "metabolic_model": args.metabolic,
        "ipopt_options": dict(ipopt),
        "beside_options": dict(beside),
        "shift_first": problem.config.shift_first,
        "beside_unshifted": args.beside_unshifted,
        # The project's default, under the options above.
        "mumps_mem_percent": MUMPS_MEM_PERCENT,
        "single_criteria": {
            k: {
                "success": s.success,
                "iterations": s.iterations,
                "wall_time_s": s.wall_time_s,
                "objective": s.objective,
                "cot": s.criteria["cot"],
            }
            for k, s in alone.items()
        },
        "random_cold": summarise(rnd, "cold"),
        "random_warm": summarise(rnd, "warm"),
        "table3_cot_walk": next(
            {
                "success": r.success,
                "iterations": r.iterations,
                "wall_time_s": r.wall_time_s,
                "objective": r.objective,
                "cot": r.cot,
            }
            for r in runs
            if r.label.startswith("table 3")
        ),
        "cot_led_cold": summarise(led, "cold"),
        "cot_led_warm": summarise(led, "warm"),
        "warm_to_polish": args.warm_to_polish,
        "gait_start": args.gait_start,
        # The other warm strategy (--both-warm), the --beside options or IPOPT's unshifted
        # first factorisation (--beside-unshifted), side by side.
        "random_warm_other": summarise(rnd, "warm*"),
        "cot_led_warm_other": summarise(led, "warm*"),
        "random_cold_other": summarise(rnd, "cold*"),
        "cot_led_cold_other": summarise(led, "cold*"),
        "table3_cold_other": summarise([r for r in runs if r.label.startswith("table 3")], "cold*"),
        # --gait-start: the warm starts' gaits without their multipliers.
        "random_gait": summarise(rnd, "gait"),
        "cot_led_gait": summarise(led, "gait"),
        "gait_over_warm": {
            name: paired_ratios(sel, "warm", "gait")
            for name, sel in (("random", rnd), ("cot_led", led))
        },
        "paired_ratios": {
            f"{name}_{start}": paired_ratios(sel, start)
            for name, sel in (("random", rnd), ("cot_led", led))
            for start in ("cold", "warm")
        },
        "all_cold": summarise(runs, "cold"),
        "peak_rss_mib": peak_rss_mib(),
    }
    if args.moco:
        summary["moco"] = moco_comparison(args.mesh)
    print(json.dumps(summary, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"summary": summary, "runs": [r.__dict__ for r in runs]}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
