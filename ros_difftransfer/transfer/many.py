"""Many targets of one task at once: every target's run advances together, their hops batched.

:func:`run_transfer_many` runs the registered method (unchanged) once per target, each in a
thread of its own with a solver port of its own (:class:`TargetPort`) that does no simulation:
its calls are handed to the coordinating thread (the caller's), which serves them together, so
JAX runs in that one thread only. Two schedules:

- ``lockstep`` (in this process, the default): each hop becomes a transfer-step generator in one
  :class:`~ros_difftransfer.sim.lockstep.Lockstep`, and every coordinator step advances every live
  hop of every target by one iteration: one padded vmapped gradient and one batched rollout for
  all. A target whose hop ends starts its next hop at the next step, beside the others' running
  ones.
- ``hops`` (any solver port; the planner's through the nodes): a round takes one hop of every
  target and runs them as one ``port.transfer_steps`` batch (in this process a
  ``transfer_step_batch``; through ROS one TransferSteps call on the transfer node), then the
  next round starts. A round lasts as long as its longest hop.

The coordinator steps as soon as every live target thread waits on it; in the lockstep schedule
also when `patience_s` has passed since it last answered while some thread still works on its
next request (a Q-network's pretraining takes seconds), so targets between hops do not hold
up the others' iterations. Which targets share a batch then depends on timing, never what a
hop computes (up to the last bits where vmapped XLA rounds differently). The hops schedule
waits for every thread: with rounds as long as a hop, a thread that missed one would
otherwise alternate with the others instead of joining them.

Each target's result is what run_transfer gives for it alone: judged by the C-engine replay,
recorded as a bag of its own. No ROS here.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.methods import DEFAULT_METHOD, get_method
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.q_network import pretrain_in, torch_one_thread
from ros_difftransfer.search.result import HopLog, RunResult
from ros_difftransfer.tasks import Task, validate_delta
from ros_difftransfer.transfer.coordinator import (
    Board,
    HopRoundServer,
    LockstepServer,
    TargetPort,
    batch_width,
    lockstep_shapes,
)
from ros_difftransfer.transfer.run import local_port, resolve_config, run_transfer

SCHEDULES = ("lockstep", "hops")
DEFAULT_PATIENCE_S = 0.05


@dataclass
class TargetOutcome:
    """One target's run: its result, or the error that ended it."""

    index: int
    target: np.ndarray
    result: RunResult | None = None
    error: str | None = None

    @property
    def success(self) -> bool:
        return self.result is not None and self.result.success


@dataclass
class ManyResult:
    """Every target's outcome (in the order given), the wall time of the whole, and the shared
    simulator calls (`calls`, each batched call once; `stats`: rows, padding, steps)."""

    task: str
    method: str
    schedule: str
    outcomes: list[TargetOutcome]
    wall_s: float
    calls: int
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def successes(self) -> int:
        return sum(o.success for o in self.outcomes)

    @property
    def targets_per_minute(self) -> float:
        return 60.0 * len(self.outcomes) / self.wall_s if self.wall_s > 0 else math.nan


# --------------------------------------------------------------------------- the meeting point


# --------------------------------------------------------------------------- servers


# --------------------------------------------------------------------------- the run


