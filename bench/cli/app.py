"""The ``hexbench`` command line: one command per user task (SPEC sec. 4).

Every command that produces results takes ``--out DIR``, writes a machine-readable JSON there
and prints where it wrote. Bad input exits with code 2 and one line naming the problem.
Heavy imports (MuJoCo, Rerun, matplotlib) happen inside the commands that need them.
"""

from __future__ import annotations

import importlib

import typer

from bench.cli.common import OneLineErrors

app = typer.Typer(
    name="hexbench",
    help="MuJoCo hexapod test bench for flight-simulator motion cueing: classical washout, "
         "AVES-geometry Stewart platform, OMCT, VMPE, offline tuning.",
    no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
    rich_markup_mode=None, cls=OneLineErrors)

# One module per command group, each exposing register(app); `--help` lists them in this order.
COMMAND_MODULES: list[str] = ["bench.cli.sets", "bench.cli.cwa", "bench.cli.demo",
                              "bench.cli.metrics", "bench.cli.data", "bench.cli.omct",
                              "bench.cli.bench", "bench.cli.run", "bench.cli.envelope",
                              "bench.cli.tune", "bench.cli.stress"]


def _register_all() -> None:
    for mod in COMMAND_MODULES:
        importlib.import_module(mod).register(app)


_register_all()


def main() -> None:  # pragma: no cover
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
