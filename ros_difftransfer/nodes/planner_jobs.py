"""The planner's jobs: its parameters, what a Transfer, TransferToDelta or TransferMany request
asks for (checked), the one slot a job holds while it runs, and the answer it gets.

Each parse reads a request's fields and refuses a bad one with a ValueError naming the field,
before the job takes the planner's slot; the planner node answers that STATUS_INVALID.
"""

from __future__ import annotations

import hashlib
import json
import threading
import time
from collections.abc import Callable
from dataclasses import KW_ONLY, dataclass, field
from typing import Any

import numpy as np
from difftransfer_interfaces.msg import TransferSummary

from ros_difftransfer.methods import DEFAULT_METHOD, method_names
from ros_difftransfer.nodes.answers import failure
from ros_difftransfer.nodes.convert import (
    actions_msg,
    check_shape,
    check_source_bag,
    check_target,
    check_task,
    with_shape,
)
from ros_difftransfer.nodes.messages import (
    STATUS_BUSY,
    STATUS_CANCELED,
    STATUS_FAILED,
    STATUS_OK,
    from_f64,
    path_msg,
    stamp_msg,
    summary_to_msg,
)
from ros_difftransfer.nodes.parameters import TASK_FILES_PARAMETER
from ros_difftransfer.nodes.spec import SIM, TRANSFER
from ros_difftransfer.search.config import NOTES, PathSearchConfig
from ros_difftransfer.search.result import RunResult
from ros_difftransfer.tasks import Task, validate_delta
from ros_difftransfer.tasks.types import short
from ros_difftransfer.transfer.many import ManyResult
from ros_difftransfer.transfer.run import resolve_config

#: Parameters besides the PathSearchConfig fields.
NODE_PARAMETERS = {
    "transfer_node": ("/" + TRANSFER.name, "the transfer node whose transfer_step service computes each hop"),
    "sim_node": ("/" + SIM.name, "the sim node whose rollout service gives the final actions' MJX d"),
    "transfer_timeout_s": (
        3600.0,
        "longest wait for one hop (one transferStep call), s: a kitchen hop may take 60 gradients of 1-5 s after its "
        "compile",
    ),
    "peer_wait_s": (10.0, "how long the transfer node's service may take to appear, s"),
    "out_dir": ("", "where result bags go (empty: the library's default)"),
    "write_bag": (True, "write a result bag of every run"),
    "checkpoint_dir": (
        "",
        "where a transfer's last accepted sub-task is kept while it runs, so that the same "
        "request sent again after a peer died goes on from there (empty: <out_dir>/checkpoints)",
    ),
    "joint_names": (
        [],
        "the robot's names of the actuated joints, in the model's order, for the JointTrajectory of "
        "every task with that many joints (empty: each task's own, its task file's ros.joint_names)",
    ),
    "use_library": (
        True,
        "start each run from the nearest solved transfer of the library when it is nearer than "
        "the source, and add every success to it (false: always from the source, nothing added)",
    ),
    "library_path": (
        "",
        "the library of solved transfers, an SQLite file (empty: $DIFFTRANSFER_LIBRARY, else "
        "$XDG_DATA_HOME/ros_difftransfer/library.sqlite3)",
    ),
    **TASK_FILES_PARAMETER,
}


def config_defaults() -> dict[str, Any]:
    """Every PathSearchConfig field and its default (tuples as lists): one ROS parameter each."""
    return PathSearchConfig().to_dict()


#: Every parameter the planner declares: {name: (default, description)}.
PARAMETERS = {
    **{name: (default, NOTES.get(name, f"PathSearchConfig.{name}")) for name, default in config_defaults().items()},
    **NODE_PARAMETERS,
}

#: The node's config with a request's overrides (``PlannerNode.config``).
ConfigOf = Callable[[dict[str, Any]], PathSearchConfig]


#: How the message of a goal starts when its cancel was accepted but the run reached its end anyway.
CANCELED_LATE = "canceled (the cancel was accepted before the run ended): "


@dataclass
class ServedJob:
    """What every job the planner serves holds: the fields its request shares with the others
    (checked), its goal (None for a service request), its stop, when it started, and whether its
    goal's cancel was accepted (set under the planner's lock)."""

    task: Task
    method: str
    seed: int
    config: PathSearchConfig
    source_bag: str | None
    _: KW_ONLY
    goal_handle: Any = None
    stop: threading.Event = field(default_factory=threading.Event)
    started: float = field(default_factory=time.monotonic)
    canceled: bool = False


