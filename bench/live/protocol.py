"""Datagrams of the live motion system (UDP, network byte order = big-endian).

Input, one of (``hexbench live --protocol``):

* ``fgnetfdm`` -- FlightGear's native FDM packet ``FGNetFDM``, version 24, 408 bytes, as
  JSBSim's ``<output type="FLIGHTGEAR" protocol="UDP">`` sends it (layout: the public
  ``net_fdm.hxx`` of FlightGear/JSBSim, :data:`FG_FIELDS`). Used: the attitude ``phi``,
  ``theta``, ``psi`` [rad] (offset 36), the Euler-angle rates ``phidot``, ``thetadot``,
  ``psidot`` [rad/s] (offset 56) and the pilot-station accelerations ``A_X_pilot``,
  ``A_Y_pilot``, ``A_Z_pilot`` [ft/s^2, body axes] (offset 100). JSBSim fills those with
  the specific force at the pilot's eye point (level at rest (0, 0, -32.17) ft/s^2): f_AA =
  0.3048 A_pilot. Body rates from the Euler rates with the attitude (inverse of eq. 2.14):
  p = phidot - psidot sin theta, q = thetadot cos phi + psidot sin phi cos theta,
  r = -thetadot sin phi + psidot cos phi cos theta. v24 carries no sequence number and no
  sub-second time (JSBSim writes a constant ``cur_time``): packets are taken in arrival order
  at the nominal rate ``--rate``; reordering or duplication cannot be detected in this
  protocol (loopback UDP does not reorder).
* ``hexbench`` -- hexbench's own input datagram (:data:`HXB_INPUT`) with the terms
  of thesis Table 4.2: body specific force, body rates (Table 4.2's MOOG interface leaves its
  rate inputs unconnected and takes angular accelerations; the CWA needs the rates, so both are
  carried), body angular accelerations, a sequence number and the sender's time stamp; 96
  bytes.

Either port also takes the control datagram :data:`HXB_CONTROL` (8 bytes): engage or stop.

Output (``--send HOST:PORT``): :data:`HXB_OUTPUT` (264 bytes), for a visual system or an
instructor station: state, platform pose commanded and measured, leg lengths commanded and
measured, measured cues at the pilot's head.

All byte layouts are tabulated in ``docs/live_protocols.md``.
"""

from __future__ import annotations

import math
import struct

FT = 0.3048  # m per ft (exact)

# --- FGNetFDM v24 (net_fdm.hxx) --------------------------------------------------------------
FG_VERSION = 24
FG_SIZE = 408
FG_FIELDS = (
    ("version", "I", 1), ("padding", "I", 1), ("longitude", "d", 1), ("latitude", "d", 1),
    ("altitude", "d", 1), ("agl", "f", 1), ("phi", "f", 1), ("theta", "f", 1), ("psi", "f", 1),
    ("alpha", "f", 1), ("beta", "f", 1), ("phidot", "f", 1), ("thetadot", "f", 1),
    ("psidot", "f", 1), ("vcas", "f", 1), ("climb_rate", "f", 1), ("v_north", "f", 1),
    ("v_east", "f", 1), ("v_down", "f", 1), ("v_wind_body_north", "f", 1),
    ("v_wind_body_east", "f", 1), ("v_wind_body_down", "f", 1), ("A_X_pilot", "f", 1),
    ("A_Y_pilot", "f", 1), ("A_Z_pilot", "f", 1), ("stall_warning", "f", 1),
    ("slip_deg", "f", 1), ("num_engines", "I", 1), ("eng_state", "I", 4), ("rpm", "f", 4),
    ("fuel_flow", "f", 4), ("fuel_px", "f", 4), ("egt", "f", 4), ("cht", "f", 4),
    ("mp_osi", "f", 4), ("tit", "f", 4), ("oil_temp", "f", 4), ("oil_px", "f", 4),
    ("num_tanks", "I", 1), ("fuel_quantity", "f", 4), ("num_wheels", "I", 1), ("wow", "I", 3),
    ("gear_pos", "f", 3), ("gear_steer", "f", 3), ("gear_compression", "f", 3),
    ("cur_time", "I", 1), ("warp", "i", 1), ("visibility", "f", 1), ("elevator", "f", 1),
    ("elevator_trim_tab", "f", 1), ("left_flap", "f", 1), ("right_flap", "f", 1),
    ("left_aileron", "f", 1), ("right_aileron", "f", 1), ("rudder", "f", 1),
    ("nose_wheel", "f", 1), ("speedbrake", "f", 1), ("spoilers", "f", 1),
)
FG_STRUCT = struct.Struct(">" + "".join(f"{n}{c}" if n > 1 else c for _, c, n in FG_FIELDS))
assert FG_STRUCT.size == FG_SIZE


def fg_offsets() -> dict[str, int]:
    """Byte offset of every FGNetFDM field (the layout table)."""
    out, off = {}, 0
    for name, c, n in FG_FIELDS:
        out[name] = off
        off += struct.calcsize(">" + c) * n
    return out


_FG_OFF = fg_offsets()
_FG_VER = struct.Struct(">I")
_FG_ATT = struct.Struct(">3f")  # phi, theta, psi at 36
_FG_RATES = struct.Struct(">3f")  # phidot, thetadot, psidot at 56
_FG_ACC = struct.Struct(">3f")  # A_X_pilot, A_Y_pilot, A_Z_pilot at 100
assert (_FG_OFF["phi"], _FG_OFF["phidot"], _FG_OFF["A_X_pilot"]) == (36, 56, 100)

