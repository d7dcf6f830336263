"""The habits that keep the house in layers (docs/layout.md): the import contracts, ruff's lint and format."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _lint_imports(root: Path) -> subprocess.CompletedProcess:
    """`lint-imports` on the package under `root`, with `root`'s pyproject.toml contracts."""
    env = {"PATH": str(BIN), "PYTHONPATH": str(root), "HOME": str(root)}
    return subprocess.run(
        [str(BIN / "lint-imports"), "--no-logo", "--no-cache"],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_the_package_keeps_its_import_contracts() -> None:
    out = _lint_imports(REPO)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "0 broken" in out.stdout and out.stdout.count("KEPT") >= 5


@pytest.mark.parametrize(
    ("module", "line", "broken"),
    [
        ("tasks/types.py", "import ros_difftransfer.transfer.run", "Each layer imports only the layers below it"),
        ("engine/replay.py", "import ros_difftransfer.sim.simulator", "never import JAX"),
        ("engine/scene.py", "import ros_difftransfer.engine.demos", "No import circle"),
        ("transfer/library.py", "import rclpy", "imports no ROS"),
    ],
)
def test_an_upward_import_a_forbidden_one_or_a_circle_breaks_a_contract(
    tmp_path: Path, module: str, line: str, broken: str
) -> None:
    """The same check on a copy of the package with one bad import added: it fails, naming the contract."""
    shutil.copytree(
        REPO / "ros_difftransfer", tmp_path / "ros_difftransfer", ignore=shutil.ignore_patterns("__pycache__")
    )
    shutil.copy(REPO / "pyproject.toml", tmp_path)
    with (tmp_path / "ros_difftransfer" / module).open("a") as f:
        f.write(f"\n{line}  # noqa: E402, F401\n")
    out = _lint_imports(tmp_path)
    assert out.returncode != 0
    assert f"{broken}" in out.stdout and "BROKEN" in out.stdout.split(broken, 1)[1].splitlines()[0], out.stdout


@pytest.mark.parametrize("command", [["check"], ["format", "--check"]])
def test_ruff_finds_nothing(command: list[str]) -> None:
    """ruff's lint (pyflakes, pycodestyle, bugbear, isort, pyupgrade) and format, as pyproject.toml sets them."""
    out = subprocess.run(
        [str(BIN / "ruff"), *command, "ros_difftransfer", "tests"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stdout + out.stderr
