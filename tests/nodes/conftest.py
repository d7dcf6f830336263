"""Fixtures of the ROS node tests: the three nodes as real processes over real DDS.

The nodes are brought up once per session (ros_support.py: localhost discovery, this run's own
DDS domain) with a cheap test configuration: one task, close_grill, compiled at start; a small
Q-network pretraining; budget 60, at most 15 iterations per hop.
"""

from __future__ import annotations

import time

import pytest
from ros_support import SKIP_REASON, TASK, TEST_PLANNER, RosClient, write_params

from ros_difftransfer.tasks import get_task  # noqa: E402


def _warm_in_process() -> None:
    """Compile this process's MJX functions (for the in-process comparisons) while the nodes boot."""
    import numpy as np

    from ros_difftransfer.sim.simulator import get_simulator

    sim = get_simulator(get_task(TASK))
    actions = np.tile(sim.qpos0[sim.info.arm_qpos], (sim.T, 1))
    sim.rollout(actions, np.zeros(6))
    sim.value_and_grad(actions, np.zeros(6))


@pytest.fixture(scope="session")
def ros_nodes(tmp_path_factory: pytest.TempPathFactory):
    """The three nodes, up once for the session (services ready, close_grill compiled)."""
    if SKIP_REASON:
        pytest.skip(SKIP_REASON)
    from ros_difftransfer.nodes.supervisor import start

    base = tmp_path_factory.mktemp("ros_nodes")
    params = write_params(
        base / "params.yaml",
        sim={"tasks": [TASK], "warmup": True},
        planner={**TEST_PLANNER, "out_dir": str(base / "bags"), "transfer_timeout_s": 300.0},
    )
    t0 = time.monotonic()
    group = start(params_file=params, log_dir=base / "logs", ready_timeout=None)
    try:
        _warm_in_process()
        group.wait_ready(timeout=900.0)
    except BaseException:
        group.stop()
        raise
    group.start_s = time.monotonic() - t0
    group.base = base
    yield group
    codes = group.stop()
    # Every node stops cleanly on SIGINT and logged no traceback during the session.
    problems = {k: group.log_tail(k) for k, c in codes.items() if c != 0 or "Traceback" in group.log_tail(k, 10**6)}
    assert not problems, f"exit codes {codes}; logs: {problems}"


@pytest.fixture(scope="session")
def ros(ros_nodes) -> RosClient:
    client = RosClient()
    yield client
    client.close()