@dataclass
class Job(ServedJob):
    """One transfer request being served."""

    delta: np.ndarray
    hops: list[Any] = field(default_factory=list)
    iterations: int = 0

    def key(self) -> str:
        """The request's identity (task, Δs_target, method, seed, source and config): the name of
        its checkpoint, so only the same request goes on from it."""
        what = {
            "task": self.task.name,
            "delta": np.round(self.delta, 9).tolist(),
            "method": self.method,
            "seed": self.seed,
            "source_bag": self.source_bag or "",
            "config": self.config.to_dict(),
        }
        return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:24]

    def describe(self) -> str:
        return (
            f"{self.method} of {self.task.name} to Δs={np.round(self.delta, 4).tolist()} seed {self.seed}, "
            f"{len(self.hops)} hops so far, running {time.monotonic() - self.started:.1f} s"
        )


@dataclass
class ManyJob(ServedJob):
    """One TransferMany goal being served."""

    targets: list[np.ndarray]
    done: int = 0

    def describe(self) -> str:
        return (
            f"{self.method} of {self.task.name} to {len(self.targets)} targets, seed {self.seed}, {self.done} done, "
            f"running {time.monotonic() - self.started:.1f} s"
        )


@dataclass
class Outcome:
    status: int
    message: str
    result: RunResult | None = None


def parse_transfer(request: Any, goal_handle: Any, config_of: ConfigOf) -> Job:
    """The job a Transfer goal or a TransferToDelta request asks for; ValueError naming the first bad field."""
    task = check_task(request.task)
    sigma = check_shape(task, request.shape_names, request.shape_values)
    shape_only = len(request.shape_names) and not len(request.delta_target) and not request.target_pose.header.frame_id
    delta = np.zeros(6) if shape_only else check_target(task, request.delta_target, request.target_pose)
    delta = with_shape(task, validate_delta(task, delta), sigma)
    overrides = {"budget": int(request.budget)} if request.budget else {}
    return Job(task, *_run_fields(request, task, config_of, overrides), delta, goal_handle=goal_handle)


