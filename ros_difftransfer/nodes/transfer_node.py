"""The transfer node ``difftransfer_transfer``: Algorithm 1 (transferStep) as a service.

``~/transfer_step`` (difftransfer_interfaces/TransferStep) runs the library's
:func:`~ros_difftransfer.sim.transfer_step.transfer_step` in a worker thread on a
:class:`RemoteSimulator`, whose ``value_and_grad`` and ``rollout`` call the sim node's
``rollout_grad`` and ``rollout`` services: every gradient comes from the sim nodes.
``~/transfer_steps`` (TransferSteps) runs several hops as one
:func:`~ros_difftransfer.sim.transfer_step.transfer_step_batch`: one batched RolloutGrad (and one
RolloutBatch) per iteration for all of them. The sim nodes are a pool (:mod:`.sim_pool`,
parameter ``sim_nodes``): each batched call is split over the ones that answer, and a share
lost with a node is sent again to the others. The service callbacks are coroutines awaiting
the worker, so the node keeps answering (a second request while one runs is refused with
STATUS_BUSY). ``~/cancel`` (std_srvs/Trigger) makes the running step stop before its next
gradient and answer with what it has.

A step that ran answers STATUS_OK, with ``success`` telling whether the sub-task was reached
(L_task <= ε_t on the judging rollout); malformed requests get STATUS_INVALID naming the field,
a missing, failing or lost sim node STATUS_FAILED with a message that names it. The callbacks
are guarded (:func:`.answers.guarded`): nothing a request does stops the node.

Parameters: ``n_epoch``, ``learning_rate``, ``eps_t`` (used when the request's field is 0;
``eps_t`` 0 means the task's default), ``knots`` (transfer_step's action basis, likewise),
``sim_timeout_s`` (longest wait for one sim answer), ``peer_wait_s`` (how
long the sim node's services may take to appear), ``sim_node`` or ``sim_nodes``, ``batch_ratio``.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np
from difftransfer_interfaces.msg import HopResult
from difftransfer_interfaces.srv import Rollout, RolloutBatch, RolloutGrad, TransferStep, TransferSteps
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from std_srvs.srv import Trigger

from ros_difftransfer.nodes.answers import failure, guarded, refuse
from ros_difftransfer.nodes.convert import actions_from_msg, actions_msg, check_delta
from ros_difftransfer.nodes.lifetime import spin
from ros_difftransfer.nodes.messages import STATUS_BUSY, STATUS_FAILED, STATUS_OK, hop_counts
from ros_difftransfer.nodes.parameters import TASK_FILES_PARAMETER, declare, load_task_files, param
from ros_difftransfer.nodes.peers import add_heartbeat, run_in_thread
from ros_difftransfer.nodes.remote_sim import RemoteSimulator
from ros_difftransfer.nodes.sim_pool import SimPool
from ros_difftransfer.nodes.spec import SIM, TRANSFER
from ros_difftransfer.sim.lockstep import BatchShapes, LockstepStats
from ros_difftransfer.sim.sampling_settings import Sampling
from ros_difftransfer.sim.sampling_step import sampling_transfer_step
from ros_difftransfer.sim.step_batch import transfer_step_batch
from ros_difftransfer.sim.transfer_step import DEFAULT_KNOTS, DEFAULT_N_EPOCH, transfer_step
from ros_difftransfer.tasks import Task

PARAMETERS = {
    "n_epoch": (DEFAULT_N_EPOCH, "Adam steps per transferStep when the request's n_epoch is 0"),
    "learning_rate": (0.0, "Adam learning rate when the request's learning_rate is 0; 0: the task's default"),
    "knots": (DEFAULT_KNOTS, "knots of transfer_step's piecewise-linear action offset (T: plain T x m update)"),
    "eps_t": (
        0.0,
        "ε_t (L_task at which a sub-task counts as reached) when the request's is 0; "
        "0: the task's default (0.3 x success threshold)^2",
    ),
    "sim_timeout_s": (
        1200.0,
        "longest wait for one sim-node answer, s (a kitchen task's first batched gradient compiles for 4-6 minutes "
        "on a loaded 2-core CPU)",
    ),
    "peer_wait_s": (10.0, "how long the sim node's services may take to appear, s"),
    "sim_node": ("/" + SIM.name, "the sim node whose services are called, when sim_nodes is empty"),
    "sim_nodes": (
        [],
        "a pool of sim nodes (e.g. [/difftransfer_sim, /difftransfer_sim_1]): batched calls are split "
        "over the ones that answer; empty: sim_node alone",
    ),
    "batch_ratio": (2, "transfer_steps pads its batches to powers of this (2 suits CPU sim nodes, 16 GPU ones)"),
    **TASK_FILES_PARAMETER,
}


@dataclass
class StepJob:
    task: Task
    actions: np.ndarray
    delta_next: np.ndarray
    n_epoch: int
    learning_rate: float | None
    eps_t: float | None
    knots: int
    sampling: Sampling | None


class TransferNode(Node):
    """Serves transferStep (see the module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(TRANSFER.name, **kwargs)

        for name, (default, text) in PARAMETERS.items():
            declare(self, name, default, text)
        load_task_files(self)
        names = sim_node_names(param(self, "sim_nodes", []), param(self, "sim_node"))
        types = {"rollout": Rollout, "rollout_batch": RolloutBatch, "rollout_grad": RolloutGrad}
        group = ReentrantCallbackGroup()
        self.pool = SimPool(
            names,
            lambda kind, name: self.create_client(types[kind], f"{name}/{kind}", callback_group=group),
            timeout_s=float(param(self, "sim_timeout_s")),
            wait_s=float(param(self, "peer_wait_s")),
        )
        self._busy = threading.Lock()
        self._stop = threading.Event()
        self._closing = threading.Event()
        self._started = 0.0
        self.create_service(TransferStep, "~/transfer_step", self._on_transfer_step, callback_group=group)
        self.create_service(TransferSteps, "~/transfer_steps", self._on_transfer_steps, callback_group=group)
        self.create_service(Trigger, "~/cancel", self._on_cancel, callback_group=group)
        add_heartbeat(self)
        self.get_logger().info(f"ready: gradients from {', '.join(names)}")

    def close(self) -> None:
        """Stop a running step (called on shutdown)."""
        self._closing.set()
        self._stop.set()

    # ------------------------------------------------------------------ services

    def _job(self, request) -> StepJob:
        """A TransferStep request (or a TransferSteps hop, the same fields) checked; ValueError naming the field."""
        task, actions, _ = actions_from_msg(request.initial, what="initial")
        delta_next = check_delta(task, request.delta_next, "delta_next")
        n_epoch = int(request.n_epoch) or int(param(self, "n_epoch"))
        lr = float(request.learning_rate) or float(param(self, "learning_rate"))
        eps = float(request.eps_t) or float(param(self, "eps_t"))
        if n_epoch < 1:
            raise ValueError(f"n_epoch must be >= 1, got {n_epoch}")
        if not (math.isfinite(lr) and lr >= 0):
            raise ValueError(f"learning_rate must be >= 0 (0: the task's default), got {lr}")
        if not (math.isfinite(eps) and eps >= 0):
            raise ValueError(f"eps_t must be >= 0 (0: the task's default), got {eps}")
        knots = int(request.knots) or int(param(self, "knots"))
        if not 2 <= knots:
            raise ValueError(f"knots must be >= 2, got {knots}")
        sampling = None
        if request.sampling:
            default = Sampling()
            sampling = Sampling(
                population=int(request.population) or default.population,
                elites=int(request.elites) or default.elites,
                sigma=float(request.sigma) or default.sigma,
                line_steps=int(request.line_steps) or default.line_steps,
                seed=int(request.seed),
            )
        return StepJob(
            task,
            actions,
            delta_next,
            n_epoch,
            lr if lr > 0 else None,
            eps if eps > 0 else None,
            min(knots, task.steps),
            sampling,
        )

    async def _serve(self, what: str, parse, run, response):
        """One request at a time: refuse while busy, parse (STATUS_INVALID naming the field), run in a thread."""
        if not self._busy.acquire(blocking=False):
            response.success, response.status = False, STATUS_BUSY
            response.message = (
                f"busy: a transfer step has been running for {time.monotonic() - self._started:.1f} s; "
                "retry when it is done (one request at a time)"
            )
            return response
        try:
            try:
                job = parse()
            except Exception as exc:  # noqa: BLE001 - ValueError: INVALID; anything else: FAILED
                return refuse(response, *failure(exc, what))
            self._stop.clear()
            if self._closing.is_set():
                self._stop.set()
            self._started = time.monotonic()
            return await run_in_thread(self, lambda: self._guarded(what, lambda: run(job, response), response), what)
        finally:
            self._busy.release()

    def _guarded(self, what: str, run, response):
        """Run a job; its failures as the response's status and message (the node keeps serving)."""
        retries, chunks = self.pool.retries, self.pool.chunks_by_node.copy()
        t0 = time.perf_counter()
        try:
            run()
        except Exception as exc:  # noqa: BLE001 - answered, with the time the step ran
            status, message = failure(exc, what)
            message += (
                f" ({sum((self.pool.chunks_by_node - chunks).values())} sim calls, {time.perf_counter() - t0:.2f} s)"
            )
            if status == STATUS_FAILED:
                self.get_logger().error(message)
            refuse(response, status, message)
        used = self.pool.chunks_by_node - chunks
        response.sim_retries = self.pool.retries - retries
        response.sim_nodes = sorted(used)
        response.sim_calls = [int(used[n]) for n in response.sim_nodes]
        if response.sim_retries:
            self.get_logger().warning(f"{what}: {response.sim_retries} chunks sent again to another sim node")
        return response

    @guarded("transfer_step")
    async def _on_transfer_step(self, request, response):
        return await self._serve("transfer_step", lambda: self._job(request), self._run, response)

    @guarded("transfer_steps")
    async def _on_transfer_steps(self, request, response):
        return await self._serve(
            "transfer_steps",
            lambda: [self._job(h) for h in request.hops],
            lambda jobs, resp: self._run_many(jobs, int(request.batch_width), resp),
            response,
        )

    def _kwargs(self, job: StepJob) -> dict:
        return dict(
            n_epoch=job.n_epoch,
            learning_rate=job.learning_rate,
            eps_t=job.eps_t,
            knots=job.knots,
            should_stop=self._stop.is_set,
        )

    def _run(self, job: StepJob, response) -> None:
        sim = RemoteSimulator(job.task, self.pool)
        t0 = time.perf_counter()
        if job.sampling is None:
            result = transfer_step(sim, job.actions, job.delta_next, **self._kwargs(job))
        else:
            result = sampling_transfer_step(
                sim, job.actions, job.delta_next, sampling=job.sampling, **self._kwargs(job)
            )
        for name, value in hop_counts(result).items():
            setattr(response, name, value)
        response.status = STATUS_OK
        response.actions = actions_msg(job.task, result.actions, job.delta_next)
        response.message = (
            f"{result.reason}: d = {result.distance:.3g} {job.task.unit}, L_task = {result.loss:.4g} "
            f"after {result.iterations} iterations ({sim.calls} sim calls, "
            f"{time.perf_counter() - t0:.2f} s)"
        )

    def _run_many(self, jobs: list[StepJob], width: int, response) -> None:
        """The hops as one transfer_step_batch over the pool (one task, one step size and knot basis)."""

        if not jobs:
            response.success, response.status, response.message = True, STATUS_OK, "no hops"
            return
        first = jobs[0]
        for job in jobs[1:]:
            if (job.task.name, job.learning_rate, job.knots) != (first.task.name, first.learning_rate, first.knots):
                raise ValueError("the hops of one TransferSteps call must share task, learning_rate and knots")
        sim = RemoteSimulator(first.task, self.pool)
        t0 = time.perf_counter()
        unit = max((j.sampling.population for j in jobs if j.sampling is not None), default=1)
        ratio = int(param(self, "batch_ratio"))
        shapes = BatchShapes(max(width, len(jobs)), unit, ratio) if width else BatchShapes(None, unit, ratio)
        stats = LockstepStats()
        results = transfer_step_batch(
            sim,
            [j.actions for j in jobs],
            [j.delta_next for j in jobs],
            n_epoch=[j.n_epoch for j in jobs],
            eps_t=[j.eps_t for j in jobs],
            sampling=[j.sampling for j in jobs],
            learning_rate=first.learning_rate,
            knots=first.knots,
            should_stop=self._stop.is_set,
            shapes=shapes,
            stats=stats,
        )
        response.results = [
            HopResult(**hop_counts(r), reason=r.reason, actions=actions_msg(j.task, r.actions, j.delta_next))
            for r, j in zip(results, jobs, strict=True)
        ]
        response.batched_calls = int(stats.calls)
        response.success, response.status = True, STATUS_OK
        response.message = (
            f"{len(jobs)} hops, {sum(r.success for r in results)} reached, {stats.calls} sim calls "
            f"({stats.padded_rows} padded rows), {time.perf_counter() - t0:.2f} s"
        )

    @guarded("cancel")
    def _on_cancel(self, request, response):
        if self._busy.locked():
            self._stop.set()
            response.success, response.message = True, "the running transferStep stops before its next gradient"
        else:
            response.success, response.message = False, "no transferStep is running"
        return response


def sim_node_names(pool: list[str], single: str) -> list[str]:
    """The sim nodes to use: the `sim_nodes` list, else the one `sim_node`; each as /name."""
    names = [str(n).strip().rstrip("/") for n in pool if str(n).strip()] or [str(single).rstrip("/") or "/" + SIM.name]
    return ["/" + n.lstrip("/") for n in dict.fromkeys(names)]


def main(args: list[str] | None = None) -> int:
    """Console script ``difftransfer-transfer-node`` (``ros2 run ros_difftransfer transfer_node``)."""
    return spin(TransferNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
