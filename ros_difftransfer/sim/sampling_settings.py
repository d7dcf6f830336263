"""The settings of the sampling transfer step (`sampling_step.sampling_transfer_step`), without JAX:
the path search's config takes its defaults from here, so they are written once."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Sampling:
    """Settings of `sampling_transfer_step`: each batched rollout holds `population` sequences,
    `line_steps` of them on the gradient's line; CEM keeps `elites`; σ in joint-target radians
    per knot; `seed` makes the step reproducible."""

    population: int = 32
    elites: int = 8
    sigma: float = 0.08
    line_steps: int = 8
    seed: int = 0

    def __post_init__(self) -> None:
        if not (
            2 <= self.population
            and 1 <= self.elites <= self.population
            and 1 <= self.line_steps < self.population
            and self.sigma > 0
        ):
            raise ValueError(
                f"Sampling needs population >= 2, 1 <= elites <= population, "
                f"1 <= line_steps < population and sigma > 0; got {self}"
            )
