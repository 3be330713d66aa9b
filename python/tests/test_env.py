"""The Gymnasium environment: registration, check_env, spaces, info, seeds and errors."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import quadsim

DIMS = {"imu": 12, "imu-force": 24, "imu-contacts": 16}


def test_check_env_passes_without_warnings():
    env = gymnasium.make(quadsim.ENV_ID, obs="imu-contacts", terrain="rough:0.104")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("space", list(DIMS))
def test_spaces_are_the_documented_ones(space):
    env = gymnasium.make(quadsim.ENV_ID, obs=space)
    n = DIMS[space]
    assert env.observation_space.shape == (n,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == (14,) and env.action_space.dtype == np.float32
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    lo, hi = env.observation_space.low, env.observation_space.high
    assert lo[0] == np.float32(-math.pi) and hi[1] == np.float32(math.pi / 2)
    assert np.all(lo[8:12] == 0) and np.all(hi[8:12] == 1)
    assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
    names = env.unwrapped.slot_names
    assert len(names) == n and names[:2] == ["roll", "pitch"]
    obs, info = env.reset(seed=1)
    assert obs.dtype == np.float32 and obs in env.observation_space
    for _ in range(20):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs in env.observation_space
        assert isinstance(reward, float)


def test_info_carries_distance_grfs_contacts_and_hash():
    env = gymnasium.make(quadsim.ENV_ID, obs="imu-force", horizon=50)
    obs, info = env.reset(seed=3)
    assert info["step"] == 0 and info["seed"] == 3 and len(info["state_hash"]) == 16
    for k in range(50):
        obs, reward, terminated, truncated, info = env.step(np.zeros(14))
        assert ("state_hash" in info) == (k == 49), "hashed at the last step only, by default"
    assert truncated and not terminated
    assert info["step"] == 50
    assert info["grf_f_base"].shape == (4, 3)
    assert info["contact"].shape == (4,) and set(info["contact"]) <= {0, 1}
    # The observation's GRF slots are info's forces (float32-rounded).
    assert np.array_equal(obs[12:24], info["grf_f_base"].reshape(-1).astype(np.float32))
    # Standing and trotting on flat ground, the feet carry about the weight (28.6 N).
    assert 15 < info["grf_f_base"][:, 2].sum() < 45
    assert info["distance_m"] > 0.02, "the open-loop trot walks forward"
    assert info["state_hash"] == env.unwrapped.state_hash()
    with pytest.raises(RuntimeError, match=r"episode ended at step 50 \(Horizon\).*reset\(\)"):
        env.step(np.zeros(14))
    every = gymnasium.make(quadsim.ENV_ID, info_hash=True)
    every.reset(seed=3)
    assert len(every.step(np.zeros(14))[4]["state_hash"]) == 16


def test_seeds_are_trainer_seeds_and_unseeded_resets_count_up():
    env = gymnasium.make(quadsim.ENV_ID, terrain="rough:0.104", horizon=5)
    a, _ = env.reset(seed=11)
    _, info = env.reset()
    assert info["seed"] == 12
    b, _ = env.reset(seed=11)
    assert np.array_equal(a, b)
    for _ in range(5):
        env.step(np.zeros(14))
    h1 = env.unwrapped.state_hash()
    env.reset(seed=11)
    for _ in range(5):
        env.step(np.zeros(14))
    assert env.unwrapped.state_hash() == h1


def test_bad_arguments_are_value_errors_naming_what_is_wrong():
    with pytest.raises(ValueError, match=r"terrain: .*rough:abc.*not a number"):
        gymnasium.make(quadsim.ENV_ID, terrain="rough:abc")
    with pytest.raises(ValueError, match=r"obs: unknown observation space 'imu-grf'"):
        gymnasium.make(quadsim.ENV_ID, obs="imu-grf")
    with pytest.raises(ValueError, match=r"action 'joints'"):
        gymnasium.make(quadsim.ENV_ID, action="joints")
    with pytest.raises(ValueError, match=r"obs_dtype"):
        gymnasium.make(quadsim.ENV_ID, obs_dtype=np.int32)
    env = gymnasium.make(quadsim.ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action has shape \(13,\); expected \(14,\)"):
        env.step(np.zeros(13))
    with pytest.raises(ValueError, match=r"action has shape \(1, 14\); expected \(14,\)"):
        env.step(np.zeros((1, 14)))
    a = np.zeros(14)
    a[3] = np.nan
    with pytest.raises(ValueError, match=r"action\[3\] is NaN"):
        env.step(a)
    a[3] = np.inf
    with pytest.raises(ValueError, match=r"action\[3\] is inf"):
        env.step(a)
    with pytest.raises(ValueError, match=r"seed: -1 is outside"):
        env.reset(seed=-1)
    with pytest.raises(ValueError, match=r"options: unknown keys \['x'\]"):
        env.reset(options={"x": 1})
    # Nothing stepped: the episode goes on.
    _, _, _, _, info = env.step(np.zeros(14))
    assert info["step"] == 1


def test_joint_targets_mode_takes_twelve_angles_within_the_urdf_limits():
    env = gymnasium.make(quadsim.ENV_ID, action="joint-targets", horizon=100)
    space = env.action_space
    assert space.shape == (12,) and np.all(space.low < space.high)
    env.reset(seed=0)
    # The standing pose the sim resets to (SimConfig's stand_q_joint, rad): held, the robot
    # stands out the horizon.
    stand = np.array([0.0, -0.944_112_886_868_106_7, 1.584_751_017_532_221_3] * 4)
    stand = np.clip(stand, space.low, space.high)
    for _ in range(100):
        obs, reward, terminated, truncated, info = env.step(stand)
        assert not terminated
    assert truncated


def test_gait_from_must_read_the_asked_space():
    from conftest import POLICIES

    with pytest.raises(ValueError, match=r"obs 'imu' but the gait's policy file .*imu-force.json reads 'imu-force'"):
        gymnasium.make(quadsim.ENV_ID, obs="imu", gait_from=str(POLICIES / "imu-force.json"))
    env = gymnasium.make(quadsim.ENV_ID, gait_from=str(POLICIES / "imu-force.json"))
    assert env.observation_space.shape == (24,)
