"""The Q-function network Q(x; θ) that guides the sub-task path search (paper, Sec. "Sub-Tasks
Generation" and "Implementation Details").

Q takes a task-space point x = Δs (6,) and outputs the estimated loss -r(x), so lower is better:

    r(x) = -(λ_t · L_task + λ_d · ‖x - Δs_target‖²)

with ‖·‖ the scaled task-space norm ‖v / scale‖. Q is pre-trained on D_pre (uniform x labelled
with L_task = c_t, since the difficulty of a sub-task is unknown beforehand) and then fine-tuned
on the online dataset D of real outcomes only; D never contains D_pre.

Pure PyTorch on the CPU, one thread, deterministic given a seed; the global torch RNG is never
read or advanced.
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Iterator, Sequence
from concurrent.futures import Executor
from typing import Any

import numpy as np
import torch
from torch import nn

from ros_difftransfer.search.task_space import (
    DEFAULT_SCALE,
    Bounds,
    as_delta,
    check_bounds,
    check_scale,
    scaled_norm,
)

Dataset = list[tuple[np.ndarray, float]]


_THREADS = threading.Lock()
_users = 0
_previous_threads = 1
#: nn.Linear draws its initial weights from torch's global generator: one network at a time.
_INIT = threading.Lock()


@contextlib.contextmanager
def torch_one_thread() -> Iterator[None]:
    """Run torch on one thread (the machine is shared) and restore the caller's setting when the
    last user leaves: the setting is process-wide, and run_transfer_many trains one Q-network
    per target thread."""
    global _users, _previous_threads
    with _THREADS:
        if _users == 0:
            _previous_threads = torch.get_num_threads()
            if _previous_threads != 1:
                torch.set_num_threads(1)
        _users += 1
    try:
        yield
    finally:
        with _THREADS:
            _users -= 1
            if _users == 0 and _previous_threads != 1:
                torch.set_num_threads(_previous_threads)


#: Where QPlanner.pretrain runs while `pretrain_in(executor)` is active (None: in the caller's thread).
_EXECUTOR: Executor | None = None


@contextlib.contextmanager
def pretrain_in(executor: Executor | None) -> Iterator[None]:
    """Run every QPlanner.pretrain in `executor` (a process pool) while inside: run_transfer_many
    trains one Q-network per target thread, and the pretraining (seconds of small torch steps) would
    otherwise hold the GIL that the coordinator needs. The same computation on one torch thread, so
    the same network, and the caller's generator advanced as if it had run here."""
    global _EXECUTOR
    previous, _EXECUTOR = _EXECUTOR, executor
    try:
        yield
    finally:
        _EXECUTOR = previous


def _pretrain_elsewhere(
    state: dict[str, Any],
    bounds: Bounds,
    hidden: tuple[int, ...],
    target: np.ndarray,
    c_t: float,
    lambda_t: float,
    lambda_d: float,
    scale: np.ndarray,
    n_samples: int,
    epochs: int,
    lr: float,
    rng: np.random.Generator,
    batch_size: int,
) -> tuple[dict[str, Any], float, dict]:
    """`pretrain` of a network with `state`, in a worker process: its new state, the MSE, the rng's state."""
    net = QNetwork(bounds, hidden)
    net.load_state_dict(_from_arrays(state))
    mse = pretrain(net, bounds, target, c_t, lambda_t, lambda_d, scale, n_samples, epochs, lr, rng, batch_size)
    return _as_arrays(net.state_dict()), mse, rng.bit_generator.state


def _as_arrays(state: dict[str, torch.Tensor]) -> dict[str, np.ndarray]:
    """A state dict as plain arrays (pickled by value between processes, not through torch's shared memory)."""
    return {k: v.detach().numpy().copy() for k, v in state.items()}


def _from_arrays(state: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(v) for k, v in state.items()}


def reward(
    l_task: float,
    x: np.ndarray,
    target: np.ndarray,
    lambda_t: float,
    lambda_d: float,
    scale: Sequence[float] | np.ndarray,
) -> float:
    """r(x) = -(λ_t · L_task + λ_d · ‖x - Δs_target‖²), ‖·‖ the scaled norm (paper, Eq. reward)."""
    l_dis = float(scaled_norm(np.asarray(x, float) - np.asarray(target, float), scale)) ** 2
    return -(lambda_t * float(l_task) + lambda_d * l_dis)


