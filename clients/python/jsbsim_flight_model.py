#!/usr/bin/env python3
"""JSBSim's Boeing 747 flown live, in real time, as hexcue's flight model.

Steps JSBSim at 180 Hz (or a multiple, --substeps), sleeps to wall time on absolute deadlines,
and publishes each frame's AircraftState on PREFIX/aircraft for a running `hexcue serve`:
the specific force at the pilot station (JSBSim's accelerations/a-pilot-{x,y,z}-ft_sec2: body
axes, gravity excluded, z down, so level flight reads about (0, 0, -9.8)), the body rates, the
angle of attack and the flap setting.

No pilot needed: a simple autopilot (pitch-attitude and bank-angle hold with the column and the
wheel, the throttle at its trim) flies a script that repeats every 60 s:

    0-5 s level flight, 5-12 s a pull-up (+8 deg of pitch in 2 s, held, then back),
    12-20 s level, 20-38 s a gentle 20 deg banked turn, 38-60 s level.

    python3 jsbsim_flight_model.py --prefix hexcue --seconds 60

Prints a status line every 5 s on stderr and, at the end, a JSON summary on stdout (what was
published, how late the loop woke, the extremes of the flight, and what the daemon answered on
PREFIX/actuators). Ctrl-C ends it early with the summary.
"""

import argparse
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import hexcue_protocol as hp  # noqa: E402

FT = 0.3048  # m per ft
PERIOD_S = 60.0
PHASES = [("level", 0.0), ("pull-up", 5.0), ("level", 12.0), ("turn", 20.0), ("level", 38.0)]


def smooth(t, t0, t1):
    """0 before t0, 1 after t1, a half cosine between."""
    if t <= t0:
        return 0.0
    if t >= t1:
        return 1.0
    return 0.5 - 0.5 * math.cos(math.pi * (t - t0) / (t1 - t0))


def script(t):
    """The autopilot's targets at time t: (pitch above trim, deg; bank, deg; phase name)."""
    s = t % PERIOD_S
    pitch = 8.0 * (smooth(s, 5.0, 7.0) - smooth(s, 9.0, 12.0))
    turn = smooth(s, 20.0, 23.0) - smooth(s, 35.0, 38.0)
    pitch += 1.0 * turn  # a little more pitch holds the height in the turn
    bank = 20.0 * turn
    phase = [name for name, start in PHASES if s >= start][-1]
    return pitch, bank, phase


def clip(x, lo, hi):
    return lo if x < lo else hi if x > hi else x


class Boeing747:
    """JSBSim's B747, trimmed for straight and level flight, with a pitch and bank autopilot."""

    def __init__(self, dt, alt_ft, kcas, flap_deg):
        import jsbsim  # noqa: PLC0415 (only this class needs it)

        fdm = jsbsim.FGFDMExec(None)  # the aircraft data that ships in the jsbsim package
        fdm.set_debug_level(0)
        if not fdm.load_model("B747"):
            raise RuntimeError("JSBSim aircraft B747 not found")
        fdm.set_dt(dt)
        for k, v in [("ic/lat-geod-deg", 43.7), ("ic/long-gc-deg", -79.4), ("ic/h-sl-ft", alt_ft),
                     ("ic/psi-true-deg", 90.0), ("ic/gamma-deg", 0.0), ("ic/vc-kts", kcas)]:
            fdm[k] = v
        fdm["fcs/flap-cmd-norm"] = flap_deg / 30.0
        fdm["gear/gear-cmd-norm"] = 0.0
        fdm.run_ic()
        fdm["fcs/flap-pos-deg"] = flap_deg
        fdm["gear/gear-pos-norm"] = 0.0
        for i in range(4):
            fdm[f"propulsion/engine[{i}]/set-running"] = 1
        fdm.run()
        fdm["simulation/do_simple_trim"] = 1  # raises if the trim fails
        self.fdm = fdm
        self.dt = dt
        self.theta_trim = fdm["attitude/theta-deg"]
        self.integral = fdm["fcs/elevator-cmd-norm"]

    def autopilot(self, pitch_above_trim_deg, bank_deg):
        """Column (positive: nose down) on the pitch error with pitch-rate damping and a slow
        integrator; wheel on the bank error with roll-rate damping."""
        f = self.fdm
        e = f["attitude/theta-deg"] - (self.theta_trim + pitch_above_trim_deg)
        col = 0.06 * e + self.integral + 2.0 * f["velocities/q-rad_sec"]
        if -1.0 < col < 1.0:
            self.integral = clip(self.integral + 0.02 * e * self.dt, -1.5, 1.5)
        f["fcs/elevator-cmd-norm"] = clip(col, -1.0, 1.0)
        ail = -0.06 * (f["attitude/phi-deg"] - bank_deg) - 2.5 * f["velocities/p-rad_sec"]
        f["fcs/aileron-cmd-norm"] = clip(ail, -1.0, 1.0)

    def step(self):
        self.fdm.run()

    def read(self):
        """Specific force at the pilot station (m/s^2), body rates (rad/s), alpha (rad), flap (deg),
        and pitch and bank (deg) for the summary. (JSBSim computes a-pilot from the previous
        frame's accelerations: it lags the rates by one JSBSim frame, 1/(180 * substeps) s.)"""
        f = self.fdm
        force = (f["accelerations/a-pilot-x-ft_sec2"] * FT, f["accelerations/a-pilot-y-ft_sec2"] * FT,
                 f["accelerations/a-pilot-z-ft_sec2"] * FT)
        rates = (f["velocities/p-rad_sec"], f["velocities/q-rad_sec"], f["velocities/r-rad_sec"])
        return force, rates, f["aero/alpha-rad"], f["fcs/flap-pos-deg"], f["attitude/theta-deg"], \
            f["attitude/phi-deg"]


