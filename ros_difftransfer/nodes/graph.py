"""``difftransfer graph``: the ROS graph as seen from this machine (there is no ros2 CLI on PyPI).

Nodes, topics, services and actions, with their types and the nodes that serve them, read
from rclpy's graph API by a short-lived node.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Sequence
from typing import Any

from rclpy.action.graph import get_action_names_and_types, get_action_server_names_and_types_by_node
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from ros_difftransfer.nodes.client import ros_node
from ros_difftransfer.nodes.peers import ros_env_hint
from ros_difftransfer.nodes.spec import LAUNCHED

#: The services every rclpy node has (its parameters' and its type description's): they are
#: discovered first, before the node's own, so they do not show a node's services have arrived.
_STANDARD_SERVICES = (
    "describe_parameters",
    "get_parameter_types",
    "get_parameters",
    "list_parameters",
    "set_parameters",
    "set_parameters_atomically",
    "get_type_description",
)


def _own_services(services: Sequence[tuple[str, Any]]) -> bool:
    return any(name.rpartition("/")[2] not in _STANDARD_SERVICES for name, _ in services)


def graph_info(
    timeout: float = 5.0, expect: Sequence[str] = tuple(s.name for s in LAUNCHED), include_hidden: bool = False
) -> dict[str, Any]:
    """The ROS graph as seen from this machine: nodes, topics, services, actions (with types and
    the nodes that serve them). Waits up to ``timeout`` for the ``expect``ed nodes and their own
    services (not only the parameter services every node has) to be discovered."""

    def visible(name: str) -> bool:
        return include_hidden or not topic_or_service_is_hidden(name)

    with ros_node("difftransfer_graph") as (node, executor):
        own = node.get_fully_qualified_name()
        deadline = time.monotonic() + timeout
        while True:
            nodes = sorted(f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces())
            nodes = [n for n in nodes if n != own]
            found = all(f"/{e.strip('/')}" in nodes for e in expect)
            if found and all(
                _own_services(node.get_service_names_and_types_by_node(e.strip("/"), "/")) for e in expect
            ):
                break
            if time.monotonic() >= deadline:
                break
            executor.spin_once(timeout_sec=0.1)  # graph events arrive while spinning
        services: dict[str, dict[str, Any]] = {}
        actions: dict[str, dict[str, Any]] = {}
        for full in nodes:
            ns, _, name = full.rpartition("/")
            ns = ns or "/"
            with contextlib.suppress(Exception):
                for srv, types in node.get_service_names_and_types_by_node(name, ns):
                    if visible(srv):
                        services.setdefault(srv, {"types": types, "nodes": []})["nodes"].append(full)
                for act, types in get_action_server_names_and_types_by_node(node, name, ns):
                    actions.setdefault(act, {"types": types, "servers": []})["servers"].append(full)
        for act, types in get_action_names_and_types(node):
            actions.setdefault(act, {"types": types, "servers": []})
        topics = {}
        for topic, types in node.get_topic_names_and_types():
            if visible(topic):
                topics[topic] = {
                    "types": types,
                    "publishers": node.count_publishers(topic),
                    "subscribers": node.count_subscribers(topic),
                }
    return {
        "nodes": nodes,
        "topics": dict(sorted(topics.items())),
        "services": dict(sorted(services.items())),
        "actions": dict(sorted(actions.items())),
        "missing": [e for e in expect if f"/{e.strip('/')}" not in nodes],
    }


def format_graph(info: dict[str, Any]) -> str:
    lines = [f"nodes ({len(info['nodes'])}):"] + [f"  {n}" for n in info["nodes"]]
    lines.append(f"topics ({len(info['topics'])}):")
    lines += [
        f"  {t}  {', '.join(v['types'])}  ({v['publishers']} pub, {v['subscribers']} sub)"
        for t, v in info["topics"].items()
    ]
    lines.append(f"services ({len(info['services'])}):")
    lines += [f"  {s}  {', '.join(v['types'])}  [{', '.join(v['nodes'])}]" for s, v in info["services"].items()]
    lines.append(f"actions ({len(info['actions'])}):")
    lines += [
        f"  {a}  {', '.join(v['types'])}  [{', '.join(v['servers']) or 'no server'}]"
        for a, v in info["actions"].items()
    ]
    if info.get("missing"):
        lines.append(f"not found: {', '.join(info['missing'])} ({ros_env_hint()}; is `difftransfer up` running?)")
    return "\n".join(lines)


def graph(timeout: float = 5.0, include_hidden: bool = False) -> str:
    """``difftransfer graph``: the graph as text (nodes, topics, services, actions)."""
    return format_graph(graph_info(timeout, include_hidden=include_hidden))
