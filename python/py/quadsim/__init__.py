"""quadsim as a Gymnasium environment.

``import quadsim`` registers ``quadsim/Quadruped-v0``::

    import gymnasium, quadsim
    env = gymnasium.make("quadsim/Quadruped-v0", obs="imu-contacts", terrain="rough:0.104")
    obs, info = env.reset(seed=5)          # the episode of `trainer rollout --seed 5`
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

The sim (rapier3d) and the controller (Bezier gait, IK) run in this process, in Rust, with the
GIL released during the physics. See ``QuadrupedEnv`` for the spaces, ``VectorEnv`` for N envs
stepped across threads, and ``Policy`` for policy files (``trainer train`` writes them).
``quadsim.ray_ars`` trains like ``trainer train``, to the same θ bits, with the rollouts on Ray
actors (``pip install ray``).

Same bits as ``trainer rollout``: build the env with ``obs_dtype=numpy.float64`` (the controller's
own f64 observation, not rounded to float32), compute each action with ``Policy.act`` (float64,
in Rust, the same code as the controller) and pass it to ``step`` unchanged (actions are always
read as float64; never cast them to float32). Then the episode is ``trainer rollout --policy FILE
--seed S --via inproc`` step for step, and ``info["state_hash"]`` at its end is that command's
``state_hash``.
"""

from __future__ import annotations

import os
import dataclasses
import importlib.util
import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from ._quadsim import NUM_ACTIONS, Policy, _Env, _EnvOptions, _VectorEnv, __version__
from ._quadsim import bench_rust_rollout as _bench_rust_rollout

__all__ = ["QuadrupedEnv", "VectorEnv", "Policy", "ResetNeeded", "NUM_ACTIONS", "ENV_ID", "__version__"]

#: The registered id.
ENV_ID = "quadsim/Quadruped-v0"

_U64 = 2**64


def _obs_dtype(obs_dtype: Any) -> np.dtype:
    dtype = np.dtype(obs_dtype)
    if dtype not in (np.dtype(np.float32), np.dtype(np.float64)):
        raise ValueError(f"obs_dtype: {dtype} is not float32 or float64")
    return dtype


def _env_options(obs, terrain, horizon, action, gait_from, urdf, config) -> _EnvOptions:
    """The checked options of QuadrupedEnv and VectorEnv (Rust checks the rest, by name)."""
    if int(horizon) < 1:
        raise ValueError(f"horizon: {horizon}; an episode needs at least 1 step")
    return _EnvOptions(obs, terrain, int(horizon), action, gait_from, urdf, config)


class ResetNeeded(gymnasium.error.ResetNeeded, RuntimeError):
    """``step`` before the first ``reset``, or after the episode ended (Gymnasium's
    ``ResetNeeded``; also a ``RuntimeError``)."""


def _closed(what: str) -> gymnasium.error.ClosedEnvironmentError:
    return gymnasium.error.ClosedEnvironmentError(
        f"{what}: this env was closed (close() released its sim); make a new one"
    )


def _spaces(core: Any, dtype: np.dtype) -> tuple[spaces.Box, spaces.Box]:
    """The observation and action Boxes of a core (see QuadrupedEnv for the bounds)."""
    lo, hi = core.observation_bounds()
    big = np.finfo(dtype).max
    lo = np.where(np.isinf(lo), -big, lo).astype(dtype)
    hi = np.where(np.isinf(hi), big, hi).astype(dtype)
    alo, ahi = core.action_bounds()
    obs_space = spaces.Box(lo, hi, dtype=dtype)
    act_space = spaces.Box(alo.astype(np.float32), ahi.astype(np.float32), dtype=np.float32)
    return obs_space, act_space


def _seed(seed: Any) -> int:
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed: {seed!r} is not an integer")
    if not 0 <= int(seed) < _U64:
        raise ValueError(f"seed: {seed} is outside [0, 2**64)")
    return int(seed)


def _check_options(options: dict[str, Any] | None) -> None:
    if options:
        raise ValueError(f"options: unknown keys {sorted(options)} (this env takes none)")


