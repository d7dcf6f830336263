"""The simulation node ``difftransfer_sim``: differentiable MJX rollouts as services.

Services (one compiled Simulator per task, built on first use or at start from ``tasks``):

- ``~/rollout`` (difftransfer_interfaces/Rollout): L_task, d and the trajectory of one action
  sequence at its Δs; with ``publish_joint_states`` the C-engine replay of it is published on
  ``joint_states`` (sensor_msgs/JointState, robot joints then the object joint, one message per
  control step, stamped now + t).
- ``~/rollout_grad`` (RolloutGrad): L_task and dL/dA of B sequences at B deltas; B = 1 uses the
  same compiled function as the in-process library (so a transfer through the nodes is
  bit-for-bit the in-process one), B > 1 the vmapped one.
- ``~/rollout_batch`` (RolloutBatch): L_task and the final object joint of B sequences at B
  deltas, forward only (the sampling methods' populations); B = 1 the unbatched rollout.

Parameters: ``tasks`` (string list; compile these at start, before the services appear),
``warmup`` (bool; compile, or load from the caches, each listed task's rollout, gradient and the
default method's batch at start, so that the first request does not pay for them),
``task_files`` (string list; a user's task YAML files).
The services run in one mutually exclusive callback group (JAX work is serialised; requests
queue), on a MultiThreadedExecutor so that parameter and graph requests are answered meanwhile.
Every request is checked before any simulator is built (a malformed one never compiles a task);
a refusal names the field (STATUS_INVALID), and a failure of the simulator is STATUS_FAILED.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from difftransfer_interfaces.srv import Rollout, RolloutBatch, RolloutGrad
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ros_difftransfer.engine.demos import joint_state_frames
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.nodes.answers import guarded
from ros_difftransfer.nodes.convert import actions_from_msg, check_task, deltas_from
from ros_difftransfer.nodes.lifetime import spin
from ros_difftransfer.nodes.messages import STATUS_OK, f64, from_f64, stamp_msg
from ros_difftransfer.nodes.parameters import TASK_FILES_PARAMETER, declare, load_task_files
from ros_difftransfer.nodes.spec import SIM
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.sim.simulator import get_simulator
from ros_difftransfer.tasks import Task

PARAMETERS = {
    "tasks": ([], "tasks to compile at start (empty: each task compiles on its first request)"),
    "warmup": (
        True,
        "compile the rollout, the gradient and the default's batch of every task in `tasks` before serving",
    ),
    **TASK_FILES_PARAMETER,
}


class SimNode(Node):
    """Serves rollouts and gradients of the library's Simulator (see the module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(SIM.name, **kwargs)

        self._JointState = JointState
        values = {name: declare(self, name, default, text) for name, (default, text) in PARAMETERS.items()}
        load_task_files(self)
        tasks = [check_task(name) for name in values["tasks"] if name]
        for task in tasks:
            self._prepare(task, bool(values["warmup"]))
        self.joint_states = self.create_publisher(JointState, "joint_states", 1000)  # a whole replay
        group = MutuallyExclusiveCallbackGroup()
        self.create_service(Rollout, "~/rollout", self._on_rollout, callback_group=group)
        self.create_service(RolloutBatch, "~/rollout_batch", self._on_rollout_batch, callback_group=group)
        self.create_service(RolloutGrad, "~/rollout_grad", self._on_rollout_grad, callback_group=group)
        self.get_logger().info(f"ready: tasks compiled {[t.name for t in tasks] or 'lazily'}")

    # ------------------------------------------------------------------ simulators

    def _prepare(self, task: Task, warm: bool) -> None:
        sim = get_simulator(task)
        if not warm:
            return
        t0 = time.perf_counter()
        batch = PathSearchConfig().hop_population  # the default method's batch of hop candidates
        self.get_logger().info(f"compiling {task.name} (rollout, gradient, batch of {batch})...")
        sim.warm(rollout_batches=(batch,))
        self.get_logger().info(f"{task.name} compiled in {time.perf_counter() - t0:.1f} s")

    # ------------------------------------------------------------------ services

    @guarded("rollout")
    def _on_rollout(self, request, response):
        task, actions, delta = actions_from_msg(request.actions)
        traj = get_simulator(task).rollout(actions, delta)
        q_final = float(traj.object_joint[-1])
        response.loss = float(traj.loss)
        response.distance = float(task.distance(q_final)) if np.isfinite(q_final) else float("nan")
        response.task_success = bool(np.isfinite(q_final) and task.succeeded(q_final))
        response.robot_qpos = f64(traj.robot_qpos)
        response.object_joint = f64(traj.object_joint)
        message = "ok"
        if request.publish_joint_states:
            try:
                n = self.publish_replay(task, actions, delta)
                message = f"ok; published {n} joint states of the C-engine replay on {self.joint_states.topic_name}"
            except Exception as exc:  # noqa: BLE001 - the rollout itself succeeded
                message = f"ok; the replay could not be published: {type(exc).__name__}: {exc}"
        response.success, response.status, response.message = True, STATUS_OK, message
        return response

    @staticmethod
    def _batch(request):
        """(task, actions (B, T, m), deltas (B, 6)) of a batched request, checked before any simulator is
        built; ValueError naming the field."""
        task = check_task(request.task)
        batch, steps, m = int(request.batch), int(request.steps), len(task.robot.joints)
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        if steps != task.steps:
            raise ValueError(f"steps: task {task.name} has T = {task.steps} steps, the request says steps={steps}")
        values = from_f64(request.actuator_targets)
        if values.size != batch * steps * m:
            raise ValueError(
                f"actuator_targets must hold B x T x m (batch x steps x joints) = {batch} x {steps} x "
                f"{m} = {batch * steps * m} values, got {values.size}"
            )
        actions = values.reshape(batch, steps, m)
        if not np.all(np.isfinite(actions)):
            raise ValueError("actuator_targets must be finite (found NaN or Inf)")
        return task, actions, deltas_from(request.deltas, task, batch)

    @guarded("rollout_batch")
    def _on_rollout_batch(self, request, response):
        task, actions, deltas = self._batch(request)
        sim = get_simulator(task)
        if len(actions) == 1:
            traj = sim.rollout(actions[0], deltas[0])
            losses, q_final = np.array([traj.loss]), traj.object_joint[-1:]
        else:
            losses, q = sim.rollout_batch(actions, deltas)
            q_final = np.asarray(q)[:, -1]
        losses = np.asarray(losses, dtype=float)
        response.losses = f64(np.where(np.isfinite(losses), losses, np.inf))
        response.final_object_joint = f64(q_final)
        response.success, response.status, response.message = True, STATUS_OK, "ok"
        return response

    @guarded("rollout_grad")
    def _on_rollout_grad(self, request, response):
        task, actions, deltas = self._batch(request)
        batch = len(actions)
        sim = get_simulator(task)
        if batch == 1:
            loss, grad, _ = sim.value_and_grad(actions[0], deltas[0])
            losses, grads = np.array([loss]), np.asarray(grad)[None]
        else:
            losses, grads = sim.value_and_grad_batch(actions, deltas)
            losses, grads = np.array(losses, dtype=float), np.array(grads, dtype=float)
        bad = [i for i in range(batch) if not (np.isfinite(losses[i]) and np.all(np.isfinite(grads[i])))]
        if bad:
            grads = grads.copy()
            grads[bad] = 0.0
        response.losses = f64(losses)
        response.gradients = f64(grads)
        response.nonfinite = [int(i) for i in bad]
        response.success, response.status = True, STATUS_OK
        response.message = "ok" if not bad else f"non-finite gradients for sequences {bad} (sent as zeros)"
        return response

    def publish_replay(self, task, actions: np.ndarray, delta: np.ndarray) -> int:
        """Replay in the C engine and publish one JointState per control step; returns the count."""
        rep = replay(task, actions, delta)
        frames = joint_state_frames(task, rep, scene_facts(task).control_dt)
        start = time.time_ns()
        for frame in frames:
            msg = self._JointState()
            msg.header.stamp = stamp_msg(start + int(frame.t * 1e9))
            msg.name = list(frame.names)
            msg.position = f64(frame.position)
            msg.velocity = f64(frame.velocity)
            self.joint_states.publish(msg)
        return len(frames)


def main(args: list[str] | None = None) -> int:
    """Console script ``difftransfer-sim-node`` (``ros2 run ros_difftransfer sim_node``)."""
    return spin(SimNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
