"""Many targets of one task at once: every target's run advances together, their hops batched.

:func:`run_transfer_many` runs the registered method (unchanged) once per target, each in a
thread of its own with a solver port of its own (:class:`_TargetPort`) that does no simulation:
its calls are handed to the coordinating thread (the caller's), which serves them together, so
JAX runs in that one thread only. Two schedules:

- ``lockstep`` (in this process, the default): each hop becomes a transfer-step generator in one
  :class:`~ros_difftransfer.lockstep.Lockstep`, and every coordinator step advances every live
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
import dataclasses
import math
import multiprocessing
import os
import re
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ros_difftransfer.path_search import PathSearchConfig
from ros_difftransfer.result import Cost, HopLog, RunResult
from ros_difftransfer.solver import StepRequest
from ros_difftransfer.tasks import Task, get_task, validate_delta

SCHEDULES = ("lockstep", "hops")
DEFAULT_PATIENCE_S = 0.05


# --------------------------------------------------------------------------- targets


@dataclass(frozen=True)
class TargetRows:
    """Targets read from a file: the good rows (with their line numbers) and one message per bad row."""

    targets: list[np.ndarray]
    lines: list[int]
    problems: list[str]


def read_targets(path: str | Path, task: Task) -> TargetRows:
    """The targets in `path`: one Δs per line, 6 numbers (dx dy dz [m] droll dpitch dyaw [rad])
    separated by commas and/or whitespace; blank lines and `#` comments are skipped. A row that
    is not 6 finite numbers inside the task's bounds is reported as ``FILE:LINE: why`` and
    skipped; FileNotFoundError when the file does not exist."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"target file {path} does not exist")
    targets, lines, problems = [], [], []
    for number, raw in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        words = [w for w in re.split(r"[,\s]+", text) if w]
        try:
            values = [float(w) for w in words]
        except ValueError:
            problems.append(f"{path}:{number}: not 6 numbers: {raw.strip()!r}")
            continue
        try:
            targets.append(validate_delta(task, values))
            lines.append(number)
        except ValueError as exc:
            problems.append(f"{path}:{number}: {exc}")
    return TargetRows(targets, lines, problems)


# --------------------------------------------------------------------------- results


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


@dataclass(eq=False)
class _Ask:
    """One call of a target thread's port, waiting for the coordinator."""

    kind: str  # "steps", "rollouts", "gradients"
    payload: Any
    answer: Any = None
    error: BaseException | None = None
    done: threading.Event = field(default_factory=threading.Event)
    pending: int = 0
    parts: list[Any] = field(default_factory=list)


class _Board:
    """Where target threads hand their calls to the coordinator and wait for the answers."""

    def __init__(self, threads: int) -> None:
        self.cond = threading.Condition()
        self.live = threads  # target threads not yet ended
        self.waiting = 0  # of them, blocked on an ask
        self.new: list[_Ask] = []
        self.answered_at = time.monotonic()

    def ask(self, kind: str, payload: Any) -> Any:
        ask = _Ask(kind, payload)
        with self.cond:
            self.new.append(ask)
            self.waiting += 1
            self.cond.notify_all()
        ask.done.wait()
        if ask.error is not None:
            raise ask.error
        return ask.answer

    def leave(self) -> None:
        with self.cond:
            self.live -= 1
            self.cond.notify_all()

    def answer(self, asks: Sequence[_Ask]) -> None:
        """Hand back finished asks; the thread counts as working (not waiting) from here on."""
        if not asks:
            return
        with self.cond:
            self.waiting -= len(asks)
            self.answered_at = time.monotonic()
        for ask in asks:
            ask.done.set()

    def take(self, busy: bool, patience_s: float, stopped: Callable[[], bool]) -> list[_Ask] | None:
        """The asks to admit before the next step; None when every thread has ended and nothing is in flight.

        Blocks until every live thread waits, or `patience_s` after the last answer while
        something is in flight or submitted."""
        with self.cond:
            while True:
                if self.live == 0 and not busy and not self.new:
                    return None
                all_waiting = self.waiting == self.live
                work = busy or bool(self.new)
                if work and (all_waiting or stopped()):
                    break
                left = self.answered_at + patience_s - time.monotonic()
                if work and left <= 0:
                    break
                self.cond.wait(timeout=(max(left, 0.001) if math.isfinite(left) else None) if work else 0.5)
            new, self.new = self.new, []
            return new


