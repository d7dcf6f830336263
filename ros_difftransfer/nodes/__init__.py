"""ROS 2 (Jazzy, rclpy) nodes of Diff-Transfer: thin adapters around the library.

Three processes talk over DDS; every computation stays in the library:

- ``difftransfer_sim`` (:mod:`.sim_node`): the compiled MJX functions per task; services
  ``~/rollout`` (Rollout) and ``~/rollout_grad`` (RolloutGrad, batched); publishes
  ``sensor_msgs/JointState`` of C-engine replays on ``joint_states`` when asked.
- ``difftransfer_transfer`` (:mod:`.transfer_node`): ``~/transfer_step`` (TransferStep) runs
  :func:`ros_difftransfer.sim.transfer_step.transfer_step` with a proxy simulator whose every
  rollout and gradient is a call to the sim node; ``~/cancel`` (std_srvs/Trigger) stops the
  running step after its current gradient.
- ``difftransfer_planner`` (:mod:`.planner_node`): ``~/transfer_to_delta`` (TransferToDelta)
  and the action ``~/transfer`` (Transfer, per-hop feedback, cancel) run
  :func:`ros_difftransfer.transfer.run.run_transfer` with a hop function that calls the transfer node;
  publishes ``~/path`` (TransferPath) and ``~/progress`` (PathHop).

Besides them, the bag recorder (:mod:`.recorder_node`) and player (:mod:`.player_node`). The
one table of the nodes is :mod:`.spec`; :mod:`.supervisor` starts them as processes
(``difftransfer up``), :mod:`.graph` lists the graph (``difftransfer graph``) and :mod:`.client`
holds what their clients share, the transfer sent to running nodes (``--via-ros``) among it.
"""
