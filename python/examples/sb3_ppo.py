"""Train Stable-Baselines3 PPO on the quadsim env for a short budget, then evaluate it beside the
committed ARS policy and the open-loop gait (θ = 0) on the same episode seeds, and save a video
of the PPO policy.

    pip install ./python stable-baselines3 moviepy     # torch comes with stable-baselines3
    python python/examples/sb3_ppo.py [--timesteps 100000] [--episodes 10] [--out sb3-run]

Not run in CI (torch is several GB). All three controllers act through the same action space
(the 14 policy actions: clearance, penetration, and each foot's residual, in [-1, 1]) on top of
the same Bezier gait (the ARS policy's gait), and see the same observation space; the
evaluation episodes use seeds the training never saw (training resets draw from --seed, the
evaluation uses --eval-seed + i). PPO acts deterministically (the mean of its Gaussian).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium
import numpy as np

import quadsim

REPO = Path(__file__).resolve().parents[2]


def make_env(args: argparse.Namespace, policy: quadsim.Policy, horizon: int, render: bool = False):
    return gymnasium.make(
        quadsim.ENV_ID, obs=args.obs, terrain=args.terrain, horizon=horizon, gait_from=policy,
        obs_dtype=np.float64, render_mode="rgb_array" if render else None,
    )


def episode(env, act, seed: int) -> dict:
    obs, info = env.reset(seed=seed)
    ret, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        ret += float(reward)
        done = terminated or truncated
    return {
        "seed": seed, "steps": info["step"], "distance_m": info["distance_m"],
        "fallen": bool(info["fallen"]), "return_per_step": ret / max(info["step"], 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default=str(REPO / "docs/reproduction/policies/imu-contacts.json"),
                    help="the ARS policy compared with (its gait and observation space are used for all three)")
    ap.add_argument("--obs", default=None, help="observation space (default: the ARS policy's)")
    ap.add_argument("--terrain", default="rough:0.104")
    ap.add_argument("--timesteps", type=int, default=100_000, help="PPO's training budget (env steps)")
    ap.add_argument("--train-horizon", type=int, default=1000, help="training episode length (steps)")
    ap.add_argument("--episodes", type=int, default=10, help="evaluation episodes per controller")
    ap.add_argument("--eval-steps", type=int, default=2000, help="evaluation episode length (steps)")
    ap.add_argument("--seed", type=int, default=0, help="PPO's seed and its training resets'")
    ap.add_argument("--eval-seed", type=int, default=90_000, help="first evaluation episode seed")
    ap.add_argument("--out", default="sb3-run", help="folder for the model, results and video")
    args = ap.parse_args()

    from stable_baselines3 import PPO  # imported here so --help works without it

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ars = quadsim.Policy.load(args.policy)
    if args.obs is None:
        args.obs = ars.observation_space

    train_env = make_env(args, ars, args.train_horizon)
    model = PPO("MlpPolicy", train_env, seed=args.seed, verbose=0, device="cpu")
    t0 = time.monotonic()
    model.learn(total_timesteps=args.timesteps)
    train_s = time.monotonic() - t0
    model.save(out / "ppo")
    train_env.close()

    controllers = {
        "open loop (θ = 0)": lambda obs: np.zeros(quadsim.NUM_ACTIONS),
        f"ARS ({Path(args.policy).name})": ars.act,
        f"PPO ({args.timesteps} steps)": lambda obs: model.predict(obs, deterministic=True)[0],
    }
    env = make_env(args, ars, args.eval_steps)
    seeds = [args.eval_seed + i for i in range(args.episodes)]
    results = {name: [episode(env, act, s) for s in seeds] for name, act in controllers.items()}
    env.close()

    print(f"PPO trained {args.timesteps} env steps in {train_s:.0f} s; evaluation: {args.episodes} episodes "
          f"of {args.eval_steps} steps on {args.terrain}, seeds {seeds[0]}..{seeds[-1]}, obs {args.obs}")
    print(f"{'controller':<34} {'mean distance m':>16} {'min..max':>14} {'falls':>6} {'return/step':>12}")
    for name, rows in results.items():
        d = [r["distance_m"] for r in rows]
        print(f"{name:<34} {np.mean(d):>16.2f} {min(d):>6.2f}..{max(d):<6.2f} "
              f"{sum(r['fallen'] for r in rows):>4}/{len(rows)} {np.mean([r['return_per_step'] for r in rows]):>12.4f}")
    (out / "results.json").write_text(json.dumps({"args": vars(args), "train_s": train_s, "results": results}, indent=1))

    try:
        video_env = gymnasium.wrappers.RecordVideo(
            make_env(args, ars, args.eval_steps, render=True), video_folder=str(out), name_prefix="ppo",
            episode_trigger=lambda _: True, disable_logger=True,
        )
    except gymnasium.error.DependencyNotInstalled as e:
        print(f"no video: {e}")
        return
    episode(video_env, controllers[f"PPO ({args.timesteps} steps)"], seeds[0])
    video_env.close()
    print(f"wrote {', '.join(map(str, sorted(out.glob('ppo*.mp4'))))}")


if __name__ == "__main__":
    main()
