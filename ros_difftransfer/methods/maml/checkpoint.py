"""MAML's checkpoints: a meta-trained policy per task under results/maml/, refused when its
scene, source or config changed, and their README."""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ros_difftransfer.bags.records import ActionRecord
from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.methods.maml.config import MAMLConfig
from ros_difftransfer.methods.maml.policy import KnotPolicy, Params
from ros_difftransfer.tasks import Task

#: Where the checkpoints live: results/maml/ of the repository, or $DIFFTRANSFER_MAML_DIR.
CHECKPOINT_DIR = Path(__file__).resolve().parents[3] / "results" / "maml"


CHECKPOINT_FORMAT = 1


def source_sha256(source: ActionRecord) -> str:
    """A hash of the source actions a checkpoint's offsets are relative to."""
    return hashlib.sha256(np.ascontiguousarray(source.actuator_targets, dtype=np.float64).tobytes()).hexdigest()


@dataclass
class Checkpoint:
    """A meta-trained policy with what made it: the source tasks, epochs run, the curves.

    `meta_loss[e]` is epoch e's mean normalised L_task of the adapted policies (the meta
    objective), `inner_loss[e]` that of the shared policy before adaptation; `stopped` says why
    training ended before `config.epochs` (empty when it ran them all; "in progress" in the
    partial checkpoints written while it runs)."""

    task: str
    config: MAMLConfig
    state: Params
    source_deltas: np.ndarray
    source_sha256: str
    scene_sha256: str
    output_scale: float
    epochs: int = 0
    meta_loss: list[float] = field(default_factory=list)
    inner_loss: list[float] = field(default_factory=list)
    wall_s: float = 0.0
    cost: dict[str, float] = field(default_factory=dict)
    machine: str = ""
    stopped: str = ""

    @property
    def iterations_offline(self) -> int:
        """Meta-training's gradient iterations: per epoch one task-level update per source task and
        one meta update."""
        return self.epochs * (self.config.source_tasks + 1)

    def policy(self, m: int) -> KnotPolicy:
        """The policy with this checkpoint's weights."""
        net = KnotPolicy(
            self.config.knots,
            m,
            self.config.hidden,
            self.config.frequencies,
            self.output_scale,
            self.config.source_seed,
        )
        net.load_state_dict(self.state)
        return net

    def info(self) -> dict[str, Any]:
        """Everything but the weights, as JSON-friendly values (the checkpoint's .json)."""
        return {
            "format": CHECKPOINT_FORMAT,
            "task": self.task,
            "config": self.config.to_dict(),
            "source_deltas": self.source_deltas.tolist(),
            "source_sha256": self.source_sha256,
            "scene_sha256": self.scene_sha256,
            "output_scale": self.output_scale,
            "epochs": self.epochs,
            "iterations_offline": self.iterations_offline,
            "meta_loss": self.meta_loss,
            "inner_loss": self.inner_loss,
            "wall_s": self.wall_s,
            "cost": self.cost,
            "machine": self.machine,
            "stopped": self.stopped,
        }

    def save(self, path: str | Path) -> Path:
        """Write the checkpoint (`path`, a .pt) and its curves (the same name, .json)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        state = {k: v.detach().clone().contiguous() for k, v in self.state.items()}
        torch.save({**self.info(), "state": state}, path)
        path.with_suffix(".json").write_text(json.dumps(self.info(), indent=1) + "\n")
        return path

    @classmethod
    def load(cls, path: str | Path) -> Checkpoint:
        path = Path(path)
        try:
            raw = torch.load(path, map_location="cpu", weights_only=True)
        except (OSError, RuntimeError, EOFError) as exc:
            raise ValueError(
                f"{path} is not a readable MAML checkpoint ({exc}); remake it with `difftransfer maml-train`"
            ) from None
        if not isinstance(raw, dict) or raw.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(
                f"{path} is not a MAML checkpoint of format {CHECKPOINT_FORMAT}; remake it with "
                "`difftransfer maml-train`"
            )
        return cls(
            task=raw["task"],
            config=MAMLConfig.from_dict(raw["config"]),
            state=dict(raw["state"]),
            source_deltas=np.asarray(raw["source_deltas"], float),
            source_sha256=raw["source_sha256"],
            scene_sha256=raw["scene_sha256"],
            output_scale=float(raw["output_scale"]),
            epochs=int(raw["epochs"]),
            meta_loss=list(raw["meta_loss"]),
            inner_loss=list(raw["inner_loss"]),
            wall_s=float(raw["wall_s"]),
            cost=dict(raw["cost"]),
            machine=str(raw["machine"]),
            stopped=str(raw["stopped"]),
        )

    def check_fits(self, task: Task, source: ActionRecord, path: Path) -> None:
        """A ValueError naming the fix when this checkpoint was trained for another task, scene or source."""
        retrain = f"retrain it with `difftransfer maml-train --task {task.name}`"
        if self.task != task.name:
            raise ValueError(f"{path} was meta-trained for task {self.task!r}, not {task.name!r}")
        if self.scene_sha256 != scene_facts(task).sha256:
            raise ValueError(f"{path} was meta-trained on another version of {task.scene}: {retrain}")
        if self.source_sha256 != source_sha256(source):
            raise ValueError(f"{path} was meta-trained from another source demonstration of {task.name}: {retrain}")


def checkpoint_path(task: str, directory: str | Path | None = None) -> Path:
    """Where task `task`'s checkpoint is: `directory`, else $DIFFTRANSFER_MAML_DIR, else results/maml/."""
    root = directory or os.environ.get("DIFFTRANSFER_MAML_DIR") or CHECKPOINT_DIR
    return Path(root) / f"{task}.pt"


def write_readme(directory: str | Path) -> Path:
    """``directory``/README.md: how each checkpoint there was made, from its .json (epochs run of
    those asked, why it stopped, wall time, machine, meta-loss at the first and last epochs)."""
    directory = Path(directory)
    lines = [
        "# MAML checkpoints",
        "",
        "Written by `difftransfer maml-train` after each training, from the .json beside each .pt; do not edit.",
        "Each .pt is a first-order MAML meta-training of the two-layer MLP knot policy (MAMLConfig in",
        "`ros_difftransfer/methods/maml/config.py`) on 4 source tasks near Δs_source; `difftransfer maml-train",
        "--task T --max-minutes M` made it. The paper meta-trains 1000 epochs; these ran what the time limit allowed.",
        "",
        "| task | epochs (of asked) | stopped | wall s | meta-loss first → last (mean of last 10) | machine |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for path in sorted(directory.glob("*.json")):
        info = json.loads(path.read_text())
        meta = info.get("meta_loss") or [float("nan")]
        tail = float(np.mean(meta[-10:]))
        lines.append(
            f"| {info['task']} | {info['epochs']} ({info['config']['epochs']}) | {info.get('stopped') or 'done'} "
            f"| {info['wall_s']:.0f} | {meta[0]:.3g} → {meta[-1]:.3g} ({tail:.3g}) | {info.get('machine', '?')} |"
        )
    out = directory / "README.md"
    out.write_text("\n".join(lines) + "\n")
    return out
