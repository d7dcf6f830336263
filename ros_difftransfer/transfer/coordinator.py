"""The coordinator of many targets' runs: their solver calls gathered on one board and served together.

Each target's run talks to a :class:`TargetPort` that does no simulation: its calls wait on the
:class:`Board` until the coordinating thread serves every waiting call together, either one
iteration of every live hop (:class:`LockstepServer`) or one whole hop of every target
(:class:`HopRoundServer`). See :mod:`.many` for the two schedules.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ros_difftransfer.methods import DEFAULT_METHOD, get_method
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.hops import StepRequest
from ros_difftransfer.search.result import Cost
from ros_difftransfer.sim.lockstep import BatchShapes, Gradients, Lockstep, Rollouts, default_ratio, one_request
from ros_difftransfer.sim.simulator import get_simulator
from ros_difftransfer.sim.step_batch import step_generator
from ros_difftransfer.tasks import Task


@dataclass(eq=False)
class Ask:
    """One call of a target thread's port, waiting for the coordinator."""

    kind: str  # "steps", "rollouts", "gradients"
    payload: Any
    answer: Any = None
    error: BaseException | None = None
    done: threading.Event = field(default_factory=threading.Event)
    pending: int = 0
    parts: list[Any] = field(default_factory=list)


class Board:
    """Where target threads hand their calls to the coordinator and wait for the answers."""

    def __init__(self, threads: int) -> None:
        self.cond = threading.Condition()
        self.live = threads  # target threads not yet ended
        self.waiting = 0  # of them, blocked on an ask
        self.new: list[Ask] = []
        self.answered_at = time.monotonic()

    def ask(self, kind: str, payload: Any) -> Any:
        ask = Ask(kind, payload)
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

    def answer(self, asks: Sequence[Ask]) -> None:
        """Hand back finished asks; the thread counts as working (not waiting) from here on."""
        if not asks:
            return
        with self.cond:
            self.waiting -= len(asks)
            self.answered_at = time.monotonic()
        for ask in asks:
            ask.done.set()

    def take(self, busy: bool, patience_s: float, stopped: Callable[[], bool]) -> list[Ask] | None:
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


class TargetPort:
    """One target's solver port: every call goes to the coordinator (see the module docstring)."""

    def __init__(self, board: Board, task: Task, ctrl_low: np.ndarray, ctrl_high: np.ndarray) -> None:
        self.board = board
        self.task = task
        self.T, self.m = task.steps, len(ctrl_low)
        self.ctrl_low, self.ctrl_high = ctrl_low, ctrl_high
        self.cost = Cost()

    def transfer_step(self, step: StepRequest) -> Any:
        return self.transfer_steps([step])[0]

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


def batch_width(config: PathSearchConfig, n_targets: int) -> int:
    """The most hops a run of `n_targets` has in flight at once: one per candidate per target."""
    return max(1, n_targets * config.parallel_candidates)


def lockstep_shapes(config: PathSearchConfig, n_targets: int, method: str | None = None) -> Any:
    """The padded batch sizes (lockstep.BatchShapes) of a lockstep run of `n_targets` with `method`
    (None: the default): `n_targets` x parallel_candidates gradient rows at most, and rollouts in
    units of a sampling hop's population where the method's hops sample (else of one row).
    What a run compiles, so what a benchmark must compile before it times one."""

    width = batch_width(config, n_targets)
    unit = config.hop_population if get_method(method or DEFAULT_METHOD).sampling_hops else 1
    return BatchShapes(width, unit, default_ratio(width))


class LockstepServer:
    """Serves the asks in this process, every hop a generator of one Lockstep."""

    def __init__(
        self, task: Task, config: PathSearchConfig, shapes: Any, should_stop: Callable[[], bool] | None
    ) -> None:

        self.sim = get_simulator(task)
        self.config = config
        self.should_stop = should_stop
        self.engine = Lockstep(self.sim, shapes)
        self.finished: list[Ask] = []

    @property
    def busy(self) -> bool:
        return self.engine.live > 0

    def admit(self, ask: Ask) -> None:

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
            gens = [
                step_generator(
                    self.sim,
                    r.actions,
                    r.delta_next,
                    n_epoch=int(r.max_iterations),
                    learning_rate=cfg.learning_rate,
                    eps_t=cfg.eps_t if r.eps_t is None else r.eps_t,
                    knots=cfg.knots,
                    sampling=r.sampling,
                    should_stop=self.should_stop,
                )
                for r in ask.payload
            ]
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

    def step(self) -> list[Ask]:
        self.engine.step()
        done, self.finished = self.finished, []
        return done

    def flush(self) -> list[Ask]:
        """Asks that ended without a step (an error at their first request, an empty batch)."""
        done, self.finished = self.finished, []
        return done

    def stats(self) -> dict[str, Any]:
        return self.engine.stats.to_dict()


class HopRoundServer:
    """Serves the asks through a solver port, a round of hops at a time (one transfer_steps call)."""

    def __init__(self, port: Any) -> None:
        self.port = port
        self.admitted: list[Ask] = []
        self.calls = 0
        self.rounds = 0

    @property
    def busy(self) -> bool:
        return bool(self.admitted)

    def admit(self, ask: Ask) -> None:
        self.admitted.append(ask)

    def flush(self) -> list[Ask]:
        return []

    def step(self) -> list[Ask]:
        asks, self.admitted = self.admitted, []
        self.rounds += 1
        steps = [a for a in asks if a.kind == "steps"]
        requests = [r for a in steps for r in a.payload]
        before = self.port.cost.batched_calls
        self._serve(
            steps,
            lambda: self.port.transfer_steps(requests) if requests else [],
            lambda out: _split(out, [len(a.payload) for a in steps]),
        )
        for kind, call in (("rollouts", self.port.rollout_batch), ("gradients", self.port.value_and_grad_batch)):
            group = [a for a in asks if a.kind == kind]
            if not group:
                continue
            sizes = [len(a.payload[0]) for a in group]
            actions = np.concatenate([a.payload[0] for a in group])
            deltas = np.concatenate([a.payload[1] for a in group])
            self._serve(
                group,
                lambda c=call, a=actions, d=deltas: c(a, d),
                lambda out, s=sizes: list(zip(*(_split(np.asarray(x), s) for x in out), strict=True)),
            )
        self.calls += self.port.cost.batched_calls - before
        return asks

    @staticmethod
    def _serve(group: list[Ask], call: Callable[[], Any], split: Callable[[Any], list[Any]]) -> None:
        if not group:
            return
        try:
            parts = split(call())
        except Exception as exc:  # noqa: BLE001 - every ask of the failed call gets the error
            for a in group:
                a.error = exc
            return
        for a, part in zip(group, parts, strict=True):
            a.answer = list(part) if a.kind == "steps" else part

    def stats(self) -> dict[str, Any]:
        return {"calls": self.calls, "rounds": self.rounds, "sim_s": round(self.port.cost.sim_s, 3)}


def _split(values: Sequence[Any], sizes: Sequence[int]) -> list[Any]:
    out, start = [], 0
    for n in sizes:
        out.append(values[start : start + n])
        start += n
    return out
