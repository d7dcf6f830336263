"""ament_python entry of ros_difftransfer; the project metadata lives in pyproject.toml.

setup.cfg holds the data files (ament index marker, package.xml, config/params.yaml) and
points `setup.py install|develop` (what colcon runs) at lib/ros_difftransfer/, where
`ros2 run ros_difftransfer planner_node` looks. This file adds the executables of the launched
nodes there (`sim_node`, `transfer_node`, `planner_node`), from the node table
ros_difftransfer/nodes/spec.py, which it loads by path (the package is not importable yet).

They are added only for a direct `setup.py install|develop`, so `pip install -e .` keeps the
venv's bin/ to the console scripts of pyproject.toml, and they are injected into egg_info
after pyproject.toml has been applied, because setuptools drops a setup.py `entry_points`
whenever pyproject.toml declares [project.scripts]. `setup(cmdclass=cmdclass)` is kept in
this literal form: colcon-core's Python package identification looks for it.
"""

import importlib.util
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.egg_info import egg_info


def _node_table():
    """ros_difftransfer/nodes/spec.py as a module of its own (it needs the standard library only)."""
    path = Path(__file__).resolve().parent / "ros_difftransfer" / "nodes" / "spec.py"
    spec = importlib.util.spec_from_file_location("_ros_difftransfer_node_table", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


ROS_EXECUTABLES = _node_table().ros_executables()
ROS_INSTALL = bool({"install", "develop"} & set(sys.argv[1:]))


class EggInfo(egg_info):
    """egg_info that adds the ROS executables to console_scripts for colcon's installs."""

    def run(self):
        if ROS_INSTALL:
            eps = self.distribution.entry_points or {}
            eps = {k: ([v] if isinstance(v, str) else list(v)) for k, v in dict(eps).items()}
            scripts = eps.setdefault("console_scripts", [])
            scripts += [s for s in ROS_EXECUTABLES if s not in scripts]
            self.distribution.entry_points = eps
        super().run()


cmdclass = {"egg_info": EggInfo}
setup(cmdclass=cmdclass)
