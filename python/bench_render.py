"""Cost of `render_mode="rgb_array"` pictures, measured from Python.

    python python/bench_render.py [--steps 300] [--pairs 10] [--terrain rough:0.104] [--width 480 --height 360]

Interleaved pairs (the order alternates) of one episode of `--steps` steps of the shipped
imu-contacts policy: without pictures (render_mode None) and with `env.render()` after every
step. Reported: each side's median steps/s, the median of the per-pair extra time per step
(the cost of a frame as a user sees it, numpy array included), and `render()` alone, called
`--steps` times on one state. Both episodes must end in the same state hash (drawing reads the
sim only). Figures, not assertions.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import gymnasium
import numpy as np

import quadsim

POLICY = Path(__file__).resolve().parents[1] / "docs" / "reproduction" / "policies" / "imu-contacts.json"


def episode(policy, args, render: bool):
    env = gymnasium.make(
        quadsim.ENV_ID, terrain=args.terrain, horizon=args.steps, gait_from=policy,
        obs_dtype=np.float64, render_mode="rgb_array" if render else None,
        width=args.width, height=args.height,
    )
    obs, _ = env.reset(seed=0)
    started = time.perf_counter()
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        if render:
            env.render()
        done = terminated or truncated
    wall = time.perf_counter() - started
    return wall, info["step"], info["state_hash"], env


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--pairs", type=int, default=10)
    ap.add_argument("--terrain", default="rough:0.104")
    ap.add_argument("--width", type=int, default=480)
    ap.add_argument("--height", type=int, default=360)
    args = ap.parse_args()
    policy = quadsim.Policy.load(POLICY)
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    off, on, extra, alone = [], [], [], []
    for k in range(args.pairs):
        runs = {}
        for render in ((False, True) if k % 2 == 0 else (True, False)):
            runs[render] = episode(policy, args, render)
        (w0, n0, h0, _), (w1, n1, h1, env) = runs[False], runs[True]
        assert h0 == h1, f"pair {k}: rendering changed the state hash ({h0} vs {h1})"
        off.append(n0 / w0)
        on.append(n1 / w1)
        extra.append((w1 - w0) / n1 * 1e3)
        started = time.perf_counter()
        for _ in range(args.steps):
            env.render()
        alone.append((time.perf_counter() - started) / args.steps * 1e3)
    q = lambda v: statistics.quantiles(v, n=4) if len(v) > 1 else [v[0]] * 3
    print(f"{args.pairs} pairs of {args.steps}-step episodes on {args.terrain}, {args.width} x {args.height} px")
    print(f"  without pictures: {statistics.median(off):.0f} steps/s")
    print(f"  render() every step: {statistics.median(on):.0f} steps/s")
    e, a = q(extra), q(alone)
    print(f"  extra time per step with a picture: {e[1]:.2f} ms (quartiles {e[0]:.2f}-{e[2]:.2f})")
    print(f"  render() alone: {a[1]:.2f} ms per frame (quartiles {a[0]:.2f}-{a[2]:.2f})")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
