"""The README cannot drift from the code: every `difftransfer` command of its shell blocks parses
with the real command line, the walk-through covers what a robot user does, and (``-m slow``)
every one of them runs, in order, as a user would type it.

The slow run works in a scratch directory that holds the repository's demonstration bags and
examples, so that what the commands write (imported demonstrations, plots) stays out of the
repository; `<bag>` is the result bag that the last transfer printed.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ros_difftransfer.cli import build_parser, parse_args

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
BLOCK = re.compile(r"```sh\n(.*?)```", re.S)


def readme_commands() -> list[list[str]]:
    """The argument lists of every `difftransfer ...` line in the README's sh blocks, in order."""
    out = []
    for block in BLOCK.findall(README.read_text(encoding="utf-8")):
        for line in block.splitlines():
            words = shlex.split(line, comments=True)
            if words[:1] == ["difftransfer"]:
                out.append(words[1:])
    return out


def _placeholders(argv: list[str], bag: str) -> list[str]:
    return [w.replace("bags/results/<bag>", bag) for w in argv]


def test_every_command_of_the_readme_parses() -> None:
    commands = readme_commands()
    parser = build_parser()
    for argv in commands:
        try:
            parse_args(_placeholders(argv, "bags/results/some_bag"), parser)
        except Exception as exc:  # noqa: BLE001 - the message names the README line
            pytest.fail(f"README: `difftransfer {' '.join(argv)}` does not parse: {exc}")
    lines = [" ".join(a) for a in commands]
    # The walk-through shows each thing a robot user does.
    for words in (
        "transfer --task",
        "--pose",
        "--via-ros",
        "up",
        "demos import",
        "--source",
        "--remap",
        "render",
        "transfer-many",
        "--task-file",
        "--shape",
    ):
        assert any(words in line for line in lines), f"the README's walk-through has no `{words}` command"


def test_the_readme_stays_a_manual() -> None:
    assert len(README.read_text(encoding="utf-8").splitlines()) <= 250


def _bag_of(out: str) -> str | None:
    """The result bag a transfer printed (its JSON's `bag`, or its `bag  PATH` line)."""
    for line in reversed(out.splitlines()):
        line = line.strip()
        if line.startswith("{"):
            try:
                bag = json.loads(line).get("bag")
            except ValueError:
                continue
            if bag:
                return bag
        if line.startswith("bag "):
            return line.split(None, 1)[1]
    return None


@pytest.mark.slow
def test_every_command_of_the_readme_runs(tmp_path: Path) -> None:
    env = {
        **os.environ,
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_DOMAIN_ID": str(1 + (os.getpid() * 11 + 5) % 98),
        "PYTHONUNBUFFERED": "1",
    }
    (tmp_path / "bags").mkdir()
    for demo in (REPO / "bags").glob("*_source"):
        (tmp_path / "bags" / demo.name).symlink_to(demo)
    (tmp_path / "examples").symlink_to(REPO / "examples")
    (tmp_path / "my_targets.csv").write_text("0.05, -0.05, 0, 0, 0, -0.3\n0.02 0.02 0 0 0 0.1\n")
    cli = [sys.executable, "-m", "ros_difftransfer.cli"]

    def interruptible() -> None:  # Ctrl-C stops these as in a terminal, even when this run's SIGINT is ignored
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    nodes: subprocess.Popen | None = None
    bag = ""
    made = [
        d for d in (REPO / "bags" / f"{f.stem}_source" for f in (REPO / "examples").glob("*.yaml")) if not d.exists()
    ]  # a task file's demonstration goes into the package's bags/: removed after

    def stop_nodes() -> None:
        if nodes is not None and nodes.poll() is None:
            nodes.send_signal(signal.SIGINT)
            nodes.wait(timeout=120)

    try:
        for argv in readme_commands():
            line = "difftransfer " + " ".join(argv)
            if argv[0] == "up":
                stop_nodes()
                log = tmp_path / f"up_{time.monotonic_ns()}.log"
                with log.open("w") as fh:
                    nodes = subprocess.Popen(
                        [*cli, *argv],
                        cwd=tmp_path,
                        env=env,
                        stdout=fh,
                        stderr=subprocess.STDOUT,
                        preexec_fn=interruptible,
                    )
                deadline = time.monotonic() + 1200
                while "ready in" not in log.read_text():
                    assert nodes.poll() is None and time.monotonic() < deadline, f"{line}: {log.read_text()[-2000:]}"
                    time.sleep(2)
                continue
            argv = _placeholders(argv, bag)
            if argv[0] == "demos" and "import" not in argv:
                argv.append("--force")  # an earlier run of this test (or the user) made it already
            if "--loop" in argv:  # plays until Ctrl-C, as a user would stop it
                proc = subprocess.Popen(
                    [*cli, *argv],
                    cwd=tmp_path,
                    env=env,
                    stdout=subprocess.PIPE,
                    stderr=subprocess.PIPE,
                    text=True,
                    preexec_fn=interruptible,
                )
                time.sleep(15)
                proc.send_signal(signal.SIGINT)
                out, err = proc.communicate(timeout=60)
                assert proc.returncode in (0, 130), f"{line}: {err}"
                continue
            done = subprocess.run([*cli, *argv], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=3600)
            assert done.returncode == 0, (
                f"{line} exited {done.returncode}:\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
            )
            if argv[0] in ("transfer", "transfer-many"):
                bag = _bag_of(done.stdout) or bag
    finally:
        stop_nodes()
        for d in made:
            shutil.rmtree(d, ignore_errors=True)
