"""transfer_step_batch: K steps in lockstep give what K separate steps give, for both steps."""

import numpy as np
import pytest

from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.sim.lockstep import BatchShapes, Gradient, Judge, Lockstep, LockstepStats, Rollouts, drive
from ros_difftransfer.sim.sampling_settings import Sampling
from ros_difftransfer.sim.sampling_step import sampling_transfer_step
from ros_difftransfer.sim.simulator import get_simulator
from ros_difftransfer.sim.step_batch import transfer_step_batch
from ros_difftransfer.sim.transfer_step import default_eps_t, transfer_step
from ros_difftransfer.tasks import DEG, get_task

TASK = "open_door"  # its batch-of-2 gradient is compiled by test_sim too
SMALL = np.array([0.03, -0.03, 0.0, 0.0, 0.0, 10 * DEG])
NUDGE = np.array([0.015, 0.0, 0.0, 0.0, 0.0, 4 * DEG])


def _same(batched, separate) -> None:
    for b, s in zip(batched, separate, strict=True):
        assert (b.success, b.iterations, b.reason, b.gradient_evals, b.rollouts) == (
            s.success,
            s.iterations,
            s.reason,
            s.gradient_evals,
            s.rollouts,
        )
        # the limit filter inside each rollout, vmapped or not, rounds apart by a few 1e-9 over 12 steps
        np.testing.assert_allclose(b.actions, s.actions, rtol=0, atol=1e-7)
        assert b.loss == pytest.approx(s.loss, rel=1e-6, abs=1e-12)
        assert b.distance == pytest.approx(s.distance, rel=1e-6, abs=1e-9)


def test_the_plain_step_batched_equals_separate_steps() -> None:
    sim = get_simulator(get_task(TASK))
    task = get_task(TASK)
    source = load_source(task).actuator_targets
    eps = 0.25 * sim.rollout(source, SMALL).loss  # some iterations of work
    hard = np.array(task.hard_target)  # zero gradient: ends at its first iteration
    cases = [(source, SMALL, 12, eps), (source, hard, 12, None), (source, NUDGE, 3, 1e-12)]
    separate = [transfer_step(sim, a, d, n_epoch=n, eps_t=e) for a, d, n, e in cases]
    assert [r.reason for r in separate] == ["converged", "zero gradient", "n_epoch reached"]
    assert separate[0].iterations > 1
    stats = LockstepStats()
    batched = transfer_step_batch(
        sim,
        [c[0] for c in cases],
        [c[1] for c in cases],
        n_epoch=[c[2] for c in cases],
        eps_t=[c[3] for c in cases],
        shapes=BatchShapes(2, ratio=2),
        stats=stats,
    )
    _same(batched, separate)
    # one gradient call per iteration for all; the widest batch is 2 rows wide (three elements, width 2 -> 4)
    assert stats.gradient_calls == max(r.iterations for r in separate)
    assert stats.gradient_rows == sum(r.iterations for r in separate)


def test_the_sampling_step_batched_equals_separate_steps() -> None:
    sim = get_simulator(get_task(TASK))
    task = get_task(TASK)
    source = load_source(task).actuator_targets
    hard = np.array(task.hard_target)
    cases = [
        (hard, Sampling(population=8, elites=2, line_steps=4, seed=1)),
        (SMALL, Sampling(population=8, elites=2, line_steps=4, seed=2)),
    ]
    separate = [
        sampling_transfer_step(sim, source, d, n_epoch=6, eps_t=default_eps_t(task) / 16, sampling=s) for d, s in cases
    ]
    assert separate[0].gradient_evals < separate[0].iterations  # the hard target samples (no contact at first)
    stats = LockstepStats()
    batched = transfer_step_batch(
        sim,
        [source, source],
        [d for d, _ in cases],
        n_epoch=6,
        eps_t=default_eps_t(task) / 16,
        sampling=[s for _, s in cases],
        shapes=BatchShapes(2, unit=8, ratio=2),
        stats=stats,
    )
    _same(batched, separate)
    assert stats.calls < sum(r.batched_calls for r in separate)


def test_one_element_alone_is_exactly_the_separate_step() -> None:
    sim = get_simulator(get_task(TASK))
    source = load_source(get_task(TASK)).actuator_targets
    alone = transfer_step_batch(sim, [source], [SMALL], n_epoch=3, eps_t=1e-12)[0]
    step = transfer_step(sim, source, SMALL, n_epoch=3, eps_t=1e-12)
    np.testing.assert_array_equal(alone.actions, step.actions)
    assert alone.loss == step.loss and alone.trajectory.robot_qpos.shape == step.trajectory.robot_qpos.shape


