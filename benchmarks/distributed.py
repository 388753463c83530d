"""The campaign on a Dask cluster (issue 17): 2 workers against 1, both against the embedded
default, and the scheduler's overhead per work unit, all measured in this run.

Starts its own cluster on loopback (``bench.cluster.loopback``: one ``dask scheduler`` and
``dask worker --nthreads 1`` processes, preloaded with ``bench.studies.warm``), runs the
campaign of every Table 3.5 set x sea state 0, 2, 4 x seeds 1..3 (45 cells + 5 OMCT
summaries = 50 work units) on one worker, then on two, then on the embedded cluster, and
checks that the three campaign.json are the same bytes.

Targets: 2 workers >= 1.8x faster than 1 worker; scheduler overhead <= 50 ms per work unit,
measured two ways: trivial units (a no-op through the whole submit -> run -> result path, one
at a time and 200 at once) and, on the campaign itself, the wall time of the 1-worker run
minus the time its worker spent computing (Dask's task stream), per unit.

Also measured here: how fast each executor starts (a thread pool, a process pool, the
embedded in-process Dask cluster, a 2-process LocalCluster), and whether a GA generation
(500 candidates) evaluated in chunks on the workers pays off against the direct call, whose
compiled kernels already run on every core of this machine (``cwa.threads``).

A 2-worker speed-up means something only on an idle machine with 2 free cores: the script
prints the load average before and after and labels every figure taken under load.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# run as a script, this file's folder comes first on sys.path and its name would shadow the
# `distributed` package
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402

SETS = ("NO", "ST", "TRA", "ROT", "OP")
SEA_STATES = (0, 2, 4)


def load_note() -> tuple[float, str]:
    la = os.getloadavg()[0]
    cores = os.cpu_count() or 1
    loaded = la > 0.25 * cores
    return la, (f"load average {la:.2f} on {cores} cores" +
                (" -- MACHINE LOADED: speed-ups below are not meaningful" if loaded else ""))


def noop(i):
    return i


def overhead_trivial(ex, n: int = 200) -> tuple[float, float]:
    """(ms per unit one at a time, ms per unit with n in flight) for a no-op unit."""
    from bench.cluster.executor import Unit

    ex.run([Unit(noop, (0,))])  # warm (fingerprint, function pickled)
    t = time.perf_counter()
    for i in range(20):
        ex.run([Unit(noop, (i,))])
    one = (time.perf_counter() - t) / 20
    t = time.perf_counter()
    ex.run([Unit(noop, (i,)) for i in range(n)])
    many = (time.perf_counter() - t) / n
    return 1e3 * one, 1e3 * many


def campaign(ex, seeds, out_dir: Path) -> tuple[float, float, float, int, str]:
    """(wall s, span s from the first task's start to the last one's end, compute s summed
    over the workers, units, campaign.json text)."""
    from distributed import get_task_stream

    from bench.studies.campaign import run_campaign, write_campaign

    t = time.perf_counter()
    with get_task_stream(ex.client) as ts:
        c = run_campaign(list(SETS), list(SEA_STATES), seeds=list(seeds), executor=ex)
    wall = time.perf_counter() - t
    # every task of the study: the units and the inputs made on the workers (the generated
    # records), so that the time between them is the scheduler's, not a record's generation
    spans = [(ss["start"], ss["stop"]) for task in ts.data
             if str(task["key"]).startswith("hexbench-")
             for ss in task["startstops"] if ss["action"] == "compute"]
    compute = sum(b - a for a, b in spans)
    span = max(b for _, b in spans) - min(a for a, _ in spans)
    n = len(c.summary["cells"]) + len(c.summary["per_set"])
    write_campaign(c, out_dir)
    return wall, span, compute, n, (out_dir / "campaign.json").read_text()


def evaluate_chunk(problem, X):
    return problem.evaluate(X)


def generation(ex, problem, X, repeat: int = 3) -> dict[str, tuple[float, np.ndarray]]:
    """Seconds per generation of len(X) candidates: the embedded direct call and 1 or 2 chunks
    on the workers, interleaved (the machine's load drifts) and the fastest of ``repeat``."""
    from bench.cluster.executor import Unit

    h = ex.share(problem, "problem")
    ex.run([Unit(evaluate_chunk, (h, X[:2]))] * 2)  # ship the problem, warm the kernels
    problem.evaluate(X[:2])
    times: dict[str, list[float]] = {"direct": [], "1 chunk": [], "2 chunks": []}
    F: dict[str, np.ndarray] = {}
    for _ in range(repeat):
        for name, chunks in (("direct", 0), ("1 chunk", 1), ("2 chunks", 2)):
            t = time.perf_counter()
            if chunks == 0:
                parts = [problem.evaluate(X)]
            else:
                b = np.linspace(0, len(X), chunks + 1).astype(int)
                parts = ex.run([Unit(evaluate_chunk, (h, X[lo:hi]))
                                for lo, hi in zip(b[:-1], b[1:], strict=True)])
            times[name].append(time.perf_counter() - t)
            F[name] = np.concatenate([p.F for p in parts])
    return {k: (min(v), F[k]) for k, v in times.items()}


def startup_times() -> dict[str, float]:
    """Seconds to start each kind of executor and get one trivial result back."""
    from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

    from bench.cluster.executor import Unit, open_executor

    out = {}
    code = "import time; t = time.perf_counter(); import distributed; " \
           "print(time.perf_counter() - t)"
    out["import distributed (fresh process)"] = float(subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
    t = time.perf_counter()
    with ThreadPoolExecutor(2) as pool:
        pool.submit(noop, 1).result()
    out["ThreadPoolExecutor(2)"] = time.perf_counter() - t
    t = time.perf_counter()
    with ProcessPoolExecutor(2) as pool:
        pool.submit(noop, 1).result()
    out["ProcessPoolExecutor(2), fork"] = time.perf_counter() - t
    t = time.perf_counter()
    with open_executor(None) as ex:
        ex.run([Unit(noop, (1,))])
    out["embedded Dask (in-process LocalCluster)"] = time.perf_counter() - t
    from distributed import Client, LocalCluster

    t = time.perf_counter()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address="127.0.0.1:0") as lc, Client(lc) as cl:
        cl.submit(noop, 1).result()
    out["LocalCluster(2 processes), no hexbench imports"] = time.perf_counter() - t
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3,
                    help="seeds per sea state (3: 45 cells; the target needs >= 40)")
    args = ap.parse_args()
    seeds = tuple(range(1, args.seeds + 1))
    os.environ.setdefault("RERUN_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("MPLBACKEND", "Agg")
    from bench.cluster.executor import open_executor
    from bench.cluster.loopback import LoopbackCluster
    from bench.studies.problem import DEFAULT_DATA, make_problem, read_records

    la0, note0 = load_note()
    print(f"distributed campaign benchmark; at start: {note0}")
    print("\nexecutor start-up (start + one trivial result):")
    for k, v in startup_times().items():
        print(f"  {k:<48} {v:7.3f} s")

    problem = make_problem(read_records(DEFAULT_DATA), "ST", "all")
    rng = np.random.default_rng(0)
    lo = np.array([g.lo for g in problem.genes])
    hi = np.array([g.hi for g in problem.genes])
    X = lo + rng.random((500, len(lo))) * (hi - lo)
    res: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        with LoopbackCluster(tmp / "logs") as cl:
            t = time.perf_counter()
            cl.add_workers(1)
            t_worker = time.perf_counter() - t
            print(f"\nloopback cluster: scheduler {cl.address}, a preloaded worker ready in "
                  f"{t_worker:.1f} s")
            with open_executor(cl.address) as ex:
                res["triv1"] = overhead_trivial(ex)
                res["c1"] = campaign(ex, seeds, tmp / "one")
            cl.add_workers(1)
            with open_executor(cl.address) as ex:
                res["triv2"] = overhead_trivial(ex)
                res["c2"] = campaign(ex, seeds, tmp / "two")
                res["g"] = generation(ex, problem, X)
        with open_executor(None) as ex:
            res["cE"] = campaign(ex, seeds, tmp / "embedded")
            threads = ex.threads
    la1 = os.getloadavg()[0]
    # the load at the end includes this benchmark's own two workers: only the start tells
    # whether something else was running
    loaded = "  [LOADED MACHINE]" if la0 > 0.25 * (os.cpu_count() or 1) else ""

    (w1, s1, c1, n, j1), (w2, s2, c2, _, j2) = res["c1"], res["c2"]
    wE, jE = res["cE"][0], res["cE"][-1]
    cells = n - len(SETS)
    print(f"\ncampaign: {cells} cells + {len(SETS)} OMCT summaries = {n} work units")
    print(f"  1 worker          {w1:7.1f} s wall, tasks running for {s1:6.1f} s, "
          f"computing {c1:6.1f} s")
    print(f"  2 workers         {w2:7.1f} s wall, tasks running for {s2:6.1f} s, "
          f"computing {c2:6.1f} s (both workers)")
    print(f"  embedded, {threads} thr.  {wE:7.1f} s wall")
    print(f"  before the first task starts (records read, platform shipped): "
          f"{w1 - s1:.1f} s on 1 worker, {w2 - s2:.1f} s on 2")
    sp = w1 / w2
    print(f"  speed-up 2 workers / 1 worker: {sp:.2f}x (target >= 1.8x: "
          f"{'met' if sp >= 1.8 else 'NOT met'}){loaded}")
    print(f"  the work itself: a unit computes {c2 / c1:.3f}x as long with both cores busy "
          f"as with one, so 2 workers can be at most {2 * c1 / c2:.2f}x one worker on this "
          f"machine (shared cache and memory, or the VM's host); reached: "
          f"{sp / (2 * c1 / c2):.2f} of that")
    print(f"  2 workers / embedded: {wE / w2:.2f}x{loaded}")
    per_unit = 1e3 * (s1 - c1) / n
    print(f"  scheduler overhead on 1 worker: (time tasks ran - time computing) / units = "
          f"{per_unit:.1f} ms per unit")
    print(f"  campaign.json identical on 1 worker, 2 workers, embedded: "
          f"{j1 == j2 == jE}")
    (o1, m1), (o2, m2) = res["triv1"], res["triv2"]
    print("\ntrivial units (scheduler round trip, no work):")
    print(f"  1 worker : {o1:6.1f} ms one at a time, {m1:6.1f} ms each with 200 in flight")
    print(f"  2 workers: {o2:6.1f} ms one at a time, {m2:6.1f} ms each with 200 in flight")
    worst = max(per_unit, o1, o2)
    print(f"  scheduler overhead per unit <= 50 ms: {'met' if worst <= 50 else 'NOT met'} "
          f"(worst {worst:.1f} ms){loaded}")
    g = res["g"]
    (g_local, F_local), (g1, F1), (g2, F2) = g["direct"], g["1 chunk"], g["2 chunks"]
    print(f"\nGA generation, {len(X)} candidates on the 3 shipped records (fastest of 3):")
    print(f"  direct call here ({threads} kernel threads): {g_local:6.3f} s")
    print(f"  one chunk on a worker                  : {g1:6.3f} s")
    print(f"  two chunks on the two workers          : {g2:6.3f} s  "
          f"({g_local / g2:.2f}x the direct call){loaded}")
    print(f"  chunked = whole, bit for bit: {np.array_equal(F_local, F1, equal_nan=True)} "
          f"and {np.array_equal(F_local, F2, equal_nan=True)}")
    print(f"\nat end: load average {la1:.2f} on {os.cpu_count()} cores (this benchmark's own "
          f"workers included)")


if __name__ == "__main__":
    main()
