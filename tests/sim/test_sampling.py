"""The sampling peers (CEM, MPPI): they find contact where the gradient is zero, reproducibly."""

import numpy as np
import pytest

from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.search.local_solver import LocalSolver
from ros_difftransfer.sim.knots import KnotSpace
from ros_difftransfer.sim.sampling import CEM, MPPI, sample
from ros_difftransfer.sim.simulator import get_simulator  # noqa: E402
from ros_difftransfer.sim.transfer_step import default_eps_t, transfer_step
from ros_difftransfer.tasks import get_task

TASK = "open_door"


@pytest.fixture(scope="module")
def setup():
    task = get_task(TASK)
    port = LocalSolver(get_simulator(get_task(TASK)))
    a0 = load_source(task).actuator_targets
    space = KnotSpace.around(a0, 16, port.ctrl_low, port.ctrl_high)
    return task, port, a0, space, np.array(task.hard_target)


@pytest.mark.parametrize("rule", [CEM(), MPPI()], ids=["cem", "mppi"])
def test_a_sampler_solves_the_hard_target_where_the_gradient_is_zero(setup, rule) -> None:
    task, port, a0, space, target = setup
    assert transfer_step(port.sim, a0, target, n_epoch=5).reason == "zero gradient"
    eps = default_eps_t(task)
    out = sample(
        port.rollout_batch, space, target, eps, rule, population=32, generations=30, rng=np.random.default_rng(0)
    )
    assert out.reason == "converged" and out.loss <= eps and out.rollouts == 32 * out.generations
    # the returned actions are the ones that scored: a fresh rollout agrees
    assert port.sim.rollout(out.actions, target).loss == pytest.approx(out.loss)
    again = sample(
        port.rollout_batch, space, target, eps, rule, population=32, generations=30, rng=np.random.default_rng(0)
    )
    np.testing.assert_array_equal(again.actions, out.actions)


def test_the_mean_is_in_every_generation_so_the_best_never_worsens(setup) -> None:
    task, port, a0, space, target = setup
    seen: list[np.ndarray] = []

    def recording(actions, deltas):
        seen.append(actions[0].copy())
        return port.rollout_batch(actions, deltas)

    out = sample(
        recording, space, target, 0.0, CEM(elites=2), population=8, generations=3, rng=np.random.default_rng(1)
    )
    np.testing.assert_allclose(seen[0], space.actions(np.zeros(space.shape)))  # generation 1 holds A_init itself
    assert out.generations == 3 and out.loss <= port.sim.rollout(a0, target).loss


def test_bad_sampler_settings_are_refused(setup) -> None:
    _, port, _, space, target = setup
    with pytest.raises(ValueError, match="elites"):
        sample(port.rollout_batch, space, target, 1.0, CEM(elites=5), population=4, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="temperature"):
        sample(port.rollout_batch, space, target, 1.0, MPPI(temperature=0.0), rng=np.random.default_rng(0))
