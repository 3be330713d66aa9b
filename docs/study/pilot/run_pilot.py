#!/usr/bin/env python3
"""Terrain-calibration pilot: the open loop and the committed policies on ref9:H.

Runs `trainer rollout --json` per (height, controller, seed), niced, JOBS at a time, and
appends one JSON line per episode to the output file (existing lines are kept and skipped, so
an interrupted pilot continues). Usage:
  run_pilot.py TRAINER OUT.jsonl --heights 0.06,0.08 --seeds 20 --steps 4000 [--jobs 2]
"""
import argparse, json, os, subprocess, sys
from concurrent.futures import ThreadPoolExecutor

POLICIES = {
    "open-loop": ["--policy", "zero", "--obs", "imu"],
    "imu": ["--policy", "docs/reproduction/policies/imu.json"],
    "imu-force": ["--policy", "docs/reproduction/policies/imu-force.json"],
    "imu-contacts": ["--policy", "docs/reproduction/policies/imu-contacts.json"],
}
# Pilot seeds: far from the study's planned training (1001-1005, 2001-2003) and evaluation
# (base 9000) seeds.
SEED0 = 700_000

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("trainer"); ap.add_argument("out")
    ap.add_argument("--heights", required=True)
    ap.add_argument("--seeds", type=int, required=True)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    done = set()
    if os.path.exists(a.out):
        for line in open(a.out):
            r = json.loads(line)
            done.add((r["height_m"], r["controller"], r["seed"]))
    todo = [(float(h), c, SEED0 + i) for h in a.heights.split(",") for i in range(a.seeds)
            for c in POLICIES if (float(h), c, SEED0 + i) not in done]
    def run(job):
        h, c, s = job
        cmd = ["nice", "-n", "10", a.trainer, "rollout", *POLICIES[c], "--terrain", f"ref9:{h}",
               "--seed", str(s), "--steps", str(a.steps), "--json"]
        out = subprocess.run(cmd, capture_output=True, text=True)
        if out.returncode != 0:
            sys.exit(f"{' '.join(cmd)}: {out.stderr}")
        r = json.loads(out.stdout)
        r.update(height_m=h, controller=c, seed=s, horizon_steps=a.steps)
        return r
    with ThreadPoolExecutor(a.jobs) as ex, open(a.out, "a") as f:
        for r in ex.map(run, todo):
            f.write(json.dumps(r, sort_keys=True) + "\n"); f.flush()

if __name__ == "__main__":
    main()
