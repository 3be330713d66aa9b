"""``render_mode="rerun"``: each step of a ``QuadrupedEnv`` logged to Rerun, in the recording
layout of ``trainer rollout --rerun`` (``viewer/src/layout.rs`` and ``viewer/src/recorder.rs``).

Needs the package's Rerun extra (``pip install 'quadsim[rerun]'``: rerun-sdk 0.36.3, the
version the Rust recorder writes with); ``rerun`` is imported only when such an env is made.

The scene is the one ``render_mode="rgb_array"`` draws, computed in Rust (``_Env.scene_static``
and ``_Env.scene_frame``: link poses by forward kinematics, GRFs in the world, the gait's foot
targets, the terrain mesh with its normals and colours); this module only hands it to the SDK,
with the Rust recorder's entity paths, timelines (``step``, ``sim_time``), application id,
colours, sizes, series names, recording properties and default blueprint.

Each episode (each ``reset``) is its own recording (a new recording id, named
``"<scenario> seed <seed>"``): with ``rerun_path`` the first episode goes to that file and
episode k ≥ 1 of the env to ``<stem>-<k><suffix>`` beside it; without one, every episode is
streamed to a live viewer (``spawn``: the viewer already listening on Rerun's default port, else
a new one).
"""

from __future__ import annotations

import os
import socket
import sys
import uuid
from pathlib import Path
from typing import Any

import numpy as np

#: What ``render_mode="rerun"`` needs; the extra that installs it.
RERUN_VERSION = "0.36.3"
EXTRA_HINT = "pip install 'quadsim[rerun]'"

APPLICATION_ID = "quadsim"
TIMELINE_STEP = "step"
TIMELINE_SIM_TIME = "sim_time"
FOOT_NAMES = ("FL", "FR", "BL", "BR")
DEFAULT_ACTION_NAMES = (
    "clearance", "penetration",
    "FL_dx", "FL_dy", "FL_dz", "FR_dx", "FR_dy", "FR_dz",
    "BL_dx", "BL_dy", "BL_dz", "BR_dx", "BR_dy", "BR_dz",
)
#: Series names of the 12 joint targets of ``action="joint-targets"``.
JOINT_TARGET_NAMES = tuple(f"{f}_{j}" for f in FOOT_NAMES for j in ("hip", "upper", "lower"))

# The Rust recorder's `paths`, colours and sizes (viewer/src/layout.rs, recorder.rs).
WORLD = "world"
ROBOT = "world/robot"
TERRAIN = "world/terrain"
FEET = "world/feet"
ATTITUDE = "plots/attitude"
BASE_HEIGHT = "plots/base_height"
DISTANCE = "plots/distance"
REWARD = "plots/reward"
GRF_NORM = "plots/grf_norm"
CONTACT = "plots/contact"
CONTACT_STATE = "plots/contact_state"
ACTIONS = "plots/actions"
DESCRIPTION = "description"
PROPERTY = "quadsim"

VISUAL_RGBA = (150, 160, 178, 255)
COLLISION_RGBA = (255, 150, 30, 255)
STANCE_RGBA = (40, 200, 90, 255)
SWING_RGBA = (210, 210, 210, 255)
GRF_RGBA = (230, 50, 50, 255)
TARGET_RGBA = (240, 200, 0, 255)
FOOT_MARKER_RADIUS_M = 0.014
TARGET_MARKER_RADIUS_M = 0.007
GRF_ARROW_RADIUS_M = 0.004
LINK_AXES_LENGTH_M = 0.03
#: Length of a GRF arrow per newton (m/N), the recorder's default.
GRF_ARROW_M_PER_N = 0.01
STANCE, SWING = "stance", "swing"

#: The terrain mesh reaches this far around the start (m), and ahead of it as far as a robot
#: walking 1 m/s gets in the horizon (the Rust recording crops to the path it knows afterwards).
TERRAIN_MARGIN_M = 1.0
TERRAIN_HALF_WIDTH_M = 2.0
TERRAIN_AHEAD_M_PER_S = 1.0
#: The port of the live viewer (Rerun's default).
VIEWER_PORT = 9876
#: How long closing a live recording waits for the viewer to take what was logged (s).
LIVE_FLUSH_TIMEOUT_S = 5.0


