"""The vector env: Gymnasium's vector API, one preallocated observation array, NEXT_STEP
autoreset, and every env's episode the single env's, with 1 or 2 threads."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import quadsim
from conftest import POLICIES


def run(n, threads, steps, policy, seed=3, copy=True):
    v = quadsim.VectorEnv(n, threads=threads, horizon=steps, gait_from=policy, obs_dtype=np.float64, copy=copy)
    obs, infos = v.reset(seed=seed)
    for _ in range(steps):
        obs, rew, term, trunc, infos = v.step(policy.act(obs))
    assert trunc.all() and not term.any()
    return v, infos


def test_vector_env_is_a_gymnasium_vector_env():
    v = gymnasium.make_vec(quadsim.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", obs="imu-force")
    assert isinstance(v.unwrapped, quadsim.VectorEnv)
    assert v.observation_space.shape == (3, 24) and v.action_space.shape == (3, 14)
    assert v.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    obs, infos = v.reset(seed=0)
    assert obs.shape == (3, 24) and obs.dtype == np.float32
    assert list(infos["seed"]) == [0, 1, 2] and infos["_seed"].all()
    obs, rew, term, trunc, infos = v.step(v.action_space.sample())
    assert rew.shape == (3,) and term.dtype == np.bool_
    v.close()


def test_every_env_runs_the_single_envs_episode_with_one_or_two_threads():
    p = quadsim.Policy.load(POLICIES / "imu-contacts.json")
    v1, i1 = run(3, 1, 100, p)
    v2, i2 = run(3, 2, 100, p)
    assert v2.threads == 2
    assert v1.state_hashes() == v2.state_hashes()
    assert list(i1["seed"]) == [3, 4, 5]
    for i, h in enumerate(v1.state_hashes()):
        env = gymnasium.make(quadsim.ENV_ID, horizon=100, gait_from=p, obs_dtype=np.float64)
        obs, _ = env.reset(seed=3 + i)
        for _ in range(100):
            obs, *_ , info = env.step(p.act(obs))
        assert info["state_hash"] == h
        assert info["distance_m"] == i1["distance_m"][i]


def test_autoreset_is_next_step_with_the_next_seeds():
    v = quadsim.VectorEnv(2, threads=2, horizon=3)
    _, infos = v.reset()
    assert list(infos["seed"]) == [0, 1], "unseeded at first: seeds 0..n, as the single env's 0"
    _, infos = v.reset()
    assert list(infos["seed"]) == [2, 3]
    v.reset(seed=10)
    for _ in range(3):
        obs, rew, term, trunc, infos = v.step(np.zeros((2, 14)))
    assert trunc.all()
    obs, rew, term, trunc, infos = v.step(np.full((2, 14), 0.5))
    assert not trunc.any() and np.all(rew == 0)
    assert list(infos["seed"]) == [12, 13] and list(infos["step"]) == [0, 0]


def test_preallocated_buffer_without_copy_and_errors_name_env_and_index():
    v = quadsim.VectorEnv(2, threads=1, copy=False)
    obs, _ = v.reset(seed=0)
    obs2, *_ = v.step(np.zeros((2, 14)))
    assert obs2 is obs, "copy=False returns the one preallocated array"
    a = np.zeros((2, 14))
    a[1, 7] = np.nan
    with pytest.raises(ValueError, match=r"actions\[1, 7\] is NaN"):
        v.step(a)
    with pytest.raises(ValueError, match=r"action has shape \(14,\); expected \(2, 14\)"):
        v.step(np.zeros(14))
    with pytest.raises(ValueError, match=r"threads = 3: must be between 1 and the number of envs \(2\)"):
        quadsim.VectorEnv(2, threads=3)