class QuadrupedEnv(gymnasium.Env):
    """The quadruped of quadsim: one in-process sim and the paper's controller.

    Args:
        obs: observation space, ``"imu"`` (12), ``"imu-force"`` (24) or ``"imu-contacts"``
            (16); default ``"imu-contacts"``, or ``gait_from``'s.
        terrain: ``"flat"``, ``"slope"``, ``"rough:HEIGHT_M"``, ``"blocks:HEIGHT_M"`` or
            ``"incline:DEG"`` (the CLI's ``--terrain``).
        horizon: steps after which an episode is truncated (default 1000, ``trainer rollout``'s
            ``--steps``; 100 steps per simulated second).
        action: ``"policy"`` (default): the paper's 14 policy outputs in [-1, 1] — clearance
            height, penetration depth, then Δx, Δy, Δz of the FL, FR, BL, BR feet — fed through
            the Bezier gait, the heading hold and the IK of the Rust controller; values outside
            [-1, 1] are clipped as the controller clips the linear policy's. ``"joint-targets"``:
            12 joint position targets (rad, ``[leg][hip, upper, lower]``, FL FR BL BR) straight
            to the servos, within the URDF limits (the Box bounds; the sim clips beyond).
        gait_from: a ``Policy`` or policy-file path whose gait and action scaling the env uses
            (its θ is not: the actions are yours); default: the default gait and scaling.
        urdf, config: a robot URDF and a sim config JSON file (the CLIs' ``--urdf``,
            ``--config``); default: the bundled robot and the built-in config.
        obs_dtype: ``numpy.float32`` (default) or ``numpy.float64`` (the controller's exact
            values: use it for bit-identical replays).
        info_hash: whether ``info`` carries ``state_hash`` at every step; by default (False) it
            does at ``reset`` and at an episode's last step only, because hashing the world
            costs about a tenth of a step (``env.unwrapped.state_hash()`` gives it any time).
        render_mode: None (default: nothing is drawn or held) or ``"rgb_array"``: ``render()``
            returns the current step as a (height, width, 3) uint8 picture, drawn in software
            (no GPU, no display): the URDF collision shapes, the ground around the robot as a
            shaded heightfield, each foot's contact (green: stance, grey: swing; also the
            squares top left, FL FR over BL BR) and its GRF as a red arrow (6 mm per N). The
            camera follows the base from behind, left and above. ``metadata["render_fps"]`` is
            the control rate (100). ``"rerun"``: every step is logged to Rerun in the layout of
            ``trainer rollout --rerun`` (the same entity paths, ``step`` and ``sim_time``
            timelines, robot, terrain, feet, GRF arrows, contact lanes, foot targets and plots),
            each episode its own recording; ``render()`` returns None. Needs the Rerun extra
            (``pip install 'quadsim[rerun]'``, rerun-sdk 0.36.3); without it, an ImportError
            that says so, and ``metadata["render_modes"]`` lists it only where rerun-sdk is
            installed (``check_env`` makes an env of each listed mode). See
            ``quadsim.rerun_view``.
        width, height: the picture's size (px; default 480 × 360).
        rerun_path: with ``render_mode="rerun"``, the ``.rrd`` file of the first episode (episode
            k ≥ 1 of this env goes to ``<stem>-<k>.rrd`` beside it); None (default) streams to a
            live viewer instead (connecting to one listening on the default port, else spawning
            ``rerun``; with neither a viewer nor a display, ``reset`` raises, naming this).

    Observation (unnormalized; units as sensed; base frame x forward, y left, z up): slots 0-1
    roll, pitch (rad; Box bounds [-π, π] and [-π/2, π/2]); 2-4 angular velocity ω (rad/s); 5-7
    angular acceleration (rad/s², finite difference of ω over one step); 8-11 gait phase S(t)
    of FL, FR, BL, BR (cycle fraction, [0, 1]); then ``imu-force``: 12-23 the ground reaction
    force of each foot, x y z (N, force of the ground on the robot); ``imu-contacts``: 12-15
    the contact bits (0 or 1, [0, 1]). ω, angular acceleration and forces have no physical
    bound: their Box bounds are the dtype's largest finite value. ``slot_names`` names them.

    Reward: the sim's per-step reward (paper eq. 4 with the configured forward term; with the
    default config, forward displacement from the start − 10(|roll| + |pitch|) − 0.03 Σ|ω|).
    Its range is (−∞, ∞) (``reward_range``): the forward term (metres from the start) and the
    rate term have no fixed bound. Until the fall detector ends an episode (1 rad of tilt by
    default) |roll| + |pitch| stays below 1.5 rad, so the tilt term stays above −15.
    ``terminated``: the robot fell. ``truncated``: ``horizon`` steps without a fall.

    ``info``: ``step``, ``seed``, ``distance_m`` and ``lateral_m`` (base displacement along
    world x and y since reset, m), ``return_per_step`` (the rewards' sum / steps, as
    ``trainer rollout`` reports), ``fallen``, ``grf_f_base`` ((4, 3), N, base frame, FL FR BL
    BR), ``contact`` ((4,), 0 or 1), ``state_hash`` (16 hex digits, ``trainer rollout``'s; at
    reset and at the episode's last step, or every step with ``info_hash=True``).

    Seeds: ``reset(seed=s)`` runs the episode of ``trainer rollout --seed s`` (terrain and
    dynamics keyed by ``s``); ``reset()`` without a seed runs the previous episode's seed + 1
    (0 first).

    Spec: made by ``gymnasium.make``, ``env.spec.max_episode_steps`` is ``horizon`` and
    ``gymnasium.make(env.spec)`` builds the same env (``spec.kwargs`` are the arguments given).

    Lifecycle: ``step`` before the first ``reset``, or after the episode ended, raises
    ``quadsim.ResetNeeded`` (Gymnasium's ``ResetNeeded``, also a ``RuntimeError``); ``close()``
    releases the sim, after which every call but ``close`` raises Gymnasium's
    ``ClosedEnvironmentError``. ``copy.deepcopy(env)`` and ``pickle`` rebuild the env from its
    construction arguments and replay the current episode's seed and actions: the copy is at
    the same step with the same state hash (a ``urdf=``/``config=`` file is read again). A copy
    of a ``render_mode="rerun"`` env logs nothing (it would write over the original's files).
    """

    #: ``"rerun"`` is listed where rerun-sdk is installed (the Rerun extra): Gymnasium's
    #: ``check_env`` makes an env of every listed mode, and without the SDK that one raises.
    metadata = {
        "render_modes": ["rgb_array"] + (["rerun"] if importlib.util.find_spec("rerun") else []),
        "render_fps": 100,
    }

    #: The per-step reward has no fixed bound (see "Reward" above): Gymnasium 1.x dropped
    #: ``Env.reward_range``; it is kept for tools that still read it.
    reward_range = (-math.inf, math.inf)

    def __init__(
        self,
        obs: str | None = None,
        terrain: str = "flat",
        horizon: int = 1000,
        action: str = "policy",
        gait_from: Any = None,
        urdf: str | os.PathLike | None = None,
        config: str | os.PathLike | None = None,
        obs_dtype: Any = np.float32,
        info_hash: bool = False,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        rerun_path: str | os.PathLike | None = None,
    ) -> None:
        # Kept for copies and pickles: an env is rebuilt from them, then replayed.
        self._kwargs = dict(
            obs=obs, terrain=terrain, horizon=horizon, action=action, gait_from=gait_from,
            urdf=urdf, config=config, obs_dtype=obs_dtype, info_hash=info_hash,
            render_mode=render_mode, width=width, height=height, rerun_path=rerun_path,
        )
        if render_mode not in (None, "rgb_array", "rerun"):
            raise ValueError(f"render_mode: {render_mode!r}; None, 'rgb_array' or 'rerun'")
        if rerun_path is not None and render_mode != "rerun":
            raise ValueError("rerun_path: only with render_mode='rerun'")
        self._rerun = None
        if render_mode == "rerun":
            from . import rerun_view

            rerun_view.import_rerun()  # the extra's ImportError before anything is built
        options = _env_options(obs, terrain, horizon, action, gait_from, urdf, config)
        dtype = _obs_dtype(obs_dtype)
        size = (int(width), int(height)) if render_mode == "rgb_array" else None
        self._core = _Env(options, dtype == np.float64, size, render_mode == "rerun")
        if render_mode == "rerun":
            what = (
                f"`quadsim.QuadrupedEnv(obs={self._core.obs!r}, terrain={terrain!r}, "
                f"action={action!r})` in Python, actions from the caller."
            )
            self._rerun = rerun_view.RerunLogger(self._core, rerun_path, what)
        self.observation_space, self.action_space = _spaces(self._core, dtype)
        self._info_hash = bool(info_hash)
        self._next_seed = 0
        self._needs_reset = True
        self.render_mode = render_mode
        # One picture per control step.
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self._core.control_dt_s}

    @property
    def spec(self) -> gymnasium.envs.registration.EnvSpec | None:
        """The spec ``gymnasium.make`` gave, with ``max_episode_steps`` = ``horizon`` (the env
        truncates there itself; ``gymnasium.make(env.spec)`` rebuilds this env)."""
        return self.__dict__.get("_spec")

    @spec.setter
    def spec(self, value: gymnasium.envs.registration.EnvSpec | None) -> None:
        if value is not None and value.max_episode_steps is None:
            value = dataclasses.replace(value, max_episode_steps=self.horizon)
        self._spec = value

    def _live(self, what: str) -> Any:
        if self._core is None:
            raise _closed(what)
        return self._core

    @property
    def slot_names(self) -> list[str]:
        """The name of each observation slot."""
        return self._live("slot_names").slot_names

    @property
    def horizon(self) -> int:
        """Steps per episode at most."""
        return int(self._kwargs["horizon"])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        core = self._live("reset")
        s = self._next_seed if seed is None else _seed(seed)
        _check_options(options)
        super().reset(seed=seed)
        obs, info = core.reset(s)
        self._next_seed = (s + 1) % _U64
        self._needs_reset = False
        if self._rerun is not None:
            self._rerun.begin()
        return obs, info

    def step(self, action):
        core = self._core
        if core is None:
            raise _closed("step")
        if self._needs_reset:
            raise ResetNeeded("step before reset(): call reset() to start an episode")
        try:
            out = core.step(action, self._info_hash)
        except RuntimeError as e:
            raise ResetNeeded(str(e)) from None
        if self._rerun is not None:
            self._rerun.step()
        return out

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``: the picture of the current step, a (height, width,
        3) uint8 array (a software rendering in Rust; the sim is only read, so the state hash
        is the same with or without pictures). With ``"rerun"``: None (each step was logged
        already). Otherwise None, with Gymnasium's warning."""
        core = self._live("render")
        if self.render_mode == "rerun":
            return None
        if self.render_mode is None:
            gymnasium.logger.warn(
                "You are calling render method without specifying any render mode. "
                "Make the env with render_mode='rgb_array'."
            )
            return None
        return core.render()

    def render_png(self) -> bytes:
        """The picture of the current step as PNG bytes (``render_mode="rgb_array"``)."""
        return self._live("render_png").render_png()

    def state_hash(self) -> str:
        """The sim's state hash now (16 hex digits)."""
        return self._live("state_hash").state_hash()

    def observation_f64(self) -> np.ndarray:
        """The current observation in float64, whatever ``obs_dtype`` is."""
        return self._live("observation_f64").observation_f64()

    @property
    def rerun_recording(self) -> Any:
        """With ``render_mode="rerun"``: the current episode's ``rerun.RecordingStream`` (to log
        more of your own into it), or None before the first reset and otherwise."""
        return None if self._rerun is None else self._rerun.recording

    def close(self) -> None:
        """Releases the sim (and closes the Rerun recording: a file gets its footer); later
        calls but ``close`` raise ``ClosedEnvironmentError``."""
        if self.__dict__.get("_rerun") is not None:
            self._rerun.close()
            self._rerun = None
        self._core = None

    def __getstate__(self) -> dict[str, Any]:
        """The construction arguments, the episode's seed and the actions of its steps: enough
        to rebuild the env where it is, to the bit (``copy.deepcopy``, ``pickle``)."""
        state = {
            "kwargs": self._kwargs, "spec": self.spec, "next_seed": self._next_seed,
            "needs_reset": self._needs_reset, "np_random": self._np_random,
            "np_random_seed": self._np_random_seed, "closed": self._core is None,
        }
        if self._core is not None:
            state["seed"], state["actions"] = self._core.seed, self._core.actions()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state["kwargs"])
        # A copy logs nothing to Rerun: it would write over the original's files.
        self._rerun = None
        if state["closed"]:
            self._core = None
        elif not state["needs_reset"]:
            self._core.replay(state["seed"], state["actions"])
        self.spec = state["spec"]
        self._next_seed = state["next_seed"]
        self._needs_reset = state["needs_reset"]
        self._np_random = state["np_random"]
        self._np_random_seed = state["np_random_seed"]


class VectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` quadrupeds stepped together in Rust across ``threads`` threads.

    Takes ``QuadrupedEnv``'s arguments, and:

    Args:
        num_envs: the number of envs.
        threads: threads stepping them (the calling thread and ``threads - 1`` workers; default
            ``min(num_envs, os.cpu_count())``). The GIL is released while they run.
        copy: return copies of the observation buffer (default, as Gymnasium's vector envs);
            ``False`` returns the one preallocated ``(num_envs, dim)`` array that every step
            overwrites in place.

    Seeds: ``reset(seed=s)`` runs env i on seed ``s + i``; afterwards env i's next episode runs
    its last seed + ``num_envs``, so no two envs share a seed. Autoreset: Gymnasium's
    ``NEXT_STEP`` mode (an env that ended is reset by the following ``step``, which ignores its
    action and returns its reset observation with reward 0). Each env's episode has the bits of
    ``trainer rollout`` on its seed, whichever thread steps it.

    ``infos``: ``distance_m``, ``step`` and ``seed`` of each env (with their ``_`` masks).
    """

    metadata = {"render_modes": [], "autoreset_mode": gymnasium.vector.AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        threads: int | None = None,
        obs: str | None = None,
        terrain: str = "flat",
        horizon: int = 1000,
        action: str = "policy",
        gait_from: Any = None,
        urdf: str | os.PathLike | None = None,
        config: str | os.PathLike | None = None,
        obs_dtype: Any = np.float32,
        copy: bool = True,
        render_mode: str | None = None,
    ) -> None:
        n = int(num_envs)
        if n < 1:
            raise ValueError(f"num_envs: {num_envs}; at least 1")
        if render_mode is not None:
            raise ValueError(f"render_mode: {render_mode!r}; the vector env renders nothing (QuadrupedEnv does)")
        options = _env_options(obs, terrain, horizon, action, gait_from, urdf, config)
        threads = min(n, os.cpu_count() or 1) if threads is None else int(threads)
        dtype = _obs_dtype(obs_dtype)
        self._core = _VectorEnv(n, threads, options)
        self.single_observation_space, self.single_action_space = _spaces(self._core, dtype)
        self.num_envs = n
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.copy = bool(copy)
        self._obs = np.zeros((n, self._core.obs_dim), dtype=dtype)
        self._reward = np.zeros(n, dtype=np.float64)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._truncated = np.zeros(n, dtype=np.bool_)
        self._distance = np.zeros(n, dtype=np.float64)
        self._steps = np.zeros(n, dtype=np.uint64)
        self._seeds = np.zeros(n, dtype=np.uint64)
        self._mask = np.ones(n, dtype=np.bool_)

    @property
    def threads(self) -> int:
        """Threads stepping the envs."""
        return self._core.threads

    def _infos(self) -> dict[str, Any]:
        self._core.episode_stats(self._distance, self._steps, self._seeds)
        m = self._mask
        return {
            "distance_m": self._distance.copy(), "_distance_m": m.copy(),
            "step": self._steps.copy(), "_step": m.copy(),
            "seed": self._seeds.copy(), "_seed": m.copy(),
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise ValueError(f"seed: {seed!r}; an int (env i runs seed + i) or None")
        seed = None if seed is None else _seed(seed)
        _check_options(options)
        super().reset(seed=seed)
        self._core.reset(
            seed,
            self._obs, self._reward, self._terminated, self._truncated,
        )
        obs = self._obs.copy() if self.copy else self._obs
        return obs, self._infos()

    def step(self, actions):
        self._core.step(actions, self._obs, self._reward, self._terminated, self._truncated)
        obs = self._obs.copy() if self.copy else self._obs
        return (
            obs,
            self._reward.copy(),
            self._terminated.copy(),
            self._truncated.copy(),
            self._infos(),
        )

    def state_hashes(self) -> list[str]:
        """Each env's state hash now (16 hex digits)."""
        return self._core.state_hashes()

    def close_extras(self, **kwargs: Any) -> None:
        self._core = None


def _register() -> None:
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="quadsim:QuadrupedEnv",
            vector_entry_point="quadsim:VectorEnv",
            disable_env_checker=False,
        )


_register()
