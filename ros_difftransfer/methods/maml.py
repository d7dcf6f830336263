"""The MAML baseline (the paper's "MAML"): a policy meta-trained on source tasks near Δs_source,
then fine-tuned on the target, every gradient from the MJX simulator.

The policy is the paper's two-layer MLP (128 hidden units a layer, tanh). It maps a time feature
of each knot k of the shared action basis (``knots.KnotSpace``: τ_k and a few Fourier terms of
it) to that knot's action offset, A = clip(A_source + W · MLP(τ)), so it starts at A_source
(its last layer starts at zero). A "trajectory" is one rollout of the policy's actions with
Gaussian exploration noise on the offsets; the task loss is L_task / (goal - initial)² (an
untouched object costs 1), and its gradient dL/dA comes from the solver port's
``value_and_grad_batch`` (:class:`PortLoss`, a ``torch.autograd.Function``) chained into the
policy by autograd.

Meta-training (:func:`meta_train`), once per task: `source_tasks` Δs drawn with a fixed seed in
the scaled ball of radius `source_radius` around Δs_source, in (x, y, yaw); every epoch
- the task-level update: `inner_trajectories` trajectories per source task, one SGD step of the
  policy per task (``torch.func.grad`` over a stacked copy of the parameters per task), and
- the meta update: `meta_trajectories` trajectories per task with the adapted policies, one
  Adam step of the shared policy on their mean loss.
The simulator gives first derivatives only, so this is first-order MAML (the adapted
parameters' dependence on the shared ones through the inner gradient is dropped). All source
tasks go into one batched port call per phase: an epoch is 2 batched calls. The result is a
:class:`Checkpoint` under ``results/maml/<task>.pt`` (+ ``.json`` of its curves), which the
method loads when present and otherwise trains and saves (a line on stderr says which).

The run (:func:`run`) fine-tunes the meta-trained policy on Δs_target for `finetune_epochs`
Adam steps of `finetune_trajectories` trajectories each (one batched call each) and returns
its noise-free actions. N: `iterations` counts the fine-tuning steps; `iterations_offline` the
meta-training's, each epoch `source_tasks` task-level updates plus one meta update. The cost
account holds what the run simulated through the port: the fine-tuning, one rollout of the
final actions, and meta-training too where the run had to do it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.func import functional_call, grad, vmap

from ros_difftransfer.bags.records import ActionRecord
from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.methods.registry import Problem
from ros_difftransfer.search.path_search import sample_candidates
from ros_difftransfer.search.result import HopLog, RunResult
from ros_difftransfer.search.solver import SolverPort
from ros_difftransfer.search.task_space import DEFAULT_SCALE
from ros_difftransfer.sim.knots import KnotSpace
from ros_difftransfer.sim.machine import in_words, machine
from ros_difftransfer.tasks import Task

#: Where the checkpoints live: results/maml/ of the repository, or $DIFFTRANSFER_MAML_DIR.
CHECKPOINT_DIR = Path(__file__).resolve().parents[2] / "results" / "maml"
CHECKPOINT_FORMAT = 1
#: The task-space dimensions the source tasks vary in: RLBench's pose variations (x, y, yaw).
VARIED = np.array([True, True, False, False, False, True])

Params = dict[str, torch.Tensor]


@dataclass(frozen=True)
class MAMLConfig:
    """Every hyper-parameter of meta-training and fine-tuning, saved with the checkpoint.

    The paper's: `hidden` (two layers of 128), `source_tasks` (4), `epochs` (1000),
    `inner_trajectories` (20) and `meta_trajectories` (5) per source task, `finetune_epochs`
    (20), Adam. Ours: the time features (`frequencies` Fourier terms of τ), the knots of the
    action basis, the source tasks' radius (scaled task-space norm: 0.5 ≙ 5 cm or 15°) and
    seed, the inner SGD step `inner_lr` with its gradient-norm clip, the Adam steps, the
    exploration noise `sigma` (joint-target radians per knot, times the task's step scale) and
    `finetune_trajectories`; `save_every` epochs a partial checkpoint is written."""

    hidden: tuple[int, ...] = (128, 128)
    frequencies: int = 3
    knots: int = 16
    source_tasks: int = 4
    source_radius: float = 0.5
    source_seed: int = 0
    epochs: int = 1000
    inner_trajectories: int = 20
    meta_trajectories: int = 5
    inner_lr: float = 0.01
    inner_clip: float = 1.0
    meta_lr: float = 3e-4
    finetune_epochs: int = 20
    finetune_trajectories: int = 20
    finetune_lr: float = 1e-3
    sigma: float = 0.02
    save_every: int = 25

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        for name in (
            "knots",
            "source_tasks",
            "inner_trajectories",
            "meta_trajectories",
            "finetune_trajectories",
            "save_every",
        ):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"MAMLConfig.{name} must be >= 1, got {getattr(self, name)}")
        for name in ("epochs", "finetune_epochs", "frequencies"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"MAMLConfig.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("source_radius", "inner_lr", "inner_clip", "meta_lr", "finetune_lr"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"MAMLConfig.{name} must be > 0, got {getattr(self, name)}")
        if not float(self.sigma) >= 0:
            raise ValueError(f"MAMLConfig.sigma must be >= 0, got {self.sigma}")
        if not self.hidden or min(self.hidden) < 1:
            raise ValueError(f"MAMLConfig.hidden must be non-empty positive layer sizes, got {self.hidden}")
        if (
            self.source_tasks * min(self.inner_trajectories, self.meta_trajectories) < 2
            or self.finetune_trajectories < 2
        ):
            raise ValueError(
                "MAMLConfig: every batched call needs at least 2 trajectories (a batch of one "
                "would compile another simulator function)"
            )

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> MAMLConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown MAML settings {unknown}: known are {sorted(known)}")
        return cls(**values)


@contextlib.contextmanager
def _one_thread() -> Iterator[None]:
    """The policy's tensors are small: one torch thread, so the simulator keeps the cores."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def time_features(knots: int, frequencies: int) -> np.ndarray:
    """(K, 1 + 2·frequencies): τ_k = k / (K - 1), then sin and cos of π n τ_k for n = 1..frequencies."""
    tau = np.linspace(0.0, 1.0, knots)
    cols = [tau] + [f(np.pi * n * tau) for n in range(1, frequencies + 1) for f in (np.sin, np.cos)]
    return np.stack(cols, axis=1)


class KnotPolicy(nn.Module):
    """The MLP policy: knot time features -> action offsets θ (K, m), times `output_scale`.

    Its last layer starts at zero, so the untrained policy's actions are A_source."""

    def __init__(
        self, knots: int, m: int, hidden: tuple[int, ...], frequencies: int, output_scale: float, seed: int
    ) -> None:
        super().__init__()
        feats = time_features(knots, frequencies)
        self.register_buffer("features", torch.as_tensor(feats, dtype=torch.float32))
        sizes = (feats.shape[1], *hidden)
        layers: list[nn.Module] = []
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            for n_in, n_out in zip(sizes[:-1], sizes[1:], strict=True):
                layers += [nn.Linear(n_in, n_out), nn.Tanh()]
            last = nn.Linear(sizes[-1], m)
        nn.init.zeros_(last.weight)
        nn.init.zeros_(last.bias)
        self.mlp = nn.Sequential(*layers, last)
        self.output_scale = float(output_scale)

    def forward(self) -> torch.Tensor:
        return self.mlp(self.features) * self.output_scale


class PortLoss(torch.autograd.Function):
    """L_task (B,) of action sequences (B, T, m) at deltas (B, 6) by the solver port; its backward
    is the port's dL/dA, so autograd chains the simulator's gradient into the policy."""

    @staticmethod
    def forward(actions: torch.Tensor, deltas: torch.Tensor, port: SolverPort) -> tuple[torch.Tensor, torch.Tensor]:
        losses, grads = port.value_and_grad_batch(actions.detach().cpu().numpy(), deltas.detach().cpu().numpy())
        return (
            torch.tensor(np.asarray(losses, float), dtype=torch.float64),
            torch.tensor(np.asarray(grads, float), dtype=torch.float64),
        )

    @staticmethod
    def setup_context(ctx: Any, inputs: tuple, output: tuple[torch.Tensor, torch.Tensor]) -> None:
        ctx.mark_non_differentiable(output[1])
        ctx.save_for_backward(output[1])

    @staticmethod
    def backward(ctx: Any, grad_losses: torch.Tensor, _: torch.Tensor) -> tuple[torch.Tensor, None, None]:
        (dl_da,) = ctx.saved_tensors
        return grad_losses[:, None, None] * dl_da, None, None


class _Space:
    """The knot space as tensors: A = clip(A_source + W θ, low, high), θ (..., K, m) -> (..., T, m)."""

    def __init__(self, space: KnotSpace) -> None:
        self.base = torch.as_tensor(space.base, dtype=torch.float64)
        self.basis = torch.as_tensor(space.basis, dtype=torch.float64)
        self.low = torch.as_tensor(np.broadcast_to(space.low, space.base.shape).copy(), dtype=torch.float64)
        self.high = torch.as_tensor(np.broadcast_to(space.high, space.base.shape).copy(), dtype=torch.float64)
        self.scale = torch.as_tensor(space.step_scale, dtype=torch.float64)

    def actions(self, theta: torch.Tensor) -> torch.Tensor:
        a = self.base + torch.einsum("tk,...km->...tm", self.basis, theta.to(torch.float64) * self.scale)
        return torch.clamp(a, self.low, self.high)


def source_sha256(source: ActionRecord) -> str:
    """A hash of the source actions a checkpoint's offsets are relative to."""
    return hashlib.sha256(np.ascontiguousarray(source.actuator_targets, dtype=np.float64).tobytes()).hexdigest()


def output_scale(task: Task) -> float:
    """The policy's output unit: the task's transfer step relative to the hinged tasks' 0.02 rad,
    so the same Adam steps suit the drawer, whose handle wants four times smaller moves."""
    return float(task.learning_rate) / 0.02


def source_deltas(task: Task, source: np.ndarray, config: MAMLConfig) -> np.ndarray:
    """The meta-training tasks (source_tasks, 6): uniform in the scaled ball of `source_radius`
    around Δs_source in (x, y, yaw), inside the task's bounds, drawn with `source_seed`."""
    low, high = task.bounds
    source = np.asarray(source, float)
    bounds = (np.where(VARIED, low, source), np.where(VARIED, high, source))
    rng = np.random.default_rng(np.random.SeedSequence([config.source_seed, 0]))
    return sample_candidates(source, config.source_tasks, config.source_radius, np.asarray(DEFAULT_SCALE), bounds, rng)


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
        "`ros_difftransfer/methods/maml.py`) on 4 source tasks near Δs_source; `difftransfer maml-train --task T",
        "--max-minutes M` made it. The paper meta-trains 1000 epochs; these ran what the time limit allowed.",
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


def _noise(rng: np.random.Generator, shape: tuple[int, ...], sigma: float) -> torch.Tensor:
    return torch.as_tensor(sigma * rng.standard_normal(shape), dtype=torch.float64)


def _clip_norm(grads: Params, max_norm: float) -> Params:
    """Per-task gradients (leading task axis) scaled so each task's global norm is at most `max_norm`."""
    norms = torch.sqrt(sum(g.flatten(1).pow(2).sum(1) for g in grads.values()))
    factor = torch.clamp(max_norm / (norms + 1e-12), max=1.0)
    return {k: g * factor.view(-1, *([1] * (g.dim() - 1))) for k, g in grads.items()}


def meta_train(
    task: Task,
    source: ActionRecord,
    port: SolverPort,
    config: MAMLConfig,
    *,
    save_to: str | Path | None = None,
    on_epoch: Callable[[int, float, float], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    stop_reason: str = "stopped",
) -> Checkpoint:
    """First-order MAML of the knot policy on the source tasks near Δs_source (module docstring).

    Writes the checkpoint to `save_to` every `save_every` epochs and at the end; `on_epoch`
    sees (epoch, meta loss, pre-adaptation loss) after each epoch. When `should_stop()` turns
    true it ends after the epoch it is in, recording `stop_reason` (e.g. a time limit)."""
    t0 = time.perf_counter()
    cost0 = port.cost.copy()
    scale = float((task.goal - task.initial) ** 2) or 1.0
    space = _Space(
        KnotSpace.around(source.actuator_targets, config.knots, port.ctrl_low, port.ctrl_high, task.robot.scale)
    )
    k, m = space.basis.shape[1], space.base.shape[1]
    net = KnotPolicy(k, m, config.hidden, config.frequencies, output_scale(task), config.source_seed)
    deltas = source_deltas(task, source.delta, config)
    n = config.source_tasks
    rng = np.random.default_rng(np.random.SeedSequence([config.source_seed, 1]))
    optimizer = torch.optim.Adam(net.parameters(), lr=config.meta_lr)
    ckpt = Checkpoint(
        task=task.name,
        config=config,
        state={},
        source_deltas=deltas,
        source_sha256=source_sha256(source),
        scene_sha256=scene_facts(task).sha256,
        output_scale=output_scale(task),
        machine=in_words(machine()),
    )

    def theta_of(params: Params) -> torch.Tensor:
        return functional_call(net, params, ())

    def batch_loss(thetas: torch.Tensor, count: int, noise: torch.Tensor) -> torch.Tensor:
        """Mean normalised loss per source task of `count` noisy trajectories each; thetas (n, K, m)."""
        actions = space.actions(thetas[:, None] + noise).reshape(n * count, *space.base.shape)
        d = torch.as_tensor(np.repeat(deltas, count, axis=0), dtype=torch.float64)
        losses, _ = PortLoss.apply(actions, d, port)
        return (losses / scale).reshape(n, count).mean(1)

    def inner_objective(stacked: Params, noise: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        per_task = batch_loss(vmap(theta_of)(stacked), config.inner_trajectories, noise)
        return per_task.sum(), per_task.detach()

    def meta_objective(params: Params, step: Params, noise: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        adapted = {key: params[key][None] - step[key] for key in params}
        per_task = batch_loss(vmap(theta_of)(adapted), config.meta_trajectories, noise)
        return per_task.mean(), per_task.detach()

    def snapshot(epochs: int, partial: bool) -> None:
        ckpt.state = {key: v.detach().clone() for key, v in net.state_dict().items()}
        ckpt.epochs, ckpt.wall_s, ckpt.cost = epochs, time.perf_counter() - t0, port.cost.since(cost0).to_dict()
        if save_to is not None:
            dataclasses.replace(ckpt, stopped="in progress" if partial else ckpt.stopped).save(save_to)

    with _one_thread():
        for epoch in range(config.epochs):
            if should_stop is not None and should_stop():
                ckpt.stopped = stop_reason
                break
            params = {key: p.detach() for key, p in net.named_parameters()}
            stacked = {key: p[None].expand(n, *p.shape).clone() for key, p in params.items()}
            noise = _noise(rng, (n, config.inner_trajectories, k, m), config.sigma)
            g, inner = grad(inner_objective, has_aux=True)(stacked, noise)
            step = {key: config.inner_lr * v for key, v in _clip_norm(g, config.inner_clip).items()}
            noise = _noise(rng, (n, config.meta_trajectories, k, m), config.sigma)
            meta_g, outer = grad(meta_objective, has_aux=True)(params, step, noise)
            optimizer.zero_grad()
            for key, p in net.named_parameters():
                p.grad = meta_g[key].to(p.dtype)
            optimizer.step()
            ckpt.meta_loss.append(float(outer.mean()))
            ckpt.inner_loss.append(float(inner.mean()))
            if on_epoch is not None:
                on_epoch(epoch + 1, ckpt.meta_loss[-1], ckpt.inner_loss[-1])
            if (epoch + 1) % config.save_every == 0 and epoch + 1 < config.epochs:
                snapshot(epoch + 1, partial=True)
        snapshot(len(ckpt.meta_loss), partial=False)
    return ckpt


def finetune(
    net: KnotPolicy,
    space: KnotSpace,
    target: np.ndarray,
    port: SolverPort,
    config: MAMLConfig,
    epochs: int,
    scale: float,
    rng: np.random.Generator,
    should_stop: Callable[[], bool] | None = None,
) -> list[float]:
    """`epochs` Adam steps of the policy on Δs_target, each on `finetune_trajectories` noisy
    trajectories (one batched call); returns each step's mean normalised loss."""
    tensors = _Space(space)
    count = config.finetune_trajectories
    deltas = torch.as_tensor(np.repeat(np.asarray(target, float)[None], count, axis=0), dtype=torch.float64)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.finetune_lr)
    losses: list[float] = []
    with _one_thread():
        for _ in range(epochs):
            if should_stop is not None and should_stop():
                break
            noise = _noise(rng, (count, *net.features.shape[:1], space.base.shape[1]), config.sigma)
            batch, _ = PortLoss.apply(tensors.actions(net()[None] + noise), deltas, port)
            loss = (batch / scale).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(float(loss.detach()))
    return losses


def policy_actions(net: KnotPolicy, space: KnotSpace) -> np.ndarray:
    """The policy's noise-free actions (T, m)."""
    with torch.no_grad():
        return _Space(space).actions(net()).numpy()


def load_or_train(
    task: Task,
    source: ActionRecord,
    port: SolverPort,
    *,
    directory: str | Path | None = None,
    config: MAMLConfig | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> tuple[Checkpoint, Path, bool]:
    """The task's checkpoint (loaded, checked against the task and source) and whether this call
    trained it: absent, it is meta-trained with `config` (default MAMLConfig()) and saved."""
    path = checkpoint_path(task.name, directory)
    if path.exists():
        ckpt = Checkpoint.load(path)
        ckpt.check_fits(task, source, path)
        print(
            f"maml: loaded the meta-trained policy of {task.name} from {path} ({ckpt.epochs} epochs"
            f"{', ' + ckpt.stopped if ckpt.stopped else ''})",
            file=sys.stderr,
            flush=True,
        )
        return ckpt, path, False
    config = config or MAMLConfig()
    print(
        f"maml: no checkpoint at {path}: meta-training {task.name} for {config.epochs} epochs first "
        f"(`difftransfer maml-train --task {task.name}` makes one ahead of the runs)",
        file=sys.stderr,
        flush=True,
    )
    ckpt = meta_train(task, source, port, config, save_to=path, should_stop=should_stop)
    return ckpt, path, True


def run(problem: Problem) -> RunResult:
    """Fine-tune the task's meta-trained policy on Δs_target; its noise-free actions are the result."""
    t0 = time.perf_counter()
    task, source, target, port = problem.task, problem.source, problem.target, problem.port
    ckpt, path, trained = load_or_train(task, source, port, should_stop=problem.should_stop)
    config = ckpt.config
    space = KnotSpace.around(source.actuator_targets, config.knots, port.ctrl_low, port.ctrl_high, task.robot.scale)
    net = ckpt.policy(port.m)
    scale = float((task.goal - task.initial) ** 2) or 1.0
    rng = np.random.default_rng(np.random.SeedSequence([problem.seed, 2]))
    epochs = min(config.finetune_epochs, problem.config.budget)
    curve = finetune(net, space, target, port, config, epochs, scale, rng, problem.should_stop)
    actions = policy_actions(net, space)
    losses, q_final = port.rollout_batch(actions[None], np.asarray(target, float)[None])
    reached = task.succeeded(float(q_final[0]))
    hop = HopLog(
        hop_index=0,
        delta=target,
        iterations=len(curve),
        loss=float(losses[0]),
        distance=task.distance(float(q_final[0])),
        accepted=bool(reached),
        q_value=float("nan"),
        depth=1,
    )
    problem.report(hop)
    reason = "reached target" if reached else ("stopped" if problem.stopped else "fine-tuning missed the goal")
    run_config = {
        **problem.config.to_dict(),
        "maml": {
            **config.to_dict(),
            "checkpoint": str(path),
            "trained_in_this_run": trained,
            "meta_epochs": ckpt.epochs,
            "source_deltas": ckpt.source_deltas.tolist(),
            "finetune_loss": curve,
        },
    }
    res = RunResult.of_hops(
        method="maml",
        seed=problem.seed,
        delta_target=target,
        success=bool(reached),
        reason=reason,
        actions=actions,
        path=[source.delta, target] if reached else [source.delta],
        hops=[hop],
        rollouts=0,
        wall_s=time.perf_counter() - t0,
        config=run_config,
        final_hop=0 if reached else None,
    )
    return dataclasses.replace(res, iterations_offline=ckpt.iterations_offline)
