"""quadsim.ray_ars without Ray: `trainer train`'s loop (`_TrainDriver`) with its batches run by a
Python callable on `_RolloutWorker`s, the code each Ray actor runs. The same seed and settings
give `trainer train`'s θ bits whatever runs the tasks and in what order; malformed messages,
misordered outcomes and bad settings are refused by name. (deploy/ray/local-test runs the same
on a local Ray cluster, with 1 and 2 actors and an actor killed mid-iteration.)"""

from __future__ import annotations

import json
import subprocess

import pytest

from quadsim import ray_ars
from quadsim._quadsim import _RolloutWorker, _TrainDriver

SETTINGS = dict(seed=3, iterations=2, episode_steps=100, directions=3, top_b=2, eval_episodes=1)
FLAGS = ["--seed", "3", "--iterations", "2", "--episode-steps", "100", "--directions", "3",
         "--top-b", "2", "--eval-episodes", "1"]


@pytest.fixture(scope="module")
def trained(trainer, tmp_path_factory):
    """`trainer train`'s run folder and --json summary for SETTINGS."""
    out = tmp_path_factory.mktemp("trainer") / "run"
    r = subprocess.run(
        [str(trainer), "train", *FLAGS, "--via", "inproc", "--workers", "2", "--json", "--out", str(out)],
        check=True, capture_output=True, text=True,
    )
    return out, json.loads(r.stdout)


def same_files(a, b):
    for f in ["policy.json", "best.json", "config.json"]:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


@pytest.mark.parametrize("workers", [1, 2])
def test_in_process_batches_give_trainer_trains_theta(trained, tmp_path, workers):
    want_dir, want = trained
    got = ray_ars.train_on(lambda plan: ray_ars.InProcessBatches(plan, workers), tmp_path / "run", **SETTINGS)
    assert got["theta_hash"] == want["theta_hash"]
    assert got["iterations"] == 2
    same_files(want_dir, tmp_path / "run")


def test_the_order_tasks_run_in_does_not_matter(trained, tmp_path):
    want_dir, want = trained

    def backwards(plan):
        worker = _RolloutWorker(plan)
        return lambda tasks: [worker.run(t) for t in tasks[::-1]][::-1]

    got = ray_ars.train_on(backwards, tmp_path / "run", **SETTINGS)
    assert got["theta_hash"] == want["theta_hash"]
    same_files(want_dir, tmp_path / "run")


def test_resume_after_a_stop_gives_the_same_theta(trained, tmp_path):
    want_dir, want = trained
    batches = lambda plan: ray_ars.InProcessBatches(plan)  # noqa: E731
    first = ray_ars.train_on(batches, tmp_path / "run", stop_after=1, **SETTINGS)
    assert first["iterations"] == 1
    got = ray_ars.train_on(batches, tmp_path / "run", resume=True, **SETTINGS)
    assert got["resumed_from_iteration"] == 1
    assert got["theta_hash"] == want["theta_hash"]


def test_a_malformed_task_is_refused_by_name(tmp_path):
    driver = _TrainDriver(str(tmp_path / "run"), **SETTINGS)
    worker = _RolloutWorker(driver.plan_json())
    with pytest.raises(ValueError, match=r"malformed task message \(4 bytes\)"):
        worker.run(b"junk")
    with pytest.raises(ValueError, match="plan: "):
        _RolloutWorker("{}")


def test_outcomes_out_of_order_are_refused(tmp_path):
    def swapped(plan):
        batches = ray_ars.InProcessBatches(plan)
        return lambda tasks: batches(tasks)[::-1]

    with pytest.raises(RuntimeError, match="the outcome of task .* came back in slot 0"):
        ray_ars.train_on(swapped, tmp_path / "run", **SETTINGS)


def test_an_exception_in_the_batch_function_is_raised_as_itself(tmp_path):
    class Lost(Exception):
        pass

    def failing(plan):
        batches = ray_ars.InProcessBatches(plan)
        calls = []

        def run(tasks):
            calls.append(1)
            if len(calls) == 2:
                raise Lost("node gone")
            return batches(tasks)

        return run

    with pytest.raises(Lost, match="node gone"):
        ray_ars.train_on(failing, tmp_path / "run", **SETTINGS)
    # The first iteration's checkpoint stands: --resume continues from it.
    driver = _TrainDriver(str(tmp_path / "run"), resume=True, **SETTINGS)
    assert driver.iterations_done == 1


@pytest.mark.parametrize(
    "bad, message",
    [
        (dict(fall_scoring="never"), 'fall-scoring = "never"'),
        (dict(obs="imu-legs"), 'obs = "imu-legs"'),
        (dict(terrain="lava"), 'terrain = "lava"'),
        (dict(top_b=9), "top_b"),
        (dict(iterations=0), 'iterations = "0"'),
    ],
)
def test_bad_settings_raise_value_error_naming_them(tmp_path, bad, message):
    with pytest.raises(ValueError, match=message):
        _TrainDriver(str(tmp_path / "run"), **{**SETTINGS, **bad})


def test_an_existing_run_is_not_overwritten(tmp_path):
    ray_ars.train_on(ray_ars.InProcessBatches, tmp_path / "run", **{**SETTINGS, "iterations": 1})
    with pytest.raises(RuntimeError, match="--resume"):
        _TrainDriver(str(tmp_path / "run"), **SETTINGS)
