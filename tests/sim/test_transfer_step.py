"""transfer_step (Algorithm 1): recovers small Δs, judges by replay, never applies NaN."""

from dataclasses import dataclass

import numpy as np
import pytest

from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.sim.simulator import Trajectory, get_simulator
from ros_difftransfer.sim.transfer_step import StepOptions, default_eps_t, transfer_step
from ros_difftransfer.tasks import DEG, PAPER_TASKS, get_task

# about 3 cm and 10 degrees; per task, the sign where the source actions lose most
SMALL_DELTA = {
    "close_grill": (0.03, 0.0, 0.0, 0.0, 0.0, 10 * DEG),
    "change_clock": (0.0, -0.03, 0.0, 0.0, 0.0, 10 * DEG),
    "open_door": (0.03, -0.03, 0.0, 0.0, 0.0, 10 * DEG),
    "open_drawer": (0.03, 0.03, 0.0, 0.0, 0.0, 10 * DEG),
}


@pytest.mark.parametrize("name", PAPER_TASKS)
def test_transfer_step_recovers_a_small_delta(name: str) -> None:
    task = get_task(name)
    sim = get_simulator(get_task(name))
    source = load_source(task).actuator_targets
    delta = np.array(SMALL_DELTA[name])
    before = sim.rollout(source, delta).loss
    # ask for better than the source achieves there, so the optimiser has work to do
    eps_t = min(default_eps_t(task), 0.25 * before)
    result = transfer_step(sim, source, delta, n_epoch=200, eps_t=eps_t)  # within the limits: 138 on the drawer
    assert result.success, f"{name}: {result.reason}, d {result.distance}"
    assert result.iterations > 1 and result.loss <= eps_t < before
    assert result.trajectory.loss == pytest.approx(result.loss)
    # the C engine agrees with the optimiser's replay
    rep = replay(task, result.actions, delta)
    assert rep.success
    assert abs(rep.distance - result.distance) <= (0.5 if task.unit == "deg" else 0.005)


# three control steps of the fake's task's actuators
_SHAPE = (3, len(get_task("close_grill").robot.joints))


@dataclass
class _FakeSim:
    """A simulator whose gradient is NaN on chosen calls: L = |A - 1|^2."""

    nan_calls: set[int]

    def __post_init__(self) -> None:
        self.task = get_task("close_grill")
        self.calls = 0
        self.ctrl_low, self.ctrl_high = -10.0, 10.0

    def check_actions(self, a: np.ndarray) -> np.ndarray:
        return np.asarray(a, float)

    def _traj(self, a: np.ndarray) -> Trajectory:
        loss = float(np.sum((a - 1.0) ** 2))
        q = np.full(3, self.task.from_unit(np.sqrt(loss)))
        return Trajectory(a, q, np.zeros((3, 6)), loss)

    def value_and_grad(self, a: np.ndarray, delta: np.ndarray):
        self.calls += 1
        g = 2 * (a - 1.0)
        if self.calls in self.nan_calls:
            g = np.full_like(a, np.nan)
        return float(np.sum((a - 1.0) ** 2)), g, self._traj(a)

    def rollout(self, a: np.ndarray, delta: np.ndarray) -> Trajectory:
        return self._traj(a)


def test_nonfinite_gradients_are_counted_and_never_applied() -> None:
    sim = _FakeSim(nan_calls={2, 3})
    a0 = np.zeros(_SHAPE)
    result = transfer_step(sim, a0, np.zeros(6), n_epoch=400, learning_rate=0.05, eps_t=1e-6, knots=3)
    assert result.nonfinite_gradients == 2
    assert np.all(np.isfinite(result.actions))
    assert result.success and result.loss <= 1e-6


def test_a_step_that_loses_contact_is_undone_with_a_smaller_step() -> None:
    class _Cliff(_FakeSim):
        """L = |A - 1|^2, but flat (no contact, zero gradient) beyond A = 1.3."""

        def value_and_grad(self, a, delta):
            self.calls += 1
            loss, g, traj = super().value_and_grad(a, delta)
            if np.any(a > 1.3):
                return 1.0, np.zeros_like(a), traj
            return loss, g, traj

    sim = _Cliff(nan_calls=set())
    result = transfer_step(sim, np.zeros(_SHAPE), np.zeros(6), n_epoch=300, learning_rate=0.4, eps_t=1e-4, knots=3)
    assert result.success and np.all(result.actions <= 1.3)


