"""The part of the simulator a transfer step uses, served by the sim nodes: the transfer node's gradients
and rollouts as calls to its pool of sim nodes."""

from __future__ import annotations

import numpy as np
from difftransfer_interfaces.msg import ActionSequence
from difftransfer_interfaces.srv import Rollout, RolloutBatch, RolloutGrad

from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.nodes.messages import f64, from_f64
from ros_difftransfer.nodes.sim_pool import SimPool, merge_grad, merge_rollouts
from ros_difftransfer.sim.simulator import Trajectory, check_actions
from ros_difftransfer.tasks import Task


class RemoteSimulator:
    """The part of :class:`ros_difftransfer.sim.simulator.Simulator` that the transfer steps use, served by
    the pool of sim nodes (:class:`.sim_pool.SimPool`): ``value_and_grad`` is a RolloutGrad of
    one row, ``value_and_grad_batch`` and ``rollout_batch`` RolloutGrad and RolloutBatch calls
    split over the pool, ``rollout`` one Rollout call. Call only from a worker thread (see
    :func:`.peers.call_peer`)."""

    def __init__(self, task: Task, pool: SimPool) -> None:
        self.task = task
        self.T = task.steps
        self.m = len(task.robot.joints)
        self.facts = scene_facts(task)  # from the C engine: no JAX compile here
        self.ctrl_low, self.ctrl_high, self.control_dt = (
            self.facts.ctrl_low,
            self.facts.ctrl_high,
            self.facts.control_dt,
        )
        self.pool = pool
        self.calls = 0

    def check_actions(self, actions: np.ndarray) -> np.ndarray:
        return check_actions(self.task, actions, self.T, self.m)

    def value_and_grad(self, actions: np.ndarray, delta: np.ndarray):
        losses, grads = self.value_and_grad_batch(self.check_actions(actions)[None], np.asarray(delta, float)[None])
        return float(losses[0]), grads[0], None

    def value_and_grad_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """L_task (B,) and dL/dA (B, T, m), NaN rows where a gradient was not finite."""

        self.calls += 1
        parts = self.pool.batched("rollout_grad", RolloutGrad, self.task.name, self.T, actions, deltas)
        return merge_grad(parts, self.m, self.T)

    def rollout_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """L_task (B,) and the final object joint (B, 1) of B sequences (the Simulator's second item
        is the whole object trajectory (B, T); the transfer steps read L_task and its last column)."""

        self.calls += 1
        losses, q = merge_rollouts(
            self.pool.batched("rollout_batch", RolloutBatch, self.task.name, self.T, actions, deltas)
        )
        return losses, q[:, None]

    def rollout(self, actions: np.ndarray, delta: np.ndarray):

        a = self.check_actions(actions)
        msg = ActionSequence(
            task=self.task.name,
            scene_file=self.task.scene,
            scene_sha256=self.facts.sha256,
            delta=f64(delta),
            control_dt=self.control_dt,
            joint_names=self.task.joint_names,
            steps=self.T,
            actuator_targets=f64(a),
        )
        self.calls += 1
        response = self.pool.call("rollout", [Rollout.Request(actions=msg, publish_joint_states=False)], 1)[0]
        delta = np.asarray(delta, float)
        return Trajectory(
            from_f64(response.robot_qpos).reshape(self.T, self.m).copy(),
            from_f64(response.object_joint).copy(),
            np.tile(delta, (self.T, 1)),
            float(response.loss),
        )
