"""The planner node ``difftransfer_planner``: every registered transfer method, over the other nodes.

- ``~/transfer_to_delta`` (difftransfer_interfaces/TransferToDelta) and the action
  ``~/transfer`` (Transfer: per-hop feedback, cancel) run the library's
  :func:`ros_difftransfer.transfer.run.run_transfer` in a worker thread with the request's method
  (``ros_difftransfer.methods``; empty: the default) and a solver port through the nodes
  (:mod:`.ros_port`): every transfer step is computed by the transfer node, every batched
  rollout and gradient by the sim node.
- The action ``~/transfer_many`` (TransferMany) runs :func:`ros_difftransfer.transfer.many.run_transfer_many`
  over the same port, in rounds: one hop of every target per round as one TransferSteps call on
  the transfer node (which spreads its batched gradients over its sim nodes); feedback per hop
  and per finished target (with its summary), cancel stops every target's run, the result holds
  every target's summary, path, bag and error.
- Topics: ``~/progress`` (PathHop, every attempt as it ends), ``~/path`` (TransferPath of a
  finished run) and ``~/joint_trajectory`` (trajectory_msgs/JointTrajectory: the final actions of
  a successful Transfer or TransferToDelta, under the robot's joint names, the same message as
  its bag's /difftransfer/joint_trajectory), both transient-local so that a late subscriber gets
  the last one. A target is a Δs or the object base's pose (``target_pose``, a PoseStamped in the
  task's frame).
- One transfer at a time: a request (service or goal) while one runs is answered at once with
  STATUS_BUSY and a message saying what runs. Malformed requests get STATUS_INVALID naming the
  field (a ``source_bag`` that is not a readable demonstration of the task included); a run that
  ends without reaching Δs_target STATUS_FAILED (with its actions, path and bag); a missing
  peer STATUS_FAILED with a message naming it, after ``peer_wait_s``; a peer that dies during
  the run STATUS_FAILED naming it within seconds (:func:`.peers.call_peer`). Every callback is
  guarded: whatever a request does, it gets an answer and the node keeps serving.
- Canceling a goal stops the search: the running hop is asked to stop before its next gradient
  (transfer node ``~/cancel``), then the goal ends CANCELED with what was reached so far. A goal
  whose cancel was accepted always ends CANCELED, even when the cut-short run reached the target.
- Every accepted attempt is checkpointed (``checkpoint_dir``): a run that a lost peer cuts short
  keeps its checkpoint, and the same request sent again goes on from its last accepted sub-task
  (its answer says "resumed after k attempts"; N and the cost count what came before).
- Parameters: every field of :class:`ros_difftransfer.search.path_search.PathSearchConfig` (checked as a
  whole when set), plus ``transfer_node``, ``sim_node`` (its ``rollout_batch`` also gives the final
  actions' MJX d, so the planner compiles no MJX), ``transfer_timeout_s``, ``peer_wait_s``, ``out_dir``,
  ``write_bag``, ``checkpoint_dir``, ``joint_names``, ``use_library`` and ``library_path`` (the
  library of solved transfers, :mod:`ros_difftransfer.transfer.library`: a run starts from the entry,
  of those nearer than the source, that leaves the lowest task loss at the target, and every
  success is added; the answer's summary
  says which start it used in its params' ``library``).

``message`` of a finished run reads ``"<reason>; <summary>"`` (reason as in RunResult.reason).
"""

from __future__ import annotations

import sys
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

from difftransfer_interfaces.action import Transfer, TransferMany
from difftransfer_interfaces.msg import PathHop, TransferPath
from difftransfer_interfaces.srv import RolloutBatch, RolloutGrad, TransferStep, TransferSteps, TransferToDelta
from rcl_interfaces.msg import SetParametersResult
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from ros_difftransfer.bags import encode_record
from ros_difftransfer.engine.demos import action_record
from ros_difftransfer.nodes.answers import clip, failure, finish_goal, guarded, refuse
from ros_difftransfer.nodes.lifetime import spin
from ros_difftransfer.nodes.messages import (
    STATUS_CANCELED,
    STATUS_FAILED,
    STATUS_INVALID,
    f64,
    hop_to_msg,
    path_msg,
    stamp_msg,
    summary_to_msg,
)
from ros_difftransfer.nodes.parameters import declare, load_task_files, param
from ros_difftransfer.nodes.peers import PeerError, add_heartbeat, run_in_thread
from ros_difftransfer.nodes.planner_jobs import (
    CANCELED_LATE,
    PARAMETERS,
    Job,
    JobSlot,
    ManyJob,
    Outcome,
    config_defaults,
    fill_answer,
    fill_many_answer,
    many_outcome,
    parse_many,
    parse_transfer,
    transfer_outcome,
)
from ros_difftransfer.nodes.ros_port import Clients, RosSolver
from ros_difftransfer.nodes.spec import PLANNER, SIM, TRANSFER
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.result import RunResult
from ros_difftransfer.tasks import Task
from ros_difftransfer.tasks.limits import joint_trajectory
from ros_difftransfer.transfer.checkpoint import Checkpoint
from ros_difftransfer.transfer.library import library_for
from ros_difftransfer.transfer.many import run_transfer_many
from ros_difftransfer.transfer.run import RESULTS_DIR, run_transfer


