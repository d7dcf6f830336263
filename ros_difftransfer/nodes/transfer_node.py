"""The transfer node ``difftransfer_transfer``: Algorithm 1 (transferStep) as a service.

``~/transfer_step`` (difftransfer_interfaces/TransferStep) runs the library's
:func:`~ros_difftransfer.transfer_step.transfer_step` in a worker thread on a
:class:`RemoteSimulator`, whose ``value_and_grad`` and ``rollout`` call the sim node's
``rollout_grad`` and ``rollout`` services: every gradient comes from the sim node. The
service callback is a coroutine awaiting the worker, so the node keeps answering (a second
step while one runs is refused with STATUS_BUSY). ``~/cancel`` (std_srvs/Trigger) makes the
running step stop before its next gradient and answer with what it has.

A step that ran answers STATUS_OK, with ``success`` telling whether the sub-task was reached
(L_task <= ε_t on the judging rollout); malformed requests get STATUS_INVALID naming the field,
a missing, failing or lost sim node STATUS_FAILED with a message that names it (a sim node that
dies during the step is noticed within seconds: :func:`common.call_peer`). Both callbacks are
guarded (:func:`common.guarded`): nothing a request does stops the node.

Parameters: ``n_epoch``, ``learning_rate``, ``eps_t`` (used when the request's field is 0;
``eps_t`` 0 means the task's default), ``knots`` (transfer_step's action basis, likewise),
``sim_timeout_s`` (longest wait for one sim answer), ``peer_wait_s`` (how
long the sim node's services may take to appear), ``sim_node``.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from ros_difftransfer.nodes.common import (
    TASK_FILES_PARAMETER,
    PeerError,
    add_heartbeat,
    call_peer,
    declare,
    failure,
    guarded,
    load_task_files,
    param,
    refuse,
    run_in_thread,
    spin,
)
from ros_difftransfer.nodes.convert import (
    STATUS_BUSY,
    STATUS_FAILED,
    STATUS_OK,
    actions_from_msg,
    actions_msg,
    check_delta,
    f64,
    from_f64,
)
from ros_difftransfer.nodes.spec import SIM, TRANSFER
from ros_difftransfer.scene import scene_facts
from ros_difftransfer.sim import Trajectory, check_actions
from ros_difftransfer.tasks import ROBOT_JOINTS, Task
from ros_difftransfer.transfer_step import DEFAULT_KNOTS, DEFAULT_N_EPOCH, Sampling, sampling_transfer_step, transfer_step

PARAMETERS = {
    "n_epoch": (DEFAULT_N_EPOCH, "Adam steps per transferStep when the request's n_epoch is 0"),
    "learning_rate": (0.0, "Adam learning rate when the request's learning_rate is 0; 0: the task's default"),
    "knots": (DEFAULT_KNOTS, "knots of transfer_step's piecewise-linear action offset (T: plain T x m update)"),
    "eps_t": (0.0, "ε_t (L_task at which a sub-task counts as reached) when the request's is 0; "
                   "0: the task's default (0.3 x success threshold)^2"),
    "sim_timeout_s": (300.0, "longest wait for one sim-node answer, s (a cold gradient compile takes about a minute)"),
    "peer_wait_s": (10.0, "how long the sim node's services may take to appear, s"),
    "sim_node": ("/" + SIM.name, "the sim node whose rollout and rollout_grad services are called"),
    **TASK_FILES_PARAMETER,
}


class RemoteSimulator:
    """The part of :class:`ros_difftransfer.sim.Simulator` that the transfer steps use, served by
    the sim node: each ``value_and_grad`` is one RolloutGrad call (B = 1), each ``rollout``
    one Rollout call, each ``rollout_batch`` one RolloutBatch call. Call only from a worker
    thread (see :func:`common.call_peer`)."""

    def __init__(self, task: Task, rollout_client, grad_client, batch_client, *, timeout_s: float,
                 wait_s: float) -> None:
        self.task = task
        self.T = task.steps
        self.m = len(ROBOT_JOINTS)
        self.facts = scene_facts(task.name)  # from the C engine: no JAX compile here
        self.ctrl_low, self.ctrl_high, self.control_dt = self.facts.ctrl_low, self.facts.ctrl_high, self.facts.control_dt
        self._rollout, self._grad, self._batch = rollout_client, grad_client, batch_client
        self._timeout_s, self._wait_s = timeout_s, wait_s
        self.calls = 0

    def check_actions(self, actions: np.ndarray) -> np.ndarray:
        return check_actions(self.task, actions, self.T, self.m)

    def _call(self, client, request):
        self.calls += 1
        response = call_peer(client, request, timeout_s=self._timeout_s, wait_s=self._wait_s, peer="sim node")
        if not response.success:
            raise PeerError(f"the sim node refused {client.srv_name}: {response.message}", response.status)
        return response

    def value_and_grad(self, actions: np.ndarray, delta: np.ndarray):
        from difftransfer_interfaces.srv import RolloutGrad

        a = self.check_actions(actions)
        request = RolloutGrad.Request(task=self.task.name, batch=1, steps=self.T, actuator_targets=f64(a),
                                      deltas=f64(delta))
        response = self._call(self._grad, request)
        loss = float(from_f64(response.losses)[0])
        grad = from_f64(response.gradients).reshape(self.T, self.m).copy()
        if 0 in list(response.nonfinite):
            grad[:] = np.nan  # the sim node sends zeros; transfer_step must see the non-finite gradient
        return loss, grad, None

    def rollout_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """L_task (B,) and the final object joint (B, 1) of B sequences (the Simulator's second item
        is the object trajectory (B, T); the sampling step reads only L_task)."""
        from difftransfer_interfaces.srv import RolloutBatch

        actions = np.asarray(actions, float)
        request = RolloutBatch.Request(task=self.task.name, batch=len(actions), steps=self.T,
                                       actuator_targets=f64(actions), deltas=f64(deltas))
        response = self._call(self._batch, request)
        return from_f64(response.losses).copy(), from_f64(response.final_object_joint)[:, None].copy()

    def rollout(self, actions: np.ndarray, delta: np.ndarray):
        from difftransfer_interfaces.msg import ActionSequence
        from difftransfer_interfaces.srv import Rollout

        a = self.check_actions(actions)
        msg = ActionSequence(task=self.task.name, scene_file=self.task.scene, scene_sha256=self.facts.sha256,
                             delta=f64(delta), control_dt=self.control_dt, joint_names=list(ROBOT_JOINTS),
                             steps=self.T, actuator_targets=f64(a))
        response = self._call(self._rollout, Rollout.Request(actions=msg, publish_joint_states=False))
        delta = np.asarray(delta, float)
        return Trajectory(from_f64(response.robot_qpos).reshape(self.T, self.m).copy(),
                          from_f64(response.object_joint).copy(), np.tile(delta, (self.T, 1)), float(response.loss))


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
        from difftransfer_interfaces.srv import Rollout, RolloutBatch, RolloutGrad, TransferStep
        from std_srvs.srv import Trigger

        for name, (default, text) in PARAMETERS.items():
            declare(self, name, default, text)
        load_task_files(self)
        sim = str(param(self, "sim_node")).rstrip("/") or "/" + SIM.name
        self._rollout_client = self.create_client(Rollout, f"{sim}/rollout")
        self._grad_client = self.create_client(RolloutGrad, f"{sim}/rollout_grad")
        self._batch_client = self.create_client(RolloutBatch, f"{sim}/rollout_batch")
        self._busy = threading.Lock()
        self._stop = threading.Event()
        self._closing = threading.Event()
        self._started = 0.0
        group = ReentrantCallbackGroup()
        self.create_service(TransferStep, "~/transfer_step", self._on_transfer_step, callback_group=group)
        self.create_service(Trigger, "~/cancel", self._on_cancel, callback_group=group)
        add_heartbeat(self)
        self.get_logger().info(f"ready: gradients from {sim}")

    def close(self) -> None:
        """Stop a running step (called on shutdown)."""
        self._closing.set()
        self._stop.set()

    # ------------------------------------------------------------------ services

    def _job(self, request) -> StepJob:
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
            sampling = Sampling(population=int(request.population) or default.population,
                                elites=int(request.elites) or default.elites,
                                sigma=float(request.sigma) or default.sigma,
                                line_steps=int(request.line_steps) or default.line_steps, seed=int(request.seed))
        return StepJob(task, actions, delta_next, n_epoch, lr if lr > 0 else None, eps if eps > 0 else None,
                       min(knots, task.steps), sampling)

    @guarded("transfer_step")
    async def _on_transfer_step(self, request, response):
        if not self._busy.acquire(blocking=False):
            response.success, response.status = False, STATUS_BUSY
            response.message = (f"busy: a transferStep has been running for {time.monotonic() - self._started:.1f} s; "
                                "retry when it is done (one step at a time)")
            return response
        try:
            job = self._job(request)
            self._stop.clear()
            if self._closing.is_set():
                self._stop.set()
            self._started = time.monotonic()
            return await run_in_thread(self, lambda: self._run(job, response), "transfer_step")
        finally:
            self._busy.release()

    def _run(self, job: StepJob, response):
        sim = RemoteSimulator(job.task, self._rollout_client, self._grad_client, self._batch_client,
                              timeout_s=float(param(self, "sim_timeout_s")), wait_s=float(param(self, "peer_wait_s")))
        t0 = time.perf_counter()
        kwargs = dict(n_epoch=job.n_epoch, learning_rate=job.learning_rate, eps_t=job.eps_t, knots=job.knots,
                      should_stop=self._stop.is_set)
        try:
            if job.sampling is None:
                result = transfer_step(sim, job.actions, job.delta_next, **kwargs)
            else:
                result = sampling_transfer_step(sim, job.actions, job.delta_next, sampling=job.sampling, **kwargs)
        except Exception as exc:  # noqa: BLE001 - answered, with the time the step ran
            status, message = failure(exc, "transfer_step")
            message += f" ({sim.calls} sim calls, {time.perf_counter() - t0:.2f} s)"
            if status == STATUS_FAILED:
                self.get_logger().error(message)
            return refuse(response, status, message)
        response.success, response.status = bool(result.success), STATUS_OK
        response.loss = float(result.loss)
        response.distance = float(result.distance)
        response.iterations = int(result.iterations)
        response.nonfinite_gradients = int(result.nonfinite_gradients)
        response.gradient_evals = int(result.gradient_evals)
        response.rollouts = int(result.rollouts)
        response.batched_calls = int(result.batched_calls)
        response.actions = actions_msg(job.task, result.actions, job.delta_next)
        response.message = (f"{result.reason}: d = {result.distance:.3g} {job.task.unit}, L_task = {result.loss:.4g} "
                            f"after {result.iterations} iterations ({sim.calls} sim calls, "
                            f"{time.perf_counter() - t0:.2f} s)")
        return response

    @guarded("cancel")
    def _on_cancel(self, request, response):
        if self._busy.locked():
            self._stop.set()
            response.success, response.message = True, "the running transferStep stops before its next gradient"
        else:
            response.success, response.message = False, "no transferStep is running"
        return response


def main(args: list[str] | None = None) -> int:
    """Console script ``difftransfer-transfer-node`` (``ros2 run ros_difftransfer transfer_node``)."""
    return spin(TransferNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