class QNetwork(nn.Module):
    """A three-layer MLP Q(x; θ) -> estimated loss -r(x) (lower is better).

    The input is normalised by the task bounds to [-1, 1] per dimension (a dimension with zero
    width maps to 0, so a fixed dimension never affects Q); the output is de-standardised by
    an affine map set from the pre-training labels, so the learning rate does not depend on
    the loss's units.
    """

    def __init__(self, bounds: tuple[np.ndarray, np.ndarray], hidden: Sequence[int] = (64, 64), seed: int = 0) -> None:
        super().__init__()
        low, high = check_bounds(bounds)
        hidden = tuple(int(h) for h in hidden)
        if not hidden or any(h < 1 for h in hidden):
            raise ValueError(f"hidden must be a non-empty sequence of positive layer sizes, got {hidden}")
        half = (high - low) / 2.0
        inv_half = np.divide(1.0, half, out=np.zeros(low.size), where=half > 0)
        self.register_buffer("center", torch.tensor((high + low) / 2.0, dtype=torch.float32))
        self.register_buffer("inv_half_width", torch.tensor(inv_half, dtype=torch.float32))
        self.register_buffer("out_shift", torch.zeros((), dtype=torch.float32))
        self.register_buffer("out_scale", torch.ones((), dtype=torch.float32))
        sizes = (low.size, *hidden)
        layers: list[nn.Module] = []
        with _INIT, torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            for n_in, n_out in zip(sizes[:-1], sizes[1:], strict=True):
                layers += [nn.Linear(n_in, n_out), nn.Tanh()]
            layers.append(nn.Linear(sizes[-1], 1))
        self.mlp = nn.Sequential(*layers)
        self.hidden = hidden

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        """x in the bounds -> [-1, 1] per dimension; zero-width dimensions -> 0."""
        return (x - self.center) * self.inv_half_width

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Estimated loss -r(x) for a batch (..., 6) -> (...)."""
        return self.mlp(self.normalize(x)).squeeze(-1) * self.out_scale + self.out_shift

    def set_output_affine(self, shift: float, scale: float) -> None:
        """Output = raw · scale + shift; pre-training sets it from its labels' mean and std."""
        if not (math.isfinite(shift) and math.isfinite(scale) and scale > 0):
            raise ValueError(f"output affine needs finite shift and scale > 0, got shift={shift}, scale={scale}")
        self.out_shift.fill_(shift)
        self.out_scale.fill_(scale)

    def estimate(self, x: np.ndarray) -> np.ndarray:
        """Estimated loss for task-space points (n, 6) or (6,), as float64, without gradients."""
        with torch_one_thread(), torch.no_grad():
            return self(torch.as_tensor(np.asarray(x, dtype=float), dtype=torch.float32)).double().numpy()


def pretrain(
    net: QNetwork,
    bounds: tuple[np.ndarray, np.ndarray],
    target: np.ndarray,
    c_t: float,
    lambda_t: float,
    lambda_d: float,
    scale: Sequence[float] | np.ndarray,
    n_samples: int,
    epochs: int,
    lr: float,
    rng: np.random.Generator,
    batch_size: int = 256,
) -> float:
    """Fit Q on D_pre: x uniform in the bounds, label -r(x) with L_task = c_t; returns the final MSE.

    Minibatch Adam over `epochs` passes; the shuffling is drawn from `rng`, so the fit is
    reproducible. D_pre is discarded afterwards: fine-tuning never sees it.
    """
    low, high = check_bounds(bounds)
    target = as_delta(target, "Δs_target")
    scale = check_scale(scale)
    if n_samples < 1 or epochs < 0 or batch_size < 1 or lr <= 0:
        raise ValueError(
            f"pretrain needs n_samples >= 1, epochs >= 0, batch_size >= 1 and lr > 0; got "
            f"n_samples={n_samples}, epochs={epochs}, batch_size={batch_size}, lr={lr}"
        )
    xs = rng.uniform(low, high, size=(n_samples, low.size))
    labels = np.array([-reward(c_t, x, target, lambda_t, lambda_d, scale) for x in xs])
    std = float(labels.std())
    mean = float(labels.mean())
    net.set_output_affine(mean, std if std > 1e-12 else (abs(mean) if abs(mean) > 1e-12 else 1.0))
    x_t = torch.as_tensor(xs, dtype=torch.float32)
    y_t = torch.as_tensor(labels, dtype=torch.float32)
    generator = torch.Generator().manual_seed(int(rng.integers(2**62)))
    optimizer = torch.optim.Adam(net.parameters(), lr=lr)
    with torch_one_thread():
        for _ in range(epochs):
            order = torch.randperm(n_samples, generator=generator)
            for start in range(0, n_samples, batch_size):
                batch = order[start : start + batch_size]
                optimizer.zero_grad()
                loss = _standardised_mse(net, x_t[batch], y_t[batch])
                loss.backward()
                optimizer.step()
        with torch.no_grad():
            return float(torch.mean((net(x_t) - y_t) ** 2))


