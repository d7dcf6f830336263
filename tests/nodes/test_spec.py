"""The node table (ros_difftransfer.nodes.spec) against everything that names a node.

pyproject.toml's [project.scripts] is static text and setup.py, config/params.yaml and the CLI
derive from the table: each must list the same nodes, so that adding a node is one table row
(and the scripts line). No DDS, no rclpy.
"""

from __future__ import annotations

import importlib.util
import runpy
import sys

import pytest
import yaml
from ros_support import REPO

from ros_difftransfer.nodes.spec import LAUNCHED, NODES, node_spec

tomllib = pytest.importorskip("tomllib", reason="tomllib (Python >= 3.11) reads pyproject.toml")


def test_pyproject_scripts_are_the_node_tables_console_scripts() -> None:
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts == {"difftransfer": "ros_difftransfer.cli:main", **{n.console_script: n.entry_point for n in NODES}}
    for node in NODES:
        assert importlib.util.find_spec(node.module) is not None, node.module


def test_setup_py_installs_the_launched_nodes_as_ros_executables(monkeypatch: pytest.MonkeyPatch) -> None:
    import setuptools

    monkeypatch.setattr(setuptools, "setup", lambda **kwargs: None)  # read setup.py, run nothing
    monkeypatch.setattr(sys, "argv", ["setup.py", "--name"])
    executables = runpy.run_path(str(REPO / "setup.py"))["ROS_EXECUTABLES"]
    assert executables == [f"{n.executable} = {n.entry_point}" for n in LAUNCHED]
    assert [e.split(" = ")[0] for e in executables] == ["sim_node", "transfer_node", "planner_node"]


def test_params_yaml_holds_the_launched_nodes_in_start_order() -> None:
    params = yaml.safe_load((REPO / "config" / "params.yaml").read_text())
    assert list(params) == [n.name for n in LAUNCHED]


def test_cli_choices_are_the_launched_nodes() -> None:
    from ros_difftransfer.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices
    nodes = next(a for a in sub["up"]._actions if a.dest == "nodes")
    assert list(nodes.choices) == [n.key for n in LAUNCHED] == ["sim", "transfer", "planner"]


@pytest.mark.parametrize("alias", ["sim", "sim_node", "difftransfer_sim", "difftransfer-sim-node", "/difftransfer_sim"])
def test_a_node_is_found_by_any_of_its_names(alias: str) -> None:
    assert node_spec(alias).key == "sim"


def test_an_unknown_node_names_the_known_ones() -> None:
    with pytest.raises(ValueError, match="choose one of sim, transfer, planner"):
        node_spec("recorder")  # not launched: `difftransfer run` and `up` do not start it
