"""`hexbench run`: a flight-data run through the CWA and the MuJoCo bench."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from bench.cli.common import MotionSetOpt, QuietOpt, handles_input_errors, say


def register(app: typer.Typer) -> None:
    app.command("run")(handles_input_errors(cmd_run))


def cmd_run(
    input: Annotated[Path, typer.Argument(help="Flight-data file (.csv, .mat, .h5).")],
    motion_set: MotionSetOpt = "ST",
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("recordings/run"),
    export: Annotated[str | None, typer.Option(help="'csv': also write run.csv.")] = None,
    columns: Annotated[str | None, typer.Option(
        help="Column map: 'heliworx', or a JSON/TOML file mapping signals to columns.")
    ] = None,
    tilt: Annotated[str, typer.Option(help="Tilt law: exact (eq. 2.11) or small (2.13).")
                    ] = "exact",
    no_shell: Annotated[bool, typer.Option(
        "--no-shell", help="Switch the safety shell off (OMCT-style small-amplitude "
                           "analysis: no input low-pass lag; a pose out of reach is refused)."
    )] = False,
    view: Annotated[bool, typer.Option(help="Open run.rrd in the Rerun viewer.")] = False,
    quiet: QuietOpt = False,
) -> None:
    """Run a flight-data file through the CWA, the safety shell and the MuJoCo bench.

    Writes run.json (VMPE and normalised VMPE of the measured and of the predicted cues,
    the motion envelope, limit events, and per axis the RMS difference, correlation and
    delay of the measured cues against the CWA prediction and the aircraft input),
    run.rrd (3-D hexapod and every time series) and, with --export csv, run.csv.
    The safety shell is on unless --no-shell; its interventions are counted in the
    limit events. Exit code 1 if the physics diverged.
    """
    import cwa
    from bench.records.csvfile import write_columns_csv
    from bench.records.output import atomic_write_text, json_text
    from bench.records.readers import read_flight_data
    from bench.records.rrd import recording
    from bench.studies.run import bench_run, check_finite_summary, log_run_rrd, run_timeseries
    from cwa.errors import InputError, RunFailure

    if export not in (None, "csv"):
        raise InputError(f"--export must be 'csv', got {export!r}")
    ms = cwa.load(motion_set)
    fd = read_flight_data(input, columns)
    say(quiet, f"bench run of {fd.source}: {fd.duration:.1f} s at {fd.rate_hz:.0f} Hz, "
               f"motion set {ms.name}")
    try:
        r = bench_run(fd, ms, tilt=tilt, shell=not no_shell)
    except RunFailure as e:  # the input was fine, the run was not: one line, exit 1
        typer.echo(f"hexbench: run failed: {str(e).splitlines()[0]}", err=True)
        raise typer.Exit(1) from None
    check_finite_summary(r.summary)
    texts = {out / "run.json": json_text(r.summary)}
    if export == "csv":  # the series kept (every sample up to runtime.toml's limit)
        note = () if r.kept_every == 1 else (
            f"every {r.kept_every}th sample of the run; run.json's statistics use all",)
        texts[out / "run.csv"] = write_columns_csv(out / "run.csv", run_timeseries(r), note)
    with recording(out / "run.rrd", view=view) as rec:
        log_run_rrd(rec, r)
    atomic_write_text(out / "run.json", texts[out / "run.json"])
    s = r.summary
    if not quiet:
        typer.echo(f"normalised VMPE: measured {_v(s['vmpe_norm'])}, CWA prediction "
                   f"{_v(s['vmpe_norm_predicted'])} (no motion = 1)")
        env = s["envelope"]
        typer.echo(f"envelope: largest DoF-limit fraction {env['max_dof_fraction']:.3f}, "
                   f"largest leg stroke usage {env['max_leg_usage']:.3f}; limit events "
                   f"{s['limit_events']} (shell {'on' if s['shell']['enabled'] else 'OFF'}: "
                   f"{sum(s['shell']['events_by_kind'].values())} interventions)")
        c = s["comparison"]["measured_vs_predicted"]
        typer.echo("measured vs predicted  " + "  ".join(
            f"f_{a}: r={_r(c['f'][a]['correlation'])} rms={c['f'][a]['rms_diff [m/s^2]']:.3g}"
            for a in "xyz"))
        typer.echo(f"loop-closure error max {s['bench']['max_loop_error [m]'] * 1e3:.3f} mm")
    for p in [out / "run.json", out / "run.rrd", *list(texts)[1:]]:
        typer.echo(f"wrote {p}")


def _v(x) -> str:
    return f"{x:.4f}" if x == x else "undefined (motionless record, see run.json)"


def _r(x) -> str:
    return "—" if x is None else f"{x:.3f}"
