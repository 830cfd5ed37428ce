"""How many KKT factorisations an iteration costs, and where a solve's time goes.

IPOPT (Wächter & Biegler 2006, Math Program) factorises the KKT matrix once per trial of
its Hessian perturbation δ_w: first with δ_w = 0, then, while the inertia is wrong, with
δ_w growing from its last value. Under ``ProblemConfig.shift_first`` (the default) a
cold solve's first trial is already shifted (:func:`solver.assembly.with_inert_variable`);
``--unshifted`` solves with IPOPT's own correction. This script solves each criterion that
the tuner's ``cot``-led region is made of — ``cot`` alone, ``muscle_activity`` alone, ``tracking``
alone and Veerkamp et al.'s (2021, J Biomech) Table 3 combination normalised by the
``cot`` walk — cold from the reference walk, without the polish, with IPOPT writing its
detailed log to a file, and reads from that log the trial factorisations of every
iteration, how many iterations needed δ_w > 0 (under ``shift_first`` every iteration
after IPOPT's degeneracy test is shifted, so that count is then all of them), and IPOPT's
timing statistics (function
evaluations, the linear solver's factorisations and back-solves, the rest). It also
reads when each solve comes near feasibility and which of its steps IPOPT's
fraction-to-the-boundary rule cut short, and names, from the iterates, the variable that
ran into its bound in each such step (an excitation at its floor, a slack, ...).

If ``tracking`` (a least-squares objective) needs the perturbation as often as ``cot``,
the indefinite curvature comes from the constraints (the skeleton, the muscles, the
contact), not from ``cot``'s metabolic model or its per-distance normalisation; both
other criteria are solved again with the μ rule of an epigraph ``cot`` (monotone μ from
a small value), so that the rates compare under one rule.

Then ``cot`` alone with the half-cycle's duration fixed at the start's (the reference
walk's): its division by the stride length is then by a constant, so the iterations from
the same point show the per-distance normalisation's share. With ``--shifts``, ``cot``
alone is solved again with a constant δ̄ · λ_f · I added to the Hessian of the
Lagrangian (λ_f: IPOPT's objective factor, its objective scaling included, 0 in its
restoration phase) for each δ̄: the KKT conditions are the same (the solves may end at
other, nearby optima), but the first trial factorisation of an iteration is the shifted
one, which a large enough δ̄ makes fail less often — at the cost of a step further from
Newton's.

With ``--warm N``, the first N of ``benchmark_inner.py``'s ``cot``-led vectors (its seed
and draws) are solved warm, with each first μ of ``--warm-mu`` (under the adaptive warm
rule, its ceiling: adaptive μ sets μ itself): from the ``cot`` walk
(solved and polished as a study's source is), a start far from their optima, and from
the optimum of a neighbouring vector (each weight times exp(``--near-spread`` · N(0, 1)),
solved warm from the ``cot`` walk), a start near them as a tuner's nearest trial is.

    python studies/inertia.py --mesh 50 --metabolic bhargava2004_epigraph \\
        --shifts 1e-5,1e-4,1e-3 --json studies/results/inertia_epigraph.json
    python studies/inertia.py --mesh 50 --json studies/results/inertia_smoothed.json
    python studies/inertia.py --mesh 50 --metabolic bhargava2004_epigraph --warm 8 \\
        --warm-mu 1e-7,1e-6,1e-5 --json studies/results/inertia_warm_epigraph.json
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import statistics
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from benchmark_inner import add_metabolic_argument, cot_led_weights
from provenance import git_commit, header, write_summary
from records import table3_weights

from solver import guess as guesses
from solver.bounds import check_speed
from solver.config import POLISH_TOLERANCE
from solver.layout import DURATION
from solver.problem import BuiltProblem, Guess, ProblemConfig, get_problem, solve
from solver.solving import EPIGRAPH_COMPLEMENTARITY, EPIGRAPH_MU_INIT
from tuner.inner import targets
from tuner.normative import load_normative

#: An iteration line of IPOPT's log: its number (``r`` in the restoration phase), then
#: objective, inf_pr, inf_du, lg(μ), ‖d‖, lg(δ_w) (``-`` for none), α_du, α_pr with its
#: code letter, ls, and at the detailed print levels the line search's codes. Groups: the
#: number, ``r``, inf_pr, lg(μ), lg(δ_w), α_pr, its letter, ls.
ITERATION = re.compile(
    # IPOPT prints ``%4d%c%14.7e`` (no space after an ``r`` before a negative objective)
    # and ``α_pr`` with its code letter straight before ``%3d`` ls.
    r"^\s*(\d+)(r?)\s*\S+\s+(\S+)\s+\S+\s+(\S+)\s+\S+\s+(\S+)\s+\S+\s+"
    r"(\d\.\d+e[+-]\d+)([A-Za-z]?)\s*(\d+)(\s.*)?$"
)
#: A primal step shorter than this, taken at the line search's first trial, is one that
#: IPOPT's fraction-to-the-boundary rule cut (its first trial is the longest step that
#: keeps every variable and slack inside its bounds).
SHORT_STEP = 0.1
#: The primal infeasibility (IPOPT's inf_pr) below which a solve counts as near feasible.
NEAR_FEASIBLE = 1e-2
#: IPOPT's default ``tau_min``: the fraction-to-the-boundary rule keeps a variable at least
#: a fraction min(1 − τ_min, μ) of its distance from its bound (τ = max(τ_min, 1 − μ)).
TAU_MIN = 0.99
#: A variable left within this many times that fraction of its distance has run into
#: its bound in the step.
BOUND_REACHED = 2.0
FACTORISATIONS = re.compile(r"Number of trial factorizations performed:\s*(\d+)")
#: The IPOPT options of a cold solve where an epigraph ``cot`` weighs
#: (:meth:`solver.problem.BuiltProblem.solver`), for criteria solved without them.
COT_MU: tuple[tuple[str, str | float | int], ...] = (
    ("mu_strategy", "monotone"),
    ("mu_init", EPIGRAPH_MU_INIT["adaptive"]),
    ("compl_inf_tol", EPIGRAPH_COMPLEMENTARITY),
    ("bound_mult_init_method", "mu-based"),
)
#: IPOPT's timing statistics [s of CPU] kept, by the name it prints: the whole run, the
#: NLP's functions, the linear solves (factorisations and back-solves) and the back-solves.
TIMINGS = {
    "total": "OverallAlgorithm",
    "function_evaluations": "Function Evaluations",
    "linear_system_solves": "StdAugSystemSolverMultiSolve",
    "back_solves": "LinearSystemBackSolve",
}


def before_feasible(step: int, near: int | None) -> bool:
    """Whether ``step`` comes before the first near-feasible iterate ``near`` (all do
    where the solve never came near feasibility)."""
    return near is None or step < near


def read_log(text: str) -> dict[str, Any]:
    """Per-iteration figures from an IPOPT log written at ``file_print_level`` 6 with
    ``print_timing_statistics``.

    Returns
    -------
    dict
        ``iterations`` (the iteration lines but the start's, restoration included),
        ``restoration`` (the restoration phase's lines), ``perturbed`` (iterations with
        δ_w > 0), ``boundary_cut`` (iterations whose primal step the
        fraction-to-the-boundary rule cut below :data:`SHORT_STEP`: one line-search
        trial, α_pr below it), ``near_feasible_at`` (the first iteration outside the
        restoration phase with inf_pr below :data:`NEAR_FEASIBLE`, ``None`` if none),
        ``boundary_cut_before`` (those of the ``boundary_cut`` iterations before it),
        ``boundary_cut_steps`` (their numbers and μ), ``factorisations`` (trial
        factorisations in all), ``histogram`` (new KKT matrices by the trial
        factorisations each took: IPOPT counts them per matrix, which the restoration
        phase and a re-solve of a singular one add to, so their number exceeds the
        iterations slightly) and ``timings_s`` (:data:`TIMINGS`, CPU s).

    Raises
    ------
    ValueError
        A log without iteration lines or factorisation counts (not written at level 6).
    """
    lines = [m for m in map(ITERATION.match, text.splitlines()) if m]
    counts = [int(c) for c in FACTORISATIONS.findall(text)]
    if not lines or not counts:
        raise ValueError("the IPOPT log has no iteration lines or factorisation counts")
    timings = {}
    for key, name in TIMINGS.items():
        found = re.search(rf"^\s*{re.escape(name)}\.*:\s*([0-9.]+)", text, re.MULTILINE)
        if found:
            timings[key] = float(found.group(1))
    # Line 0 is the starting point: no step; an ``R`` line starts the restoration phase
    # without taking one.
    cut = [
        (int(m.group(1)), 10.0 ** float(m.group(4)))
        for m in lines[1:]
        if int(m.group(8)) == 1 and float(m.group(6)) < SHORT_STEP and m.group(7) != "R"
    ]
    near = next(
        (int(m.group(1)) for m in lines if not m.group(2) and float(m.group(3)) < NEAR_FEASIBLE),
        None,
    )
    return {
        "iterations": len(lines) - 1,
        "restoration": sum(bool(m.group(2)) for m in lines),
        "perturbed": sum(m.group(5) != "-" for m in lines),
        "boundary_cut": len(cut),
        "boundary_cut_steps": cut,
        "near_feasible_at": near,
        "boundary_cut_before": sum(before_feasible(k, near) for k, _ in cut),
        "factorisations": sum(counts),
        "histogram": dict(sorted(Counter(counts).items())),
        "timings_s": timings,
    }


class Iterates(ca.Callback):
    """IPOPT's primal iterates in the NLP's scaled variables, kept as CasADi's
    ``iteration_callback`` reports them (the start first)."""

    def __init__(self, n_x: int) -> None:
        ca.Callback.__init__(self)
        self.n_x = n_x
        self.x: list[np.ndarray] = []
        self.construct("iterates", {})

    def get_n_in(self) -> int:
        return int(ca.nlpsol_n_out())

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return str(ca.nlpsol_out(i))

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.n_x)
        return ca.Sparsity(0, 0)

    def eval(self, arg: Sequence[ca.DM]) -> list[int]:
        self.x.append(np.array(arg[0]).ravel())
        return [0]


def blocking_kinds(
    iterates: list[np.ndarray],
    lbx: np.ndarray,
    ubx: np.ndarray,
    names: list[str],
    steps: list[tuple[int, float]],
) -> list[str]:
    """What ran into a bound in each of ``steps`` (step k, from ``iterates[k − 1]`` to
    ``iterates[k]``, taken at barrier parameter μ): the variable whose distance to a bound
    shrank by the largest factor, where it was left within :data:`BOUND_REACHED` times the
    fraction-to-the-boundary rule's min(1 − :data:`TAU_MIN`, μ) of its distance, named by
    kind (its name's prefix: ``e`` an excitation, ``epi`` an epigraph slack, ...) and side
    (``"e lower"``); otherwise ``"row slack"`` (what cut the step is then the slack of an
    inequality row, which IPOPT keeps apart from the decision variables). Fixed variables
    are passed over.

    Raises
    ------
    ValueError
        A step beyond the iterates.
    """
    free = lbx < ubx
    kinds = []
    for k, mu in steps:
        if not 0 < k < len(iterates):
            raise ValueError(f"step {k} is beyond the {len(iterates)} iterates")
        before, after = iterates[k - 1], iterates[k]
        # Each bound's distance after the step over its distance before: [lower, upper].
        # Measured to the bounds as given: IPOPT relaxes each by about 1e-8 of itself
        # (bound_relax_factor), so a variable already inside that margin is passed over.
        ratio = np.full((2, before.size), np.inf)
        pairs = ((before - lbx, after - lbx), (ubx - before, ubx - after))
        for row, (d0, d1) in enumerate(pairs):
            ok = free & np.isfinite(d0) & (d0 > 0)
            ratio[row, ok] = d1[ok] / d0[ok]
        side, j = (int(i) for i in np.unravel_index(int(np.argmin(ratio)), ratio.shape))
        if ratio[side, j] < BOUND_REACHED * min(1.0 - TAU_MIN, mu):
            kinds.append(f"{names[j].split(':')[0]} {('lower', 'upper')[side]}")
        else:
            kinds.append("row slack")
    return kinds


def blocked_by(
    log: dict[str, Any], iterates: list[np.ndarray], problem: BuiltProblem
) -> dict[str, dict[str, int]] | None:
    """What the cut steps of a solve's log (:func:`read_log`) ran into
    (:func:`blocking_kinds`), counted before and after the solve came near feasibility;
    ``None`` where the iterates cannot be matched to the log's steps: leaving the
    restoration phase repeats an iterate in CasADi's callback."""
    if log["restoration"] or len(iterates) != log["iterations"] + 1:
        return None
    steps = log["boundary_cut_steps"]
    kinds = blocking_kinds(iterates, problem.lbx, problem.ubx, problem.variable_names(), steps)
    near = log["near_feasible_at"]
    return {
        phase: dict(
            Counter(
                kind
                for (k, _), kind in zip(steps, kinds, strict=True)
                if before_feasible(k, near) == (phase == "before")
            ).most_common()
        )
        for phase in ("before", "after")
    }


def shifted(hess: ca.Function, shift: float, n_w: int) -> ca.Function:
    """A ``hess_lag`` Function with δ̄ · λ_f added to the first ``n_w`` entries of its
    diagonal, the NLP's own variables (upper triangle, as IPOPT takes it); ``shift`` δ̄ in
    the NLP's scaled variables. An inert variable after them keeps its empty row, so that
    IPOPT still classes the Hessian as degenerate under ``shift_first``."""
    x, p, lam_f, lam_g = (
        ca.MX.sym(hess.name_in(i), hess.sparsity_in(i)) for i in range(hess.n_in())
    )
    rest = x.size1() - n_w
    eye = ca.diagcat(ca.MX.eye(n_w), ca.MX(rest, rest))
    h = hess(x, p, lam_f, lam_g) + lam_f * shift * eye
    return ca.Function(
        hess.name(), [x, p, lam_f, lam_g], [ca.triu(h)], hess.name_in(), hess.name_out()
    )


def shifts(text: str) -> list[float]:
    """``--shifts``: comma-separated Hessian shifts δ̄ ≥ 0."""
    values = [float(v) for v in text.split(",")]
    if any(not v >= 0 for v in values):
        raise ValueError(text)
    return values


def mus(text: str) -> list[float]:
    """``--warm-mu``: comma-separated first μ > 0, each once."""
    values = shifts(text)
    if any(v <= 0 for v in values) or len(set(values)) != len(values):
        raise ValueError(text)
    return values


def mu_option(parser: argparse.ArgumentParser, text: str, flag: str = "--mu") -> list[float]:
    """:func:`mus` of a script's ``flag``, or the parser's one-line error naming it."""
    try:
        return mus(text)
    except ValueError:
        parser.error(f"{flag}: comma-separated first μ > 0, each once: {text!r}")


def warm_rows(
    args: argparse.Namespace,
    config: ProblemConfig,
    solve_logged: Callable[..., dict[str, float]],
    rows: dict[str, dict[str, Any]],
    guess: Guess,
    speed: float,
    mean: np.ndarray,
    weight: np.ndarray,
) -> dict[str, Any]:
    """The ``--warm`` solves (labelled ``cot-led i, far|near, μ m``, logged by
    ``solve_logged`` into ``rows``) and, by start and first μ, how many converged, their
    median iterations, and over all their iterations the share of steps that the
    fraction-to-the-boundary rule cut, what those steps ran into (:func:`blocked_by`,
    summed), the share with δ_w > 0 and the factorisations per iteration (empty without
    ``--warm``).

    Raises
    ------
    RuntimeError
        The ``cot`` walk to start from did not converge.
    """
    if not args.warm:
        return {}
    sources = get_problem(dataclasses.replace(config, polish_tolerance=POLISH_TOLERANCE))
    cot = solve(sources, {"cot": 1.0}, guess, speed, mean, weight)
    if not cot.success:
        raise RuntimeError(f"the cot walk to start from did not converge: {cot.status}")
    far = guesses.from_solution(sources, cot)
    draws = np.random.default_rng([args.seed, 1])
    spread = np.random.default_rng([args.seed, 2])
    results: dict[str, list[dict[str, Any]]] = {}
    for i in range(args.warm):
        weights = cot_led_weights(draws, cot.criteria)
        factors = np.exp(args.near_spread * spread.standard_normal(len(weights)))
        neighbour = {k: v * float(f) for (k, v), f in zip(weights.items(), factors, strict=True)}
        near = solve(sources, neighbour, far, speed, mean, weight)
        starts = {"far": far}
        if near.success:
            starts["near"] = guesses.from_solution(sources, near)
        for where, start in starts.items():
            for mu in args.warm_mu:
                label = f"cot-led {i}, {where}, μ {mu:g}"
                solve_logged(label, weights, ipopt=(("mu_init", mu),), start=start)
                results.setdefault(f"{where}, μ {mu:g}", []).append(rows[label])
    summary = {}
    for key, runs in results.items():
        iterations = max(sum(r["iterations"] for r in runs), 1)
        blocked: Counter[str] = Counter()
        for r in runs:
            for phase in (r["blocked_by"] or {}).values():
                blocked.update(phase)
        summary[key] = {
            "converged": sum(r["success"] for r in runs),
            "of": len(runs),
            "median_iterations": statistics.median(r["iterations"] for r in runs),
            "boundary_cut_share": sum(r["boundary_cut"] for r in runs) / iterations,
            "blocked_by": dict(blocked.most_common()),
            "perturbed_share": sum(r["perturbed"] for r in runs) / iterations,
            "factorisations_per_iteration": sum(r["factorisations"] for r in runs) / iterations,
        }
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mesh", type=int, default=50)
    parser.add_argument("--speed", type=float, default=1.26, help="imposed speed [m/s]")
    add_metabolic_argument(parser)
    parser.add_argument(
        "--shifts",
        type=shifts,
        default=[],
        help="comma-separated Hessian shifts δ̄ for cot alone, e.g. 1e-5,1e-4,1e-3",
    )
    parser.add_argument("--warm", type=int, default=0, help="cot-led vectors solved warm")
    parser.add_argument(
        "--warm-mu",
        type=mus,
        default=[EPIGRAPH_MU_INIT["warm"]],
        help="comma-separated first μ of the warm solves (under the adaptive warm rule, "
        "the ceiling of μ)",
    )
    parser.add_argument(
        "--near-spread",
        type=float,
        default=0.3,
        help="a near start's weights: each times exp(spread · N(0, 1))",
    )
    parser.add_argument("--seed", type=int, default=0, help="benchmark_inner.py's --seed")
    parser.add_argument(
        "--unshifted",
        action="store_true",
        help="IPOPT's own inertia correction, unshifted first (ProblemConfig.shift_first off)",
    )
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    try:
        speed = check_speed(args.speed)
        config = ProblemConfig(
            intervals=args.mesh,
            metabolic_model=args.metabolic,
            polish_tolerance=None,
            retry=False,
            shift_first=not args.unshifted,
        )
    except ValueError as exc:
        parser.error(str(exc))

    commit = git_commit()
    # One NLP for every solve (the variants differ in IPOPT's options): its targets and
    # start are computed once.
    base = get_problem(config)
    mean, weight = targets(base, load_normative())
    guess = guesses.from_reference(base, speed)
    rows: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory() as tmp:

        def solve_logged(
            label: str,
            weights: dict[str, float],
            shift: float = 0.0,
            duration_s: float | None = None,
            ipopt: tuple[tuple[str, str | float | int], ...] = (),
            start: Guess = guess,
        ) -> dict[str, float]:
            log = Path(tmp) / f"{len(rows)}.txt"
            problem = get_problem(
                dataclasses.replace(
                    config,
                    ipopt_options=(
                        ("output_file", str(log)),
                        ("file_print_level", 6),
                        ("print_timing_statistics", "yes"),
                        *ipopt,
                    ),
                )
            )
            # Both sets of Functions IPOPT may be given: a cold attempt under shift_first
            # solves the NLP with the inert variable, whose iterates are one entry longer.
            given: dict[str, dict[str, Any]] = {}
            kept: dict[str, Iterates] = {}
            for name in ("derivatives", "inert_derivatives"):
                derivatives = dict(getattr(problem, name))
                kept[name] = Iterates(derivatives["grad_f"].size1_in(0))
                derivatives["iteration_callback"] = kept[name]
                if shift:
                    derivatives["hess_lag"] = shifted(
                        derivatives["hess_lag"], shift, problem.lbx.size
                    )
                given[name] = derivatives
            problem = dataclasses.replace(problem, **given, _solvers={})
            if duration_s is not None:
                at = problem.layout.head_names.index(DURATION)
                lbx, ubx = problem.lbx.copy(), problem.ubx.copy()
                lbx[at] = ubx[at] = duration_s
                problem = dataclasses.replace(problem, lbx=lbx, ubx=ubx)
            t0 = time.perf_counter()
            s = solve(problem, weights, start, speed, mean, weight)
            row = {
                "weights": weights,
                "hessian_shift": shift,
                "duration_fixed": duration_s is not None,
                "start_duration_s": start.duration_s,
                "duration_s": float(problem.layout.duration(s.variables)),
                "status": s.status,
                "success": s.success,
                "objective": s.objective,
                "wall_time_s": time.perf_counter() - t0,
                **read_log(log.read_text()),
            }
            row["ipopt_iterations"] = s.iterations
            # One attempt (no retry, no polish): one of the two NLPs was solved.
            solved = [it.x for it in kept.values() if it.x]
            if len(solved) != 1:
                raise AssertionError("expected the iterates of one IPOPT attempt")
            n_w = problem.lbx.size
            iterates = [x[:n_w] for x in solved[0]]
            row["blocked_by"] = blocked_by(row, iterates, problem)
            row["factorisations_per_iteration"] = row["factorisations"] / max(row["iterations"], 1)
            rows[label] = row
            t = row["timings_s"]
            print(
                f"{label:<20} {s.status:<18} it {row['iterations']:4d}  δ_w>0 in "
                f"{row['perturbed']:4d}  factorisations {row['factorisations']:4d} "
                f"({row['factorisations_per_iteration']:.2f}/it) {row['histogram']}  "
                f"steps cut below {SHORT_STEP:g} {row['boundary_cut']:4d} "
                f"({row['boundary_cut_before']} before inf_pr < {NEAR_FEASIBLE:g} at "
                f"{row['near_feasible_at']}; bounds {row['blocked_by']})  "
                f"CPU s: total {t.get('total', float('nan')):.1f}, functions "
                f"{t.get('function_evaluations', float('nan')):.1f}, linear solves "
                f"{t.get('linear_system_solves', float('nan')):.1f}",
                flush=True,
            )
            return dict(s.criteria)

        cot_walk = solve_logged("cot", {"cot": 1.0})
        for key in ("muscle_activity", "tracking"):
            solve_logged(key, {key: 1.0})
            # With the μ rule of a solve where an epigraph cot weighs, so that the rate
            # compares with cot's whatever the metabolic model.
            solve_logged(f"{key}, cot's μ", {key: 1.0}, ipopt=COT_MU)
        solve_logged("table 3 / cot_walk", table3_weights(cot_walk))
        for shift in args.shifts:
            solve_logged(f"cot, shift {shift:g}", {"cot": 1.0}, shift)
        # The per-distance normalisation's share: T fixed at the start's, so that cot's
        # division by the stride is by a constant and the start is the same point.
        solve_logged("cot, T fixed", {"cot": 1.0}, duration_s=rows["cot"]["start_duration_s"])
        warm = warm_rows(args, config, solve_logged, rows, guess, speed, mean, weight)

    summary = {
        **header(commit),
        "mesh": args.mesh,
        "speed_m_s": speed,
        "metabolic_model": args.metabolic,
        "shift_first": config.shift_first,
        "solves": rows,
        "warm": warm,
    }
    if args.json:
        write_summary(args.json, summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