def finetune(
    net: QNetwork, dataset: Dataset, steps: int, lr: float, optimizer: torch.optim.Optimizer | None = None
) -> float:
    """Fit Q to the online dataset D = [(x_k, r_k)] by full-batch MSE on -r_k; returns the final MSE.

    Pass a persistent `optimizer` (as QPlanner does) to keep Adam's moments across fine-tunes;
    without one a fresh Adam with `lr` is used.
    """
    if not dataset:
        raise ValueError("finetune needs a non-empty dataset D of (x, r) pairs from real hop outcomes")
    if steps < 0:
        raise ValueError(f"finetune steps must be >= 0, got {steps}")
    if optimizer is None:
        if lr <= 0:
            raise ValueError(f"finetune lr must be > 0, got {lr}")
        optimizer = torch.optim.Adam(net.parameters(), lr=lr)
    x_t = torch.as_tensor(np.stack([np.asarray(x, dtype=float) for x, _ in dataset]), dtype=torch.float32)
    y_t = torch.as_tensor([-float(r) for _, r in dataset], dtype=torch.float32)
    with torch_one_thread():
        for _ in range(steps):
            optimizer.zero_grad()
            loss = _standardised_mse(net, x_t, y_t)
            loss.backward()
            optimizer.step()
        with torch.no_grad():
            return float(torch.mean((net(x_t) - y_t) ** 2))


def _standardised_mse(net: QNetwork, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """MSE in the standardised output space, so gradients have the same size for any loss unit."""
    return torch.mean(((net(x) - y) / net.out_scale) ** 2)


class QPlanner:
    """Q(x; θ) with its persistent fine-tuning optimizer and the online dataset D.

    `observe` turns a real hop outcome into (x_k, r_k), appends it to D and fine-tunes θ on D,
    as in Algorithm 2; `estimate` ranks candidates by estimated loss (lowest first is best).
    """

    def __init__(
        self,
        bounds: tuple[np.ndarray, np.ndarray],
        target: np.ndarray,
        *,
        lambda_t: float = 1.0,
        lambda_d: float = 1.0,
        c_t: float = 1.0,
        scale: Sequence[float] | np.ndarray = DEFAULT_SCALE,
        hidden: Sequence[int] = (64, 64),
        lr_finetune: float = 1e-3,
        finetune_steps: int = 50,
        seed: int = 0,
    ) -> None:
        if lambda_t < 0 or lambda_d < 0:
            raise ValueError(f"λ_t and λ_d must be >= 0, got λ_t={lambda_t}, λ_d={lambda_d}")
        if lr_finetune <= 0 or finetune_steps < 0:
            raise ValueError(f"need lr_finetune > 0 and finetune_steps >= 0, got {lr_finetune}, {finetune_steps}")
        self.bounds = check_bounds(bounds)
        self.target = as_delta(target, "Δs_target")
        self.scale = check_scale(scale)
        self.lambda_t, self.lambda_d, self.c_t = float(lambda_t), float(lambda_d), float(c_t)
        self.finetune_steps = int(finetune_steps)
        self.net = QNetwork(self.bounds, hidden, seed=seed)
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=lr_finetune)
        self.dataset: Dataset = []

    def pretrain(
        self, n_samples: int, epochs: int, lr: float, rng: np.random.Generator, batch_size: int = 256
    ) -> float:
        """Fit Q on D_pre (L_task = c_t everywhere); returns the final MSE. In the executor of
        `pretrain_in` when one is set."""
        args = (self.target, self.c_t, self.lambda_t, self.lambda_d, self.scale, n_samples, epochs, lr)
        if _EXECUTOR is None:
            return pretrain(self.net, self.bounds, *args, rng, batch_size)
        state, mse, rng_state = _EXECUTOR.submit(
            _pretrain_elsewhere, _as_arrays(self.net.state_dict()), self.bounds, self.net.hidden, *args, rng, batch_size
        ).result()
        self.net.load_state_dict(_from_arrays(state))
        rng.bit_generator.state = rng_state
        return mse

    def estimate(self, xs: np.ndarray) -> np.ndarray:
        """Estimated loss -r(x) per candidate (n, 6) -> (n,)."""
        return self.net.estimate(np.atleast_2d(xs))

    def reward(self, x: np.ndarray, l_task: float) -> float:
        """r(x) for a real L_task with this planner's λ_t, λ_d and scale."""
        return reward(l_task, x, self.target, self.lambda_t, self.lambda_d, self.scale)

    def observe(self, x: np.ndarray, l_task: float) -> float:
        """Append (x, r(x)) to D and fine-tune θ on D only; returns r(x)."""
        r = self.reward(x, l_task)
        self.dataset.append((np.array(x, dtype=float), r))
        finetune(self.net, self.dataset, self.finetune_steps, self.optimizer.param_groups[0]["lr"], self.optimizer)
        return r