class _Quadratic:
    """A simulator of L = |A - c|^2 per row (c from Δs[0]) that records its calls."""

    T, m = 3, 2

    def __init__(self) -> None:
        self.task = get_task("close_grill")
        self.ctrl_low, self.ctrl_high = -10.0, 10.0
        self.calls: list[tuple[str, int]] = []

    def check_actions(self, a):
        return np.asarray(a, float)

    def _loss(self, a, d):
        return np.sum((np.asarray(a) - d[..., :1, None]) ** 2, axis=(-2, -1))

    def value_and_grad(self, a, d):
        self.calls.append(("vg", 1))
        return float(self._loss(a, np.asarray(d))), 2 * (a - d[0]), None

    def value_and_grad_batch(self, a, d):
        self.calls.append(("vg", len(a)))
        return self._loss(a, d), 2 * (a - d[:, :1, None])

    def rollout(self, a, d):
        from ros_difftransfer.sim.simulator import Trajectory

        self.calls.append(("fwd", 1))
        loss = float(self._loss(a, np.asarray(d)))
        return Trajectory(a, np.full(3, np.sqrt(loss)), np.zeros((3, 6)), loss)

    def rollout_batch(self, a, d):
        self.calls.append(("fwd", len(a)))
        loss = self._loss(a, d)
        return loss, np.repeat(np.sqrt(loss)[:, None], 3, axis=1)


def test_batches_are_padded_to_fixed_shapes_and_a_lone_row_is_unbatched() -> None:
    shapes = BatchShapes(16, unit=8)
    assert shapes.sizes() == [1, 4, 16]
    assert [shapes.rows(n) for n in (1, 2, 4, 5, 16, 17, 33)] == [1, 4, 4, 16, 16, 32, 48]
    assert [shapes.rollout_rows(n) for n in (1, 2, 8, 9, 40, 129)] == [1, 8, 8, 32, 128, 256]
    assert shapes.rollout_sizes() == sorted({shapes.rollout_rows(n) for n in range(2, 8 * 16 + 1)}) == [8, 32, 128]
    assert BatchShapes(256, ratio=256).sizes() == [1, 256]
    sim = _Quadratic()
    engine = Lockstep(sim, BatchShapes(4, unit=2, ratio=4))

    def asks(n: int, tag: float):
        d = np.full(6, tag)
        for _ in range(n):
            yield Gradient(np.zeros((3, 2)), d)
        losses, q = yield Rollouts(np.zeros((2, 3, 2)), np.stack([d, d]))
        traj = yield Judge(np.zeros((3, 2)), d)
        return float(losses[0]), traj.loss

    jobs = [engine.add(asks(n, t)) for n, t in ((1, 1.0), (2, 2.0), (3, 3.0))]
    engine.run()
    assert [j.result for j in jobs] == [(6.0, 6.0), (24.0, 24.0), (54.0, 54.0)]
    # three gradients padded to 4; then two rows of gradients (4) beside a rollout of 2 (unit 2: 2)...
    assert sim.calls[:2] == [("vg", 4), ("vg", 4)] and ("fwd", 2) in sim.calls
    assert sim.calls[-1] == ("fwd", 1)  # the last judge alone: the unbatched rollout
    assert engine.stats.gradient_rows == 6 and engine.stats.rollout_rows == 9
    # drive() answers the same generator with unbatched calls
    alone = _Quadratic()
    assert drive(asks(2, 2.0), alone) == (24.0, 24.0)
    assert alone.calls == [("vg", 1), ("vg", 1), ("fwd", 2), ("fwd", 1)]


def test_an_optimiser_error_ends_only_its_own_job() -> None:
    engine = Lockstep(_Quadratic(), BatchShapes(2))

    def bad():
        yield Gradient(np.zeros((3, 2)), np.zeros(6))
        raise ValueError("my mistake")

    def good():
        loss, _ = yield Gradient(np.ones((3, 2)), np.zeros(6))
        return loss

    b, g = engine.add(bad()), engine.add(good())
    engine.run()
    assert isinstance(b.error, ValueError) and g.result == 6.0 and g.error is None
