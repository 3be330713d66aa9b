"""``render_mode="rerun"``: the layout of ``trainer rollout --rerun``, read back.

Without rerun-sdk (python/ci-test's venv) the mode raises an ImportError naming the extra. With
it (.ci/run's Rerun block: ``target/rerun-venv`` with the wheel, ``QUADSIM_RERUN_TRAINER`` a
trainer built with ``--features rerun``) the same 50-step episode is recorded by the trainer and
by the env, and both files are read back with rerun-sdk's dataframe API: the same entity paths,
components and timelines, and the same values (f32 bits of the link poses, the scalars).
"""

from __future__ import annotations

import importlib.util
import os
import pickle
import subprocess
from pathlib import Path

import numpy as np
import pytest

import quadsim

HAS_RERUN = importlib.util.find_spec("rerun") is not None
STEPS = 50
TERRAIN, SEED = "rough:0.104", 5
POLICY = Path(__file__).resolve().parents[2] / "docs" / "reproduction" / "policies" / "imu-contacts.json"
TRAINER = os.environ.get("QUADSIM_RERUN_TRAINER")


def test_the_mode_is_listed_where_rerun_sdk_is_installed():
    # Gymnasium's check_env makes an env of every listed mode: without the SDK it would raise.
    assert ("rerun" in quadsim.QuadrupedEnv.metadata["render_modes"]) == HAS_RERUN
    with pytest.raises(ValueError, match="rerun_path"):
        quadsim.QuadrupedEnv(rerun_path="x.rrd")


@pytest.mark.skipif(HAS_RERUN, reason="rerun-sdk is installed here")
def test_without_rerun_sdk_the_mode_names_the_extra():
    with pytest.raises(ImportError, match=r"pip install 'quadsim\[rerun\]'"):
        quadsim.QuadrupedEnv(render_mode="rerun")


def _store(path: Path):
    try:  # rerun-sdk >= 0.41
        from rerun.chunk import RrdReader
    except ImportError:  # rerun-sdk 0.36 … 0.40
        from rerun.experimental import RrdReader
    reader = RrdReader(str(path))
    recordings = reader.recordings()
    assert len(recordings) == 1, f"{path}: {len(recordings)} recordings"
    assert len(reader.blueprints()) >= 1, f"{path}: no blueprint"
    return recordings[0], reader.stream(store=recordings[0]).collect()


def _columns(store) -> dict[str, set[tuple[str, bool]]]:
    """entity → {(component, static)}, properties included."""
    out: dict[str, set[tuple[str, bool]]] = {}
    for c in store.schema().component_columns():
        out.setdefault(c.entity_path, set()).add((c.component, c.is_static))
    return out


def _at_step(store, entity: str, column: str, step: int):
    t = store.reader(index="step", contents=entity).to_arrow_table().sort_by("step")
    steps = t.column("step").to_numpy()
    rows = np.nonzero(steps == step)[0]
    assert len(rows), f"{entity}: no row at step {step}"
    v = t.column(column)[int(rows[0])].as_py()
    return np.array(v[0] if isinstance(v[0], list) else v, dtype=np.float64), steps


def _record_with_env(path: Path) -> quadsim.QuadrupedEnv:
    env = quadsim.QuadrupedEnv(
        terrain=TERRAIN, horizon=STEPS, gait_from=POLICY, obs_dtype=np.float64,
        render_mode="rerun", rerun_path=path,
    )
    policy = quadsim.Policy.load(POLICY)
    obs, _ = env.reset(seed=SEED)
    assert env.render() is None
    for _ in range(STEPS):
        obs, _, terminated, truncated, _ = env.step(policy.act(obs))
        if terminated or truncated:
            break
    assert truncated and not terminated
    return env


