"""A flight simulation that feeds `hexbench live` over UDP (loopback): the tests' client.

``jsbsim`` mode: JSBSim flies the shipped AH-1S script (``scripts/ah1s_flight_test.xml``,
lift-off and hover; ``--variant 4`` keeps the hover until 120 s). With ``--protocol
fgnetfdm`` JSBSim itself sends FGNetFDM v24 at 100 Hz through an output directive
``<output type="FLIGHTGEAR" protocol="UDP" .../>``; with ``--protocol hexbench`` this
program reads JSBSim's pilot-station specific force, body rates and angular accelerations
each step and sends hexbench datagrams. Output starts at ``--start`` [s] of simulated time
(before it JSBSim runs as fast as it can) and lasts ``--duration``; the simulation is paced
at ``--speed`` times real time.

``replay`` mode: the samples of a flight-data CSV as hexbench datagrams.

``synthetic`` mode (hexbench datagrams, no flight model): from trim, one isolated positive
pulse per axis in turn (f_x, f_y, f_z, p, q, r), for the steering-sense check.

Bad traffic (``--garbage N``): every N-th sample, from a second socket, a datagram of the
wrong size, one of the wrong version, one with a NaN; for the hexbench protocol also a
duplicate and an out-of-order (old) sequence number. What was injected is written to
``--report FILE`` (JSON) when the run ends. ``--stop`` sends a stop datagram at the end.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.live import protocol as P  # noqa: E402

G0 = 9.80665


def _paced(t_sim: float, t0_sim: float, wall0: float, speed: float) -> None:
    lag = (t_sim - t0_sim) / speed - (time.perf_counter() - wall0)
    if lag > 0.0005:
        time.sleep(lag)


class Garbage:
    def __init__(self, port: int, every: int, protocol: str):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.addr = ("127.0.0.1", port)
        self.every, self.protocol = every, protocol
        self.until = math.inf  # samples
        self.report = None
        self.counts = {"wrong_size": 0, "wrong_version": 0, "non_finite": 0, "duplicate": 0,
                       "out_of_order": 0}

    def maybe(self, k: int, seq: int = 0, t: float = 0.0, last: bytes | None = None) -> None:
        if not self.every or k == 0 or k % self.every or k >= self.until:
            return
        s = self.sock
        s.sendto(os.urandom(100), self.addr)
        self.counts["wrong_size"] += 1
        if self.protocol == "fgnetfdm":
            s.sendto(P.encode_fgnetfdm(version=23), self.addr)
            s.sendto(P.encode_fgnetfdm(A_pilot=(math.nan, 0.0, -32.17)), self.addr)
        else:
            bad = bytearray(P.encode_hexbench(seq + 1, t, (0, 0, -G0), (0, 0, 0)))
            bad[4:6] = (9).to_bytes(2, "big")
            s.sendto(bytes(bad), self.addr)
            s.sendto(P.encode_hexbench(seq + 1, t, (math.nan, 0, -G0), (0, 0, 0)), self.addr)
            if last is not None:
                s.sendto(last, self.addr)  # the same sequence number again
                self.counts["duplicate"] += 1
                s.sendto(P.encode_hexbench(max(seq - 5, 0), t, (0, 0, -G0), (0, 0, 0)),
                         self.addr)
                self.counts["out_of_order"] += 1
        self.counts["wrong_version"] += 1
        self.counts["non_finite"] += 1
        if k + self.every >= self.until and self.report is not None:
            write_report(self.report, {"garbage": self.counts, "complete": True})


def write_report(path: Path, rep: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(rep))
    tmp.replace(path)


def _garbage(a, protocol: str) -> Garbage:
    g = Garbage(a.port, a.garbage, protocol)
    if a.garbage_until is not None:
        g.until = int(round(a.garbage_until * 100))
        g.report = a.report
    return g


def run_jsbsim(a) -> dict:
    import jsbsim

    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # JSBSim prints its script notifications on fd 1
    fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
    fdm.set_debug_level(0)
    fdm.load_script("scripts/ah1s_flight_test.xml")
    fdm.set_dt(0.005)  # 200 Hz: a 100 Hz output is exactly every second step (NOTES.md)
    fdm["simulation/test-variant"] = a.variant
    out_sock = None
    if a.protocol == "fgnetfdm":
        d = tempfile.mkdtemp()
        xml = os.path.join(d, "fg_out.xml")
        Path(xml).write_text(f'<output type="FLIGHTGEAR" protocol="UDP" name="127.0.0.1" '
                             f'port="{a.port}" rate="100"/>')
        if not fdm.set_output_directive(xml):
            raise SystemExit("JSBSim refused the output directive")
    else:
        out_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    if a.protocol == "fgnetfdm":
        fdm.disable_output()  # before run_ic, which would otherwise send the t = 0 state
    fdm.run_ic()
    while fdm.get_sim_time() < a.start - 1e-9:
        fdm.run()
    if a.protocol == "fgnetfdm":
        fdm.enable_output()
    garbage = _garbage(a, a.protocol)
    wall0, t0 = time.perf_counter(), fdm.get_sim_time()
    k = seq = 0
    last = None
    while fdm.get_sim_time() < a.start + a.duration - 1e-9:
        fdm.run()
        t = fdm.get_sim_time()
        step = round((t - t0) / 0.005)
        if step % 2:
            continue  # 100 Hz
        if out_sock is not None:
            f = [fdm[f"accelerations/a-pilot-{x}-ft_sec2"] * P.FT for x in "xyz"]
            w = [fdm[f"velocities/{x}-rad_sec"] for x in "pqr"]
            wd = [fdm[f"accelerations/{x}dot-rad_sec2"] for x in "pqr"]
            last = P.encode_hexbench(seq, t, f, w, wd)
            out_sock.sendto(last, ("127.0.0.1", a.port))
            seq += 1
        garbage.maybe(k, seq - 1, t, last)
        k += 1
        _paced(t, t0, wall0, a.speed)
    return {"samples": k, "garbage": garbage.counts, "t_end": fdm.get_sim_time()}


def run_synthetic(a) -> dict:
    """Trim, then per axis a positive half-sine pulse (1 s) followed by 3 s of trim."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    addr = ("127.0.0.1", a.port)
    garbage = _garbage(a, "hexbench")
    amp = {"f_x": 1.0, "f_y": 1.0, "f_z": 1.0, "p": 0.1, "q": 0.1, "r": 0.1}
    lead, pulse, gap, dt = a.lead, 1.0, a.gap, 0.01
    n = int(round((lead + len(amp) * (pulse + gap)) / dt))
    wall0 = time.perf_counter()
    last = None
    for k in range(n):
        t = k * dt
        f, w = [0.0, 0.0, -G0], [0.0, 0.0, 0.0]
        i, tau = divmod(t - lead, pulse + gap)
        if t >= lead and tau < pulse:
            x = math.sin(math.pi * tau / pulse)
            axis = list(amp)[int(i)]
            j = "xyz".index(axis[-1]) if axis.startswith("f_") else "pqr".index(axis)
            (f if axis.startswith("f_") else w)[j] += amp[axis] * x
        last = P.encode_hexbench(k, t, f, w)
        s.sendto(last, addr)
        garbage.maybe(k, k, t, last)
        _paced(t, 0.0, wall0, a.speed)
    return {"samples": n, "garbage": garbage.counts, "axes": list(amp), "lead": lead,
            "pulse": pulse, "gap": gap, "amplitudes": amp}


