"""The ``hexbench`` command line: one command per user task (SPEC sec. 4).

Every command that produces results takes ``--out DIR``, writes a machine-readable JSON there
and prints where it wrote. Bad input exits with code 2 and one line naming the problem.
Heavy imports (MuJoCo, Rerun, matplotlib) happen inside the commands that need them.
"""

from __future__ import annotations

import functools
import importlib
import json
import math
from pathlib import Path
from typing import Annotated

import typer

from cwa.errors import InputError

app = typer.Typer(
    name="hexbench",
    help="MuJoCo hexapod test bench for flight-simulator motion cueing: classical washout, "
         "AVES-geometry Stewart platform, OMCT, VMPE, offline tuning.",
    no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
    rich_markup_mode=None)

sets_app = typer.Typer(help="List the shipped motion sets, or show one.", no_args_is_help=False,
                       invoke_without_command=True)
app.add_typer(sets_app, name="sets")

MotionSetOpt = Annotated[str, typer.Option("--motion-set", "-m",
                                           help="A shipped set's name (see `hexbench sets`) "
                                                "or the path of a motion-set TOML file.")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress or summary output.")]


def fail(msg: str) -> None:
    typer.echo(f"hexbench: error: {msg}", err=True)
    raise typer.Exit(2)


def handles_input_errors(fn):
    """Turn InputError (and a missing input file) into one line on stderr and exit code 2."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except InputError as e:
            fail(str(e).splitlines()[0] if str(e) else type(e).__name__)
        except FileNotFoundError as e:
            fail(f"{e.filename}: no such file")

    return wrapper


def say(quiet: bool, msg: str) -> None:
    if not quiet:
        typer.echo(msg)


# --- hexbench sets ----------------------------------------------------------------------
@sets_app.callback()
def sets_list(ctx: typer.Context) -> None:
    """List the shipped motion sets with their source."""
    if ctx.invoked_subcommand is not None:
        return
    import cwa

    for name in cwa.shipped_names():
        ms = cwa.load(name)
        typer.echo(f"{name:<4} {ms.description}  [{ms.source}]")


@sets_app.command("show")
@handles_input_errors
def sets_show(name: Annotated[str, typer.Argument(help="Set name or motion-set file path.")],
              as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False
              ) -> None:
    """Show one motion set: every filter parameter, its source, and the chosen values."""
    import cwa

    ms = cwa.load(name)
    if as_json:
        typer.echo(json.dumps(ms.to_dict(), indent=2))
        return
    typer.echo(f"motion set {ms.name}: {ms.description}\nsource: {ms.source}")
    typer.echo(f"tilt-rate limit: {math.degrees(ms.tilt_rate_limit):.3g} deg/s")
    typer.echo(f"{'axis':<8}{'K':>7}{'omega':>9}{'zeta':>7}{'omega_2':>9}   (rad/s)")
    for a, h in zip(("x", "y", "z", "phi", "theta", "psi"), ms.hp, strict=True):
        typer.echo(f"HP {a:<5}{h.K:>7.3g}{h.omega:>9.4g}{h.zeta:>7.3g}{h.omega_2:>9.4g}")
    for a, p in zip(("x", "y"), ms.lp, strict=True):
        typer.echo(f"LP {a:<5}{p.K:>7.3g}{p.omega:>9.4g}{p.zeta:>7.3g}")
    for k, v in ms.chosen.items():
        typer.echo(f"chosen: {k}: {v}")


# --- hexbench cwa -------------------------------------------------------------------------
def cwa_summary(res, ms, fd) -> dict:
    """The cwa.json content: peak demand per DoF as a fraction of the AVES limits."""
    from cwa.limits import DOFS, aves_limits

    from .envelope import command_acceleration_fraction

    env = res.envelope
    fr = env.fractions()
    lim = aves_limits()
    acc_cmd = command_acceleration_fraction(res.pose, fd.dt)
    per = {}
    for i, dof in enumerate(DOFS):
        unit = "m" if i < 3 else "rad"
        per[dof] = {
            "excursion": float(fr["excursion"][0, i]), "velocity": float(fr["velocity"][0, i]),
            "acceleration": float(fr["acceleration"][0, i]),
            # the cubic-spline command the bench executes (bench.envelope, cwa.spline)
            "acceleration_command": float(acc_cmd[i]),
            f"peak_pos [{unit}]": float(env.pos_max[0, i]),
            f"peak_neg [{unit}]": float(env.pos_min[0, i]),
            f"peak_abs_velocity [{unit}/s]": float(env.vel_absmax[0, i]),
            f"peak_abs_acceleration [{unit}/s^2]": float(env.acc_absmax[0, i]),
        }
    return {"motion_set": ms.name, "input": fd.source, "samples": int(len(fd.t)),
            "rate_hz": fd.rate_hz, "duration_s": fd.duration,
            "envelope": per, "max_fraction": float(env.max_fraction()[0]),
            "tilt_limited_samples": int(env.tilt_limited_samples[0]),
            "limits_source": lim.source}


def cwa_timeseries(fd, res) -> dict:
    cols = {"t [s]": fd.t}
    for i, a in enumerate("xyz"):
        cols[f"f_{a} [m/s^2]"] = fd.f_AA[:, i]
    for i, a in enumerate("pqr"):
        cols[f"{a} [rad/s]"] = fd.omega_AA[:, i]
    from .output import axis_columns

    for key, unit in (("S_I", "m"), ("S_I_dot", "m/s"), ("S_I_ddot", "m/s^2")):
        axis_columns(cols, key, getattr(res, key), "xyz", unit)
    for key, unit in (("beta_S", "rad"), ("beta_S_dot", "rad/s"), ("beta_S_ddot", "rad/s^2")):
        axis_columns(cols, key, getattr(res, key), ("phi", "theta", "psi"), unit)
    axis_columns(cols, "f_SS", res.f_SS, "xyz", "m/s^2")
    axis_columns(cols, "omega_SS", res.omega_SS, "pqr", "rad/s")
    cols["tilt_limited [-]"] = res.tilt_limited.astype(float)
    return cols


@app.command("cwa")
@handles_input_errors
def cmd_cwa(
    input: Annotated[Path, typer.Argument(help="Flight-data file (.csv: t [s], f_x..f_z "
                                                "[m/s^2], p, q, r [rad/s or deg/s]; .mat, .h5)."
                                           )],
    motion_set: MotionSetOpt = "ST",
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("recordings/cwa"),
    export: Annotated[str | None, typer.Option(help="'csv': also write the time series.")
                      ] = None,
    tilt: Annotated[str, typer.Option(help="Tilt law: exact (eq. 2.11) or small (eq. 2.13).")
                    ] = "exact",
    columns: Annotated[str | None, typer.Option(
        help="Column map: 'heliworx', or a JSON/TOML file mapping signals to columns.")
    ] = None,
    quiet: QuietOpt = False,
) -> None:
    """Run a flight-data file through the CWA (no physics) and report the motion envelope.

    Writes cwa.json (peak excursion, velocity and acceleration per DoF as a fraction of the
    AVES limits of thesis Table 2.5) and, with --export csv, cwa.csv.
    """
    import cwa
    from bench.flightdata import atomic_write_text, csv_text, read_flight_data
    from bench.output import json_text

    if export not in (None, "csv"):
        raise InputError(f"--export must be 'csv', got {export!r}")
    ms = cwa.load(motion_set)
    fd = read_flight_data(input, columns)
    res = cwa.run(fd.f_AA, fd.omega_AA, fd.dt, ms, tilt=tilt)
    summary = cwa_summary(res, ms, fd)
    texts = {out / "cwa.json": json_text(summary)}
    if export == "csv":
        texts[out / "cwa.csv"] = csv_text(cwa_timeseries(fd, res))
    for p, txt in texts.items():
        atomic_write_text(p, txt)
    if not quiet:
        typer.echo(f"CWA run of {fd.source} ({fd.duration:.1f} s at {fd.rate_hz:.0f} Hz) with "
                   f"motion set {ms.name}")
        typer.echo(f"{'DoF':<7}{'excursion':>10}{'velocity':>10}{'accel':>10}{'accel cmd':>11}"
                   "  (fraction of AVES limit; cmd: the bench's cubic-spline command)")
        for dof, v in summary["envelope"].items():
            typer.echo(f"{dof:<7}{v['excursion']:>10.3f}{v['velocity']:>10.3f}"
                       f"{v['acceleration']:>10.3f}{v['acceleration_command']:>11.3f}")
        typer.echo(f"tilt-rate limiter active on {summary['tilt_limited_samples']} samples")
    for p in texts:
        typer.echo(f"wrote {p}")


# --- hexbench demo -------------------------------------------------------------------------
DEMO_INPUT = Path(__file__).resolve().parent / "data" / "scenarios" / "superslide_ss2_seed1.csv"


@app.command("demo")
@handles_input_errors
def cmd_demo(out: Annotated[Path, typer.Option(help="Output folder.")] = Path("recordings/demo"),
             quiet: QuietOpt = False) -> None:
    """The default bench job (what `make demo` runs): the shipped synthetic superslide record
    at sea state 2 through the CWA with motion set OP and the MuJoCo bench, written to run.json,
    run.rrd and run.csv."""
    from .cli_run import cmd_run

    cmd_run(DEMO_INPUT, motion_set="OP", out=out, export="csv", columns=None, tilt="exact",
            view=False, quiet=quiet)


# Commands contributed by other modules; each exposes register(app).
COMMAND_MODULES: list[str] = ["bench.cli_metrics", "bench.cli_data", "bench.cli_omct",
                              "bench.cli_bench", "bench.cli_run", "bench.cli_envelope",
                              "bench.cli_tune", "bench.cli_stress"]


def _register_all() -> None:
    for mod in COMMAND_MODULES:
        importlib.import_module(mod).register(app)


_register_all()


def main() -> None:  # pragma: no cover
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
