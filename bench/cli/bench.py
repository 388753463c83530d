"""``hexbench bench-response``: the bench's own transfer per DoF at the OMCT frequencies.

The CWA is bypassed: each DoF is driven directly with a small sinusoid (amplitudes in
bench/data/assumptions.toml [bench_response]) at w = 0.1 * 10^(k/5) rad/s, k = 0..11, and the
first-harmonic gain/phase of the measured pose and cue against the command is reported. All
72 runs go through one threaded, chunked ``mujoco.rollout``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from bench.cli.common import QuietOpt, handles_input_errors


def register(app: typer.Typer) -> None:
    @app.command("bench-response")
    @handles_input_errors
    def cmd_bench_response(
        out: Annotated[Path, typer.Option(help="Output folder.")] =
        Path("recordings/bench_response"),
        quiet: QuietOpt = False,
    ) -> None:
        """Measure the bench bandwidth: gain and phase per DoF at the 12 OMCT frequencies.

        Writes bench_response.json (pose: measured/commanded pose; cue: measured pilot-site
        acceleration or body rate / commanded one; phase in deg, negative = lag).
        """
        import math

        from bench.physics.geometry import default_geometry
        from bench.physics.response import bench_response
        from bench.records.output import write_json

        bar = None
        if not quiet:
            bar = typer.progressbar(length=1000, label="bench response (72 runs)")
            bar.__enter__()
        last = [0]

        def progress(done, total):
            if bar is not None:
                v = int(1000 * done / total)
                bar.update(v - last[0])
                last[0] = v

        try:  # a BenchDivergence is a RunFailure: one line, exit 1 (bench.cli.common)
            res = bench_response(progress=progress)
        finally:
            if bar is not None:
                bar.__exit__(None, None, None)
        g = default_geometry()
        doc = {"description": "hexapod bench transfer, CWA bypassed (first-harmonic Fourier "
                              "ratio, whole periods after the start-up transient)",
               "model": "models/hexapod.xml",
               "assumptions": "bench/data/assumptions.toml",
               "geometry": g.to_dict(), **res.to_dict()}
        path = write_json(Path(out) / "bench_response.json", doc)
        if not quiet:
            typer.echo(f"{'omega':>8} " + " ".join(f"{d:>13}" for d in res.dofs)
                       + "   (cue gain / phase deg)")
            for j, w in enumerate(res.omega):
                typer.echo(f"{w:>8.3f} " + " ".join(
                    f"{res.cue_gain[i, j]:>6.3f}/{res.cue_phase_deg[i, j]:>6.1f}"
                    for i in range(len(res.dofs))))
            typer.echo(f"max loop-closure error {1e3 * res.max_loop_error:.4f} mm; "
                       f"{res.duration_s:.1f} s per run; "
                       f"lowest period {2 * math.pi / res.omega.min():.1f} s")
        typer.echo(f"wrote {path}")
