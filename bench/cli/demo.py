"""`hexbench demo`: the default bench job, what `make demo` runs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from bench import DATA_DIR
from bench.cli.common import PlatformOpt, QuietOpt, handles_input_errors
from bench.cli.run import cmd_run


def register(app: typer.Typer) -> None:
    app.command("demo")(handles_input_errors(cmd_demo))


# a turbulent JSBSim hover of the shipped database (scripts/make_flight_database.py)
DEMO_INPUT = DATA_DIR / "flight" / "records" / "hover_30kt.csv"


def cmd_demo(out: Annotated[Path, typer.Option(help="Output folder.")] = Path("recordings/demo"),
             quiet: QuietOpt = False, platform: PlatformOpt = None) -> None:
    """The default bench job (what `make demo` runs): the shipped JSBSim hover at 30 kt in
    turbulence (AH-1S, bench/data/flight/records/hover_30kt.csv) through the CWA with motion set
    OP and the MuJoCo bench, written to run.json, run.html, run.rrd and run.csv. OP, not the
    other commands' default ST: it is the set the thesis arrives at for this task (Table 4.7),
    so the demo shows its result."""
    cmd_run(DEMO_INPUT, motion_set="OP", out=out, export="csv", columns=None, tilt="exact",
            view=False, quiet=quiet, platform=platform)