def test_the_step_size_defaults_to_the_tasks() -> None:
    def one_step(lr):
        return transfer_step(
            _FakeSim(nan_calls=set()), np.zeros(_SHAPE), np.zeros(6), n_epoch=2, learning_rate=lr, eps_t=0.0, knots=3
        ).actions

    default = one_step(None)
    np.testing.assert_array_equal(default, one_step(get_task("close_grill").learning_rate))
    assert not np.allclose(default, one_step(4 * get_task("close_grill").learning_rate))


def test_persistent_nan_stops_with_reason() -> None:
    sim = _FakeSim(nan_calls=set(range(1, 100)))
    result = transfer_step(sim, np.zeros(_SHAPE), np.zeros(6), n_epoch=50, eps_t=1e-6, knots=3)
    assert result.reason == "non-finite gradients" and not result.success
    np.testing.assert_array_equal(result.actions, np.zeros(_SHAPE))


@pytest.mark.parametrize("name", PAPER_TASKS)
def test_a_step_straight_to_the_hard_target_has_no_gradient(name: str) -> None:
    task = get_task(name)
    source = load_source(task).actuator_targets
    result = transfer_step(get_simulator(task), source, np.array(task.hard_target), n_epoch=50)
    assert not result.success
    # the source actions never touch the moved object: no gradient to follow
    assert result.reason == "zero gradient" and result.iterations == 1
    assert result.distance == pytest.approx(abs(task.goal - task.initial))


@pytest.mark.parametrize("name", ["open_door", "close_grill"])
def test_the_sampling_step_regains_contact_where_the_gradient_is_zero(name: str) -> None:
    from ros_difftransfer.sim.sampling_settings import Sampling
    from ros_difftransfer.sim.sampling_step import sampling_transfer_step

    task = get_task(name)
    source = load_source(task).actuator_targets
    target = np.array(task.hard_target)
    plain = transfer_step(get_simulator(get_task(name)), source, target, n_epoch=30)
    assert plain.reason == "zero gradient" and not plain.success
    out = sampling_transfer_step(get_simulator(get_task(name)), source, target, n_epoch=30, sampling=Sampling(seed=0))
    assert out.success and out.reason == "converged", out.reason
    assert replay(task, out.actions, target).success
    # its account: every iteration is one call, its gradients among them, plus the judging replay
    assert out.batched_calls == out.iterations + 1 and out.gradient_evals < out.iterations
    assert out.rollouts == 1 + out.gradient_evals + 32 * (out.iterations - out.gradient_evals)
    again = sampling_transfer_step(get_simulator(get_task(name)), source, target, n_epoch=30, sampling=Sampling(seed=0))
    np.testing.assert_array_equal(again.actions, out.actions)


def test_the_sampling_step_keeps_sigma_and_spends_no_gradient_where_every_sample_scores_the_same() -> None:
    """Driven by hand in a world where nothing touches the object (every rollout scores 100): the
    flat first batch sends it straight to sampling, and the flat elites never narrow σ."""
    from ros_difftransfer.sim.lockstep import Gradient, Judge, Rollouts
    from ros_difftransfer.sim.sampling_settings import Sampling
    from ros_difftransfer.sim.sampling_step import sampling_step

    sim = get_simulator(get_task("close_grill"))
    source = load_source(sim.task).actuator_targets
    gen = sampling_step(sim, source, np.zeros(6), StepOptions(n_epoch=25), Sampling(seed=3))
    request, spreads = next(gen), []
    while True:
        assert not isinstance(request, Gradient)
        if isinstance(request, Judge):
            try:
                gen.send(sim.rollout(request.actions, request.delta))
            except StopIteration as done:
                result = done.value
            break
        assert isinstance(request, Rollouts)
        spreads.append(float(np.std(request.actions - request.actions.mean(axis=0), axis=0).mean()))
        request = gen.send((np.full(len(request.actions), 100.0), np.zeros(len(request.actions))))
    assert result.gradient_evals == 0 and result.iterations == 25
    assert spreads[-1] > 0.5 * spreads[1]  # σ held: shrinking elites would leave about 0.1 of it by now