def _listening(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


def _check_viewer_can_be_had() -> None:
    """Refuses a live recording that no viewer could take: none listening and, on Linux, no
    display to spawn one on (a spawned viewer would exit at once, and the SDK would then wait
    for it without end when the recording is closed)."""
    headless = sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    )
    if headless and not _listening(VIEWER_PORT):
        raise RuntimeError(
            f"render_mode='rerun' without rerun_path: no Rerun viewer listens on "
            f"127.0.0.1:{VIEWER_PORT} and there is no display to spawn one on; pass "
            "rerun_path='episode.rrd' (then `rerun episode.rrd`) or start a viewer first"
        )


def import_rerun() -> Any:
    """``rerun``, or an ImportError that names the extra."""
    try:
        import rerun
    except ImportError as e:
        raise ImportError(
            f"render_mode='rerun' needs rerun-sdk=={RERUN_VERSION}, the package's Rerun extra: "
            f"{EXTRA_HINT}"
        ) from e
    return rerun


def _path(rr: Any, prefix: str, *names: str) -> str:
    """``prefix/name/...`` with each name one path part (as the recorder's `path_of`)."""
    return "/".join([prefix, *(rr.escape_entity_path_part(n) for n in names)])


def episode_path(base: str | os.PathLike, episode: int) -> Path:
    """The file of the env's episode ``episode`` (0: ``base``; k: ``<stem>-<k><suffix>``)."""
    p = Path(base)
    return p if episode == 0 else p.with_name(f"{p.stem}-{episode}{p.suffix}")


def _blueprint(rr: Any) -> Any:
    """The recorder's default layout: the world left, the plots in a grid right."""
    import rerun.blueprint as rrb

    def series(name: str, ent: str) -> Any:
        return rrb.TimeSeriesView(name=name, origin=ent)

    plots = rrb.Grid(
        series("roll, pitch (rad)", ATTITUDE),
        series("base height (m)", BASE_HEIGHT),
        series("forward distance (m)", DISTANCE),
        series("reward", REWARD),
        series("|GRF| (N)", GRF_NORM),
        rrb.StateTimelineView(name="contact", origin=CONTACT_STATE),
        series("actions (raw)", ACTIONS),
        rrb.TextDocumentView(name="recording", origin=DESCRIPTION),
        grid_columns=2,
    )
    world = rrb.Spatial3DView(name="world", origin=WORLD)
    return rrb.Blueprint(
        rrb.Horizontal(world, plots, column_shares=[1.2, 1.0]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIMELINE_STEP, play_state="following", state="collapsed"),
    )


def _description(info: dict[str, Any], n_links: int, what: str) -> str:
    return (
        "# quadsim recording\n\n"
        "| | |\n| --- | --- |\n"
        f"| scenario | `{info['scenario']}` |\n| seed | {info['seed']} |\n"
        f"| policy hash | `{info['policy_hash']}` |\n| config hash | `{info['config_hash']}` |\n"
        f"| robot | `{info['robot_name']}` ({n_links} links) |\n\n"
        "World frame: x forward, y left, z up; SI units, angles in rad. "
        "GRF arrows at the feet in the world frame; feet green in stance, grey in swing; "
        f"yellow dots are the gait's foot targets.\n\n{what}\n"
    )