def run_transfer_many(
    task: Task,
    targets: Sequence[Any],
    *,
    method: str | None = None,
    seed: int = 0,
    config: PathSearchConfig | None = None,
    source_bag: str | Path | None = None,
    port: Any = None,
    schedule: str = "lockstep",
    on_hop: Callable[[int, HopLog], None] | None = None,
    on_done: Callable[[TargetOutcome], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    out_dir: str | Path | None = None,
    write_bag: bool = True,
    patience_s: float | None = None,
    pretrain_workers: int | None = None,
    joint_names: list[str] | None = None,
    library: str | Path | None = None,
) -> ManyResult:
    """Transfer the task's source actions to every target with `method`, all runs together.

    Each target's run is ``run.run_transfer`` of that target and `seed`, in a thread of its own
    (see the module docstring for the two schedules; `port` is the solver port of the ``hops``
    schedule, default this process's). `on_hop(index, hop)` sees every target's every attempt,
    `on_done` each target's outcome as it ends, both called under one lock. A target whose run
    raises ends with its error and the others go on. Targets are validated first: a bad one
    raises ValueError naming its index. `patience_s` (None: DEFAULT_PATIENCE_S for lockstep,
    no limit for hops, whose rounds are whole hops) is how long a step waits for a target
    thread that is still working on its next request. `pretrain_workers` processes pretrain the
    targets' Q-networks (``q_network.pretrain_in``; the same networks), so that seconds of small
    torch steps per target do not hold the GIL the coordinator needs; None: half the cores, at
    least 1 and at most 8 (on 2 cores too: with none, the coordinator waited on the target threads
    for much of a run of 16 Algorithm 2 targets); 0: in the target threads. The workers are
    spawned, so a script that calls this needs an ``if __name__ == "__main__":`` guard. `joint_names`:
    the robot's names in each bag's JointTrajectory (as run_transfer's). `library`: a library file
    of solved transfers (None: none): each target starts from its nearest entry when that is
    nearer than the source, and each success is added (as run_transfer's; the entries of
    targets of the same call that end first are not waited for)."""

    t0 = time.perf_counter()
    spec = task
    method = method or DEFAULT_METHOD
    get_method(method)  # an unknown method is refused before any thread starts
    if schedule not in SCHEDULES:
        raise ValueError(f"unknown schedule {schedule!r}: choose one of {', '.join(SCHEDULES)}")
    if port is not None and schedule == "lockstep":
        raise ValueError("the lockstep schedule runs in this process; give a port only with schedule='hops'")
    checked = []
    for i, target in enumerate(targets):
        try:
            checked.append(validate_delta(spec, target))
        except ValueError as exc:
            raise ValueError(f"target {i}: {exc}") from None
    cfg = resolve_config(spec, config)
    facts = scene_facts(spec)
    board = Board(len(checked))
    if schedule == "lockstep":
        server: Any = LockstepServer(spec, cfg, lockstep_shapes(cfg, len(checked), method), should_stop)
    else:
        port = port or local_port(spec, cfg, should_stop)
        if hasattr(port, "batch_width"):
            port.batch_width = batch_width(cfg, len(checked))
        server = HopRoundServer(port)
    lock = threading.Lock()
    outcomes = [TargetOutcome(i, t) for i, t in enumerate(checked)]

    def report_hop(i: int) -> Callable[[HopLog], None] | None:
        if on_hop is None:
            return None

        def hop(h: HopLog) -> None:
            with lock:
                on_hop(i, h)

        return hop

    def one(i: int) -> None:
        try:
            outcomes[i].result = run_transfer(
                spec,
                checked[i],
                method=method,
                seed=seed,
                config=cfg,
                source_bag=source_bag,
                port=TargetPort(board, spec, facts.ctrl_low, facts.ctrl_high),
                on_hop=report_hop(i),
                should_stop=should_stop,
                out_dir=out_dir,
                write_bag=write_bag,
                bag_tag=f"t{i:03d}",
                joint_names=joint_names,
                library=library,
            )
        except Exception as exc:  # noqa: BLE001 - this target's failure, the others go on
            outcomes[i].error = f"{type(exc).__name__}: {exc}"
        finally:
            board.leave()
            if on_done is not None:
                with lock:
                    on_done(outcomes[i])

    threads = [threading.Thread(target=one, args=(i,), name=f"target-{i}", daemon=True) for i in range(len(checked))]
    stopped = should_stop or (lambda: False)
    if patience_s is None:
        patience_s = DEFAULT_PATIENCE_S if schedule == "lockstep" else math.inf
    cores = os.cpu_count() or 1
    workers = max(1, min(8, cores // 2)) if pretrain_workers is None else int(pretrain_workers)
    workers = min(workers, len(checked))
    with contextlib.ExitStack() as stack:
        if workers > 0:
            pool = stack.enter_context(ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")))
            stack.enter_context(pretrain_in(pool))
        stack.enter_context(torch_one_thread())
        for thread in threads:
            thread.start()
        while True:
            new = board.take(server.busy, patience_s, stopped)
            if new is None:
                break
            for ask in new:
                server.admit(ask)
            board.answer(server.flush())
            if server.busy:
                board.answer(server.step())
        for thread in threads:
            thread.join()
    stats = server.stats()
    return ManyResult(
        spec.name, method, schedule, outcomes, time.perf_counter() - t0, int(stats.get("calls", 0)), stats
    )