@pytest.mark.skipif(not HAS_RERUN, reason="needs rerun-sdk (pip install 'quadsim[rerun]')")
def test_an_env_recording_has_the_layout_and_values_of_trainer_rollout(tmp_path):
    if not TRAINER:
        if os.environ.get("QUADSIM_RERUN_REQUIRED"):
            pytest.fail("QUADSIM_RERUN_TRAINER is not set (a trainer built with --features rerun)")
        pytest.skip("set QUADSIM_RERUN_TRAINER to a trainer built with --features rerun")
    a, b = tmp_path / "trainer.rrd", tmp_path / "env.rrd"
    out = subprocess.run(
        [TRAINER, "rollout", "--policy", str(POLICY), "--terrain", TERRAIN, "--seed", str(SEED),
         "--steps", str(STEPS), "--rerun", str(a)],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    env = _record_with_env(b)
    final_hash = env.state_hash()
    env.close()
    assert f"wrote {STEPS} steps" in out.stderr
    assert f"state hash {final_hash}" in out.stdout, (final_hash, out.stdout)

    (entry_a, sa), (entry_b, sb) = _store(a), _store(b)
    assert getattr(entry_a, "application_id", "quadsim") == getattr(entry_b, "application_id", "quadsim")
    assert {c.name for c in sa.schema().index_columns()} == {c.name for c in sb.schema().index_columns()}
    ca, cb = _columns(sa), _columns(sb)
    assert sorted(ca) == sorted(cb), (
        f"only trainer: {sorted(set(ca) - set(cb))}; only env: {sorted(set(cb) - set(ca))}"
    )
    diff = {e: (sorted(ca[e] - cb[e]), sorted(cb[e] - ca[e])) for e in ca if ca[e] != cb[e]}
    assert not diff, f"components (only trainer, only env): {diff}"

    # Values: every link's pose at step 10 and the last step, to the f32 bit; the scalars.
    links = [e for e in ca if e.startswith("/world/robot/") and e.count("/") == 3]
    assert "/world/robot/base" in links and len(links) >= 13
    for step in (10, STEPS - 1):
        for ent in links:
            for comp in ("Transform3D:translation", "Transform3D:quaternion"):
                va, steps_a = _at_step(sa, ent, f"{ent}:{comp}", step)
                vb, steps_b = _at_step(sb, ent, f"{ent}:{comp}", step)
                assert np.array_equal(va.astype(np.float32), vb.astype(np.float32)), (ent, comp, step, va, vb)
                assert list(np.unique(steps_a)) == list(np.unique(steps_b)) == list(range(STEPS))
        for ent in ("/plots/attitude", "/plots/base_height", "/plots/distance", "/plots/reward",
                    "/plots/grf_norm", "/plots/contact", "/plots/actions"):
            va, _ = _at_step(sa, ent, f"{ent}:Scalars:scalars", step)
            vb, _ = _at_step(sb, ent, f"{ent}:Scalars:scalars", step)
            if ent == "/plots/actions":
                assert len(va) == 14 and np.any(va != 0), va
            np.testing.assert_allclose(va, vb, rtol=1e-12, atol=1e-12, err_msg=f"{ent} at step {step}")
        for foot in ("FL", "FR", "BL", "BR"):
            for ent, comp in ((f"/world/feet/{foot}", "Points3D:positions"),
                              (f"/world/feet/{foot}/target", "Points3D:positions"),
                              (f"/world/feet/{foot}/grf", "Arrows3D:vectors")):
                va, _ = _at_step(sa, ent, f"{ent}:{comp}", step)
                vb, _ = _at_step(sb, ent, f"{ent}:{comp}", step)
                np.testing.assert_allclose(va, vb, rtol=0, atol=1e-6, err_msg=f"{ent} at step {step}")

    # The recording properties: the same scenario, seed, policy and config hashes.
    def props(store):
        t = store.reader(index=None, contents="/__properties/**").to_arrow_table()
        out = {}
        for name in t.column_names:
            key = name.rsplit(":", 1)[-1]
            if key in ("seed", "scenario", "policy_hash", "config_hash", "robot", "link_parents"):
                v = t.column(name)[0].as_py()
                out[key] = v
        return out

    pa, pb = props(sa), props(sb)
    assert len(pa) == 6 and pa == pb, (pa, pb)
    seed = pa["seed"][0] if isinstance(pa["seed"], list) else pa["seed"]
    assert seed == SEED and TERRAIN in str(pa["scenario"]), pa


@pytest.mark.skipif(not HAS_RERUN, reason="needs rerun-sdk (pip install 'quadsim[rerun]')")
def test_each_episode_is_its_own_file(tmp_path):
    env = quadsim.QuadrupedEnv(horizon=5, render_mode="rerun", rerun_path=tmp_path / "ep.rrd")
    for seed in (3, 4):
        env.reset(seed=seed)
        for _ in range(5):
            env.step(np.zeros(14, dtype=np.float32))
    h = env.state_hash()
    copy = pickle.loads(pickle.dumps(env))  # logs nothing: the files stay the original's
    copy.reset(seed=9)
    copy.step(np.zeros(14, dtype=np.float32))
    assert copy.rerun_recording is None and copy.render() is None
    env.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ep-1.rrd", "ep.rrd"]
    _, store = _store(tmp_path / "ep-1.rrd")
    t = store.reader(index="step", contents="/world/robot/base").to_arrow_table()
    assert sorted(set(t.column("step").to_pylist())) == list(range(5))
    # Logging reads the sim only: the same episode without it has the same state hash.
    plain = quadsim.QuadrupedEnv(horizon=5)
    plain.reset(seed=4)
    for _ in range(5):
        plain.step(np.zeros(14, dtype=np.float32))
    assert plain.state_hash() == h


@pytest.mark.skipif(not HAS_RERUN, reason="needs rerun-sdk (pip install 'quadsim[rerun]')")
def test_live_mode_without_a_viewer_or_a_display_says_what_to_do(monkeypatch):
    from quadsim import rerun_view

    if rerun_view._listening(rerun_view.VIEWER_PORT):
        pytest.skip("a Rerun viewer listens here")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(rerun_view.sys, "platform", "linux")
    env = quadsim.QuadrupedEnv(horizon=5, render_mode="rerun")
    with pytest.raises(RuntimeError, match="rerun_path='episode.rrd'"):
        env.reset(seed=0)
    env.close()
