"""Every registered method through run_transfer on one small target, judged by the C-engine replay."""

import subprocess
import sys

import numpy as np
import pytest

from ros_difftransfer.engine.replay import replay
from ros_difftransfer.methods import DEFAULT_METHOD, METHODS, get_method, method_names
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.tasks import DEG, get_task
from ros_difftransfer.transfer.run import run_transfer

TASK = "open_door"
NEAR = (0.03, -0.03, 0.0, 0.0, 0.0, 10 * DEG)  # the source actions miss the goal here, a short step fixes them
SMALL = PathSearchConfig(
    pretrain_samples=256, pretrain_epochs=20, budget=120, n_epoch=40, population=32, generations=30
)
ONLINE = [m for m in method_names() if m not in ("maml", "dmp")]  # those two have tests of their own


def test_the_registry_refuses_an_unknown_method_and_lists_the_known() -> None:
    with pytest.raises(ValueError) as err:
        get_method("gradient-free-magic")
    for name in method_names():
        assert name in str(err.value)
    assert DEFAULT_METHOD == method_names()[0] == "diff-transfer"
    assert {"diff-transfer", "diff-transfer-paper", "direct", "linear", "lambda0", "cem", "mppi"} <= set(method_names())


def test_the_registry_names_every_method_without_loading_one() -> None:
    """Listing, labelling and choosing methods (the CLI's help, the report) imports none of their
    numerical code; each method's function is found where its row says, on first use."""
    code = (
        "import sys; from ros_difftransfer.methods import METHODS; "
        "print(sorted({'jax', 'torch', 'optax'} & set(sys.modules)), [m.name for m in METHODS])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.startswith("[] ") and "'diff-transfer'" in out
    for method in METHODS:
        assert callable(method.run) and method.run.__module__ == method.entry.partition(":")[0]
        assert method.label and method.summary


@pytest.mark.parametrize("method", ONLINE)
def test_each_method_solves_a_small_target(method: str) -> None:
    r = run_transfer(get_task(TASK), NEAR, method=method, seed=0, config=SMALL, write_bag=False)
    assert r.success, f"{method}: {r.reason}, d {r.distance}"
    assert r.method == method and r.iterations >= 1 and r.cost.rollouts >= 1
    rep = replay(get_task(TASK), r.actions, np.array(NEAR))
    assert rep.success and rep.distance == pytest.approx(r.distance)
    if method in ("cem", "mppi"):
        assert r.cost.gradient_evals == 0  # the peers never take a gradient


@pytest.mark.parametrize("method", ["cem", "mppi"])
def test_the_budget_bounds_a_sampling_peers_generations(method: str) -> None:
    """Two generations of budget: a peer that has not converged stops there, N = 2."""
    far = np.array(get_task(TASK).hard_target)
    r = run_transfer(
        get_task(TASK),
        far,
        method=method,
        seed=0,
        config=PathSearchConfig(budget=2, population=8, elites=4, generations=30),
        write_bag=False,
    )
    assert r.iterations == 2 and r.cost.rollouts == 16 and not r.success
