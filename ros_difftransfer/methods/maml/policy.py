"""MAML's policy: a two-layer MLP from each knot's time features to its action offset, and the
task loss whose gradient comes from the solver port."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import numpy as np
import torch
from torch import nn

from ros_difftransfer.search.solver import SolverPort
from ros_difftransfer.sim.knots import KnotSpace
from ros_difftransfer.tasks import Task

Params = dict[str, torch.Tensor]


@contextlib.contextmanager
def one_torch_thread() -> Iterator[None]:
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


class PolicySpace:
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


def output_scale(task: Task) -> float:
    """The policy's output unit: the task's transfer step relative to the hinged tasks' 0.02 rad,
    so the same Adam steps suit the drawer, whose handle wants four times smaller moves."""
    return float(task.learning_rate) / 0.02


def exploration_noise(rng: np.random.Generator, shape: tuple[int, ...], sigma: float) -> torch.Tensor:
    return torch.as_tensor(sigma * rng.standard_normal(shape), dtype=torch.float64)


def clip_norm(grads: Params, max_norm: float) -> Params:
    """Per-task gradients (leading task axis) scaled so each task's global norm is at most `max_norm`."""
    norms = torch.sqrt(sum(g.flatten(1).pow(2).sum(1) for g in grads.values()))
    factor = torch.clamp(max_norm / (norms + 1e-12), max=1.0)
    return {k: g * factor.view(-1, *([1] * (g.dim() - 1))) for k, g in grads.items()}


def policy_actions(net: KnotPolicy, space: KnotSpace) -> np.ndarray:
    """The policy's noise-free actions (T, m)."""
    with torch.no_grad():
        return PolicySpace(space).actions(net()).numpy()
