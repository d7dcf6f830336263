"""Many optimisations through one simulator at once: their requests gathered into batched calls.

An optimiser here is written once, as a generator that yields what it needs from the simulator
and is sent the answer (:data:`SimRequests`): a value_and_grad of one action sequence
(:class:`Gradient`), a batch of rollouts (:class:`Rollouts`), or the judging replay of its
result (:class:`Judge`); it returns its result. :func:`drive` runs one such generator with the
simulator's unbatched calls (exactly what a plain loop would call); :class:`Lockstep` runs
many together: each :meth:`Lockstep.step` gathers the pending request of every generator into
at most one ``value_and_grad_batch`` and one ``rollout_batch`` call, sends each its rows and
advances it. Generators may join between steps and end at any step, each with its own state.

Batches are padded to a few fixed sizes (:class:`BatchShapes`), the unused rows filled with
copies of a used one and their results dropped: XLA compiles once per shape (about a minute on
a 2-core CPU), so the shapes must not follow the number of live generators. A batch of one
row uses the unbatched compiled functions, so one generator alone computes exactly what
:func:`drive` does.

The simulator (``sim.Simulator`` in this process, the transfer node's remote one) does the
computing; this module only gathers and splits. Call a Lockstep from one thread.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Generator
from dataclasses import dataclass
from typing import Any, Protocol

import jax
import numpy as np

from ros_difftransfer.sim.simulator import Trajectory


@dataclass(frozen=True)
class _Single:
    """A request about one action sequence (T, m) at one Δs."""

    actions: np.ndarray
    delta: np.ndarray


@dataclass(frozen=True)
class _Batch:
    """A request about B action sequences (B, T, m) at B deltas (B, 6)."""

    actions: np.ndarray
    deltas: np.ndarray


class Gradient(_Single):
    """L_task and dL/dA of one action sequence (T, m) at Δs: answered with (loss, grad (T, m))."""


class Gradients(_Batch):
    """L_task and dL/dA of B sequences (B, T, m) at B deltas: answered with (losses (B,), grads (B, T, m))."""


class Rollouts(_Batch):
    """B forward rollouts (B, T, m) at B deltas: answered with (losses (B,), final object joint (B,))."""


class Judge(_Single):
    """The replay that judges an optimiser's result: answered with its Trajectory (through a batch,
    with the object joint alone: robot_qpos then has no rows)."""


SimRequest = Gradient | Gradients | Rollouts | Judge
#: An optimiser: yields simulator requests, is sent their answers, returns its result.
SimRequests = Generator[SimRequest, Any, Any]


class BatchSim(Protocol):
    """What the lockstep driver calls: ``sim.Simulator`` and the transfer node's remote simulator."""

    T: int
    m: int

    def value_and_grad(self, actions: np.ndarray, delta: np.ndarray) -> tuple[float, np.ndarray, Any]: ...

    def rollout(self, actions: np.ndarray, delta: np.ndarray) -> Trajectory: ...

    def value_and_grad_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def rollout_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


def _final_joint(q: np.ndarray) -> np.ndarray:
    """The final object joint (B,) of a batch's object joint, (B, T) or (B, 1)."""
    q = np.asarray(q, float)
    return q[:, -1] if q.ndim == 2 else q


def answer_one(sim: BatchSim, request: SimRequest) -> Any:
    """The answer to one request from the simulator's calls for it alone (what :func:`drive` sends)."""
    if isinstance(request, Gradient):
        loss, grad, _ = sim.value_and_grad(request.actions, request.delta)
        return loss, grad
    if isinstance(request, Judge):
        return sim.rollout(request.actions, request.delta)
    if isinstance(request, Rollouts):
        if len(request.actions) == 1:  # the unbatched compiled rollout: no compile of a batch of one
            traj = sim.rollout(request.actions[0], request.deltas[0])
            return np.array([traj.loss]), np.asarray(traj.object_joint)[-1:]
        losses, q = sim.rollout_batch(request.actions, request.deltas)
        return np.asarray(losses), _final_joint(q)
    if isinstance(request, Gradients):
        if len(request.actions) == 1:
            loss, grad, _ = sim.value_and_grad(request.actions[0], request.deltas[0])
            return np.array([loss]), np.asarray(grad)[None]
        losses, grads = sim.value_and_grad_batch(request.actions, request.deltas)
        return np.asarray(losses), np.asarray(grads)
    raise TypeError(f"not a simulator request: {type(request).__name__}")