class PlannerNode(Node):
    """Serves transfers to a new Δs (see the module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(PLANNER.name, **kwargs)

        self._Transfer = Transfer
        self._TransferMany = TransferMany
        self._CancelResponse = CancelResponse
        for name, (default, text) in PARAMETERS.items():
            declare(self, name, default, text)
        load_task_files(self)
        self.config()  # a bad parameter file fails at start, with the reason
        self.add_on_set_parameters_callback(self._check_parameters)
        peer = str(param(self, "transfer_node")).rstrip("/") or "/" + TRANSFER.name
        sim = str(param(self, "sim_node")).rstrip("/") or "/" + SIM.name
        self._peers = Clients(
            transfer_step=self.create_client(TransferStep, f"{peer}/transfer_step"),
            transfer_steps=self.create_client(TransferSteps, f"{peer}/transfer_steps"),
            cancel=self.create_client(Trigger, f"{peer}/cancel"),
            rollout_batch=self.create_client(RolloutBatch, f"{sim}/rollout_batch"),
            rollout_grad=self.create_client(RolloutGrad, f"{sim}/rollout_grad"),
        )
        self._slot = JobSlot()
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        self.progress_pub = self.create_publisher(PathHop, "~/progress", 100)
        self.path_pub = self.create_publisher(TransferPath, "~/path", latched)

        self.trajectory_pub = self.create_publisher(JointTrajectory, "~/joint_trajectory", latched)
        group = ReentrantCallbackGroup()
        self.create_service(TransferToDelta, "~/transfer_to_delta", self._on_transfer_to_delta, callback_group=group)
        self._action = self._action_server(Transfer, "~/transfer", self._execute_goal, group)
        self._many_action = self._action_server(TransferMany, "~/transfer_many", self._execute_many_goal, group)
        add_heartbeat(self)
        self.get_logger().info(f"ready: hops by {peer}/transfer_step")

    def _action_server(
        self, action_type: Any, name: str, execute: Callable[[Any], Awaitable[Any]], group: ReentrantCallbackGroup
    ) -> ActionServer:
        """An action server that accepts every goal (the slot refuses one while another runs) and
        takes a cancel only for the goal that runs."""
        return ActionServer(
            self,
            action_type,
            name,
            execute_callback=execute,
            goal_callback=lambda _goal: GoalResponse.ACCEPT,
            cancel_callback=self._on_cancel_goal,
            callback_group=group,
        )

    def close(self) -> None:
        """Stop a running transfer and refuse new ones (called on shutdown, before its callbacks are joined)."""
        self._slot.close()

    def destroy_node(self) -> None:
        """Destroy the action servers too (rclpy's ``destroy_node`` leaves them), then the node."""
        self._action.destroy()
        self._many_action.destroy()
        super().destroy_node()

    # ------------------------------------------------------------------ parameters

    def config(self, overrides: dict[str, Any] | None = None) -> PathSearchConfig:
        """The PathSearchConfig of the current parameters (ValueError when they do not make one)."""
        values = {name: param(self, name, default) for name, default in config_defaults().items()}
        values.update(overrides or {})
        try:
            return PathSearchConfig(**values)
        except TypeError as exc:
            raise ValueError(f"planner parameters do not make a PathSearchConfig: {exc}") from None

    def _check_parameters(self, params):

        fields = config_defaults()
        changes = {
            p.name: (list(p.value) if hasattr(p.value, "tolist") or isinstance(p.value, tuple) else p.value)
            for p in params
            if p.name in fields
        }
        if not changes:
            return SetParametersResult(successful=True)
        try:
            self.config(changes)
        except Exception as exc:  # noqa: BLE001 - a refused change, never a dead node
            return SetParametersResult(successful=False, reason=clip(str(exc)))
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ requests

    async def _run(self, request, goal_handle=None, parse=parse_transfer, execute=None) -> tuple[Any, Outcome]:
        """Take the slot with the request's job (or refuse it), run it in a worker thread, free the
        slot: service and actions alike."""
        job, outcome = self._slot.take(lambda: parse(request, goal_handle, self.config))
        if job is not None:
            run = execute or self._execute
            try:
                outcome = await run_in_thread(self, lambda: run(job), "transfer")
            finally:
                self._slot.release(job)
        return job, outcome

    @guarded("transfer")
    async def _on_transfer_to_delta(self, request, response):
        job, outcome = await self._run(request)
        fill_answer(response, job, outcome)
        return response

    async def _execute_goal(self, goal_handle):
        """A Transfer goal: run it, then end it CANCELED (its cancel was accepted), SUCCEEDED or
        ABORTED; an exception anywhere becomes an aborted goal with a non-OK status and a message."""
        result = self._Transfer.Result()
        try:
            job, outcome = await self._run(goal_handle.request, goal_handle)
            if job is not None and job.canceled and outcome.status != STATUS_CANCELED:
                outcome = Outcome(STATUS_CANCELED, f"{CANCELED_LATE}{outcome.message}", outcome.result)
            fill_answer(result, job, outcome)
        except Exception as exc:  # noqa: BLE001 - the goal still gets a result
            status, message = failure(exc, "transfer")
            self.get_logger().error(message)
            refuse(result, status, message)
        finish_goal(goal_handle, result.status, self.get_logger())
        return result

    def _on_cancel_goal(self, goal_handle):
        try:
            if self._slot.cancel(bytes(goal_handle.goal_id.uuid)):
                self.get_logger().info("cancel requested: stopping the search after the running hop's current gradient")
                return self._CancelResponse.ACCEPT
        except Exception as exc:  # noqa: BLE001 - refused, never a dead node
            self.get_logger().error(f"cancel refused: {type(exc).__name__}: {exc}")
        return self._CancelResponse.REJECT

    # ------------------------------------------------------------------ the run

    def _checkpoint_path(self, job: Job) -> Path:
        where = str(param(self, "checkpoint_dir") or "")
        base = Path(where) if where else Path(str(param(self, "out_dir") or "") or RESULTS_DIR) / "checkpoints"
        return base / f"{job.key()}.npz"

    def _execute(self, job: Job) -> Outcome:
        """Run the job. Every accepted attempt is checkpointed; a run cut short by a lost peer keeps
        its checkpoint, so the same request sent again goes on from its last accepted sub-task."""
        saved = self._checkpoint_path(job)
        resume = None
        if saved.exists():
            try:
                resume = Checkpoint.load(saved)
                self.get_logger().info(f"going on from checkpoint {saved} ({len(resume.hops)} attempts)")
            except Exception as exc:  # noqa: BLE001 - a torn checkpoint: start over
                self.get_logger().warning(f"checkpoint {saved} is unreadable ({exc}); starting over")
        try:
            result = run_transfer(
                job.task,
                job.delta,
                on_hop=lambda hop: self._on_hop(job, hop),
                resume=resume,
                checkpoint=lambda point: point.save(saved),
                **self._run_options(job),
            )
        except Exception as exc:  # noqa: BLE001 - the node keeps serving
            status, message = failure(exc, "transfer")
            if not isinstance(exc, PeerError):
                saved.unlink(missing_ok=True)
            elif saved.exists():
                message += "; its accepted sub-tasks are checkpointed: send the same request again to go on"
            if status == STATUS_FAILED:
                self.get_logger().error(clip(message))
            return Outcome(status, message)
        saved.unlink(missing_ok=True)
        self.path_pub.publish(path_msg(job.task.name, job.method, job.delta, result.hops, stamp_msg()))
        if result.success:
            self._publish_trajectory(job.task, result)
        outcome = transfer_outcome(job, result)
        self.get_logger().info(f"{job.method} {job.task.name}: {outcome.message}")
        return outcome

    def _run_options(self, job: Job | ManyJob) -> dict[str, Any]:
        """What a run of `job` is given besides its target(s): the request's fields and the node's parameters."""
        return {
            "method": job.method,
            "seed": job.seed,
            "config": job.config,
            "source_bag": job.source_bag,
            "port": self._port(job),
            "should_stop": job.stop.is_set,
            "out_dir": str(param(self, "out_dir") or "") or None,
            "write_bag": bool(param(self, "write_bag")),
            "joint_names": self._joint_names(job.task),
            "library": self._library(),
        }

    def _library(self) -> Path | None:
        """The library file runs use: ``library_path``, else the default one (``use_library``)."""
        return library_for(str(param(self, "library_path") or "") or None, bool(param(self, "use_library")))

    def _joint_names(self, task: Task) -> list[str]:
        """The robot's names of the task's actuated joints: the ``joint_names`` parameter where it
        has one per joint, else the task's own (Task.robot_joint_names)."""
        names = [str(n) for n in param(self, "joint_names") or []]
        return names if len(names) == len(task.joint_names) else task.robot_joint_names

    def _publish_trajectory(self, task: Task, result: RunResult) -> None:
        """The final actions on ``~/joint_trajectory`` (positions, velocities, accelerations): the
        very CDR bytes of the bag's copy."""
        record = joint_trajectory(action_record(task, result.actions, result.delta_target), self._joint_names(task))
        self.trajectory_pub.publish(encode_record(record)[1])

    def _port(self, job: Job | ManyJob) -> RosSolver:
        """The run's solver port: its transfer steps on the transfer node, rollouts on the sim node."""
        return RosSolver(
            job.task,
            self._peers,
            learning_rate=job.config.learning_rate,
            eps_t=job.config.eps_t,
            knots=job.config.knots,
            timeout_s=float(param(self, "transfer_timeout_s")),
            wait_s=float(param(self, "peer_wait_s")),
            should_stop=job.stop.is_set,
        )

    def _on_hop(self, job: Job, hop: Any) -> None:
        job.hops.append(hop)
        job.iterations += int(hop.iterations)
        self.progress_pub.publish(hop_to_msg(hop))
        if job.goal_handle is not None:
            feedback = self._Transfer.Feedback(
                hop_index=int(hop.hop_index),
                hop_delta=f64(hop.delta),
                loss=float(hop.loss),
                distance=float(hop.distance),
                iterations_so_far=int(job.iterations),
                accepted=bool(hop.accepted),
            )
            job.goal_handle.publish_feedback(feedback)

    # ------------------------------------------------------------------ many targets

    def _execute_many(self, job: ManyJob) -> Outcome:
        """run_transfer_many over the nodes (a round of hops a TransferSteps call), feedback per target."""

        def on_hop(index: int, hop: Any) -> None:
            self.progress_pub.publish(hop_to_msg(hop))
            job.goal_handle.publish_feedback(
                self._TransferMany.Feedback(
                    target_index=index, target_done=False, hop=hop_to_msg(hop), targets_done=job.done
                )
            )

        def on_done(outcome: Any) -> None:
            job.done += 1
            feedback = self._TransferMany.Feedback(target_index=outcome.index, target_done=True, targets_done=job.done)
            if outcome.result is not None:
                feedback.summary = summary_to_msg(outcome.result.summary(), stamp_msg())
            job.goal_handle.publish_feedback(feedback)

        try:
            many = run_transfer_many(
                job.task, job.targets, schedule="hops", on_hop=on_hop, on_done=on_done, **self._run_options(job)
            )
        except FileNotFoundError as exc:
            return Outcome(STATUS_INVALID, f"transfer_many refused: {exc}")
        except Exception as exc:  # noqa: BLE001 - the node keeps serving
            status, message = failure(exc, "transfer_many")
            if status == STATUS_FAILED:
                self.get_logger().error(message)
            return Outcome(status, message)
        outcome = many_outcome(job, many)
        self.get_logger().info(f"{job.method} {job.task.name}: {outcome.message}")
        return outcome

    async def _execute_many_goal(self, goal_handle):
        result = self._TransferMany.Result()
        try:
            job, outcome = await self._run(goal_handle.request, goal_handle, parse_many, self._execute_many)
            fill_many_answer(result, job, outcome)
        except Exception as exc:  # noqa: BLE001 - the goal still gets a result
            status, message = failure(exc, "transfer_many")
            self.get_logger().error(message)
            result.status, result.message = int(status), message
        finish_goal(goal_handle, result.status, self.get_logger())
        return result


def main(args: list[str] | None = None) -> int:
    """Console script ``difftransfer-planner-node`` (``ros2 run ros_difftransfer planner_node``)."""
    return spin(PlannerNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
