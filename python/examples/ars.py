"""Train a linear policy with Augmented Random Search (Mania et al. 2018, V2-t: observation
normalization, top-b directions) in a few lines of numpy on quadsim's Gymnasium environment,
and write a policy file that `trainer rollout` and `trainer eval` run bit for bit.

    python python/examples/ars.py [--iterations 8] [--directions 8] [--steps 400] [--out ars-policy.json]

`trainer train` is the same algorithm with the paper's sizes, worker processes and checkpoints;
this is the loop, for people who want to change it in Python.
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np

import quadsim


def episode(env, policy: quadsim.Policy, seed: int, seen: list | None = None):
    """(return per step, distance) of one episode, float64 all the way (bit-identical to
    `trainer rollout`); appends the observations to `seen` for the normalizer."""
    obs, info = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        if seen is not None:
            seen.append(obs)
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        total, done = total + reward, terminated or truncated
    return total / info["step"], info["distance_m"]


def merge(stats, xs):
    """Chan et al.'s merge of observations `xs` into (count, mean, m2)."""
    n, mean, m2 = stats
    xs = np.asarray(xs)
    nb, mb = len(xs), xs.mean(axis=0)
    m2b = ((xs - mb) ** 2).sum(axis=0)
    d, tot = mb - mean, n + nb
    return tot, mean + d * nb / tot, m2 + m2b + d * d * n * nb / tot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--obs", default="imu-contacts")
    ap.add_argument("--terrain", default="rough:0.06")
    ap.add_argument("--iterations", type=int, default=8)
    ap.add_argument("--directions", type=int, default=8)
    ap.add_argument("--top", type=int, default=4, help="best directions used per update")
    ap.add_argument("--steps", type=int, default=400, help="episode horizon")
    ap.add_argument("--step-size", type=float, default=0.03)
    ap.add_argument("--noise", type=float, default=0.05)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="ars-policy.json")
    args = ap.parse_args()

    env = gymnasium.make(
        quadsim.ENV_ID, obs=args.obs, terrain=args.terrain, horizon=args.steps, obs_dtype=np.float64
    )
    policy = quadsim.Policy.zero(args.obs)  # θ = 0: the open-loop gait
    theta = policy.theta
    rng = np.random.default_rng(args.seed)
    started = time.perf_counter()
    for it in range(args.iterations):
        deltas = rng.standard_normal((args.directions, *theta.shape))
        seen: list = []
        r = np.array([  # each direction's pair runs one terrain
            [episode(env, policy.with_theta(theta + s * args.noise * d), 1000 * it + k, seen)[0] for s in (1, -1)]
            for k, d in enumerate(deltas)
        ])
        top = np.argsort(-r.max(axis=1))[: args.top]
        sigma = r[top].std() or 1.0
        theta = theta + args.step_size / (args.top * sigma) * np.einsum("k,kij->ij", r[top, 0] - r[top, 1], deltas[top])
        policy = policy.with_theta(theta).with_normalizer(*merge(policy.normalizer, seen))
        ret, dist = episode(env, policy, seed=10_000)
        print(f"iteration {it}: eval return/step {ret:+.4f}, distance {dist:.2f} m")
    policy.save(args.out)
    ret, dist = episode(env, policy, seed=10_000)
    print(f"done in {time.perf_counter() - started:.1f} s; wrote {args.out}")
    print(
        f"`trainer rollout --policy {args.out} --seed 10000 --steps {args.steps} --terrain {args.terrain}` "
        f"ends in state hash {env.unwrapped.state_hash()} ({dist:.3f} m)"
    )


if __name__ == "__main__":
    main()
