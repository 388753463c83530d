"""`hexbench tune`, `hexbench robustness` and `hexbench campaign` (thesis sec. 4.3, 3.3)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from bench.cli.common import QuietOpt, handles_input_errors, say


def register(app: typer.Typer) -> None:
    app.command("tune")(handles_input_errors(cmd_tune))
    app.command("robustness")(handles_input_errors(cmd_robustness))
    app.command("campaign")(handles_input_errors(cmd_campaign))


def _split(values: list[str] | None) -> list[str]:
    out: list[str] = []
    for v in values or []:
        out += [s.strip() for s in v.split(",") if s.strip()]
    return out


def _ints(spec: str, what: str) -> list[int]:
    from cwa.errors import InputError

    if spec.strip().lower() in ("", "none"):
        return []
    try:
        return [int(s) for s in spec.split(",") if s.strip()]
    except ValueError:
        raise InputError(f"{what} must be a comma-separated list of integers, got "
                         f"{spec!r}") from None


class _Bars:
    """One progress bar per optimiser run (generations for the GA, evaluations else)."""

    def __init__(self, quiet: bool, generations: int, budget: int):
        self.quiet, self.generations, self.budget = quiet, generations, budget
        self.bar, self.method, self.pos = None, None, 0

    def __call__(self, method: str, row: dict) -> None:
        if self.quiet:
            return
        if method != self.method:
            self.close()
            self.method = method
            n = self.generations if method == "ga" else self.budget
            self.bar = typer.progressbar(length=n, label=f"tune ({method})")
            self.bar.__enter__()
            self.pos = 0
        target = row["generation"] + 1 if method == "ga" else row["evaluations"]
        target = min(target, self.bar.length)
        self.bar.update(target - self.pos)
        self.pos = target

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None


def cmd_tune(
    data: Annotated[list[str] | None, typer.Option(
        "--data", help="Flight-data file(s); repeat or comma-separate. Default: the shipped "
                       "superslide SS0/SS2/SS4 records.")] = None,
    base: Annotated[str, typer.Option(help="Base motion set (name or file).")] = "ST",
    tune: Annotated[str, typer.Option(
        help="translational (K, omega of HP x,y,z and tilt LP x,y = TRA), rotational (HP "
             "phi,theta,psi = ROT) or all (OP).")] = "all",
    method: Annotated[str, typer.Option(help="ga (thesis), de (scipy) or cma (CMA-ES).")
                      ] = "ga",
    seed: Annotated[int, typer.Option(help="Random seed.")] = 1,
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("recordings/tune"),
    generations: Annotated[int, typer.Option(
        help="GA: at most this many generations; DE/CMA: budget = population x this.")] = 100,
    population: Annotated[int, typer.Option(help="GA chromosomes (Table 4.5: 500).")] = 500,
    compare: Annotated[str, typer.Option(
        help="Also run these methods on the same problem and budget, e.g. 'de,cma'.")] = "",
    robustness_seeds: Annotated[str, typer.Option(
        help="Seeds of the robustness database (superslide SS0/2/4 x seeds); 'none' skips.")
    ] = "2,3",
    bench_check: Annotated[bool, typer.Option(
        help="Re-run the best set on the MuJoCo bench on every tuning record.")] = True,
    unify: Annotated[bool, typer.Option(
        help="One gene for surge+sway, one for roll+pitch+yaw, one for the tilt LP x+y "
             "(the thesis' retuned sets, Table 4.7).")] = False,
    quiet: QuietOpt = False,
) -> None:
    """Tune a motion set offline with the thesis' binary GA, DE or CMA-ES.

    The objective is the fitness with eq. 4.1 and Table 4.4 (thesis 4.3); a candidate that
    exceeds any Table 2.5 limit or leg limit on the data is infeasible. Writes tune.json,
    the best set as TOML (usable with --motion-set PATH), convergence.png and
    robustness.png."""
    from bench.studies.problem import DEFAULT_DATA
    from bench.studies.tune import run_tune, write_tune
    from cwa.errors import InputError

    if data is not None and not _split(data):
        raise InputError(f"--data: no file given in {data!r}")
    files = _split(data) or [str(p) for p in DEFAULT_DATA]
    comp = [m for m in _split([compare]) if m != method]
    seeds = _ints(robustness_seeds, "--robustness-seeds")
    bars = _Bars(quiet, generations, population * generations)
    try:
        res = run_tune(files, base=base, group=tune, method=method, seed=seed,
                       population=population, generations=generations, compare=comp,
                       robustness_seeds=seeds, progress=bars, bench_check=bench_check, unify=unify)
    finally:
        bars.close()
    paths = write_tune(res, out)
    s = res.summary
    if not quiet:
        if s["best_fitness"] is None:
            typer.echo("no feasible motion set found")
        else:
            typer.echo(f"best {s['best_set']}: fitness {s['best_fitness']:.4f} (base "
                       f"{s['base']} {s['base_evaluation']['fitness']:.4f}; thesis Table 4.8 "
                       f"{s['thesis_set']} {s['thesis_table_4_8_fitness'][s['thesis_set']]}), "
                       f"largest limit fraction {s['envelope']['max_fraction']:.3f}, "
                       f"{s['evaluations']} evaluations, {s['generations']} generations, "
                       f"{s['seconds']:.1f} s")
            for k, v in s["tuned"].items():
                typer.echo(f"  {k} = {v:.4g}")
            bc = s.get("bench_check")
            if bc is not None:
                n = sum(c["limit_events"] for c in bc["records"])
                typer.echo("bench check: no limit event on any tuning record" if n == 0 else
                           f"bench check: WARNING {n} limit event(s) on the MuJoCo bench "
                           "(see tune.json bench_check)")
        for m, c in s.get("comparison", {}).items():
            if m != "definition":
                typer.echo(f"  {m}: best {c['best_fitness']} after {c['evaluations']} "
                           f"evaluations ({c['seconds']:.1f} s)")
    for p in paths:
        typer.echo(f"wrote {p}")


def cmd_robustness(
    sets: Annotated[str, typer.Option(help="Comma-separated motion sets (names or files).")
                    ] = "ST,TRA,ROT,OP",
    sea_states: Annotated[str, typer.Option(help="Sea states of the database.")] = "0,2,4",
    seeds: Annotated[str, typer.Option(help="Scenario seeds of the database.")] = "2,3",
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("recordings/robustness"),
    quiet: QuietOpt = False,
) -> None:
    """Spread of each set's predicted envelope and VMPE over a database of generated records
    (thesis sec. 4.3.3, Fig. 4.20): robustness.json and robustness.png."""
    import cwa
    from bench.records.output import atomic_write_text, json_text
    from bench.studies.robustness import scenario_records, spread, spread_figure
    from cwa.errors import InputError

    ms = [cwa.load(s) for s in _split([sets])]
    if not ms:
        raise InputError("--sets: no motion set given")
    ss, sd = _ints(sea_states, "--sea-states"), _ints(seeds, "--seeds")
    if not ss or not sd:
        raise InputError("--sea-states and --seeds need at least one value each")
    say(quiet, f"generating {len(ss) * len(sd)} superslide records ...")
    db = scenario_records(tuple(ss), tuple(sd))
    sp = spread(ms, db)
    sp["database"] = f"superslide at sea states {ss} x seeds {sd} (bench.records.scenario), 50 Hz"
    spread_figure(sp, out / "robustness.png")
    atomic_write_text(out / "robustness.json", json_text(sp))
    if not quiet:
        for name, d in sp["sets"].items():
            typer.echo(f"{name:<10} fitness {d['fitness']:7.3f}  max limit fraction "
                       f"{d['max_fraction']['min']:.3f}..{d['max_fraction']['max']:.3f}  "
                       f"VMPE_norm {d['vmpe_norm_predicted']['min']:.4f}.."
                       f"{d['vmpe_norm_predicted']['max']:.4f}")
    typer.echo(f"wrote {out / 'robustness.json'}")
    typer.echo(f"wrote {out / 'robustness.png'}")


def cmd_campaign(
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("recordings/campaign"),
    sets: Annotated[str, typer.Option(help="Motion sets (rows of Table 3.5).")
                    ] = "NO,ST,TRA,ROT,OP",
    sea_states: Annotated[str, typer.Option(help="Sea states (columns of Table 3.5).")
                          ] = "0,2,4",
    seed: Annotated[int, typer.Option(help="Scenario seed.")] = 1,
    quiet: QuietOpt = False,
) -> None:
    """The offline test matrix of thesis Table 3.5: every motion set x sea state through the
    MuJoCo bench on a generated superslide record; campaign.json, campaign.md, campaign.png."""
    from bench.studies.campaign import run_campaign, write_campaign

    names = _split([sets])
    ss = _ints(sea_states, "--sea-states")
    res = run_campaign(names, ss, seed, progress=None if quiet else typer.echo)
    for p in write_campaign(res, out):
        typer.echo(f"wrote {p}")
