"""Throughput of quadsim from Python, against the Rust in-process loop of the same run.

    python python/bench.py [--steps 500] [--pairs 20] [--terrain flat] [--envs 2] [--json]

Two interleaved comparisons, each as `--pairs` back-to-back pairs (A B, B A, A B, ...: the
order alternates), so that a pair's two halves see the same machine; a ratio per pair, reported as the median with its
quartiles, and each side's median steps/s:

- rust vs python: one episode of `--steps` steps of `trainer rollout --via inproc`'s loop in
  Rust (sim + controller with the policy, in this process, timed from reset to the end), then
  the same episode through `gymnasium.make(...)` stepped from Python with `Policy.act(obs)`
  (the same work: policy, gait, IK, physics, plus the Python round trip and the info dict),
  timed the same way. Every pair's Python episode must end in the Rust one's state hash.
- vector env, 1 vs 2 threads: two `quadsim.VectorEnv(envs)` alive side by side, one stepped by
  1 thread and one by 2, `--steps` vector steps each per pair with `Policy.act` on the batch;
  env-steps per second.

With `--hash-each-step` the Python side puts the state hash in every step's info.

Run it on a quiet machine: with the kernel's autogroup scheduling (on here) a `nice 19` build in
another terminal still takes its share of the cores, and the 2-thread figure then measures the
sharing. The load average before and after is printed with the figures; `--wait-quiet S`
starts each pair only once the cores were 90 % idle (waiting up to S s), and says how many did.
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


def _cpu_times():
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    return sum(v), v[3] + v[4]  # total, idle + iowait


def wait_quiet(timeout_s: float, idle_min: float = 0.9, window_s: float = 0.3) -> bool:
    """Waits (up to `timeout_s`) until the cores were ≥ `idle_min` idle over `window_s`: another
    process's burst then falls between pairs rather than inside one. False on timeout (or
    where /proc/stat does not exist)."""
    end = time.monotonic() + timeout_s
    while True:
        try:
            t1, i1 = _cpu_times()
            time.sleep(window_s)
            t2, i2 = _cpu_times()
        except OSError:
            return False
        if (i2 - i1) >= idle_min * max(t2 - t1, 1):
            return True
        if time.monotonic() > end:
            return False


def python_episode(env, policy, seed):
    act, step = policy.act, env.step
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = step(act(obs))
    wall = time.perf_counter() - t0
    return info["step"] / wall, info["state_hash"]


def vector_block(v, policy, obs, steps):
    act, step = policy.act, v.step
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, *_ = step(act(obs))
    return v.num_envs * steps / (time.perf_counter() - t0), obs


def quartiles(xs):
    q = statistics.quantiles(xs, n=4) if len(xs) > 1 else [xs[0]] * 3
    return {"median": statistics.median(xs), "q1": q[0], "q3": q[2], "min": min(xs), "max": max(xs)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=500, help="steps per episode / per vector block")
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--terrain", default="flat")
    ap.add_argument("--policy", default=str(POLICY))
    ap.add_argument("--envs", type=int, default=2, help="envs of the vector env")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--hash-each-step", action="store_true")
    ap.add_argument("--wait-quiet", type=float, default=0.0, metavar="S",
                    help="before each pair, wait up to S seconds for the cores to be 90%% idle")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    load_before = os.getloadavg()[0]
    policy = quadsim.Policy.load(args.policy)
    # One env for every pair, as a user steps one env for many episodes (its passive checker
    # then runs once, at the first reset and step).
    env = gymnasium.make(
        quadsim.ENV_ID, terrain=args.terrain, horizon=args.steps, gait_from=policy,
        obs_dtype=np.float64, info_hash=args.hash_each_step,
    )

    quiet = {"python pairs": 0, "vector pairs": 0}
    rust, python, same = [], [], True
    for k in range(args.pairs):
        if args.wait_quiet:
            quiet["python pairs"] += wait_quiet(args.wait_quiet)
        # Which side goes first alternates, so that an order effect cancels.
        for side in (("rust", "python") if k % 2 == 0 else ("python", "rust")):
            if side == "rust":
                sps, _, h_rust = quadsim._bench_rust_rollout(policy, args.terrain, args.steps, args.seed)
                rust.append(sps)
            else:
                sps, h_py = python_episode(env, policy, args.seed)
                python.append(sps)
        same = same and h_py == h_rust
    # Long horizon: no autoreset inside the blocks.
    horizon = args.steps * args.pairs + 1
    vs = {t: quadsim.VectorEnv(args.envs, threads=t, terrain=args.terrain, horizon=horizon,
                               gait_from=policy, obs_dtype=np.float64, copy=False) for t in (1, 2)}
    obs = {t: v.reset(seed=args.seed)[0] for t, v in vs.items()}
    vec = {1: [], 2: []}
    for k in range(args.pairs):
        if args.wait_quiet:
            quiet["vector pairs"] += wait_quiet(args.wait_quiet)
        for t in ((1, 2) if k % 2 == 0 else (2, 1)):
            sps, obs[t] = vector_block(vs[t], policy, obs[t], args.steps)
            vec[t].append(sps)
    assert vs[1].state_hashes() == vs[2].state_hashes(), "1 and 2 threads ran the same episodes"
    load = {"before": load_before, "after": os.getloadavg()[0]}
    result = {
        "settings": vars(args),
        "load_average_1min": load,
        "steps_per_s": {"rust": quartiles(rust), "python": quartiles(python),
                        "vector 1 thread": quartiles(vec[1]), "vector 2 threads": quartiles(vec[2])},
        "ratios": {"python / rust": quartiles([p / r for p, r in zip(python, rust)]),
                   "vector 2 / 1 threads": quartiles([b / a for a, b in zip(vec[1], vec[2])])},
        "python_ends_in_rusts_state_hash": same,
        "pairs_started_on_a_quiet_machine": quiet if args.wait_quiet else None,
    }
    if args.json:
        print(json.dumps(result))
        return
    print(f"{args.terrain}, {args.steps} steps per episode or block, {args.pairs} interleaved pairs, "
          f"policy {Path(args.policy).name}, vector env of {args.envs}, "
          f"hash each step {args.hash_each_step}; load average {load['before']:.2f} before, "
          f"{load['after']:.2f} after")
    for k, v in result["steps_per_s"].items():
        unit = "env-steps/s" if k.startswith("vector") else "steps/s"
        print(f"  {k:<17} {v['median']:8.0f} {unit} (median; quartiles {v['q1']:.0f}–{v['q3']:.0f})")
    for k, v in result["ratios"].items():
        print(f"  {k:<21} {v['median']:.3f} (quartiles {v['q1']:.3f}–{v['q3']:.3f}; "
              f"range {v['min']:.3f}–{v['max']:.3f})")
    print(f"  every python episode ended in the rust episode's state hash: {same}")
    if args.wait_quiet:
        print(f"  pairs started on a quiet machine (≥ 90 % idle): {quiet['python pairs']} of "
              f"{args.pairs} python, {quiet['vector pairs']} of {args.pairs} vector")


if __name__ == "__main__":
    main()
