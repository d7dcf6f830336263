"""MAML's meta-training on source tasks near Δs_source (first-order), and the fine-tuning on a target."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from torch.func import functional_call, grad, vmap

from ros_difftransfer.bags.records import ActionRecord
from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.methods.maml.checkpoint import Checkpoint, source_sha256
from ros_difftransfer.methods.maml.config import MAMLConfig
from ros_difftransfer.methods.maml.policy import (
    KnotPolicy,
    Params,
    PolicySpace,
    PortLoss,
    clip_norm,
    exploration_noise,
    one_torch_thread,
    output_scale,
)
from ros_difftransfer.search.path_search import sample_candidates
from ros_difftransfer.search.solver import SolverPort
from ros_difftransfer.search.task_space import DEFAULT_SCALE
from ros_difftransfer.sim.knots import KnotSpace
from ros_difftransfer.sim.machine import in_words, machine
from ros_difftransfer.tasks import Task

#: The task-space dimensions the source tasks vary in: RLBench's pose variations (x, y, yaw).
VARIED = np.array([True, True, False, False, False, True])


def source_deltas(task: Task, source: np.ndarray, config: MAMLConfig) -> np.ndarray:
    """The meta-training tasks (source_tasks, 6): uniform in the scaled ball of `source_radius`
    around Δs_source in (x, y, yaw), inside the task's bounds, drawn with `source_seed`."""
    low, high = task.bounds
    source = np.asarray(source, float)
    bounds = (np.where(VARIED, low, source), np.where(VARIED, high, source))
    rng = np.random.default_rng(np.random.SeedSequence([config.source_seed, 0]))
    return sample_candidates(source, config.source_tasks, config.source_radius, np.asarray(DEFAULT_SCALE), bounds, rng)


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
    space = PolicySpace(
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

    with one_torch_thread():
        for epoch in range(config.epochs):
            if should_stop is not None and should_stop():
                ckpt.stopped = stop_reason
                break
            params = {key: p.detach() for key, p in net.named_parameters()}
            stacked = {key: p[None].expand(n, *p.shape).clone() for key, p in params.items()}
            noise = exploration_noise(rng, (n, config.inner_trajectories, k, m), config.sigma)
            g, inner = grad(inner_objective, has_aux=True)(stacked, noise)
            step = {key: config.inner_lr * v for key, v in clip_norm(g, config.inner_clip).items()}
            noise = exploration_noise(rng, (n, config.meta_trajectories, k, m), config.sigma)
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
    tensors = PolicySpace(space)
    count = config.finetune_trajectories
    deltas = torch.as_tensor(np.repeat(np.asarray(target, float)[None], count, axis=0), dtype=torch.float64)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.finetune_lr)
    losses: list[float] = []
    with one_torch_thread():
        for _ in range(epochs):
            if should_stop is not None and should_stop():
                break
            noise = exploration_noise(rng, (count, *net.features.shape[:1], space.base.shape[1]), config.sigma)
            batch, _ = PortLoss.apply(tensors.actions(net()[None] + noise), deltas, port)
            loss = (batch / scale).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(float(loss.detach()))
    return losses