class _TargetPort:
    """One target's solver port: every call goes to the coordinator (see the module docstring)."""

    def __init__(self, board: _Board, task: Task, ctrl_low: np.ndarray, ctrl_high: np.ndarray) -> None:
        self.board = board
        self.task = task
        self.T, self.m = task.steps, len(ctrl_low)
        self.ctrl_low, self.ctrl_high = ctrl_low, ctrl_high
        self.cost = Cost()

    def transfer_step(self, actions: np.ndarray, delta_start: np.ndarray, delta_next: np.ndarray,
                      max_iterations: int, eps_t: float | None = None, sampling: Any = None) -> Any:
        return self.transfer_steps([StepRequest(actions, delta_start, delta_next, max_iterations, eps_t, sampling)])[0]

    def transfer_steps(self, requests: Sequence[StepRequest]) -> list[Any]:
        t0 = time.perf_counter()
        out = self.board.ask("steps", [dataclasses.replace(r, actions=np.array(r.actions, float)) for r in requests])
        for step in out:
            self.cost.add_step(step, self.T)
        self.cost.sim_s += time.perf_counter() - t0
        return out

    def rollout_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t0 = time.perf_counter()
        losses, q = self.board.ask("rollouts", (np.asarray(actions, float), np.asarray(deltas, float)))
        self.cost.add_rollouts(len(losses), self.T, time.perf_counter() - t0)
        return losses, q

    def value_and_grad_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t0 = time.perf_counter()
        losses, grads = self.board.ask("gradients", (np.asarray(actions, float), np.asarray(deltas, float)))
        self.cost.add_gradients(len(losses), self.T, time.perf_counter() - t0)
        return losses, grads


# --------------------------------------------------------------------------- servers


def batch_width(config: PathSearchConfig, n_targets: int) -> int:
    """The most hops a run of `n_targets` has in flight at once: one per candidate per target."""
    return max(1, n_targets * config.parallel_candidates)


def lockstep_shapes(config: PathSearchConfig, n_targets: int, method: str | None = None) -> Any:
    """The padded batch sizes (lockstep.BatchShapes) of a lockstep run of `n_targets` with `method`
    (None: the default): `n_targets` x parallel_candidates gradient rows at most, and rollouts in
    units of a sampling hop's population where the method's hops sample (else of one row).
    What a run compiles, so what a benchmark must compile before it times one."""
    from ros_difftransfer.lockstep import BatchShapes, default_ratio
    from ros_difftransfer.methods import DEFAULT_METHOD, get_method

    width = batch_width(config, n_targets)
    unit = config.hop_population if get_method(method or DEFAULT_METHOD).sampling_hops else 1
    return BatchShapes(width, unit, default_ratio(width))


class _LockstepServer:
    """Serves the asks in this process, every hop a generator of one Lockstep."""

    def __init__(self, task: Task, config: PathSearchConfig, shapes: Any,
                 should_stop: Callable[[], bool] | None) -> None:
        from ros_difftransfer.lockstep import Lockstep
        from ros_difftransfer.sim import get_simulator

        self.sim = get_simulator(task.name)
        self.config = config
        self.should_stop = should_stop
        self.engine = Lockstep(self.sim, shapes)
        self.finished: list[_Ask] = []

    @property
    def busy(self) -> bool:
        return self.engine.live > 0

    def admit(self, ask: _Ask) -> None:
        from ros_difftransfer.lockstep import Gradients, Rollouts, one_request
        from ros_difftransfer.transfer_step import step_generator

        cfg = self.config

        def part_done(job: Any) -> None:
            ask.parts[job.tag] = job.result
            ask.pending -= 1
            if job.error is not None and ask.error is None:
                ask.error = job.error
            if ask.pending == 0:
                ask.answer = list(ask.parts) if ask.kind == "steps" else ask.parts[0]
                self.finished.append(ask)

        if ask.kind == "steps":
            gens = [step_generator(self.sim, r.actions, r.delta_next, n_epoch=int(r.max_iterations),
                                   learning_rate=cfg.learning_rate, eps_t=cfg.eps_t if r.eps_t is None else r.eps_t,
                                   knots=cfg.knots, sampling=r.sampling, should_stop=self.should_stop)
                    for r in ask.payload]
        else:
            request = (Rollouts if ask.kind == "rollouts" else Gradients)(*ask.payload)
            gens = [one_request(request)]
        if not gens:
            ask.answer = []
            self.finished.append(ask)
            return
        ask.pending = len(gens)
        ask.parts = [None] * len(gens)
        for i, gen in enumerate(gens):
            self.engine.add(gen, on_done=part_done, tag=i)

    def step(self) -> list[_Ask]:
        self.engine.step()
        done, self.finished = self.finished, []
        return done

    def flush(self) -> list[_Ask]:
        """Asks that ended without a step (an error at their first request, an empty batch)."""
        done, self.finished = self.finished, []
        return done

    def stats(self) -> dict[str, Any]:
        return self.engine.stats.to_dict()