class RerunLogger:
    """Logs a ``_Env``'s episodes: ``begin`` at each reset, ``step`` after each step."""

    def __init__(self, core: Any, path: str | os.PathLike | None, what: str) -> None:
        self.rr = import_rerun()
        self._core = core
        self._path = path
        self._what = what
        self._episodes = 0
        self._rec: Any = None
        self._last_contact: np.ndarray | None = None
        self._links: list[str] = []
        self._action_names = DEFAULT_ACTION_NAMES if core.action == "policy" else JOINT_TARGET_NAMES

    @property
    def recording(self) -> Any:
        """The current episode's ``rerun.RecordingStream`` (None before the first reset)."""
        return self._rec

    def begin(self) -> None:
        """A new recording for the episode just reset, with its static part."""
        self.close()
        rr = self.rr
        core = self._core
        x0, y0 = core.scene_frame()["link_translations_m"][0][:2]
        ahead = TERRAIN_AHEAD_M_PER_S * core.horizon * core.control_dt_s
        scene = core.scene_static(
            (x0 - TERRAIN_MARGIN_M, x0 + ahead + TERRAIN_MARGIN_M),
            (y0 - TERRAIN_HALF_WIDTH_M, y0 + TERRAIN_HALF_WIDTH_M),
        )
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
        blueprint = _blueprint(rr)
        if self._path is not None:
            rec.save(episode_path(self._path, self._episodes), default_blueprint=blueprint)
        else:
            _check_viewer_can_be_had()
            # Rerun's spawn connects to a viewer already listening on its port, else starts one.
            rec.spawn(port=VIEWER_PORT, default_blueprint=blueprint)
        # Only simulated time and steps mean anything; the file is then a function of its input.
        rec.set_log_time_enabled(False)
        rec.send_recording_name(f"{scene['scenario']} seed {scene['seed']}")
        self._rec = rec
        self._episodes += 1
        self._last_contact = None
        self._log_static(scene)

    def _log_static(self, scene: dict[str, Any]) -> None:
        rr, rec = self.rr, self._rec
        links = scene["links"]
        info = {**scene}
        rec.send_property(
            PROPERTY,
            rr.AnyValues(
                policy_hash=scene["policy_hash"],
                scenario=scene["scenario"],
                seed=np.array([scene["seed"]], dtype=np.uint64),
                config_hash=scene["config_hash"],
                robot=scene["robot_name"],
                link_parents=[f"{l['name']}:{l['parent'] or ''}" for l in links],
            ),
        )
        rec.log(DESCRIPTION, rr.TextDocument(_description(info, len(links), self._what), media_type="text/markdown"), static=True)
        rec.log(WORLD, rr.ViewCoordinates.FLU, static=True)
        rec.log(
            TERRAIN,
            rr.Mesh3D(
                vertex_positions=scene["terrain_vertices"].astype(np.float32),
                triangle_indices=scene["terrain_triangles"],
                vertex_normals=scene["terrain_normals"].astype(np.float32),
                vertex_colors=scene["terrain_colors"],
            ),
            static=True,
        )
        self._links = [_path(rr, ROBOT, l["name"]) for l in links]
        for link, ent in zip(links, self._links):
            if not link["geometry"]:
                rec.log(ent, rr.TransformAxes3D(LINK_AXES_LENGTH_M), static=True)
            counts = {"visual": 0, "collision": 0}
            for g in link["geometry"]:
                role = g["role"]
                child = f"{ent}/{rr.escape_entity_path_part(f'{role}_{counts[role]}')}"
                counts[role] += 1
                fill = "Solid" if role == "visual" else "MajorWireframe"
                color = g["color_rgba"] or (VISUAL_RGBA if role == "visual" else COLLISION_RGBA)
                rec.log(child, self._transform(g["translation_m"], g["rotation_xyzw"]), static=True)
                if g["shape"] == "box":
                    shape = rr.Boxes3D(half_sizes=[np.float32(g["half_extents_m"])], fill_mode=fill, colors=[color])
                elif g["shape"] == "cylinder":
                    shape = rr.Cylinders3D(
                        lengths=[np.float32(2.0 * g["half_length_m"])],
                        radii=[np.float32(g["radius_m"])],
                        fill_mode=fill,
                        colors=[color],
                    )
                else:
                    shape = rr.Ellipsoids3D(radii=[np.float32(g["radius_m"])], fill_mode=fill, colors=[color])
                rec.log(child, shape, static=True)

        def names(ent: str, series: list[str] | tuple[str, ...]) -> None:
            rec.log(ent, rr.SeriesLines(names=list(series)), static=True)

        names(ATTITUDE, ["roll (rad)", "pitch (rad)"])
        names(BASE_HEIGHT, ["base height (m)"])
        names(DISTANCE, ["forward distance (m)"])
        names(REWARD, ["reward"])
        names(GRF_NORM, [f"{f} |GRF| (N)" for f in FOOT_NAMES])
        names(CONTACT, [f"{f} contact" for f in FOOT_NAMES])
        names(ACTIONS, self._action_names)
        for f in FOOT_NAMES:
            rec.log(
                _path(rr, CONTACT_STATE, f),
                rr.StateConfiguration(values=[STANCE, SWING], colors=[STANCE_RGBA, SWING_RGBA]),
                static=True,
            )

    def _transform(self, translation: Any, rotation_xyzw: Any) -> Any:
        rr = self.rr
        return rr.Transform3D(
            translation=np.asarray(translation, dtype=np.float32),
            quaternion=rr.Quaternion(xyzw=np.asarray(rotation_xyzw, dtype=np.float32)),
        )

    def step(self) -> None:
        """Logs the step just taken on the ``step`` and ``sim_time`` timelines."""
        rr, rec = self.rr, self._rec
        if rec is None:
            return
        f = self._core.scene_frame()
        rec.set_time(TIMELINE_STEP, sequence=int(f["step"]))
        rec.set_time(TIMELINE_SIM_TIME, duration=float(f["time_s"]))
        for ent, t, q in zip(self._links, f["link_translations_m"], f["link_rotations_xyzw"]):
            rec.log(ent, self._transform(t, q))
        feet = f["foot_pos_m"].astype(np.float32)
        grf = f["grf_n"]
        arrows = (grf * GRF_ARROW_M_PER_N).astype(np.float32)
        targets = f["foot_targets_m"]
        contact = f["contact"]
        for k, foot in enumerate(FOOT_NAMES):
            ent = _path(rr, FEET, foot)
            rgba = STANCE_RGBA if contact[k] else SWING_RGBA
            rec.log(ent, rr.Points3D([feet[k]], radii=[FOOT_MARKER_RADIUS_M], colors=[rgba]))
            rec.log(
                f"{ent}/grf",
                rr.Arrows3D(vectors=[arrows[k]], origins=[feet[k]], radii=[GRF_ARROW_RADIUS_M], colors=[GRF_RGBA]),
            )
            if targets is not None:
                rec.log(
                    f"{ent}/target",
                    rr.Points3D([targets[k].astype(np.float32)], radii=[TARGET_MARKER_RADIUS_M], colors=[TARGET_RGBA]),
                )
            # State lanes change only at touchdown and lift-off: transitions only.
            if self._last_contact is None or self._last_contact[k] != contact[k]:
                rec.log(_path(rr, CONTACT_STATE, foot), rr.StateChange(state=[STANCE if contact[k] else SWING]))
        self._last_contact = contact.copy()
        rec.log(ATTITUDE, rr.Scalars([f["roll_rad"], f["pitch_rad"]]))
        rec.log(BASE_HEIGHT, rr.Scalars([f["base_height_m"]]))
        rec.log(DISTANCE, rr.Scalars([f["distance_m"]]))
        rec.log(REWARD, rr.Scalars([f["reward"]]))
        rec.log(GRF_NORM, rr.Scalars(np.sqrt((grf * grf).sum(axis=1))))
        rec.log(CONTACT, rr.Scalars(contact.astype(np.float64)))
        rec.log(ACTIONS, rr.Scalars(f["actions"]))

    def close(self) -> None:
        """Flushes and closes the current recording (a file gets its footer). A live viewer
        that does not take the data within ``LIVE_FLUSH_TIMEOUT_S`` (none started, e.g. no
        display) is given up on, with a warning, rather than waited for."""
        rec, self._rec = self._rec, None
        if rec is None:
            return
        if self._path is not None:
            rec.flush()
        else:
            try:
                rec.flush(timeout_sec=LIVE_FLUSH_TIMEOUT_S)
            except Exception as e:  # noqa: BLE001 - the SDK raises on the timeout
                import warnings

                warnings.warn(f"quadsim: the Rerun viewer did not take the recording: {e}", stacklevel=2)
                # disconnect() would wait for the viewer without end: the stream is dropped.
                return
        rec.disconnect()