def run_replay(a) -> dict:
    """The samples of a flight-data CSV (e.g. a session's live_input.csv) as hexbench
    datagrams at ``--speed`` times their own rate."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from bench.records.csvfile import read_csv

    fd = read_csv(a.csv)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    addr = ("127.0.0.1", a.port)
    wall0 = time.perf_counter()
    for k in range(len(fd.t)):
        s.sendto(P.encode_hexbench(k, float(fd.t[k]), fd.f_AA[k], fd.omega_AA[k]), addr)
        _paced(float(fd.t[k]), float(fd.t[0]), wall0, a.speed)
    return {"samples": len(fd.t)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=["jsbsim", "synthetic", "replay"])
    ap.add_argument("--csv", type=Path, help="replay: the flight-data CSV to send")
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--protocol", choices=["fgnetfdm", "hexbench"], default="fgnetfdm")
    ap.add_argument("--variant", type=int, default=4)
    ap.add_argument("--start", type=float, default=15.0)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--garbage", type=int, default=0)
    ap.add_argument("--garbage-until", type=float, help="seconds of output with bad traffic; "
                    "the report is written when they end")
    ap.add_argument("--lead", type=float, default=4.0, help="synthetic: trim before the pulses")
    ap.add_argument("--gap", type=float, default=3.0, help="synthetic: trim after each pulse")
    ap.add_argument("--stop", action="store_true")
    ap.add_argument("--report", type=Path)
    a = ap.parse_args()
    rep = {"jsbsim": run_jsbsim, "synthetic": run_synthetic, "replay": run_replay}[a.mode](a)
    if a.stop:
        time.sleep(0.05)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(P.encode_control(P.CMD_STOP), ("127.0.0.1", a.port))
    if a.report:
        write_report(a.report, rep)


if __name__ == "__main__":
    main()
