"""colcon builds the package the way a ROS 2 workspace does, into a temporary directory.

- With colcon-ros (colcon's ament_python support; on a real Jazzy install, or
  `pip install colcon-ros==0.5.0`) the package is identified by package.xml as
  ``ros.ament_python``; skipped with that reason when colcon-ros is missing.
- With colcon-core alone (in the venv) it is identified by setup.cfg as a ``python`` package;
  the same `setup.py install` runs, so the same layout is checked, and the installed
  executable is started and stopped as `ros2 run ros_difftransfer transfer_node` would.

Both check what `ros2 run` needs: the executables in install/ros_difftransfer/lib/ros_difftransfer/,
the ament index marker, package.xml and config/params.yaml under share/.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ros_difftransfer.nodes.spec import LAUNCHED

pytest.importorskip("colcon_core", reason="colcon-core is not installed (pip install colcon-core==0.21.3)")

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "ros_difftransfer"
EXECUTABLES = tuple(n.executable for n in LAUNCHED)  # the node table's: sim_node, transfer_node, planner_node
SOURCES = ("setup.py", "setup.cfg", "pyproject.toml", "package.xml", "README.md", "resource", "config", PACKAGE)


def _colcon_ros() -> bool:
    try:
        import colcon_ros  # noqa: F401
    except ImportError:
        return False
    return True


def build(tmp_path: Path) -> tuple[Path, str]:
    """Copy the package into a workspace, `colcon build` it; (install prefix of the package, log)."""
    src = tmp_path / "ws" / "src" / PACKAGE
    src.mkdir(parents=True)
    for name in SOURCES:
        path = REPO / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        elif path.exists():
            shutil.copy2(path, src / name)
    ws = tmp_path / "ws"
    cmd = [
        sys.executable,
        "-m",
        "colcon",
        "--log-base",
        str(ws / "log"),
        "build",
        "--paths",
        str(src),
        "--build-base",
        str(ws / "build"),
        "--install-base",
        str(ws / "install"),
    ]
    done = subprocess.run(cmd, cwd=ws, capture_output=True, text=True, timeout=600)
    log = ws / "log" / "latest_build" / "logger_all.log"
    text = log.read_text() if log.exists() else ""
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return ws / "install" / PACKAGE, text


def check_layout(prefix: Path) -> None:
    lib = prefix / "lib" / PACKAGE
    for exe in EXECUTABLES:
        path = lib / exe
        assert path.is_file() and os.access(path, os.X_OK), f"{path} missing or not executable"
        assert f"'{exe}'" in path.read_text()  # the console-script wrapper of that entry point
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    assert (prefix / "share" / PACKAGE / "package.xml").is_file()
    assert (prefix / "share" / PACKAGE / "config" / "params.yaml").read_text() == (
        REPO / "config" / "params.yaml"
    ).read_text()


@pytest.mark.skipif(
    not _colcon_ros(),
    reason="colcon's ament_python support (colcon-ros) is not installed: "
    "pip install colcon-ros==0.5.0 to build the package as ROS does",
)
def test_colcon_builds_the_ament_python_package(tmp_path):
    prefix, log = build(tmp_path)
    assert f"with type 'ros.ament_python' and name '{PACKAGE}'" in log
    check_layout(prefix)


@pytest.mark.ros
def test_colcon_core_build_installs_runnable_executables_where_ros2_run_looks(tmp_path):
    pytest.importorskip("rclpy", reason="rclpy is needed to start the installed node")
    t0 = time.monotonic()
    prefix, log = build(tmp_path)
    print(f"colcon build: {time.monotonic() - t0:.1f} s")
    assert f"'{PACKAGE}'" in log
    check_layout(prefix)
    site = next((prefix / "lib").glob("python3*/site-packages"))
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    }
    where = subprocess.run(
        [sys.executable, "-c", "import ros_difftransfer.nodes.transfer_node as m; print(m.__file__)"],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert where.stdout.strip().startswith(str(site)), where.stdout + where.stderr
    # `ros2 run ros_difftransfer transfer_node` executes exactly this file.
    exe = prefix / "lib" / PACKAGE / "transfer_node"
    proc = subprocess.Popen(
        [str(exe), "--ros-args", "-r", f"__node:=colcon_probe_{os.getpid()}"],
        env=env,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines = []
    try:
        for line in proc.stdout:
            lines.append(line)
            if "ready" in line:
                break
        assert lines and "ready" in lines[-1], "".join(lines)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        lines.append(proc.stdout.read())  # after a crash: faulthandler's stacks
    assert proc.returncode == 0, "".join(lines)
