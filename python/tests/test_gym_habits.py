"""What Gymnasium users expect of an env beyond reset and step: the spec (max_episode_steps,
make(spec)), the lifecycle (close, ResetNeeded), copies and pickles at the same state hash,
and render_mode="rgb_array" (check_env, frames, state hashes unchanged by drawing)."""

from __future__ import annotations

import copy
import importlib.util
import dataclasses
import pickle
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import quadsim
from conftest import POLICIES

TERRAIN = "rough:0.104"


def walk(env, steps: int, seed: int = 5, policy: quadsim.Policy | None = None):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        a = policy.act(obs) if policy is not None else rng.uniform(-1, 1, 14)
        obs, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    return obs


def test_spec_max_episode_steps_is_the_horizon_and_make_spec_rebuilds_the_env():
    env = gymnasium.make(quadsim.ENV_ID, terrain=TERRAIN, horizon=120, obs_dtype="float64")
    assert env.spec.max_episode_steps == 120
    assert env.unwrapped.spec.max_episode_steps == 120
    assert env.spec.kwargs == {"terrain": TERRAIN, "horizon": 120, "obs_dtype": "float64"}
    assert gymnasium.make(quadsim.ENV_ID).spec.max_episode_steps == 1000
    again = gymnasium.make(env.spec)
    assert again.spec == env.spec
    for e in (env, again):
        walk(e, 500)
    assert again.unwrapped.state_hash() == env.unwrapped.state_hash()
    assert again.unwrapped.horizon == 120
    # The spec survives JSON (its kwargs are plain values) and pickle.
    from gymnasium.envs.registration import EnvSpec

    assert EnvSpec.from_json(env.spec.to_json()) == env.spec
    assert pickle.loads(pickle.dumps(env.spec)) == env.spec
    assert quadsim.QuadrupedEnv.reward_range == (-np.inf, np.inf)


def test_step_before_reset_and_after_the_end_raise_reset_needed():
    env = quadsim.QuadrupedEnv(horizon=3)
    with pytest.raises(gymnasium.error.ResetNeeded, match=r"step before reset\(\)"):
        env.step(np.zeros(14))
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(14))
    with pytest.raises(quadsim.ResetNeeded, match=r"episode ended at step 3 \(Horizon\)"):
        env.step(np.zeros(14))
    assert issubclass(quadsim.ResetNeeded, RuntimeError)


def test_close_releases_the_sim_and_later_calls_say_so():
    env = gymnasium.make(quadsim.ENV_ID)
    env.reset(seed=1)
    env.close()
    env.close()  # twice is allowed
    with pytest.raises(gymnasium.error.ClosedEnvironmentError, match=r"step: this env was closed"):
        env.unwrapped.step(np.zeros(14))
    with pytest.raises(gymnasium.error.ClosedEnvironmentError, match=r"reset: this env was closed"):
        env.unwrapped.reset(seed=1)
    assert env.unwrapped._core is None


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copy_is_at_the_same_step_with_the_same_state_hash(how):
    policy = quadsim.Policy.load(POLICIES / "imu-contacts.json")
    env = gymnasium.make(
        quadsim.ENV_ID, terrain=TERRAIN, horizon=400, gait_from=policy, obs_dtype=np.float64
    ).unwrapped
    walk(env, 137, seed=9, policy=policy)
    twin = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    assert twin is not env and twin._core is not env._core
    assert twin.state_hash() == env.state_hash()
    assert np.array_equal(twin.observation_f64(), env.observation_f64())
    # The same spec, its policy a copy (policies compare by identity; theirs are the same file).
    assert twin.spec.kwargs["gait_from"].to_json() == policy.to_json()
    same = lambda spec: dataclasses.replace(spec, kwargs={**spec.kwargs, "gait_from": None})
    assert same(twin.spec) == same(env.spec) and twin.horizon == 400
    # Both go on alike: the same next steps give the same hashes.
    for e in (env, twin):
        obs = e.observation_f64()
        for _ in range(50):
            obs, *_ = e.step(policy.act(obs))
    assert twin.state_hash() == env.state_hash()
    # A copy before the first reset still needs one; a copy of a closed env is closed.
    fresh = copy.deepcopy(quadsim.QuadrupedEnv())
    with pytest.raises(quadsim.ResetNeeded):
        fresh.step(np.zeros(14))
    env.close()
    with pytest.raises(gymnasium.error.ClosedEnvironmentError):
        copy.deepcopy(env).step(np.zeros(14))


def test_policies_pickle_to_the_same_bits():
    p = quadsim.Policy.load(POLICIES / "imu-force.json")
    q = pickle.loads(pickle.dumps(p))
    assert np.array_equal(q.theta, p.theta) and q.to_json() == p.to_json() and q.name == p.name


def test_check_env_with_rgb_array_passes_without_any_warning():
    env = gymnasium.make(quadsim.ENV_ID, terrain=TERRAIN, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []
    modes = ["rgb_array"] + (["rerun"] if importlib.util.find_spec("rerun") else [])
    assert env.metadata["render_modes"] == modes and env.metadata["render_fps"] == 100


def test_frames_have_the_size_asked_and_two_renders_of_a_state_are_identical():
    env = gymnasium.make(quadsim.ENV_ID, terrain=TERRAIN, render_mode="rgb_array")
    walk(env, 60)
    a, b = env.render(), env.render()
    assert a.shape == (360, 480, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b) and a is not b
    twin = copy.deepcopy(env.unwrapped)
    assert np.array_equal(twin.render(), a), "a copy draws the same picture"
    env.unwrapped.step(np.zeros(14))
    assert not np.array_equal(env.render(), a), "the next step is another picture"
    small = gymnasium.make(quadsim.ENV_ID, render_mode="rgb_array", width=64, height=48)
    small.reset(seed=0)
    assert small.render().shape == (48, 64, 3)
    assert small.unwrapped.render_png()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match=r"render size 0 × 48"):
        gymnasium.make(quadsim.ENV_ID, render_mode="rgb_array", width=0, height=48)
    with pytest.raises(ValueError, match=r"render_mode: 'human'"):
        quadsim.QuadrupedEnv(render_mode="human")


def test_rendering_off_or_on_changes_no_state_hash(rollout):
    policy = quadsim.Policy.load(POLICIES / "imu-contacts.json")
    want = rollout("--policy", str(POLICIES / "imu-contacts.json"), "--seed", "5", "--steps", "200", "--terrain", TERRAIN)
    hashes = {}
    for mode in (None, "rgb_array"):
        env = gymnasium.make(
            quadsim.ENV_ID, terrain=TERRAIN, horizon=200, gait_from=policy, obs_dtype=np.float64,
            render_mode=mode,
        )
        obs, _ = env.reset(seed=5)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            done = terminated or truncated
            if mode is not None:
                env.render()
        hashes[mode] = info["state_hash"]
    assert hashes[None] == hashes["rgb_array"] == want["state_hash"]


def test_record_video_gets_every_frame_from_the_env():
    """RecordVideo's frames are the env's renders (writing the MP4 needs moviepy, which CI
    does not install; `python/examples/record_video.py` writes one)."""
    env = gymnasium.make(quadsim.ENV_ID, terrain=TERRAIN, horizon=20, render_mode="rgb_array")
    frames = []
    wrapped = gymnasium.wrappers.RenderCollection(env)
    wrapped.reset(seed=2)
    for _ in range(20):
        wrapped.step(np.zeros(14))
    frames = wrapped.render()
    assert len(frames) == 21 and all(f.shape == (360, 480, 3) for f in frames)
    assert not np.array_equal(frames[0], frames[-1])
