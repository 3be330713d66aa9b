"""Throughput of quadsim from Python, against the Rust in-process loop of the same run.

    python python/bench.py [--steps 2000] [--repeats 5] [--terrain flat] [--envs 2] [--json]

Interleaved repeats (A B C D E, A B C D E, ...), medians with their spread:

- rust: `trainer rollout --via inproc`'s loop in Rust (sim + controller with the policy), in this
  process, timed from reset to the end of the episode;
- python: `gymnasium.make(...)` stepped from Python with `Policy.act(obs)` (the same work:
  policy, gait, IK, physics, plus the Python round trip and the info dict), timed the same way;
  `python, hash each step` with `info_hash=True` (the state hash in every step's info);
- vector 1 / 2 threads: `quadsim.VectorEnv(envs)` stepped with `Policy.act` on the batch,
  env-steps per second.

Prints the ratios python / rust and vector 2 threads / 1 thread, and checks that the Python
episode ended in the Rust one's state hash. Run it on a quiet machine: with the kernel's
autogroup scheduling (on here) a `nice 19` build in another terminal still takes its share of
the cores, and the 2-thread figure then measures the sharing, not the vector env. The load
average before and after is printed with the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import gymnasium
import numpy as np

import quadsim

POLICY = Path(__file__).resolve().parents[1] / "docs" / "reproduction" / "policies" / "imu-contacts.json"


def python_env(policy, terrain, steps, seed, info_hash=False):
    env = gymnasium.make(
        quadsim.ENV_ID, terrain=terrain, horizon=steps, gait_from=policy,
        obs_dtype=np.float64, info_hash=info_hash,
    )
    act, step = policy.act, env.step
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = step(act(obs))
    wall = time.perf_counter() - t0
    return info["step"] / wall, env.unwrapped.state_hash()


def vector_env(policy, terrain, steps, seed, n, threads):
    v = quadsim.VectorEnv(n, threads=threads, terrain=terrain, horizon=steps, gait_from=policy,
                          obs_dtype=np.float64, copy=False)
    act, step = policy.act, v.step
    t0 = time.perf_counter()
    obs, _ = v.reset(seed=seed)
    for _ in range(steps):
        obs, *_ = step(act(obs))
    wall = time.perf_counter() - t0
    v.close()
    return n * steps / wall


def summary(xs):
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs), "runs": xs}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--terrain", default="flat")
    ap.add_argument("--policy", default=str(POLICY))
    ap.add_argument("--envs", type=int, default=2, help="envs of the vector env")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    load_before = os.getloadavg()[0]
    policy = quadsim.Policy.load(args.policy)
    runs = {k: [] for k in ("rust", "python", "python, hash each step", "vector 1 thread", "vector 2 threads")}
    hashes = set()
    for r in range(args.repeats):
        sps, steps, h_rust = quadsim._bench_rust_rollout(policy, args.terrain, args.steps, args.seed)
        runs["rust"].append(sps)
        sps, h_py = python_env(policy, args.terrain, args.steps, args.seed)
        runs["python"].append(sps)
        hashes.add((h_rust, h_py))
        runs["python, hash each step"].append(python_env(policy, args.terrain, args.steps, args.seed, True)[0])
        runs["vector 1 thread"].append(vector_env(policy, args.terrain, args.steps, args.seed, args.envs, 1))
        runs["vector 2 threads"].append(vector_env(policy, args.terrain, args.steps, args.seed, args.envs, 2))
    s = {k: summary(v) for k, v in runs.items()}
    ratios = {
        "python / rust": [p / r for p, r in zip(runs["python"], runs["rust"])],
        "python hash each step / rust": [p / r for p, r in zip(runs["python, hash each step"], runs["rust"])],
        "vector 2 / 1 threads": [b / a for a, b in zip(runs["vector 1 thread"], runs["vector 2 threads"])],
    }
    same_bits = all(a == b for a, b in hashes)
    load = {"before": load_before, "after": os.getloadavg()[0]}
    if args.json:
        print(json.dumps({"settings": vars(args), "steps_per_s": s,
                          "ratios": {k: summary(v) for k, v in ratios.items()},
                          "same_state_hash": same_bits, "load_average_1min": load}))
        return
    print(f"{args.terrain}, {args.steps} steps per episode, {args.repeats} interleaved repeats, "
          f"policy {Path(args.policy).name}, vector env of {args.envs}; "
          f"load average {load['before']:.2f} before, {load['after']:.2f} after")
    for k, v in s.items():
        unit = "env-steps/s" if k.startswith("vector") else "steps/s"
        print(f"  {k:<22} {v['median']:8.0f} {unit} (median; {v['min']:.0f}–{v['max']:.0f})")
    for k, v in ratios.items():
        print(f"  {k:<28} {statistics.median(v):.3f} ({min(v):.3f}–{max(v):.3f})")
    print(f"  python episode ends in the rust episode's state hash: {same_bits} {sorted(hashes)[0][0]}")


if __name__ == "__main__":
    main()
