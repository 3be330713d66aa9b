"""ARS training on a Ray cluster, with the θ bits of ``trainer train``.

    python -m quadsim.ray_ars --actors 2 --seed 0 --iterations 20 --out runs/ray-seed0
    python -m quadsim.ray_ars --address auto --actors 64 ...   # on a running Ray cluster

Each Ray actor holds one sim and controller (``_quadsim._RolloutWorker``) and runs the
iteration's rollouts (the evaluation episodes, then each direction's + and − rollout) sent to
it as serialized tasks. The driver is ``trainer train``'s own Rust loop (``_quadsim._TrainDriver``:
the batch, the ARS update, the normalizer merge, the checkpoint and the run folder); it hands
each batch to :class:`RayBatches` and gets the outcomes back in task order. θ depends only on
those outcomes, so the same seed and settings give the same θ bits as ``trainer train`` at any
number of actors, whichever actor runs which task and in whatever order they finish.

An actor that dies (its process killed, its node lost) is replaced by a new one and the tasks
it had in hand run again: a rollout depends only on its task, so the rerun gives the same
outcome. The run folder is ``trainer train``'s (``config.json``, ``checkpoint.bin``,
``policy.json``, ``best.json``, ``curve.csv``): ``trainer rollout --policy DIR/policy.json``
replays its policy, and ``--resume`` continues it here or with ``trainer train``.

``ray`` is not a dependency of the package: ``pip install ray`` where this runs.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import sys
import time
from typing import Any, Callable, Sequence

from ._quadsim import _RolloutWorker, _TrainDriver

__all__ = ["train", "train_on", "RayBatches", "InProcessBatches", "MAX_ATTEMPTS", "main"]

#: Runs of one task (the first and its reruns after an actor died) before the batch fails:
#: a task that kills every actor it lands on is a bug to report, not to retry for ever.
MAX_ATTEMPTS = 3


class InProcessBatches:
    """Runs a batch's tasks in this process, on ``workers`` workers in turn (no Ray): the same
    messages and code as the actors, for tests and for checking a setup."""

    def __init__(self, plan_json: str, workers: int = 1) -> None:
        if int(workers) < 1:
            raise ValueError(f"workers: {workers}; at least 1")
        self.workers = [_RolloutWorker(plan_json) for _ in range(int(workers))]

    def __call__(self, tasks: Sequence[bytes]) -> list[bytes]:
        return [self.workers[i % len(self.workers)].run(t) for i, t in enumerate(tasks)]


class _RolloutActor:
    """A Ray actor's state: one worker (its own sim)."""

    def __init__(self, plan_json: str) -> None:
        self._worker = _RolloutWorker(plan_json)

    def run(self, task: bytes, exit_before_reply: bool = False) -> bytes:
        outcome = self._worker.run(task)
        if exit_before_reply:
            # Fault injection (--inject-actor-exit): the actor's process dies with the
            # rollout done but its outcome never delivered, as a killed node would.
            os._exit(17)
        return outcome


class RayBatches:
    """Runs a batch's tasks on ``actors`` Ray actors, results in task order.

    Each idle actor takes the next task not yet run (so a slow actor holds up no other); a
    finished task's outcome goes to its task's slot. When an actor dies, a new one takes its
    place and its task goes back to the front of the queue. ``exit_at``: test-only, task run
    number ``exit_at`` (counted from 0 over the object's life) makes its actor exit before
    replying, once.
    """

    def __init__(self, plan_json: str, actors: int, exit_at: int | None = None) -> None:
        import ray

        if int(actors) < 1:
            raise ValueError(f"actors: {actors}; at least 1")
        cpus = ray.cluster_resources().get("CPU", 0)
        if int(actors) > cpus:
            # Ray would start the ones that fit and leave the others pending, and their tasks
            # with them, for ever.
            raise ValueError(f"actors: {actors}, but the Ray cluster has {cpus:g} CPUs (one per actor)")
        self._ray = ray
        # One CPU each: Ray places as many actors per node as it has CPUs. Ray's own restarts
        # are off: this class replaces a dead actor and knows which task to run again.
        self._actor_class = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(_RolloutActor)
        self._plan = plan_json
        self.actors = [self._actor_class.remote(plan_json) for _ in range(int(actors))]
        #: Actors replaced after they died.
        self.replaced = 0
        self._runs = 0
        self._exit_at = exit_at

    def __call__(self, tasks: Sequence[bytes]) -> list[bytes]:
        ray = self._ray
        waiting = collections.deque(range(len(tasks)))
        attempts = [0] * len(tasks)
        outcomes: list[bytes | None] = [None] * len(tasks)
        idle = collections.deque(range(len(self.actors)))
        running: dict[Any, tuple[int, int]] = {}  # object ref → (actor slot, task index)
        while waiting or running:
            while waiting and idle:
                slot, i = idle.popleft(), waiting.popleft()
                attempts[i] += 1
                die = self._runs == self._exit_at
                self._runs += 1
                running[self.actors[slot].run.remote(tasks[i], die)] = (slot, i)
            done, _ = ray.wait(list(running), num_returns=1)
            for ref in done:
                slot, i = running.pop(ref)
                try:
                    outcomes[i] = ray.get(ref)
                except ray.exceptions.RayActorError as e:
                    if attempts[i] >= MAX_ATTEMPTS:
                        raise RuntimeError(
                            f"task {i}: its actor died on each of {MAX_ATTEMPTS} runs; last: {e}"
                        ) from e
                    ray.kill(self.actors[slot])
                    self.actors[slot] = self._actor_class.remote(self._plan)
                    self.replaced += 1
                    waiting.appendleft(i)
                idle.append(slot)
        return outcomes  # type: ignore[return-value]


