"""Every hyper-parameter of MAML's meta-training and fine-tuning, saved with its checkpoint."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any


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
