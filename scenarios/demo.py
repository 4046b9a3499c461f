"""The embedded flight of `hexcue demo`: 30 s of the JSBSim B747 severe stall (s1), from 10 s
before control handover (pitch 45 deg, the stall) to the pull-out, time shifted to start at 0.

The demo is built into the binary (src/scenario.rs includes scenarios/demo.csv), so that
`cargo run --release -- demo` flies on a fresh machine without arguments.
Run: python3 scenarios/demo.py   (after scenarios/make.sh has made s1-severe-stall.csv)
"""
import csv
import pathlib

HERE = pathlib.Path(__file__).parent
START_S, LENGTH_S = 17.0, 30.0

with open(HERE / "s1-severe-stall.csv") as src, open(HERE / "demo.csv", "w", newline="") as dst:
    rows = csv.reader(src)
    out = csv.writer(dst, lineterminator="\n")
    header = next(rows)
    out.writerow(header)
    t_col = header.index("t_s")
    for row in rows:
        t = float(row[t_col])
        if START_S <= t < START_S + LENGTH_S:
            row[t_col] = f"{t - START_S:.6f}"
            out.writerow(row)
