#!/usr/bin/env python3
"""Pilot table from run_pilot.py's JSON lines: per height and controller, the share of
episodes that crossed the 8.925 m patch edge and were not fallen at the end (with a Wilson 95 %
interval), the fall share, the share alive but short of the edge at the horizon and the mean distance."""
import json, math, sys
from collections import defaultdict

EDGE_M = 8.925
ORDER = ["open-loop", "imu", "imu-force", "imu-contacts"]

def wilson(k, n, z=1.96):
    if n == 0:
        return (0.0, 0.0)
    p = k / n; d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d; w = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, 100 * (c - w)), min(100.0, 100 * (c + w)))

rows = defaultdict(list)
for line in open(sys.argv[1]):
    r = json.loads(line); rows[(r["height_m"], r["controller"])].append(r)
print("| H (m) | controller | n | crossed, alive | 95 % | fallen | short at horizon | mean distance (m) |")
print("|---|---|---|---|---|---|---|---|")
for h in sorted({k[0] for k in rows}):
    for c in ORDER:
        rs = rows.get((h, c), [])
        if not rs:
            continue
        n = len(rs)
        ok = sum(1 for r in rs if r["distance_m"] > EDGE_M and not r["fallen"])
        fell = sum(1 for r in rs if r["fallen"])
        stuck = sum(1 for r in rs if not r["fallen"] and r["distance_m"] <= EDGE_M)
        lo, hi = wilson(ok, n)
        dist = sum(r["distance_m"] for r in rs) / n
        print(f"| {h} | {c} | {n} | {ok} ({100*ok/n:.0f} %) | [{lo:.0f}, {hi:.0f}] | {fell} | {stuck} | {dist:.2f} |")
