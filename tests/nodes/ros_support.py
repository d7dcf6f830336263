"""Shared by the ROS node tests: DDS settings, the test configuration, a test-side client node.

Importing this module pins every process of the tests (this one and the nodes it starts) to
localhost-only discovery and a DDS domain of this run's own: DIFFTRANSFER_TEST_DOMAIN_ID, else
one derived from the pid, in 1..98; OTHER_DOMAIN_ID (+1) is for tests that start a node set of
their own (:func:`own_nodes`, and :func:`own_client` to talk to it).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import yaml

DOMAIN_ID = int(os.environ.get("DIFFTRANSFER_TEST_DOMAIN_ID", 1 + (os.getpid() * 7 + 3) % 98))
OTHER_DOMAIN_ID = DOMAIN_ID + 1  # <= 99
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(DOMAIN_ID)

SKIP_REASON = ""
try:
    import rclpy  # noqa: F401
except ImportError as exc:  # pragma: no cover - depends on the environment
    SKIP_REASON = f"rclpy cannot be imported ({exc}); run `make venv`"
else:
    try:
        import difftransfer_interfaces.action  # noqa: F401
        import difftransfer_interfaces.srv  # noqa: F401
    except ImportError as exc:  # pragma: no cover
        SKIP_REASON = f"difftransfer_interfaces cannot be imported ({exc}); run `make interfaces`"

REPO = Path(__file__).resolve().parents[2]
TASK = "close_grill"
#: The planner's parameters in these tests (everything else: config/params.yaml).
TEST_PLANNER = {"pretrain_samples": 256, "pretrain_epochs": 20, "finetune_steps": 10, "budget": 60, "n_epoch": 15}
#: A Δs that one transferStep from the source reaches (in one iteration).
NEAR = [0.04, 0.02, 0.0, 0.0, 0.0, 0.1]
#: A Δs that the linear method reaches in two hops.
LINE = [0.08, 0.0, 0.0, 0.0, 0.0, 0.0]
#: A Δs more than one hop away (scaled norm > eps_sample): every search tries several sub-tasks.
FAR = [0.06, -0.05, 0.0, 0.0, 0.0, 0.3]


def write_params(
    path: Path,
    *,
    planner: dict[str, Any] | None = None,
    sim: dict[str, Any] | None = None,
    transfer: dict[str, Any] | None = None,
) -> Path:
    """The nodes' declared parameters (what config/params.yaml holds) with some values replaced."""
    from ros_difftransfer.nodes.params import params_yaml

    params = yaml.safe_load(params_yaml())
    for node, values in (
        ("difftransfer_planner", planner),
        ("difftransfer_sim", sim),
        ("difftransfer_transfer", transfer),
    ):
        params[node]["ros__parameters"].update(values or {})
    path.write_text(yaml.safe_dump(params, sort_keys=False))
    return path


class RosClient:
    """A test-side node in a private context, spun by a MultiThreadedExecutor in a thread.

    Its helpers wait on threading.Events from the test thread (never inside a callback)."""

    def __init__(self, domain_id: int | None = None) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import MultiThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f"difftransfer_test_{os.getpid()}", context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=3, context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()
        self._clients: dict[str, Any] = {}

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.context.try_shutdown()

    @staticmethod
    def wait(future: Any, timeout: float) -> Any:
        done = threading.Event()
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(timeout):
            raise TimeoutError(f"no answer within {timeout} s")
        return future.result()

    def client(self, srv_type: Any, name: str) -> Any:
        if name not in self._clients:
            self._clients[name] = self.node.create_client(srv_type, name)
        client = self._clients[name]
        assert client.wait_for_service(timeout_sec=30.0), f"service {name} not available"
        return client

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 120.0) -> Any:
        return self.wait(self.client(srv_type, name).call_async(request), timeout)

    def subscribe(self, msg_type: Any, topic: str, qos: Any = 10) -> list[Any]:
        received: list[Any] = []
        self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def wait_for(self, condition: Any, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise TimeoutError(f"{what} within {timeout} s")
            time.sleep(0.05)


@contextmanager
def own_nodes(base: Path, task: str, *, planner: dict[str, Any] | None = None, sims: int = 1) -> Iterator[Any]:
    """A node set of a test module's own, in OTHER_DOMAIN_ID (apart from the session's nodes):
    ``sims`` sim nodes warm for ``task``, the planner with TEST_PLANNER and ``planner`` over it,
    its bags and the nodes' logs under ``base``; ready on entry, stopped on exit."""
    from ros_difftransfer.nodes.supervisor import start

    params = write_params(
        base / "params.yaml",
        sim={"tasks": [task], "warmup": True},
        planner={**TEST_PLANNER, "out_dir": str(base / "bags"), **(planner or {})},
    )
    env = {"ROS_DOMAIN_ID": str(OTHER_DOMAIN_ID)}
    group = start(params_file=params, log_dir=base / "logs", env=env, sims=sims, ready_timeout=900.0)
    group.base = base
    try:
        yield group
    finally:
        group.stop()


@contextmanager
def own_client() -> Iterator[RosClient]:
    """A test-side client in OTHER_DOMAIN_ID, where :func:`own_nodes` runs; closed on exit."""
    client = RosClient(domain_id=OTHER_DOMAIN_ID)
    try:
        yield client
    finally:
        client.close()
