"""Train a linear policy with Augmented Random Search (Mania et al. 2018, V1-t) in a few lines
of numpy, on quadsim's Gymnasium environment, and write a policy file that `trainer rollout`
and `trainer eval` run bit for bit.

    python python/examples/ars.py [--iterations 5] [--directions 4] [--steps 300] [--out ars.json]

(The trainer's own `trainer train` is the full V2-t with online normalization and workers;
this is the loop the paper describes, with a fixed, empty normalizer.)
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np

import quadsim


def episode(env, policy: quadsim.Policy, seed: int) -> tuple[float, float]:
    """(return per step, distance) of one episode; float64 all the way (bit-identical)."""
    obs, info = env.reset(seed=seed)
    total, terminated, truncated = 0.0, False, False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        total += reward
    return total / info["step"], info["distance_m"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--obs", default="imu-contacts")
    ap.add_argument("--terrain", default="rough:0.06")
    ap.add_argument("--iterations", type=int, default=5)
    ap.add_argument("--directions", type=int, default=4)
    ap.add_argument("--steps", type=int, default=300, help="episode horizon")
    ap.add_argument("--step-size", type=float, default=0.03)
    ap.add_argument("--noise", type=float, default=0.05)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="ars-policy.json")
    args = ap.parse_args()

    env = gymnasium.make(
        quadsim.ENV_ID, obs=args.obs, terrain=args.terrain, horizon=args.steps, obs_dtype=np.float64
    )
    base = quadsim.Policy.zero(args.obs)
    theta = np.zeros_like(base.theta)  # θ = 0: the open-loop gait
    rng = np.random.default_rng(args.seed)
    started = time.perf_counter()
    for it in range(args.iterations):
        deltas = rng.standard_normal((args.directions, *theta.shape))
        seed = 1000 * it  # each direction's pair runs one terrain
        r = np.array([
            [episode(env, base.with_theta(theta + s * args.noise * d), seed + k)[0] for s in (1, -1)]
            for k, d in enumerate(deltas)
        ])
        sigma = r.std() or 1.0
        theta = theta + args.step_size / (args.directions * sigma) * np.einsum("k,kij->ij", r[:, 0] - r[:, 1], deltas)
        ret, dist = episode(env, base.with_theta(theta), seed=10_000)
        print(f"iteration {it}: eval return/step {ret:+.4f}, distance {dist:.2f} m")
    policy = base.with_theta(theta)
    policy.save(args.out)
    ret, dist = episode(env, policy, seed=10_000)
    info_hash = env.unwrapped.state_hash()
    print(f"done in {time.perf_counter() - started:.1f} s; wrote {args.out}")
    print(
        f"trainer rollout --policy {args.out} --seed 10000 --steps {args.steps} --terrain {args.terrain} "
        f"ends in state hash {info_hash} (distance {dist:.3f} m)"
    )


if __name__ == "__main__":
    main()
