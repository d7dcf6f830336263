"""Live progress of long commands: one line per hop, under it a tqdm bar of the iterations used.

A transfer reports each hop through ``run_transfer``'s ``on_hop`` (a HopRecord) in this process, or
through the Transfer action's feedback with ``--via-ros``; :class:`HopProgress` takes either and
shows the same line: hop, the task-space distance left to the target, the hop's iterations and
the run's of its budget, d and whether the hop was accepted. :class:`RunsProgress` is the bar of a
command that runs many (``bench``). Everything goes to stderr, so stdout keeps the
result; the bar is drawn only on a terminal (a log gets the lines alone), and ``enabled=False``
(``--json``) shows nothing. No ROS, no JAX.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator, Sequence
from types import TracebackType
from typing import IO, Any, TypeVar

import numpy as np
from tqdm import tqdm

from ros_difftransfer.tasks import DEG, Task

T = TypeVar("T")


def left_to_target(target: Sequence[float], delta: Sequence[float]) -> tuple[float, float]:
    """Task-space distance from task point `delta` to `target`: (translation and a shape task's
    shape change together, in m; rotation in rad)."""
    diff = np.asarray(target, float) - np.asarray(delta, float)
    return float(np.linalg.norm(np.concatenate([diff[:3], diff[6:]]))), float(np.linalg.norm(diff[3:6]))


def hop_line(
    task: Task,
    target: Sequence[float],
    hop_index: int,
    delta: Sequence[float],
    iterations: int | None,
    used: int,
    budget: int | None,
    distance: float,
    accepted: bool,
) -> str:
    """One hop as a line: where it went (distance left to the target), its cost, its outcome."""
    metres, radians = left_to_target(target, delta)
    d = f"{distance:.3g}{'°' if task.unit == 'deg' else ' m'}"
    cost = f"{iterations:3d} it, " if iterations is not None else ""
    of_budget = f"{used}/{budget}" if budget else f"{used}"
    return (
        f"hop {hop_index:2d}  left {100 * metres:4.1f} cm {radians / DEG:4.1f}°  "
        f"{cost}{of_budget} of budget  d {d}  {'accepted' if accepted else 'rejected'}"
    )


def _is_terminal(stream: IO[str]) -> bool:
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


_D = TypeVar("_D", bound="_Display")


class _Display:
    """What both displays share: their stream (stderr by default), whether they show anything, and
    their tqdm bar, drawn only on a terminal unless `bar` says (`tqdm_args` make it), closed on
    leaving the ``with``."""

    def __init__(self, file: IO[str] | None, enabled: bool, bar: bool | None, **tqdm_args: Any) -> None:
        self.file = file if file is not None else sys.stderr
        self.enabled = enabled
        draw = enabled and (_is_terminal(self.file) if bar is None else bar)
        self._bar: tqdm | None = tqdm(file=self.file, dynamic_ncols=True, **tqdm_args) if draw else None

    def write(self, line: str) -> None:
        """A line above the bar (a plain line without one)."""
        if self._bar is not None:
            self._bar.write(line, file=self.file)
        elif self.enabled:
            print(line, file=self.file, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self: _D) -> _D:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


class HopProgress(_Display):
    """The progress of one transfer: a line per hop, and a bar of the iterations used of `budget`.

    Use as a context manager; feed it ``on_hop`` (run_transfer's callback) or ``on_feedback`` (the
    Transfer action's). `bar` None: draw the bar only when `file` is a terminal."""

    def __init__(
        self,
        task: Task,
        target: Sequence[float],
        budget: int | None,
        *,
        label: str = "",
        file: IO[str] | None = None,
        enabled: bool = True,
        bar: bool | None = None,
    ) -> None:
        self.task = task
        self.target = np.asarray(target, float)
        self.budget = int(budget) if budget else None
        self.used = 0
        self.lines: list[str] = []
        super().__init__(file, enabled, bar, total=self.budget, desc=label or task.name, unit="it", leave=False)

    def update(
        self,
        *,
        hop_index: int,
        delta: Sequence[float],
        used: int,
        distance: float,
        accepted: bool,
        iterations: int | None = None,
    ) -> None:
        """Show one hop; `used` is the run's iterations so far, this hop's included."""
        line = hop_line(self.task, self.target, hop_index, delta, iterations, used, self.budget, distance, accepted)
        self.lines.append(line)
        step, self.used = max(0, used - self.used), max(self.used, used)
        self.write(line)
        if self._bar is not None:
            self._bar.update(step)
            metres, radians = left_to_target(self.target, delta)
            self._bar.set_postfix_str(
                f"hop {hop_index}, left {100 * metres:.1f} cm {radians / DEG:.1f}°, d {distance:.3g}"
            )

    def on_hop(self, hop: Any) -> None:
        """run_transfer's ``on_hop``: a HopRecord (its `iterations` are this hop's)."""
        self.update(
            hop_index=int(hop.hop_index),
            delta=hop.delta,
            used=self.used + int(hop.iterations),
            distance=float(hop.distance),
            accepted=bool(hop.accepted),
            iterations=int(hop.iterations),
        )

    def on_feedback(self, feedback: Any) -> None:
        """The Transfer action's feedback (difftransfer_interfaces/action/Transfer)."""
        used = int(feedback.iterations_so_far)
        self.update(
            hop_index=int(feedback.hop_index),
            delta=list(feedback.hop_delta),
            used=used,
            distance=float(feedback.distance),
            accepted=bool(feedback.accepted),
            iterations=used - self.used,
        )


class RunsProgress(_Display):
    """A bar over the runs of a command that makes many (``bench``), with a line above it per
    finished run; used as a context manager."""

    def __init__(
        self, total: int, label: str, *, file: IO[str] | None = None, enabled: bool = True, bar: bool | None = None
    ) -> None:
        super().__init__(file, enabled, bar, total=total, desc=label, unit="run")

    def advance(self, n: int = 1) -> None:
        if self._bar is not None:
            self._bar.update(n)


def iterate(items: Sequence[T], label: str, *, file: IO[str] | None = None, enabled: bool = True) -> Iterator[T]:
    """`items`, with a bar over them on a terminal (``bench core``'s tasks)."""
    stream = file if file is not None else sys.stderr
    if enabled and _is_terminal(stream):
        yield from tqdm(items, desc=label, file=stream, dynamic_ncols=True)
    else:
        yield from items