# --- hexbench datagrams ------------------------------------------------------------------------
HXB_VERSION = 1
MAGIC_INPUT, MAGIC_CONTROL, MAGIC_OUTPUT = b"HXBI", b"HXBC", b"HXBO"
HXB_INPUT = struct.Struct(">4sHHI4x10d")  # magic, version, flags, seq, pad, t, f, w, wdot
HXB_INPUT_SIZE = HXB_INPUT.size
HXB_CONTROL = struct.Struct(">4sHH")  # magic, version, command
CMD_ENGAGE, CMD_STOP = 1, 2
HXB_OUTPUT = struct.Struct(">4sHBBI4xd6d6d6d6d3d3d")
assert (HXB_INPUT_SIZE, HXB_CONTROL.size, HXB_OUTPUT.size) == (96, 8, 264)

# decode outcomes (the kinds live.json counts)
OK, CONTROL, WRONG_SIZE, WRONG_VERSION, NON_FINITE = "ok", "control", "wrong_size", \
    "wrong_version", "non_finite"


def decode_fgnetfdm(buf, n: int, out: list) -> str:
    """Decode an FGNetFDM v24 datagram of ``n`` bytes into ``out`` =
    [f_x, f_y, f_z (m/s^2), p, q, r (rad/s), phi, theta, psi (rad)]; returns the outcome."""
    if n == HXB_CONTROL.size and bytes(buf[:4]) == MAGIC_CONTROL:
        return CONTROL
    if n != FG_SIZE:
        return WRONG_SIZE
    if _FG_VER.unpack_from(buf, 0)[0] != FG_VERSION:
        return WRONG_VERSION
    phi, theta, psi = _FG_ATT.unpack_from(buf, 36)
    phid, thetad, psid = _FG_RATES.unpack_from(buf, 56)
    ax, ay, az = _FG_ACC.unpack_from(buf, 100)
    vals = (ax, ay, az, phid, thetad, psid, phi, theta, psi)
    if not all(math.isfinite(v) for v in vals):
        return NON_FINITE
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    out[0], out[1], out[2] = FT * ax, FT * ay, FT * az
    out[3] = phid - psid * st
    out[4] = thetad * cf + psid * sf * ct
    out[5] = -thetad * sf + psid * cf * ct
    out[6], out[7], out[8] = phi, theta, psi
    return OK


def decode_hexbench(buf, n: int, out: list) -> tuple[str, int, float]:
    """Decode a hexbench input datagram into ``out`` = [f (3), omega (3), omega_dot (3)];
    returns (outcome, sequence number, sender time)."""
    if n == HXB_CONTROL.size and bytes(buf[:4]) == MAGIC_CONTROL:
        return CONTROL, 0, 0.0
    if n != HXB_INPUT_SIZE:
        return WRONG_SIZE, 0, 0.0
    magic, ver, _flags, seq, t, *vals = HXB_INPUT.unpack_from(buf, 0)
    if magic != MAGIC_INPUT:
        return WRONG_SIZE, 0, 0.0  # not a hexbench input datagram at all
    if ver != HXB_VERSION:
        return WRONG_VERSION, 0, 0.0
    if not (math.isfinite(t) and all(math.isfinite(v) for v in vals)):
        return NON_FINITE, seq, 0.0
    out[:9] = vals
    return OK, seq, t


def decode_control(buf, n: int) -> int:
    """The command of a control datagram (CMD_ENGAGE, CMD_STOP), 0 if it is none."""
    if n != HXB_CONTROL.size:
        return 0
    magic, ver, cmd = HXB_CONTROL.unpack_from(buf, 0)
    if magic != MAGIC_CONTROL or ver != HXB_VERSION or cmd not in (CMD_ENGAGE, CMD_STOP):
        return 0
    return cmd


def encode_hexbench(seq: int, t: float, f, omega, omega_dot=(0.0, 0.0, 0.0)) -> bytes:
    """A hexbench input datagram (for senders and tests)."""
    return HXB_INPUT.pack(MAGIC_INPUT, HXB_VERSION, 0, seq, t, *f, *omega, *omega_dot)


def encode_control(cmd: int) -> bytes:
    return HXB_CONTROL.pack(MAGIC_CONTROL, HXB_VERSION, cmd)


def encode_fgnetfdm(*, phi=0.0, theta=0.0, psi=0.0, phidot=0.0, thetadot=0.0, psidot=0.0,
                    A_pilot=(0.0, 0.0, -9.80665 / FT), version=FG_VERSION) -> bytes:
    """An FGNetFDM datagram with the fields hexbench reads (others zero), for tests."""
    vals = []
    named = {"version": version, "phi": phi, "theta": theta, "psi": psi, "phidot": phidot,
             "thetadot": thetadot, "psidot": psidot, "A_X_pilot": A_pilot[0],
             "A_Y_pilot": A_pilot[1], "A_Z_pilot": A_pilot[2]}
    for name, _c, n in FG_FIELDS:
        v = named.get(name, 0)
        vals.extend([v] * n if n > 1 else [v])
    return FG_STRUCT.pack(*vals)


def pack_output(buf, state: int, seq: int, t: float, pose_cmd, pose_meas, leg_cmd, leg_meas,
                f_meas, omega_meas) -> None:
    """Fill the output datagram into the preallocated ``buf`` (HXB_OUTPUT.size bytes)."""
    HXB_OUTPUT.pack_into(buf, 0, MAGIC_OUTPUT, HXB_VERSION, state, 0, seq, t, *pose_cmd,
                         *pose_meas, *leg_cmd, *leg_meas, *f_meas, *omega_meas)


def unpack_output(data: bytes) -> dict:
    v = HXB_OUTPUT.unpack(data)
    return {"magic": v[0], "version": v[1], "state": v[2], "seq": v[4], "t": v[5],
            "pose_cmd": v[6:12], "pose_meas": v[12:18], "leg_cmd": v[18:24],
            "leg_meas": v[24:30], "f_meas": v[30:33], "omega_meas": v[33:36]}
