"""The default method's logic: the target first, a path of sub-tasks only when that stalls."""

from types import SimpleNamespace

import numpy as np

from ros_difftransfer.bags.records import ActionRecord
from ros_difftransfer.methods import Problem, get_method
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.result import Cost
from ros_difftransfer.tasks import ROBOT_JOINTS, get_task

TASK = get_task("open_door")


class ReachPort:
    """A stand-in port whose steps succeed only within `reach` (metres of dx) of where they start."""

    def __init__(self, reach: float) -> None:
        self.reach, self.calls, self.cost = reach, [], Cost()

    def transfer_step(self, step):
        actions, delta_start, delta_next, max_iterations, eps_t, sampling = vars(step).values()
        self.calls.append((np.array(delta_start), np.array(delta_next), max_iterations, sampling))
        ok = abs(delta_next[0] - delta_start[0]) <= self.reach
        n = min(4, max_iterations) if ok else max_iterations
        return SimpleNamespace(
            actions=actions + 0.01,
            loss=0.0 if ok else 1.0,
            success=ok,
            iterations=n,
            distance=0.0 if ok else 30.0,
            rollouts=n + 1,
        )


def problem(port: ReachPort, target: float, **config) -> Problem:
    record = ActionRecord(
        task=TASK.name,
        scene_file=TASK.scene,
        scene_sha256="",
        delta=np.zeros(6),
        control_dt=0.01,
        joint_names=list(ROBOT_JOINTS),
        actuator_targets=np.zeros((TASK.steps, 7)),
        initial_qpos=np.zeros(7),
        initial_qvel=np.zeros(7),
    )
    cfg = PathSearchConfig(
        **{
            "pretrain_samples": 64,
            "pretrain_epochs": 5,
            "budget": 400,
            "n_epoch": 20,
            "probe_iterations": 10,
            "eps_t": 1e-4,
            **config,
        }
    )
    return Problem(task=TASK, source=record, target=np.array([target, 0, 0, 0, 0, 0.0]), port=port, config=cfg, seed=3)


def test_a_target_within_reach_is_one_probe() -> None:
    port = ReachPort(reach=0.05)
    r = get_method("diff-transfer").run(problem(port, 0.04))
    assert r.success and len(port.calls) == 1 and len(r.hops) == 1 and r.iterations == 4
    start, nxt, budget, sampling = port.calls[0]
    assert budget == 10 and sampling is not None and nxt[0] == 0.04  # straight at the target, sampling


def test_a_probe_that_stalls_hands_over_to_the_path_search() -> None:
    port = ReachPort(reach=0.05)
    r = get_method("diff-transfer").run(problem(port, 0.12))
    assert r.success and r.hops[0].delta[0] == 0.12 and not r.hops[0].accepted  # the probe failed ...
    assert r.hops[-1].accepted and r.hops[-1].delta[0] == 0.12  # ... the path reached the target
    assert [h.hop_index for h in r.hops] == list(range(len(r.hops)))
    assert (
        r.iterations
        == sum(h.iterations for h in r.hops)
        == sum(c[2] if not ok else 4 for c, ok in zip(port.calls, [h.accepted for h in r.hops], strict=True))
    )
    assert all(c[3] is not None for c in port.calls)  # every hop samples
    seeds = [c[3].seed for c in port.calls]
    assert len(set(seeds)) == len(seeds)  # each hop its own seed
    again = get_method("diff-transfer").run(problem(ReachPort(reach=0.05), 0.12))
    assert [h.delta.tolist() for h in again.hops] == [h.delta.tolist() for h in r.hops]  # same seed, same run


def test_a_probe_that_spends_the_whole_budget_ends_the_run_as_exhausted() -> None:
    port = ReachPort(reach=0.05)  # a re-plan's budget can be what is left: here no more than the probe's
    r = get_method("diff-transfer").run(problem(port, 0.12, budget=10))
    assert not r.success and r.reason == "budget exhausted" and r.iterations == 10 and len(port.calls) == 1


def test_the_probe_can_be_turned_off() -> None:
    port = ReachPort(reach=0.05)
    r = get_method("diff-transfer").run(problem(port, 0.04, probe_iterations=0))
    assert r.success and port.calls[0][2] == 20  # the first call is a path-search hop (n_epoch)