class _HopRoundServer:
    """Serves the asks through a solver port, a round of hops at a time (one transfer_steps call)."""

    def __init__(self, port: Any) -> None:
        self.port = port
        self.admitted: list[_Ask] = []
        self.calls = 0
        self.rounds = 0

    @property
    def busy(self) -> bool:
        return bool(self.admitted)

    def admit(self, ask: _Ask) -> None:
        self.admitted.append(ask)

    def flush(self) -> list[_Ask]:
        return []

    def step(self) -> list[_Ask]:
        asks, self.admitted = self.admitted, []
        self.rounds += 1
        steps = [a for a in asks if a.kind == "steps"]
        requests = [r for a in steps for r in a.payload]
        before = self.port.cost.batched_calls
        self._serve(steps, lambda: self.port.transfer_steps(requests) if requests else [],
                    lambda out: _split(out, [len(a.payload) for a in steps]))
        for kind, call in (("rollouts", self.port.rollout_batch), ("gradients", self.port.value_and_grad_batch)):
            group = [a for a in asks if a.kind == kind]
            if not group:
                continue
            sizes = [len(a.payload[0]) for a in group]
            actions = np.concatenate([a.payload[0] for a in group])
            deltas = np.concatenate([a.payload[1] for a in group])
            self._serve(group, lambda c=call, a=actions, d=deltas: c(a, d),
                        lambda out, s=sizes: list(zip(*(_split(np.asarray(x), s) for x in out))))
        self.calls += self.port.cost.batched_calls - before
        return asks

    @staticmethod
    def _serve(group: list[_Ask], call: Callable[[], Any], split: Callable[[Any], list[Any]]) -> None:
        if not group:
            return
        try:
            parts = split(call())
        except Exception as exc:  # noqa: BLE001 - every ask of the failed call gets the error
            for a in group:
                a.error = exc
            return
        for a, part in zip(group, parts):
            a.answer = list(part) if a.kind == "steps" else part

    def stats(self) -> dict[str, Any]:
        return {"calls": self.calls, "rounds": self.rounds, "sim_s": round(self.port.cost.sim_s, 3)}


def _split(values: Sequence[Any], sizes: Sequence[int]) -> list[Any]:
    out, start = [], 0
    for n in sizes:
        out.append(values[start:start + n])
        start += n
    return out


# --------------------------------------------------------------------------- the run


def run_transfer_many(
    task: str,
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
    from ros_difftransfer.methods import DEFAULT_METHOD, get_method
    from ros_difftransfer.q_network import pretrain_in, torch_one_thread
    from ros_difftransfer.run import local_port, resolve_config, run_transfer
    from ros_difftransfer.scene import scene_facts

    t0 = time.perf_counter()
    spec = get_task(task)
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
    facts = scene_facts(spec.name)
    board = _Board(len(checked))
    if schedule == "lockstep":
        server: Any = _LockstepServer(spec, cfg, lockstep_shapes(cfg, len(checked), method), should_stop)
    else:
        port = port or local_port(spec, cfg, should_stop)
        if hasattr(port, "batch_width"):
            port.batch_width = batch_width(cfg, len(checked))
        server = _HopRoundServer(port)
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
                spec.name, checked[i], method=method, seed=seed, config=cfg, source_bag=source_bag,
                port=_TargetPort(board, spec, facts.ctrl_low, facts.ctrl_high), on_hop=report_hop(i),
                should_stop=should_stop, out_dir=out_dir, write_bag=write_bag, bag_tag=f"t{i:03d}",
                joint_names=joint_names, library=library)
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
    return ManyResult(spec.name, method, schedule, outcomes, time.perf_counter() - t0, int(stats.get("calls", 0)),
                      stats)

