"""``swarmd sweep STUDY --out DIR``: a Monte-Carlo study of a mission on serial, a process pool
or Dask distributed; ``swarmd sweep schema``: the JSON Schema of study files."""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from swarmd.errors import ConfigError
from swarmd.sweep.engine import ENGINES, make_engine
from swarmd.sweep.execute import sweep
from swarmd.sweep.study import load_study, study_json_schema

SCHEDULER = re.compile(r"^(tcp|tls|inproc|ucx)://[^\s:/]+(:\d{1,5})?$")


def _workers(text: str) -> int:
    """argparse type for --workers: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value


def run_sweep(args: argparse.Namespace) -> int:
    """Handler of ``swarmd sweep``."""
    if args.study == "schema":
        print(json.dumps(study_json_schema(), indent=2))
        return 0
    if args.out is None:
        raise ConfigError("--out: required: the directory for runs.csv, runs.parquet, report.png")
    if args.scheduler is not None:
        if args.engine != "dask":
            raise ConfigError(f"--scheduler: only with --engine dask, not {args.engine}")
        if not SCHEDULER.match(args.scheduler):
            raise ConfigError(f"--scheduler: must be like tcp://HOST:8786, got {args.scheduler!r}")
        if args.workers is not None:
            raise ConfigError("--workers: the cluster at --scheduler has its own workers")
    if args.engine == "serial" and args.workers not in (None, 1):
        raise ConfigError(f"--workers: the serial engine has one worker, got {args.workers}")
    plan = load_study(args.study)  # every problem before any run
    engine = make_engine(args.engine, args.workers, args.scheduler)
    outcome = sweep(plan, Path(args.out), engine, resume=args.resume, bar=not args.quiet)
    print(
        f"{plan.study.name}: {outcome.total} runs, {outcome.skipped} already done, "
        f"{outcome.flown} flown, {outcome.failed} failed"
    )
    print(f"outputs    {', '.join(str(p) for p in outcome.written)}")
    return 0


def add_sweep_command(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``swarmd sweep STUDY --out DIR [--scheduler ADDR] [--workers K] [--engine E] [--resume]``
    and ``swarmd sweep schema``."""
    parser = commands.add_parser(
        "sweep",
        help="fly a study (a grid of mission fields x seeds) and tabulate and plot its metrics",
        description="Fly every run of STUDY (a study JSON file; 'schema' prints its JSON Schema) "
        "and write DIR/runs.csv (as runs finish), DIR/runs.parquet and DIR/report.png.",
    )
    parser.add_argument("study", metavar="STUDY", help="study JSON file, or 'schema'")
    parser.add_argument("--out", metavar="DIR", help="directory for the rows and the report")
    parser.add_argument(
        "--engine", choices=ENGINES, default="dask",
        help="dask (default: a LocalCluster, or --scheduler's cluster), processes (a process "
        "pool) or serial (this process)",
    )  # fmt: skip
    parser.add_argument(
        "--scheduler", metavar="ADDR", help="a running Dask scheduler, e.g. tcp://HOST:8786"
    )
    parser.add_argument(
        "--workers", metavar="K", type=_workers, help="worker processes (default: the cores)"
    )
    parser.add_argument(
        "--resume", action="store_true", help="skip the runs already in DIR and go on"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run_sweep)