def drive(gen: SimRequests, sim: BatchSim) -> Any:
    """Run one optimiser generator to its end with the simulator's unbatched calls; its result."""
    try:
        request = next(gen)
        while True:
            request = gen.send(answer_one(sim, request))
    except StopIteration as stop:
        return stop.value


@dataclass(frozen=True)
class BatchShapes:
    """The padded sizes of a Lockstep's batched calls.

    Gradient batches take the smallest of 1, ratio, ratio², ... below `width`, then `width`
    (beyond it: multiples of `width`; `width` None: powers of ratio alone). Rollout batches
    count in units of `unit` rows (a sampling step's population): a batch of r > 1 rows is
    padded to `unit` x the gradient size of ceil(r / unit). The ratio trades idle rows (at most
    1 - 1/ratio of a batch) against compiles (one per size): see `default_ratio`."""

    width: int | None
    unit: int = 1
    ratio: int = 4

    def __post_init__(self) -> None:
        if (self.width is not None and self.width < 1) or self.unit < 1 or self.ratio < 2:
            raise ValueError(f"BatchShapes needs width >= 1 (or None), unit >= 1 and ratio >= 2, got {self}")

    def sizes(self) -> list[int]:
        """The gradient sizes up to `width` (up to ratio⁸ without one)."""
        top = self.width if self.width is not None else self.ratio**8
        out, s = [1], self.ratio
        while s < top:
            out.append(s)
            s *= self.ratio
        return sorted({*out, top})

    def rows(self, n: int) -> int:
        """The padded size of a gradient batch of n rows."""
        if n <= 1:
            return n
        if self.width is None:
            return self.ratio ** math.ceil(math.log(n, self.ratio) - 1e-9)
        for s in self.sizes():
            if s >= n:
                return s
        return self.width * math.ceil(n / self.width)

    def rollout_sizes(self) -> list[int]:
        """Every padded size of a rollout batch of more than one row, up to `unit` x `width` rows."""
        first = 1 if self.unit > 1 else 2  # one row alone is unbatched
        return [self.unit * s for s in self.sizes() if s >= first]

    def rollout_rows(self, n: int) -> int:
        """The padded size of a rollout batch of n rows."""
        if n <= 1:
            return n
        return self.unit * self.rows(math.ceil(n / self.unit))


def default_ratio(width: int) -> int:
    """BatchShapes.ratio for this process's JAX backend.

    CPU: 2. A row costs about the same at any batch size there (close_grill on 2 cores: 99 ms a
    gradient in a batch of 4, 54 ms in one of 16; 7 ms a rollout in 32, 5 ms in 512), so idle
    rows are paid in full and finer sizes beat fewer compiles. GPU: 16 (up to `width`): a batch
    of 1024 gradients costs little more than one of 64, so coarse sizes lose little and save
    compiles (about 40 s each)."""

    return 2 if jax.default_backend() == "cpu" else max(2, min(16, width))


@dataclass
class LockstepStats:
    """What a Lockstep called: simulator calls, the rows they held, and the padding among them."""

    calls: int = 0
    gradient_calls: int = 0
    rollout_calls: int = 0
    gradient_rows: int = 0
    rollout_rows: int = 0
    padded_rows: int = 0
    steps: int = 0
    sim_s: float = 0.0

    def to_dict(self) -> dict[str, float]:
        return {**self.__dict__, "sim_s": round(self.sim_s, 3)}


@dataclass(eq=False)
class Job:
    """One generator in a Lockstep: its pending request, and once ended its result or error."""

    gen: SimRequests
    on_done: Callable[[Job], None] | None = None
    request: SimRequest | None = None
    result: Any = None
    error: BaseException | None = None
    done: bool = False
    calls: int = 0  # batched calls it took part in
    tag: Any = None

    def _advance(self, answer: Any, first: bool = False) -> None:
        try:
            request = next(self.gen) if first else self.gen.send(answer)
            if not isinstance(request, (Gradient, Gradients, Rollouts, Judge)):
                raise TypeError(f"an optimiser yielded {type(request).__name__}, not a simulator request")
            self.request = request
        except StopIteration as stop:
            self._finish(stop.value, None)
        except Exception as exc:  # noqa: BLE001 - handed to its owner
            self._finish(None, exc)

    def _finish(self, result: Any, error: BaseException | None) -> None:
        self.request, self.result, self.error, self.done = None, result, error, True
        if self.on_done is not None:
            self.on_done(self)


def _rows(request: SimRequest) -> tuple[np.ndarray, np.ndarray]:
    """(actions (b, T, m), deltas (b, 6)) of a request."""
    if isinstance(request, _Single):
        return np.asarray(request.actions, float)[None], np.asarray(request.delta, float)[None]
    return np.asarray(request.actions, float), np.asarray(request.deltas, float)


