"""The one table of the project's ROS nodes: key, ROS name, module, console script, readiness.

Everything that names a node derives from :data:`NODES`: the supervisor (``difftransfer up``,
``difftransfer run NODE``) and its start order, config/params.yaml (each node module's
``PARAMETERS``), the CLI's choices, the graph listing and setup.py's ROS executables
(``ros2 run ros_difftransfer <executable>``). pyproject.toml's ``[project.scripts]`` is static
text; a test holds it to this table. Standard library only: setup.py loads this file by path.
"""

from __future__ import annotations

import dataclasses
import importlib
import re
from dataclasses import dataclass
from typing import Any

PACKAGE = "ros_difftransfer"


@dataclass(frozen=True)
class Endpoint:
    """A service or action of a node, which must answer before the node counts as ready."""

    kind: str  # "service" or "action"
    name: str  # relative to the node, e.g. "rollout" for /difftransfer_sim/rollout
    type: str  # ROS type name, e.g. "difftransfer_interfaces/srv/Rollout"


@dataclass(frozen=True)
class NodeSpec:
    """One node of the package.

    ``key`` is its short name (``difftransfer run sim``, ``up --nodes sim``); ``launched`` nodes
    are the ones ``difftransfer up`` starts (in table order; stopped in reverse), whose
    parameters config/params.yaml holds and which colcon installs as ROS executables."""

    key: str
    name: str
    module: str
    console_script: str
    ready: tuple[Endpoint, ...] = ()
    launched: bool = True

    @property
    def executable(self) -> str:
        """The ROS executable (``ros2 run ros_difftransfer sim_node``): the module's own name."""
        return self.module.rpartition(".")[2]

    @property
    def entry_point(self) -> str:
        """The console script's and the ROS executable's target, in :mod:`.entry`: it catches the
        signals before it imports ``module`` and calls its ``main``."""
        return f"{PACKAGE}.nodes.entry:{self.executable}"

    def endpoints(self) -> list[tuple[str, str, str]]:
        """(kind, absolute name, type) of each ready endpoint."""
        return [(e.kind, f"/{self.name}/{e.name}", e.type) for e in self.ready]

    def parameters(self) -> dict[str, tuple[Any, str]]:
        """The node's declared parameters, {name: (default, description)}: its module's PARAMETERS.

        Imports the node's module (and so rclpy)."""
        return dict(getattr(importlib.import_module(self.module), "PARAMETERS", {}))


#: The package of the nodes' own interfaces.
INTERFACES = "difftransfer_interfaces"
_FOLDERS = {"service": "srv", "action": "action"}


def _endpoints(kind: str, *names: str) -> tuple[Endpoint, ...]:
    """Endpoints of one kind, each of the interface type its name spells in CamelCase, as ROS names
    them (``rollout_batch``: ``difftransfer_interfaces/srv/RolloutBatch``)."""
    return tuple(Endpoint(kind, n, f"{INTERFACES}/{_FOLDERS[kind]}/{n.title().replace('_', '')}") for n in names)


def _node(key: str, console_script: str, ready: tuple[Endpoint, ...] = (), launched: bool = True) -> NodeSpec:
    """The node ``key``: named ``difftransfer_<key>``, its module ``nodes/<key>_node.py``."""
    return NodeSpec(key, f"difftransfer_{key}", f"{PACKAGE}.nodes.{key}_node", console_script, ready, launched)


SIM = _node("sim", "difftransfer-sim-node", _endpoints("service", "rollout", "rollout_batch", "rollout_grad"))
TRANSFER = _node("transfer", "difftransfer-transfer-node", _endpoints("service", "transfer_step", "transfer_steps"))
PLANNER = _node(
    "planner",
    "difftransfer-planner-node",
    _endpoints("service", "transfer_to_delta") + _endpoints("action", "transfer", "transfer_many"),
)
RECORDER = _node("recorder", "difftransfer-recorder", launched=False)
PLAYER = _node("player", "difftransfer-player", launched=False)

NODES: tuple[NodeSpec, ...] = (SIM, TRANSFER, PLANNER, RECORDER, PLAYER)
#: The nodes ``difftransfer up`` starts, in start order.
LAUNCHED: tuple[NodeSpec, ...] = tuple(n for n in NODES if n.launched)


def sim_replica(index: int) -> NodeSpec:
    """Sim node `index` of a pool (``difftransfer up --sims N``): index 0 is SIM itself, index i
    the same node named ``difftransfer_sim_<i>`` (key ``sim_<i>``)."""
    if index < 0:
        raise ValueError(f"a sim node's index must be >= 0, got {index}")
    return SIM if index == 0 else dataclasses.replace(SIM, key=f"{SIM.key}_{index}", name=f"{SIM.name}_{index}")


def sim_pool(count: int) -> tuple[NodeSpec, ...]:
    """The `count` sim nodes of a pool, SIM first."""
    if count < 1:
        raise ValueError(f"a pool needs at least one sim node, got {count}")
    return tuple(sim_replica(i) for i in range(count))


def launched(sims: int = 1) -> tuple[NodeSpec, ...]:
    """The nodes ``difftransfer up --sims N`` starts, in start order: the N sim nodes in SIM's place."""
    return tuple(n for spec in LAUNCHED for n in (sim_pool(sims) if spec is SIM else (spec,)))


def node_spec(name: str) -> NodeSpec:
    """The launched node called ``name``: its key, executable, node name or console script
    (``sim``, ``sim_node``, ``difftransfer_sim``, ``difftransfer-sim-node``), or a pool's sim node
    (``sim_1``, ``difftransfer_sim_1``); ValueError otherwise."""
    key = name.strip().strip("/").replace("-", "_").removeprefix("difftransfer_").removesuffix("_node")
    replica = re.fullmatch(rf"{SIM.key}_(\d+)", key)
    if replica:
        return sim_replica(int(replica.group(1)))
    for spec in LAUNCHED:
        if key == spec.key:
            return spec
    raise ValueError(f"unknown node {name!r}: choose one of {', '.join(s.key for s in LAUNCHED)}")


def ros_executables() -> list[str]:
    """setup.py's console_scripts for a ROS install: ``<executable> = <entry point>`` per launched node."""
    return [f"{s.executable} = {s.entry_point}" for s in LAUNCHED]
