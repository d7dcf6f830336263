"""The MAML baseline on a tiny config: meta-training, its checkpoint, fine-tuning and N's two parts."""

import json

import numpy as np
import pytest
import torch

from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.methods import get_method, maml
from ros_difftransfer.methods.maml import policy, train
from ros_difftransfer.search.local_solver import LocalSolver
from ros_difftransfer.search.task_space import DEFAULT_SCALE, scaled_norm
from ros_difftransfer.sim.knots import KnotSpace
from ros_difftransfer.sim.machine import in_words, machine
from ros_difftransfer.sim.simulator import get_simulator  # noqa: E402
from ros_difftransfer.tasks import DEG, get_task
from ros_difftransfer.transfer.run import run_transfer

TASK = "open_door"
NEAR = (0.03, -0.03, 0.0, 0.0, 0.0, 10 * DEG)
# Every batched call holds 2 trajectories: the batch size the simulator tests compile too.
TINY = maml.MAMLConfig(
    source_tasks=2,
    inner_trajectories=1,
    meta_trajectories=1,
    epochs=2,
    finetune_epochs=3,
    finetune_trajectories=2,
    save_every=1,
)


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[maml.Checkpoint, LocalSolver, object]:
    """A 2-epoch checkpoint of the tiny config, saved where the method looks for it."""
    path = tmp_path_factory.mktemp("maml") / f"{TASK}.pt"
    task = get_task(TASK)
    port = LocalSolver(get_simulator(get_task(TASK)))
    ckpt = maml.meta_train(task, load_source(task), port, TINY, save_to=path)
    return ckpt, port, path


def test_meta_training_counts_its_epochs_and_batches_the_source_tasks(trained) -> None:
    ckpt, _, _ = trained
    assert ckpt.epochs == 2 and len(ckpt.meta_loss) == len(ckpt.inner_loss) == 2 and ckpt.stopped == ""
    assert ckpt.iterations_offline == 2 * (TINY.source_tasks + 1)
    assert ckpt.cost["batched_calls"] == 2 * 2  # one batched call per phase and epoch
    assert ckpt.cost["gradient_evals"] == 2 * TINY.source_tasks * (TINY.inner_trajectories + TINY.meta_trajectories)
    assert np.all(np.isfinite(ckpt.meta_loss))
    untrained = policy.KnotPolicy(TINY.knots, 7, TINY.hidden, TINY.frequencies, ckpt.output_scale, TINY.source_seed)
    assert torch.all(untrained().eq(0)) and not torch.all(ckpt.policy(7)().eq(0))  # the meta update moved it


def test_the_source_tasks_are_fixed_and_near_the_source() -> None:
    task = get_task(TASK)
    deltas = train.source_deltas(task, np.zeros(6), maml.MAMLConfig())
    assert deltas.shape == (4, 6)
    np.testing.assert_array_equal(deltas, train.source_deltas(task, np.zeros(6), maml.MAMLConfig()))
    assert np.all(scaled_norm(deltas, DEFAULT_SCALE) <= 0.5) and np.all(deltas[:, 2:5] == 0)
    assert len({tuple(d) for d in deltas}) == 4


def test_the_checkpoint_loads_back_as_it_was_saved(trained) -> None:
    ckpt, _, path = trained
    loaded = maml.Checkpoint.load(path)
    assert loaded.config == TINY and loaded.epochs == 2 and loaded.meta_loss == ckpt.meta_loss
    np.testing.assert_array_equal(loaded.source_deltas, ckpt.source_deltas)
    assert all(torch.equal(loaded.state[k], ckpt.state[k]) for k in ckpt.state)
    assert torch.equal(loaded.policy(7)(), ckpt.policy(7)())
    info = json.loads(path.with_suffix(".json").read_text())
    assert info["epochs"] == 2 and info["meta_loss"] == ckpt.meta_loss and info["iterations_offline"] == 6
    assert path.stat().st_size < 1_000_000
    task = get_task(TASK)
    loaded.check_fits(task, load_source(task), path)
    loaded.source_sha256 = "0" * 64
    with pytest.raises(ValueError, match="another source demonstration.*maml-train --task open_door"):
        loaded.check_fits(task, load_source(task), path)


def test_the_simulator_gradient_reaches_the_knot_offsets(trained) -> None:
    _, port, _ = trained
    task = get_task(TASK)
    space = KnotSpace.around(load_source(task).actuator_targets, 16, port.ctrl_low, port.ctrl_high)
    theta = torch.zeros((2, 16, 7), dtype=torch.float64, requires_grad=True)
    deltas = torch.tensor(np.array([NEAR, NEAR]), dtype=torch.float64)
    losses, _ = policy.PortLoss.apply(policy.PolicySpace(space).actions(theta), deltas, port)
    (g,) = torch.autograd.grad(losses.sum(), theta)
    _, dl_da = port.value_and_grad_batch(space.actions(np.zeros((2, 16, 7))), np.array([NEAR, NEAR]))
    inside = (space.base > space.low) & (space.base < space.high)
    expected = np.einsum("tk,btm->bkm", space.basis, dl_da * inside)
    assert np.abs(expected).max() > 0
    np.testing.assert_allclose(g.numpy(), expected, rtol=1e-9, atol=1e-12)


def test_the_method_fine_tunes_the_checkpoint_and_reports_n_in_two_parts(trained, monkeypatch) -> None:
    ckpt, _, path = trained
    monkeypatch.setenv("DIFFTRANSFER_MAML_DIR", str(path.parent))
    method = get_method("maml")
    assert method.stochastic and not method.refine and method.label == "MAML"
    r = run_transfer(get_task(TASK), NEAR, method="maml", seed=0, write_bag=False)
    assert r.iterations == TINY.finetune_epochs and r.iterations_offline == ckpt.iterations_offline
    assert r.cost.gradient_evals == TINY.finetune_epochs * TINY.finetune_trajectories
    assert r.cost.rollouts == r.cost.gradient_evals + 1  # and one rollout of the final actions
    assert not r.config["maml"]["trained_in_this_run"] and len(r.config["maml"]["finetune_loss"]) == 3
    assert r.distance == pytest.approx(replay(get_task(TASK), r.actions, np.array(NEAR)).distance)
    facts = scene_facts(get_task(TASK))
    space = KnotSpace.around(load_source(get_task(TASK)).actuator_targets, 16, facts.ctrl_low, facts.ctrl_high)
    assert not np.allclose(r.actions, policy.policy_actions(ckpt.policy(7), space))  # fine-tuning moved it


def test_without_a_checkpoint_it_trains_saves_and_then_loads(tmp_path, capsys) -> None:
    task = get_task(TASK)
    port = LocalSolver(get_simulator(get_task(TASK)))
    ckpt, path, trained_now = maml.load_or_train(task, load_source(task), port, directory=tmp_path, config=TINY)
    assert trained_now and path == tmp_path / f"{TASK}.pt" and path.exists() and ckpt.epochs == 2
    assert "no checkpoint" in capsys.readouterr().err
    again, _, trained_again = maml.load_or_train(task, load_source(task), port, directory=tmp_path)
    assert not trained_again and again.meta_loss == ckpt.meta_loss
    assert "loaded the meta-trained policy" in capsys.readouterr().err


def test_the_checkpoints_readme_has_a_row_per_checkpoint(trained) -> None:
    ckpt, _, path = trained
    text = maml.write_readme(path.parent).read_text()
    row = next(line for line in text.splitlines() if line.startswith(f"| {TASK} |"))
    assert f"| {ckpt.epochs} ({TINY.epochs}) | done |" in row and in_words(machine()) in row
