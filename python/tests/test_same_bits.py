"""Same bits as the Rust rollouts: the env stepped with a policy file's linear policy ends in
`trainer rollout --policy FILE --seed S --via inproc`'s state hash, in every observation space,
with trained policies (θ and normalizer from `trainer train`) and with a random θ written from
Python. The path is float64 end to end: the env's float64 observation, `Policy.act` (the
controller's own code), the action passed to `step` unchanged."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import quadsim
from conftest import POLICIES

SPACES = ["imu", "imu-force", "imu-contacts"]
STEPS = 300
TERRAIN = "rough:0.104"
SEED = 5


def env_rollout(policy: quadsim.Policy, obs_dtype=np.float64, seed=SEED, steps=STEPS):
    env = gymnasium.make(
        quadsim.ENV_ID, terrain=TERRAIN, horizon=steps, gait_from=policy, obs_dtype=obs_dtype
    )
    obs, info = env.reset(seed=seed)
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        if terminated or truncated:
            return info


@pytest.mark.parametrize("space", SPACES)
def test_trained_policy_gives_trainer_rollouts_state_hash(space, rollout):
    path = POLICIES / f"{space}.json"
    want = rollout("--policy", str(path), "--seed", str(SEED), "--steps", str(STEPS), "--terrain", TERRAIN)
    zero = rollout("--policy", "zero", "--obs", space, "--seed", str(SEED), "--steps", str(STEPS), "--terrain", TERRAIN)
    assert want["state_hash"] != zero["state_hash"], "the trained policy changes the episode"
    got = env_rollout(quadsim.Policy.load(path))
    assert got["state_hash"] == want["state_hash"]
    assert got["step"] == want["steps"]
    assert got["fallen"] == want["fallen"]
    # Same bits, so the same floats (JSON round-trips them exactly).
    assert got["distance_m"] == want["distance_m"]
    assert got["return_per_step"] == want["return_per_step"]


@pytest.mark.parametrize("space", SPACES)
def test_random_theta_written_from_python_gives_the_same_hash(space, rollout, tmp_path):
    zero = quadsim.Policy.zero(space)
    theta = np.random.default_rng(13).normal(0.0, 0.4, size=zero.theta.shape)
    policy = zero.with_theta(theta)
    path = tmp_path / f"random-{space}.json"
    policy.save(path)
    again = quadsim.Policy.load(path)
    assert np.array_equal(again.theta, theta), "save → load keeps θ's bits"
    want = rollout("--policy", str(path), "--seed", "2", "--steps", "200", "--terrain", TERRAIN)
    got = env_rollout(again, seed=2, steps=200)
    assert got["state_hash"] == want["state_hash"]
    assert got["step"] == want["steps"]


def test_float32_observations_lose_the_bits(rollout):
    """Why the same-bits path is float64: the default float32 observation rounds the inputs of
    θ · normalize(o), and the episode drifts from the Rust one."""
    path = POLICIES / "imu-force.json"
    want = rollout("--policy", str(path), "--seed", str(SEED), "--steps", str(STEPS), "--terrain", TERRAIN)
    got = env_rollout(quadsim.Policy.load(path), obs_dtype=np.float32)
    assert got["state_hash"] != want["state_hash"]


def test_policy_act_takes_batches_and_names_bad_shapes():
    p = quadsim.Policy.load(POLICIES / "imu-contacts.json")
    obs = np.random.default_rng(1).normal(size=(5, 16))
    batch = p.act(obs)
    assert batch.shape == (5, 14) and batch.dtype == np.float64
    for i in range(5):
        assert np.array_equal(batch[i], p.act(obs[i]))
    with pytest.raises(ValueError, match=r"obs has shape \(12,\); expected \(16,\)"):
        p.act(np.zeros(12))
    with pytest.raises(ValueError, match=r"theta has shape \(14, 12\); expected \(14, 16\)"):
        p.with_theta(np.zeros((14, 12)))
    with pytest.raises(ValueError, match=r"theta\[2, 3\] is NaN"):
        t = np.zeros((14, 16))
        t[2, 3] = np.nan
        p.with_theta(t)
    count, mean, m2 = p.normalizer
    q = p.with_normalizer(count, mean, m2)
    assert np.array_equal(q.act(obs), batch), "the same statistics, the same bits"
    with pytest.raises(ValueError, match=r"m2 has shape \(3,\); expected \(16,\)"):
        p.with_normalizer(count, mean, np.zeros(3))
    with pytest.raises(ValueError, match=r"normalizer.m2"):
        p.with_normalizer(count, mean, -np.ones(16))
    assert p.observation_space == "imu-contacts"
    assert len(p.slot_names) == 16 and p.slot_names[12] == "contact_FL"
    with pytest.raises(ValueError, match="cannot read"):
        quadsim.Policy.load("/nonexistent/policy.json")


def test_a_fall_terminates_like_trainer_rollout_with_the_same_config(rollout, tmp_path):
    """`config=` is the CLIs' `--config`: with the fall threshold lowered to 0.05 rad of tilt
    the 0.104 m terrain ends the open-loop episode early, `terminated` and not `truncated`,
    at trainer rollout's step and hash."""
    cfg = tmp_path / "low-fall.json"
    cfg.write_text('{"fall": {"max_tilt_rad": 0.05}}')
    env = gymnasium.make(quadsim.ENV_ID, obs="imu", terrain=TERRAIN, horizon=5000, config=str(cfg))
    env.reset(seed=1)
    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.zeros(14))
    assert terminated and not truncated and info["fallen"] and info["step"] < 5000
    want = rollout("--config", str(cfg), "--obs", "imu", "--seed", "1", "--steps", "5000", "--terrain", TERRAIN)
    assert want["fallen"] and want["steps"] == info["step"]
    assert want["state_hash"] == info["state_hash"]
