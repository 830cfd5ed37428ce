"""The ``gaittune`` command line.

Each command's work lives in its own module and is imported only when the command runs,
so that ``gaittune --help`` is instant and OpenSim, CasADi and the tuner are loaded only
by the commands that need them.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Callable, Sequence


def _run_model_import(args: argparse.Namespace) -> int:
    from solver.importer import cli_import

    return cli_import(args)


def _run_check_model(args: argparse.Namespace) -> int:
    from solver.check import cli_check_model

    return cli_check_model(args)


def _run_evaluate(args: argparse.Namespace) -> int:
    from tuner.evaluation import cli_evaluate

    return cli_evaluate(args)


def _run_solve(args: argparse.Namespace) -> int:
    from tuner.inner import cli_solve

    return cli_solve(args)


def _run_validate(args: argparse.Namespace) -> int:
    from tuner.inner import cli_validate

    return cli_validate(args)


def _run_tune(args: argparse.Namespace) -> int:
    from tuner.worker import cli_tune

    return cli_tune(args)


def _run_worker(args: argparse.Namespace) -> int:
    from tuner.worker import cli_worker

    return cli_worker(args)


def _run_report(args: argparse.Namespace) -> int:
    from tuner.report import cli_report

    return cli_report(args)


def _run_dashboard(args: argparse.Namespace) -> int:
    from tuner.report import cli_dashboard

    return cli_dashboard(args)


def _run_serve(args: argparse.Namespace) -> int:
    from api.serve import cli_serve

    return cli_serve(args)


# Kept here, not imported from tuner.storage, so that `gaittune --help` stays instant (a
# test keeps them equal to tuner.storage's).
DEFAULT_STORAGE = "sqlite:///gaittune.db"
HEARTBEAT_INTERVAL_S = 10
GRACE_PERIOD_S = 60
STORAGE_ENV = "GAITTUNE_STORAGE"
#: The artifact folder of the service's studies and of the dashboard, when not given.
ARTIFACTS_ENV = "GAITTUNE_ARTIFACTS"


def _storage_options(parser: argparse.ArgumentParser, *, heartbeat: bool = True) -> None:
    parser.add_argument(
        "--storage",
        default=os.environ.get(STORAGE_ENV, DEFAULT_STORAGE),
        help="sqlite:///FILE.db, postgresql://…, or a journal FILE "
        f"(default ${STORAGE_ENV}, else {DEFAULT_STORAGE})",
    )
    if heartbeat:
        parser.add_argument(
            "--heartbeat-interval",
            type=int,
            default=HEARTBEAT_INTERVAL_S,
            help=f"seconds between heartbeats (default {HEARTBEAT_INTERVAL_S})",
        )
        parser.add_argument(
            "--grace-period",
            type=int,
            default=GRACE_PERIOD_S,
            help="seconds without a heartbeat before a trial is stale and retried "
            f"(default {GRACE_PERIOD_S})",
        )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gaittune",
        description="Tune predictive gait simulations against normative gait data.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    model = commands.add_parser("model", help="model files").add_subparsers(
        dest="model_command", required=True, metavar="SUBCOMMAND"
    )
    imp = model.add_parser("import", help="import a planar OpenSim model (needs opensim)")
    imp.add_argument("osim", help="the .osim file")
    imp.add_argument("-o", "--output", default=None, help="model file to write (.json)")
    imp.add_argument(
        "--grid", type=int, default=None, help="grid points per crossed coordinate in the fits"
    )
    imp.add_argument(
        "--lock",
        action="append",
        default=[],
        metavar="COORDINATE",
        help="lock a pin joint's coordinate at 0 (its child merges into its parent); repeatable",
    )
    imp.set_defaults(run=_run_model_import)

    check = commands.add_parser("check", help="cross-checks").add_subparsers(
        dest="check_command", required=True, metavar="SUBCOMMAND"
    )
    chk = check.add_parser("model", help="compare the project's model with OpenSim's")
    chk.add_argument("--states", type=int, default=200, help="random states (default 200)")
    chk.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    chk.add_argument("--json", action="store_true", help="print the rows as JSON")
    chk.add_argument("--model", default=None, help="project model file (default: built in)")
    chk.add_argument("--osim", default=None, help="OpenSim model (default: built in)")
    chk.set_defaults(run=_run_check_model)

    sol = commands.add_parser("solve", help="predict a gait for one set of weights")
    sol.add_argument("--weights", default="cot=1", help="criterion=weight,… (default cot=1)")
    sol.add_argument("--mesh", type=int, default=50, help="mesh intervals (default 50)")
    sol.add_argument(
        "--scheme", default="trapezoidal", help="trapezoidal | hermite_simpson | radau2 | radau3"
    )
    sol.add_argument("--speed", default="1.2", help="imposed speed [m/s] or 'free'")
    sol.add_argument(
        "--guess", default="reference", help="reference | normative | tracking | SOLUTION.npz"
    )
    sol.add_argument("--normative", default=None, help="normative set (guess, tracking)")
    sol.add_argument(
        "--model",
        default="gait2d",
        help="built-in model (gait2d, gait2d_locked_lumbar, gait2d_toes, gait2d_achilles, "
        "gait2d_achilles_locked_lumbar) or model file (default gait2d)",
    )
    sol.add_argument("--out", default="out", help="output folder (default ./out)")
    sol.add_argument("--json", action="store_true", help="print the summary as JSON")
    sol.set_defaults(run=_run_solve)

    val = commands.add_parser("validate", help="forward-integrate solutions (transcription error)")
    val.add_argument("--mesh", default="25,50,100", help="mesh intervals, comma-separated")
    # The problem of the validation's source (Ackermann and van den Bogert's group, eq. 4)
    # with w = 1: tracking plus activations squared.
    val.add_argument("--weights", default="tracking=1,muscle_activity=1", help="criterion=weight,…")
    val.add_argument(
        "--scheme",
        default="trapezoidal,hermite_simpson",
        help="schemes, comma-separated (trapezoidal, hermite_simpson, radau2, radau3)",
    )
    val.add_argument("--speed", type=float, default=1.2, help="imposed speed [m/s]")
    # Tighter than a solve's default (1e-4), so that the difference measures the
    # transcription rather than where IPOPT stopped.
    val.add_argument(
        "--constraint-tolerance",
        type=float,
        default=1e-6,
        help="largest scaled constraint violation of the solutions (default 1e-6)",
    )
    val.add_argument(
        "--max-iterations", type=int, default=2000, help="IPOPT iterations per solve (2000)"
    )
    val.add_argument(
        "--refine",
        action="store_true",
        help="also solve each mesh again with its nodes moved to spread the local error evenly",
    )
    val.add_argument("--normative", default=None, help="normative set (guess)")
    val.add_argument("--json", action="store_true", help="also print the rows as JSON")
    val.set_defaults(run=_run_validate)

    ev = commands.add_parser("evaluate", help="score a gait against normative data")
    ev.add_argument("solution", help="a saved gait cycle or solution")
    ev.add_argument("--normative", default=None, help="normative set name or CSV file")
    ev.add_argument("--plot", default=None, help="write a figure (.png or .svg)")
    ev.add_argument("--json", action="store_true", help="print the metrics as JSON")
    ev.set_defaults(run=_run_evaluate)

    tune = commands.add_parser("tune", help="create or resume a study and run its workers")
    tune.add_argument("study", help="the study definition (YAML)")
    tune.add_argument("--trials", type=int, default=None, help="trial budget (overrides the file)")
    tune.add_argument(
        "--workers",
        type=int,
        default=1,
        help="worker processes (default 1; 0: prepare the study for workers started elsewhere)",
    )
    tune.add_argument(
        "--artifacts", default=None, help="artifact folder (default: beside the storage file)"
    )
    _storage_options(tune)
    tune.set_defaults(run=_run_tune)

    work = commands.add_parser("worker", help="join a study's workers (any terminal or machine)")
    work.add_argument(
        "--study", default=None, help="study name (default: every study and job of the storage)"
    )
    work.add_argument(
        "--wait",
        action="store_true",
        help="without --study: keep waiting for new studies and jobs (a service's worker)",
    )
    work.add_argument("--index", type=int, default=None, help=argparse.SUPPRESS)
    _storage_options(work)
    work.set_defaults(run=_run_worker)

    rep = commands.add_parser("report", help="write a study's report (tables and figures)")
    rep.add_argument("--study", default=None, help="study name (default: the only one)")
    rep.add_argument("--out", default=None, help="output folder (default report/STUDY)")
    rep.add_argument(
        "--resolve",
        type=int,
        default=3,
        help="re-solve the best N weight vectors from fixed starts (default 3, 0: none)",
    )
    _storage_options(rep, heartbeat=False)
    rep.set_defaults(run=_run_report)

    dash = commands.add_parser("dashboard", help="serve optuna-dashboard on a storage")
    dash.add_argument("--host", default="127.0.0.1", help="address (default 127.0.0.1)")
    dash.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    dash.add_argument(
        "--artifacts",
        default=os.environ.get(ARTIFACTS_ENV),
        help=f"artifact folder (default ${ARTIFACTS_ENV}, else the studies')",
    )
    _storage_options(dash, heartbeat=False)
    dash.set_defaults(run=_run_dashboard)

    srv = commands.add_parser(
        "serve", help="the REST service: submit and follow studies and solves over HTTP"
    )
    srv.add_argument("--host", default="127.0.0.1", help="address (default 127.0.0.1)")
    srv.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    srv.add_argument(
        "--artifacts",
        default=os.environ.get(ARTIFACTS_ENV),
        help=f"artifact folder of new studies (default ${ARTIFACTS_ENV}, else beside the "
        "storage file); every worker must see it",
    )
    _storage_options(srv, heartbeat=False)
    srv.set_defaults(run=_run_serve)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    # Long one-off work (compiling the solver's kernel) says what it is doing.
    log = logging.getLogger("gaittune")
    if not log.handlers:
        handler = logging.StreamHandler()
        handler.setFormatter(logging.Formatter("gaittune: %(message)s"))
        log.addHandler(handler)
        log.setLevel(logging.INFO)
    if args.command in ("tune", "worker", "report", "dashboard", "serve"):
        import optuna

        # Our progress lines say what Optuna's INFO lines would.
        optuna.logging.set_verbosity(optuna.logging.WARNING)
    run: Callable[[argparse.Namespace], int] = args.run
    try:
        return run(args)
    except ValueError as exc:
        print(f"gaittune: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
