"""ament_python entry of ros_difftransfer; the project metadata lives in pyproject.toml.

setup.cfg holds the data files (ament index marker, package.xml, config/params.yaml) and
points `setup.py install|develop` (what colcon runs) at lib/ros_difftransfer/, where
`ros2 run ros_difftransfer planner_node` looks. This file adds the executables `sim_node`,
`transfer_node` and `planner_node` there.

They are added only for a direct `setup.py install|develop`, so `pip install -e .` keeps the
venv's bin/ to the console scripts of pyproject.toml, and they are injected into egg_info
after pyproject.toml has been applied, because setuptools drops a setup.py `entry_points`
whenever pyproject.toml declares [project.scripts]. `setup(cmdclass=cmdclass)` is kept in
this literal form: colcon-core's Python package identification looks for it.
"""

import sys

from setuptools import setup
from setuptools.command.egg_info import egg_info

ROS_EXECUTABLES = [
    "sim_node = ros_difftransfer.nodes.sim_node:main",
    "transfer_node = ros_difftransfer.nodes.transfer_node:main",
    "planner_node = ros_difftransfer.nodes.planner_node:main",
]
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