def main():
    ap = argparse.ArgumentParser(description="JSBSim's B747 as hexcue's live flight model.")
    ap.add_argument("--prefix", default=hp.DEFAULT_PREFIX, help="the daemon's service prefix")
    ap.add_argument("--seconds", type=float, default=60.0, help="how long to fly (0: until Ctrl-C)")
    ap.add_argument("--substeps", type=int, default=1, help="JSBSim frames per 180 Hz tick")
    ap.add_argument("--altitude-ft", type=float, default=10000.0)
    ap.add_argument("--kcas", type=float, default=250.0)
    ap.add_argument("--flap-deg", type=float, default=0.0)
    ap.add_argument("--wait-daemon", type=float, default=20.0,
                    help="wait this long for the daemon's control service first (0: do not wait)")
    ap.add_argument("--quiet", action="store_true", help="no status lines on stderr")
    args = ap.parse_args()
    if args.substeps < 1:
        ap.error("--substeps must be at least 1")

    dt_tick = 1.0 / hp.RATE_HZ
    aircraft = Boeing747(dt_tick / args.substeps, args.altitude_ft, args.kcas, args.flap_deg)

    node = hp.node("hexcue-jsbsim")
    services = hp.open_services(node, args.prefix)
    publisher = services.aircraft.publisher_builder().create()
    commands = hp.subscriber(services.actuators)
    if args.wait_daemon > 0:
        hp.wait_for_daemon(services, args.wait_daemon)

    n_ticks = int(round(args.seconds * hp.RATE_HZ)) if args.seconds > 0 else None
    tick_ns = int(round(1e9 * dt_tick))
    summary = {
        "aircraft": aircraft.fdm.get_model_name(), "rate_hz": hp.RATE_HZ, "substeps": args.substeps,
        "theta_trim_deg": aircraft.theta_trim, "phases": [[n, s] for n, s in PHASES],
        "published": 0, "first_seq": 1, "last_seq": 0, "late_ticks": 0, "max_late_ms": 0.0,
        "resyncs": 0, "max_step_ms": 0.0,
        "extremes": {"theta_deg": [1e9, -1e9], "phi_deg": [1e9, -1e9], "q_radps": [1e9, -1e9],
                     "fz_mps2": [1e9, -1e9], "fx_mps2": [1e9, -1e9]},
        "commands": 0, "last_command": None,
    }
    ext = summary["extremes"]

    def widen(key, v):
        ext[key][0] = min(ext[key][0], v)
        ext[key][1] = max(ext[key][1], v)

    start = hp.monotonic_ns()
    k = 0
    seq = 0
    last_cmd = None
    try:
        while n_ticks is None or k < n_ticks:
            deadline = start + k * tick_ns
            hp.sleep_until_ns(deadline)
            woke = hp.monotonic_ns()
            late_ms = (woke - deadline) * 1e-6
            if late_ms > 100.0:
                # Descheduled for long (a laptop lid, a debugger): skip ahead instead of bursting.
                summary["resyncs"] += 1
                k = (woke - start) // tick_ns + 1
                continue
            summary["max_late_ms"] = max(summary["max_late_ms"], late_ms)
            if late_ms > 1000.0 * dt_tick:
                summary["late_ticks"] += 1
            t = k * dt_tick
            pitch_cmd, bank_cmd, phase = script(t)
            aircraft.autopilot(pitch_cmd, bank_cmd)
            for _ in range(args.substeps):
                aircraft.step()
            force, rates, alpha, flap, theta, phi = aircraft.read()
            seq += 1
            hp.send(publisher, hp.make_state(seq, t, force, rates, alpha, flap))
            summary["max_step_ms"] = max(summary["max_step_ms"], (hp.monotonic_ns() - woke) * 1e-6)
            widen("theta_deg", theta)
            widen("phi_deg", phi)
            widen("q_radps", rates[1])
            widen("fz_mps2", force[2])
            widen("fx_mps2", force[0])
            for c in hp.receive_all(commands):
                summary["commands"] += 1
                last_cmd = c
            if not args.quiet and k % int(5 * hp.RATE_HZ) == 0:
                daemon = (f"daemon {hp.state_name(last_cmd.state)}, input_seq {last_cmd.input_seq}"
                          if last_cmd is not None else "no command from the daemon yet")
                print(f"t={t:5.1f} s {phase:8s} pitch {theta:5.1f} deg bank {phi:5.1f} deg "
                      f"fz {force[2]:6.2f} m/s^2; seq {seq}; {daemon}", file=sys.stderr, flush=True)
            k += 1
    except KeyboardInterrupt:
        pass
    summary["published"] = seq
    summary["last_seq"] = seq
    summary["seconds"] = seq * dt_tick
    if last_cmd is not None:
        summary["last_command"] = {
            "seq": last_cmd.seq, "input_seq": last_cmd.input_seq,
            "state": hp.state_name(last_cmd.state), "tuning": hp.decode_str(last_cmd.tuning),
            "pose": list(last_cmd.pose),
        }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