class Lockstep:
    """Runs optimiser generators together over one simulator (see the module docstring)."""

    def __init__(self, sim: BatchSim, shapes: BatchShapes) -> None:
        self.sim = sim
        self.shapes = shapes
        self.jobs: list[Job] = []
        self.stats = LockstepStats()

    def add(self, gen: SimRequests, on_done: Callable[[Job], None] | None = None, tag: Any = None) -> Job:
        """Start a generator (it runs to its first request now); its Job."""
        job = Job(gen, on_done, tag=tag)
        job._advance(None, first=True)
        if not job.done:
            self.jobs.append(job)
        return job

    @property
    def live(self) -> int:
        return len(self.jobs)

    def step(self) -> list[Job]:
        """Answer every live generator's pending request in at most two batched calls; the jobs that ended."""
        jobs = [j for j in self.jobs if not j.done]
        if not jobs:
            return []
        self.stats.steps += 1
        grads = [j for j in jobs if isinstance(j.request, (Gradient, Gradients))]
        fwd = [j for j in jobs if isinstance(j.request, (Rollouts, Judge))]
        answers: dict[int, Any] = {}
        for group, gradient in ((grads, True), (fwd, False)):
            if not group:
                continue
            try:
                answers.update(self._serve(group, gradient))
            except Exception as exc:  # noqa: BLE001 - every job of the failed call gets the error
                for j in group:
                    j._finish(None, exc)
        ended = []
        for j in jobs:
            if not j.done:
                j.calls += 1
                j._advance(answers[id(j)])
            if j.done:
                ended.append(j)
        self.jobs = [j for j in self.jobs if not j.done]
        return ended

    def run(self) -> None:
        """Step until every generator has ended."""
        while self.jobs:
            self.step()

    def _serve(self, group: list[Job], gradient: bool) -> dict[int, Any]:
        blocks = [_rows(j.request) for j in group]
        n = sum(len(a) for a, _ in blocks)
        t0 = time.perf_counter()
        if n == 1:
            # One row: the unbatched compiled function, exactly what drive() calls.
            answers = {id(group[0]): answer_one(self.sim, group[0].request)}
            self._count(gradient, 1, 1, t0)
            return answers
        size = self.shapes.rows(n) if gradient else self.shapes.rollout_rows(n)
        actions = np.concatenate([a for a, _ in blocks])
        deltas = np.concatenate([d for _, d in blocks])
        if size > n:
            actions = np.concatenate([actions, np.repeat(actions[:1], size - n, axis=0)])
            deltas = np.concatenate([deltas, np.repeat(deltas[:1], size - n, axis=0)])
        if gradient:
            losses, grads = self.sim.value_and_grad_batch(actions, deltas)
            losses, extra = np.asarray(losses, float), np.asarray(grads, float)
        else:
            losses, q = self.sim.rollout_batch(actions, deltas)
            losses, extra = np.asarray(losses, float), np.asarray(q, float)
            if extra.ndim == 1:
                extra = extra[:, None]
        self._count(gradient, n, size, t0)
        answers: dict[int, Any] = {}
        start = 0
        for j, (a, _) in zip(group, blocks, strict=True):
            stop = start + len(a)
            answers[id(j)] = _answer(j.request, losses[start:stop], extra[start:stop], self.sim)
            start = stop
        return answers

    def _count(self, gradient: bool, rows: int, size: int, t0: float) -> None:
        s = self.stats
        s.calls += 1
        s.sim_s += time.perf_counter() - t0
        s.padded_rows += size - rows
        if gradient:
            s.gradient_calls += 1
            s.gradient_rows += rows
        else:
            s.rollout_calls += 1
            s.rollout_rows += rows


def _answer(request: SimRequest, losses: np.ndarray, extra: np.ndarray, sim: BatchSim) -> Any:
    """A request's answer from its rows of a batched call (extra: gradients, or the object joint)."""
    if isinstance(request, Gradient):
        return float(losses[0]), extra[0]
    if isinstance(request, Gradients):
        return losses, extra
    if isinstance(request, Rollouts):
        return losses, extra[:, -1]
    delta = np.asarray(request.delta, float)
    q = extra[0]
    return Trajectory(np.zeros((0, sim.m)), q, np.tile(delta, (len(q), 1)), float(losses[0]))


def one_request(request: SimRequest) -> SimRequests:
    """A generator of a single request, returning its answer: a raw batch in a Lockstep."""
    answer = yield request
    return answer