def parse_many(request: Any, goal_handle: Any, config_of: ConfigOf) -> ManyJob:
    """The job a TransferMany goal asks for: its targets as Δs or as poses (not both), each checked."""
    task = check_task(request.task)
    overrides: dict[str, Any] = {}
    if request.budget:
        overrides["budget"] = int(request.budget)
    if request.parallel_candidates:
        overrides["parallel_candidates"] = int(request.parallel_candidates)
    flat, shapes, names = from_f64(request.targets), from_f64(request.shapes), list(request.shape_names)
    if names and not flat.size and not len(request.target_poses):  # shape-only targets: Δs = 0
        flat = np.zeros(6 * (shapes.size // len(names)))
    targets = many_shapes(task, many_targets(task, flat, request.target_poses), names, shapes)
    return ManyJob(task, *_run_fields(request, task, config_of, overrides), targets, goal_handle=goal_handle)


def many_targets(task: Task, flat: np.ndarray, poses: Any) -> list[np.ndarray]:
    """A TransferMany request's targets: six numbers a target, or PoseStamped target poses."""
    if len(poses):
        if flat.size:
            raise ValueError("targets and target_poses: give the targets one way, not both")
        targets = []
        for i, pose in enumerate(poses):
            if not pose.header.frame_id:
                raise ValueError(
                    f"target_poses[{i}].header.frame_id: empty; a pose names its frame "
                    f"({task.ros.frame!r} for task {task.name})"
                )
            targets.append(check_target(task, [], pose, pose_field=f"target_poses[{i}]"))
        return targets
    if flat.size == 0 or flat.size % 6:
        raise ValueError(f"targets must hold 6 values per target (at least one), got {flat.size} values")
    targets = []
    for i, delta in enumerate(flat.reshape(-1, 6)):
        try:
            targets.append(validate_delta(task, delta))
        except ValueError as exc:
            raise ValueError(f"target {i}: {exc}") from None
    return targets


def many_shapes(task: Task, targets: list[np.ndarray], names: list[str], flat: np.ndarray) -> list[np.ndarray]:
    """The targets with a TransferMany request's shapes: len(names) values per target, each row
    checked as a Transfer goal's shape fields are (the refusal names the target's row)."""
    if not names and flat.size == 0:
        return targets
    k = len(names)
    if not task.shape:
        check_shape(task, names, flat, "shape_names", "shapes")  # refused: the task has none
    if k == 0 or flat.size != k * len(targets):
        raise ValueError(
            f"shapes: expected {len(targets)} targets x {k} shape_names = {k * len(targets)} values, got {flat.size}"
        )
    rows = flat.reshape(len(targets), k)
    return [
        with_shape(task, t, check_shape(task, names, rows[i], "shape_names", "shapes", i * k), f"targets[{i}]")
        for i, t in enumerate(targets)
    ]


def _run_fields(
    request: Any, task: Task, config_of: ConfigOf, overrides: dict[str, Any]
) -> tuple[str, int, PathSearchConfig, str | None]:
    """The fields a Transfer and a TransferMany request share, checked: method, seed, the run's
    config (the node's with the request's `overrides`, resolved for the task) and source bag."""
    method = request.method or DEFAULT_METHOD
    if method not in method_names():
        raise ValueError(f"method: unknown method {short(method)}: choose one of {', '.join(method_names())}")
    seed = int(request.seed)
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    # What the run will use (the task's ε_t, step size, loss scale): the hops need it.
    config = resolve_config(task, config_of(overrides))
    source_bag = request.source_bag or None
    check_source_bag(task, source_bag)
    return method, seed, config, source_bag


def transfer_outcome(job: Job, result: RunResult) -> Outcome:
    """A finished run's answer: OK when it reached Δs_target, CANCELED when its goal's cancel was
    accepted (saying so where it reached the target anyway), FAILED otherwise."""
    if job.canceled:
        return Outcome(STATUS_CANCELED, f"{CANCELED_LATE}{result.line()}" if result.success else result.line(), result)
    return Outcome(STATUS_OK if result.success else STATUS_FAILED, result.line(), result)


def many_outcome(job: ManyJob, many: ManyResult) -> Outcome:
    """A finished TransferMany's answer: OK when every target was reached, else CANCELED or FAILED."""
    summary = (
        f"{many.successes}/{len(many.outcomes)} targets reached in {many.wall_s:.1f} s "
        f"({many.targets_per_minute:.2f} targets/min, {many.calls} batched calls)"
    )
    if many.successes == len(many.outcomes):
        return Outcome(STATUS_OK, summary, many)
    return Outcome(STATUS_CANCELED if job.canceled else STATUS_FAILED, summary, many)


def fill_many_answer(result: Any, job: ManyJob | None, outcome: Outcome) -> None:
    """A TransferMany result: every target's summary, path, bag and error."""
    result.status, result.message = int(outcome.status), outcome.message
    many = outcome.result
    if many is not None and job is not None:
        stamp = stamp_msg()
        result.reached = many.successes
        result.success = many.successes == len(many.outcomes)
        result.wall_s = float(many.wall_s)
        result.batched_calls = int(many.calls)
        for o in many.outcomes:
            r = o.result
            result.summaries.append(summary_to_msg(r.summary(), stamp) if r is not None else TransferSummary())
            result.paths.append(path_msg(job.task.name, job.method, o.target, r.hops if r else [], stamp))
            result.bag_paths.append(str(r.bag) if r is not None and r.bag else "")
            result.errors.append(o.error or "")


def fill_answer(out: Any, job: Job | None, outcome: Outcome) -> None:
    """Fill a TransferToDelta response or a Transfer result (same fields): the run's summary as its
    bag holds it, its final actions labelled with the Δs they solve, its path, its bag."""
    out.status, out.message = int(outcome.status), outcome.message
    result: RunResult | None = outcome.result
    out.success = bool(result is not None and result.success and outcome.status == STATUS_OK)
    if result is None or job is None:
        return
    stamp = stamp_msg()
    out.summary = summary_to_msg(result.summary(), stamp)
    out.actions = actions_msg(job.task, np.asarray(result.actions, float), result.final_delta, stamp)
    out.path = path_msg(job.task.name, job.method, job.delta, result.hops, stamp)
    out.bag_path = str(result.bag) if result.bag else ""


class JobSlot:
    """The planner's one slot: at most one job runs at a time. A request while one runs is refused
    BUSY saying what runs, a malformed one INVALID (its parse's ValueError), any after `close`."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._job: Job | ManyJob | None = None
        self._closing = threading.Event()

    def take(self, parse: Callable[[], Job | ManyJob]) -> tuple[Job | ManyJob | None, Outcome | None]:
        """The parsed job, now holding the slot; or None and the refusal."""
        with self._lock:
            if self._closing.is_set():
                return None, Outcome(STATUS_FAILED, "the planner is shutting down")
            if self._job is not None:
                return None, Outcome(
                    STATUS_BUSY,
                    f"busy: one transfer at a time and one is running "
                    f"({self._job.describe()}); retry when it is done or cancel it",
                )
            try:
                self._job = parse()
            except Exception as exc:  # noqa: BLE001 - ValueError: INVALID; anything else: FAILED
                return None, Outcome(*failure(exc, "transfer"))
            return self._job, None

    def release(self, job: Job | ManyJob) -> None:
        """The job is over: from now on no cancel of it is accepted, so ``job.canceled`` is final."""
        with self._lock:
            if self._job is job:
                self._job = None

    def cancel(self, goal_id: bytes) -> bool:
        """Stop the running job if it is the goal `goal_id`'s (its cancel is then accepted)."""
        with self._lock:
            job = self._job
            if job is None or job.goal_handle is None or bytes(job.goal_handle.goal_id.uuid) != goal_id:
                return False
            job.canceled = True
            job.stop.set()
            return True

    def close(self) -> None:
        """Refuse every later job and stop the running one."""
        self._closing.set()
        with self._lock:
            if self._job is not None:
                self._job.stop.set()
