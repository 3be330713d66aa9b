#!/usr/bin/env python3
"""PLAN.md §1.1's calibration on the pilot-trained imu policy: `trainer eval survival` on
ref9:H for each H of a grid, with the study's evaluation protocol (randomized dynamics,
friction 0.8-1.5, 5000-step horizon, stop at the patch edge), 40 paired episodes per height
on calibration base seed 7000 (never the study's 9000). Each height's records go to
OUT/<H>/episodes.jsonl (figures removed); an existing complete folder is skipped, so an
interrupted calibration continues. Prints one line per height: crossed (patch edge reached,
not fallen), fallen, short at the horizon, for the policy and the open loop.
Usage: calibrate.py TRAINER POLICY OUT --heights 0.08,0.085 [--episodes 40]
"""
import argparse, json, os, subprocess, sys

def summary(path):
    crossed = fallen = short = n = 0
    dist = 0.0
    with open(path) as f:
        next(f)  # the plan
        for line in f:
            r = json.loads(line)["result"]
            n += 1
            dist += r["distance_m"]
            if r["fallen"]:
                fallen += 1
            elif r["end"] == "distance":
                crossed += 1
            else:
                short += 1
    return n, crossed, fallen, short, dist / max(n, 1)

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("trainer"); ap.add_argument("policy"); ap.add_argument("out")
    ap.add_argument("--heights", required=True)
    ap.add_argument("--episodes", type=int, default=40)
    a = ap.parse_args()
    for h in a.heights.split(","):
        d = os.path.join(a.out, h)
        done = os.path.exists(os.path.join(d, "summary.json"))
        if not done:
            cmd = [a.trainer, "eval", "survival", "--policy", a.policy, "--terrain", f"ref9:{h}",
                   "--episodes", str(a.episodes), "--max-steps", "5000", "--seed", "7000",
                   "--randomize-dynamics", "--friction-range", "0.8,1.5", "--out", d, "--force"]
            out = subprocess.run(cmd, capture_output=True, text=True)
            if out.returncode != 0:
                sys.exit(f"{' '.join(cmd)}: {out.stderr}")
            for root, _, files in os.walk(d):
                for name in files:
                    if name.endswith((".png", ".svg")):
                        os.remove(os.path.join(root, name))
        for who, p in [("policy", os.path.join(d, "episodes.jsonl")),
                       ("open loop", os.path.join(d, "open-loop", "episodes.jsonl"))]:
            n, c, fl, sh, md = summary(p)
            print(f"H {h} {who:9}: {c:2}/{n} crossed ({100*c/n:5.1f} %), {fl:2} fallen, "
                  f"{sh:2} short, mean distance {md:5.2f} m", flush=True)

if __name__ == "__main__":
    main()
