#!/usr/bin/env python3
"""A minimal flight model and platform listener in one: publishes a scripted flight on
PREFIX/aircraft at 180 Hz, records what the daemon publishes on PREFIX/actuators and
PREFIX/telemetry, asks PREFIX/control for its status (and for a tuning that does not exist),
and prints one JSON summary.

The flight: level flight, then (from --pitch-at seconds) a pitch-up, a nose-up pitch rate of
--pitch-rate rad/s held for 1.5 s with the matching extra normal load, then level again.

    python3 scripted_client.py --prefix hexcue --seconds 6

Used by tests/python_client.rs; also a small example of joining hexcue from Python.
"""

import argparse
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import hexcue_protocol as hp  # noqa: E402


def flight(t, pitch_at, rate):
    """Specific force and body rates at time t: level, then a 1.5 s pull-up (smooth on/off)."""
    x = (t - pitch_at) / 1.5
    shape = math.sin(math.pi * x) ** 2 if 0.0 <= x <= 1.0 else 0.0
    q = rate * shape
    # the pull-up's centripetal acceleration at ~100 m/s shows as extra normal load (z down)
    fz = -hp.GRAVITY_MPS2 - 100.0 * q
    return (0.0, 0.0, fz), (0.0, q, 0.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--prefix", default=hp.DEFAULT_PREFIX)
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--pitch-at", type=float, default=4.0, help="start of the pull-up, s")
    ap.add_argument("--pitch-rate", type=float, default=0.1, help="peak pitch rate, rad/s")
    ap.add_argument("--first-seq", type=int, default=1)
    ap.add_argument("--wait-daemon", type=float, default=20.0)
    args = ap.parse_args()

    node = hp.node("hexcue-python-client")
    services = hp.open_services(node, args.prefix)
    publisher = services.aircraft.publisher_builder().create()
    commands_sub = hp.subscriber(services.actuators)
    telemetry_sub = hp.subscriber(services.telemetry)
    control = hp.wait_for_daemon(services, args.wait_daemon)

    status = control.status()
    status_before = hp.to_dict(status)

    dt_ns = int(1e9 / hp.RATE_HZ)
    n = int(args.seconds * hp.RATE_HZ)
    start = hp.monotonic_ns()
    published = []
    commands = []
    telemetry = []
    late = 0
    max_late_ms = 0.0
    for k in range(n):
        deadline = start + k * dt_ns
        hp.sleep_until_ns(deadline)
        late_ns = hp.monotonic_ns() - deadline
        max_late_ms = max(max_late_ms, late_ns * 1e-6)
        if late_ns > 20_000_000:
            late += 1
        t = k / hp.RATE_HZ
        force, rates = flight(t, args.pitch_at, args.pitch_rate)
        seq = args.first_seq + k
        hp.send(publisher, hp.make_state(seq, t, force, rates))
        published.append(seq)
        for c in hp.receive_all(commands_sub):
            commands.append((t, c))
        telemetry.extend(hp.receive_all(telemetry_sub))
    hp.sleep_until_ns(start + n * dt_ns + 20_000_000)
    commands.extend((args.seconds, c) for c in hp.receive_all(commands_sub))
    telemetry.extend(hp.receive_all(telemetry_sub))
    status_after = hp.to_dict(control.status())
    unknown_tuning = hp.to_dict(control.set_tuning("no-such-tuning"))

    print(json.dumps({
        "published": len(published),
        "first_seq": published[0] if published else None,
        "last_seq": published[-1] if published else None,
        "late_publishes": late,
        "max_late_ms": max_late_ms,
        "commands": len(commands),
        "actuators_max_buffer": services.actuators.static_config.subscriber_max_buffer_size,
        "states_seen": sorted({hp.state_name(c.state) for _, c in commands}),
        "command_seq": [c.seq for _, c in commands],
        "input_seq": [c.input_seq for _, c in commands],
        "state": [c.state for _, c in commands],
        "status_flags": [c.status_flags for _, c in commands],
        "pitch_rad": [c.pose[4] for _, c in commands],
        "client_time_s": [t for t, _ in commands],
        "tuning": hp.decode_str(commands[-1][1].tuning) if commands else "",
        "telemetry": len(telemetry),
        "telemetry_last": hp.to_dict(telemetry[-1]) if telemetry else None,
        "status_before": status_before,
        "status_after": status_after,
        "unknown_tuning": unknown_tuning,
    }))


if __name__ == "__main__":
    main()
