"""The solver port through the nodes: what the planner's methods ask of the simulator, as services.

:class:`RosSolver` satisfies :class:`ros_difftransfer.search.solver.SolverPort`, so the planner runs
every registered method unchanged: a transfer step is one TransferStep call on the transfer
node (which takes each gradient and batched rollout from the sim nodes), several as one
TransferSteps call (one batched gradient per iteration for all), a batched rollout one
RolloutBatch call and a batched gradient one RolloutGrad call on the sim node. Its cost
account adds what each answer says it simulated. Call it only from a worker thread
(:func:`.peers.call_peer`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from difftransfer_interfaces.msg import HopRequest
from difftransfer_interfaces.srv import RolloutBatch, RolloutGrad, TransferStep, TransferSteps
from std_srvs.srv import Trigger

from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.nodes.convert import actions_msg
from ros_difftransfer.nodes.messages import STATUS_BUSY, STATUS_OK, f64, from_f64, hop_counts
from ros_difftransfer.nodes.peers import PeerError, call_peer
from ros_difftransfer.search.hops import StepRequest
from ros_difftransfer.search.result import Cost
from ros_difftransfer.tasks import Task

#: Wait between retries while another client's step runs on the transfer node.
BUSY_RETRY_S = 0.2


@dataclass
class HopResult:
    """What one transferStep through the transfer node returned (TransferResult-like)."""

    loss: float
    success: bool
    actions: np.ndarray
    iterations: int
    distance: float
    nonfinite_gradients: int
    rollouts: int
    gradient_evals: int
    batched_calls: int
    reason: str
    trajectory: Any = None


@dataclass(frozen=True)
class Clients:
    """The planner's clients of its peers' services."""

    transfer_step: Any
    transfer_steps: Any
    cancel: Any
    rollout_batch: Any
    rollout_grad: Any


class RosSolver:
    """The solver port of one run through the nodes (see the module docstring).

    `learning_rate`, `eps_t` and `knots` are the run's; `should_stop()` cancels a running
    transfer step on the transfer node (its ``~/cancel``)."""

    def __init__(
        self,
        task: Task,
        clients: Clients,
        *,
        learning_rate: float,
        eps_t: float,
        knots: int,
        timeout_s: float,
        wait_s: float,
        should_stop: Callable[[], bool] | None = None,
    ) -> None:
        self.task = task
        self.T, self.m = task.steps, len(task.robot.joints)
        facts = scene_facts(task)
        self.ctrl_low, self.ctrl_high = facts.ctrl_low, facts.ctrl_high
        self.clients = clients
        self.learning_rate, self.eps_t, self.knots = float(learning_rate), float(eps_t), int(knots)
        self.timeout_s, self.wait_s = float(timeout_s), float(wait_s)
        self.should_stop = should_stop
        self.cost = Cost()
        self.batch_width: int | None = None  # transfer_steps' padded width (None: the transfer node's sizes)

    def _cancel(self) -> None:

        if self.clients.cancel.service_is_ready():
            self.clients.cancel.call_async(Trigger.Request())

    def _hop_fields(self, step: StepRequest) -> dict[str, Any]:
        """The fields that TransferStep's request and a TransferSteps HopRequest share."""
        eps_t = float(self.eps_t if step.eps_t is None else step.eps_t)
        sampling = step.sampling
        fields: dict[str, Any] = dict(
            initial=actions_msg(self.task, np.asarray(step.actions, dtype=float), step.delta_start),
            delta_next=f64(step.delta_next),
            n_epoch=int(step.max_iterations),
            learning_rate=self.learning_rate,
            eps_t=eps_t if eps_t > 0 else 5e-324,  # 0 would mean "the node's default"
            knots=self.knots,
        )
        if sampling is not None:
            fields.update(
                sampling=True,
                population=int(sampling.population),
                elites=int(sampling.elites),
                sigma=float(sampling.sigma),
                line_steps=int(sampling.line_steps),
                seed=int(sampling.seed),
            )
        return fields

    def _call_transfer(self, client: Any, request: Any, what: str) -> Any:
        """Call the transfer node (waiting while it is busy with another client's step); its OK response."""
        deadline = time.monotonic() + self.timeout_s
        stop = self.should_stop
        while True:
            response = call_peer(
                client,
                request,
                timeout_s=max(0.1, deadline - time.monotonic()),
                wait_s=self.wait_s,
                peer="transfer node",
                should_stop=stop,
                on_stop=self._cancel,
            )
            if response.status != STATUS_BUSY or (stop is not None and stop()) or time.monotonic() > deadline:
                break
            time.sleep(BUSY_RETRY_S)
        if response.status != STATUS_OK:
            raise PeerError(f"the transfer node could not run {what}: {response.message}", response.status)
        return response

    def _outcome(self, r: Any, reason: str) -> HopResult:
        actions = from_f64(r.actions.actuator_targets).reshape(-1, self.m).copy()
        return HopResult(**hop_counts(r), actions=actions, reason=reason)

    def transfer_step(self, step: StepRequest) -> HopResult:
        """One hop on the transfer node."""
        t0 = time.perf_counter()
        request = TransferStep.Request(**self._hop_fields(step))
        response = self._call_transfer(
            self.clients.transfer_step, request, f"the hop to Δs={np.round(step.delta_next, 5).tolist()}"
        )
        out = self._outcome(response, response.message)
        self.cost.add_step(out, self.T, time.perf_counter() - t0)
        return out

    def transfer_steps(self, requests: Sequence[StepRequest]) -> list[HopResult]:
        """The steps as one TransferSteps call on the transfer node (one alone: a TransferStep),
        padded to `batch_width` rows when it is set."""

        if len(requests) == 1:
            return [self.transfer_step(requests[0])]
        if not requests:
            return []
        t0 = time.perf_counter()
        request = TransferSteps.Request(
            hops=[HopRequest(**self._hop_fields(r)) for r in requests],
            batch_width=int(self.batch_width or 0),
        )
        response = self._call_transfer(self.clients.transfer_steps, request, f"{len(requests)} hops")
        out = [self._outcome(r, r.reason) for r in response.results]
        self.cost.add_steps(out, self.T, int(response.batched_calls), time.perf_counter() - t0)
        return out

    def _batch_request(self, srv_type: Any, actions: np.ndarray, deltas: np.ndarray) -> Any:
        actions = np.asarray(actions, float)
        return srv_type.Request(
            task=self.task.name, batch=len(actions), steps=self.T, actuator_targets=f64(actions), deltas=f64(deltas)
        )

    def _call_sim(self, client: Any, request: Any) -> Any:
        response = call_peer(client, request, timeout_s=self.timeout_s, wait_s=self.wait_s, peer="sim node")
        if response.status != STATUS_OK:
            raise PeerError(f"the sim node refused {client.srv_name}: {response.message}", response.status)
        return response

    def rollout_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:

        t0 = time.perf_counter()
        response = self._call_sim(self.clients.rollout_batch, self._batch_request(RolloutBatch, actions, deltas))
        losses = from_f64(response.losses).copy()
        self.cost.add_rollouts(len(losses), self.T, time.perf_counter() - t0)
        return losses, from_f64(response.final_object_joint).copy()

    def value_and_grad_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:

        t0 = time.perf_counter()
        response = self._call_sim(self.clients.rollout_grad, self._batch_request(RolloutGrad, actions, deltas))
        losses = from_f64(response.losses).copy()
        grads = from_f64(response.gradients).reshape(len(losses), self.T, self.m).copy()
        grads[list(response.nonfinite)] = np.nan  # the sim node sends zeros where a gradient was not finite
        self.cost.add_gradients(len(losses), self.T, time.perf_counter() - t0)
        return losses, grads
