"""Record an episode as an MP4 with Gymnasium's RecordVideo wrapper, from the env's
``render_mode="rgb_array"`` pictures (software-rendered in Rust: no GPU, no display).

    pip install ./python moviepy      # RecordVideo writes MP4s through moviepy (imageio-ffmpeg)
    python python/examples/record_video.py [--policy FILE] [--terrain rough:0.104] [--steps 300] [--out videos]

The episode is ``trainer rollout --policy FILE --seed S --steps N --terrain T``'s, to the bit
(float64 observations, ``Policy.act``); the last line prints its state hash. ``--png FILE``
also writes the picture of step ``--png-step`` as a PNG.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium
import numpy as np

import quadsim

REPO = Path(__file__).resolve().parents[2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default=str(REPO / "docs/reproduction/policies/imu-contacts.json"))
    ap.add_argument("--terrain", default="rough:0.104")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="videos", help="folder RecordVideo writes into")
    ap.add_argument("--png", help="also write one picture as a PNG file")
    ap.add_argument("--png-step", type=int, default=150)
    args = ap.parse_args()

    policy = quadsim.Policy.load(args.policy)
    env = gymnasium.make(
        quadsim.ENV_ID, terrain=args.terrain, horizon=args.steps, gait_from=policy,
        obs_dtype=np.float64, render_mode="rgb_array",
    )
    env = gymnasium.wrappers.RecordVideo(
        env, video_folder=args.out, name_prefix=Path(args.policy).stem, episode_trigger=lambda _: True,
        disable_logger=True,
    )
    obs, info = env.reset(seed=args.seed)
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        done = terminated or truncated
        if args.png and info["step"] == args.png_step:
            Path(args.png).write_bytes(env.unwrapped.render_png())
    env.close()
    videos = sorted(Path(args.out).glob("*.mp4"))
    print(f"wrote {', '.join(map(str, videos))} (a {info['step']}-step episode at {env.metadata['render_fps']:g} fps)")
    print(
        f"{args.policy} on {args.terrain}, seed {args.seed}: {info['step']} steps, "
        f"{info['distance_m']:.3f} m forward, fallen {info['fallen']}, state hash {info['state_hash']}"
    )


if __name__ == "__main__":
    main()