def train_on(
    make_batches: Callable[[str], Callable[[Sequence[bytes]], list[bytes]]],
    out: str | os.PathLike,
    *,
    workers: int = 1,
    resume: bool = False,
    stop_after: int | None = None,
    on_progress: Callable[[int, int, float], None] | None = None,
    **settings: Any,
) -> dict:
    """``trainer train --out OUT`` with each batch run by ``make_batches(plan_json)``, a
    callable from a list of task messages to their outcome messages in the same order (e.g.
    ``lambda plan: InProcessBatches(plan, 2)``). ``settings``: ``trainer train``'s flags that
    decide θ, as keywords (``seed``, ``iterations``, ``episode_steps``, ``directions``,
    ``top_b``, ``step_size``, ``noise``, ``terrain``, ``eval_episodes``, ``fall_scoring``,
    ``randomize``, ``obs``, ``urdf``, ``config``), with its defaults; a bad one raises
    ``ValueError`` naming it. Returns the summary (``theta_hash`` is ``trainer train --json``'s)."""
    started = time.monotonic()
    driver = _TrainDriver(os.fspath(out), resume=resume, **settings)
    driver.run(make_batches(driver.plan_json()), workers, stop_after, on_progress)
    curve = driver.curve()
    return {
        "out": os.fspath(out),
        "iterations": driver.iterations_done,
        "resumed_from_iteration": driver.resumed_from,
        "final_eval_return_per_step": curve[-1]["eval_return_per_step"] if curve else None,
        "theta_hash": driver.theta_hash(),
        "wall_s": time.monotonic() - started,
    }


def train(
    out: str | os.PathLike,
    *,
    actors: int = 2,
    address: str | None = None,
    num_cpus: int | None = None,
    inject_actor_exit: int | None = None,
    **kwargs: Any,
) -> dict:
    """ARS training into ``out`` with the rollouts on ``actors`` Ray actors. Connects to the
    cluster at ``address`` (``"auto"``: the one this node belongs to), or starts a local one
    with ``num_cpus`` CPUs, unless Ray is initialized already. Other arguments: see
    :func:`train_on`. The summary adds ``actors`` and ``actor_replacements``."""
    import ray

    if not ray.is_initialized():
        if address is None:
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    made: list[RayBatches] = []

    def make(plan: str) -> RayBatches:
        made.append(RayBatches(plan, actors, inject_actor_exit))
        return made[0]

    summary = train_on(make, out, workers=actors, **kwargs)
    summary["actors"] = actors
    summary["actor_replacements"] = made[0].replaced
    return summary


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m quadsim.ray_ars",
        description="ARS training with the rollouts on Ray actors: trainer train's update, run "
        "folder and θ bits. Settings not given take trainer train's defaults.",
    )
    opt = argparse.SUPPRESS  # unset → the Rust side's default, which is trainer train's
    p.add_argument("--out", required=True, help="run folder (trainer train --out)")
    p.add_argument("--actors", type=int, default=2, help="Ray actors, one sim each (default 2)")
    p.add_argument("--address", help="Ray cluster to join ('auto': this node's); default: start a local one")
    p.add_argument("--num-cpus", type=int, help="CPUs of the local Ray instance (default: all)")
    p.add_argument("--obs", default=opt, help="imu, imu-force or imu-contacts")
    p.add_argument("--iterations", type=int, default=opt)
    p.add_argument("--seed", type=int, default=opt)
    p.add_argument("--episode-steps", type=int, default=opt)
    p.add_argument("--directions", type=int, default=opt)
    p.add_argument("--top-b", type=int, default=opt)
    p.add_argument("--step-size", type=float, default=opt)
    p.add_argument("--noise", type=float, default=opt)
    p.add_argument("--terrain", default=opt)
    p.add_argument("--eval-episodes", type=int, default=opt)
    p.add_argument("--fall-scoring", default=opt, help="hold-last or per-step-run")
    p.add_argument("--no-randomize", dest="randomize", action="store_false", default=opt)
    p.add_argument("--urdf", default=opt, help="robot file (trainer --urdf)")
    p.add_argument("--config", default=opt, help="sim config (trainer --config)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--json", action="store_true", help="print one JSON summary")
    # Test-only: task run N (from 0, over the run) kills its actor before it replies.
    p.add_argument("--inject-actor-exit", type=int, help=argparse.SUPPRESS)
    p.add_argument("--stop-after", type=int, help=argparse.SUPPRESS)
    return p


def _shutdown_ray() -> None:
    ray = sys.modules.get("ray")
    if ray is not None and ray.is_initialized():
        ray.shutdown()


def main(argv: Sequence[str] | None = None) -> int:
    args = vars(_parser().parse_args(argv))
    as_json = args.pop("json")
    started = time.monotonic()

    def progress(done: int, total: int, eval_return: float) -> None:
        print(
            f"iteration {done}/{total}: eval return/step {eval_return:+.4f}, "
            f"{time.monotonic() - started:.0f} s elapsed",
            file=sys.stderr,
        )

    # Ray's driver-side messages (an actor's death, worker logs) are printed to sys.stdout from
    # its threads: send them to stderr, so stdout holds only the summary.
    stdout, sys.stdout = sys.stdout, sys.stderr
    try:
        summary = train(args.pop("out"), on_progress=progress, **args)
    except (ValueError, RuntimeError) as e:
        print(f"Error: {e}", file=sys.stderr)
        return 1
    finally:
        _shutdown_ray()
        sys.stdout = stdout
    if as_json:
        print(json.dumps(summary))
    else:
        print(
            f"done in {summary['wall_s']:.1f} s on {summary['actors']} actors "
            f"({summary['actor_replacements']} replaced); theta_hash {summary['theta_hash']}; "
            f"files in {summary['out']}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
