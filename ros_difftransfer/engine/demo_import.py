"""A demonstration from a robot's own recording: any rosbag2 bag of `sensor_msgs/JointState`.

A skill taught on a robot (kinesthetic teaching, a teleoperated run) is a bag of `ros2 bag
record /joint_states`, at the robot's rate and with the robot's joint names. This module makes
it a task's source demonstration A_source (T x m):

1. read the JointState messages of one topic (MCAP or sqlite3 storage, through the project's
   bag reader), time = each message's log time minus the first one's;
2. map the recorded joint names to the task's (`--joint-map recorded:model`; recorded joints
   the task does not have are ignored);
3. cut `start..end` and resample each joint linearly to the task's control step: the action of
   step k is the posture at start + (k+1) * control_dt; a recording shorter than the horizon
   T * control_dt holds its last posture, a longer one is refused;
4. turn the postures into the position actuators' targets (`demos.gravity_targets`: the
   posture plus its gravity load over the actuator's stiffness, zero without gravity), as the
   robot's controller runs them (`controller.executed`: through its limit filter, which leaves
   a motion inside the robot's limits as it is);
5. replay it from the task's home posture at Δs = 0 in the C engine (and a Franka Kitchen
   task's also by the benchmark's judge), so that a demonstration that does not complete the
   task is known before a transfer starts from it.

No rclpy: this is library code, used by `difftransfer demos import`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from ros_difftransfer.bags import TYPE_JOINT_STATE, BagError, BagReader
from ros_difftransfer.bags.cdr import deserialize
from ros_difftransfer.engine.controller import executed
from ros_difftransfer.engine.demos import save_demo
from ros_difftransfer.engine.ik import gravity_targets
from ros_difftransfer.engine.judge import judge
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import initial_qpos, load_model, scene_facts, scene_info
from ros_difftransfer.tasks import Task

if TYPE_CHECKING:
    from ros_difftransfer.engine.judge import Verdict

#: The topic `ros2 bag record` names for a robot's joint states.
DEFAULT_TOPIC = "/joint_states"
#: A recording may exceed the horizon by this much (s) and still count as fitting it.
_FIT_S = 1e-6
#: How far (rad or m) a joint must move from its first (last) posture to count as moving.
_MOVING = 1e-3


class DemoImportError(ValueError):
    """A recording that cannot be made into the task's demonstration; the message says why and what to do."""


@dataclass(frozen=True)
class Recording:
    """The JointState stream of one topic of a bag: every joint's samples on the bag's clock.

    ``stamps``: each message's log time, seconds after the first message's; ``samples``: the
    recorded joint name -> (times, positions), from the messages that carry its position."""

    path: Path
    topic: str
    stamps: np.ndarray
    samples: dict[str, tuple[np.ndarray, np.ndarray]]

    @property
    def duration(self) -> float:
        """Seconds from the first message to the last."""
        return float(self.stamps[-1])

    @property
    def rate(self) -> float:
        """Messages per second (from the median interval; 0 for a single message)."""
        gaps = np.diff(self.stamps)
        gaps = gaps[gaps > 0]
        return float(1.0 / np.median(gaps)) if gaps.size else 0.0

    def joints_text(self) -> str:
        """The recorded joint names, for messages."""
        return ", ".join(self.samples) or "none"


@dataclass(frozen=True)
class ImportedDemo:
    """A recording made into a task's demonstration, and how its replay from home ends."""

    task: Task
    recording: Recording
    joints: dict[str, str]  # task joint -> recorded joint
    start: float  # s, on the recording's clock
    stop: float  # s: the end of the cut (the last posture used)
    messages: int  # JointState messages within start..stop
    postures: np.ndarray  # (T, m) recorded posture at each control step's end
    actions: np.ndarray  # (T, m) the position actuators' targets
    held_steps: int  # steps after the recording's end, which hold its last posture
    home_offset: float  # largest |first posture - home| over the joints (rad, or m for a slide joint)
    home_joint: str  # the task joint of that largest difference
    home_unit: str
    distance: float  # C replay at Δs = 0, task unit
    success: bool
    benchmark: Verdict | None = None  # a kitchen task's verdict by its benchmark's own judge

    @property
    def completes(self) -> bool:
        """Whether its replay completes the task (by the scene's judge and, if any, the benchmark's)."""
        return self.success and (self.benchmark is None or bool(self.benchmark.success))

    def failure(self) -> str:
        """Why the demonstration does not complete the task ('' when it does)."""
        task = self.task
        why = []
        if not self.success:
            why.append(
                f"its replay from home at Δs = 0 ends at d = {self.distance:.4g} {task.unit} from the goal "
                f"(success needs d <= {task.success_threshold:g} {task.unit})"
            )
        if self.benchmark is not None and not self.benchmark.success:
            why.append(
                f"the benchmark's judge ({self.benchmark.element}) finds distance {self.benchmark.distance:.3g} "
                f">= {self.benchmark.threshold:g}"
            )
        return "; ".join(why)

    def summary(self, path: Path) -> str:
        """The one line `demos import` prints: what was recorded, what it became, its verdict, where."""
        task = self.task
        used = ", ".join(self.joints[j] for j in task.joint_names)
        line = (
            f"{task.name}: joints {used} at {self.recording.rate:.4g} Hz, {self.messages} messages over "
            f"{self.stop - self.start:.4g} s -> {task.steps} steps x {scene_facts(task).control_dt:g} s"
            f"{f' ({self.held_steps} held at the last posture)' if self.held_steps else ''}; first posture "
            f"{self.home_offset:.3g} {self.home_unit} from home ({self.home_joint}); d = {self.distance:.4g} "
            f"{task.unit} (threshold {task.success_threshold:g}), success {self.success}"
        )
        if self.benchmark is not None:
            line += (
                f"; benchmark {self.benchmark.element} distance {self.benchmark.distance:.3g} "
                f"(threshold {self.benchmark.threshold:g}), success {bool(self.benchmark.success)}"
            )
        return f"{line} -> {path}"


def parse_joint_map(specs: Sequence[str] | str | None, model_joints: Sequence[str] = ()) -> dict[str, str]:
    """`recorded:model,...` (one string or several) -> {recorded: model}; refuses a malformed pair,
    a recorded name given twice and two recorded names for one model joint.

    A name may hold colons itself (the kitchen's `robot:panda0_joint1`): a pair is split at the
    colon after which a name of `model_joints` follows, else at its first colon."""
    out: dict[str, str] = {}
    texts = [specs] if isinstance(specs, str) else list(specs or [])
    for text in texts:
        for pair in text.split(","):
            pair = pair.strip()
            cuts = [i for i, c in enumerate(pair) if c == ":"]
            known = [i for i in cuts if pair[i + 1 :].strip() in model_joints]
            cut = known[0] if known else cuts[0] if cuts else -1
            recorded, model = pair[:cut].strip(), pair[cut + 1 :].strip()
            if cut < 0 or not recorded or not model:
                raise DemoImportError(
                    f"--joint-map: {pair!r} is not recorded:model "
                    "(e.g. --joint-map fr3_joint1:panda_joint1,fr3_joint2:panda_joint2)"
                )
            if recorded in out and out[recorded] != model:
                raise DemoImportError(f"--joint-map: {recorded} is mapped twice ({out[recorded]} and {model})")
            other = next((r for r, m in out.items() if m == model and r != recorded), None)
            if other is not None:
                raise DemoImportError(f"--joint-map: {other} and {recorded} are both mapped to {model}")
            out[recorded] = model
    return out


def read_recording(bag: str | os.PathLike[str], topic: str = DEFAULT_TOPIC) -> Recording:
    """Every JointState message on `topic` of a rosbag2 bag (a directory or an .mcap file).

    Raises DemoImportError for a bag that cannot be read, a topic of another type or without
    messages, and a message whose positions do not match its names."""
    path = Path(bag)
    try:
        reader = BagReader(path)
        topics = reader.topics()
        info = topics.get(topic)
        if info is None or info["count"] == 0:
            have = ", ".join(f"{t} ({i['type']}, {i['count']})" for t, i in sorted(topics.items())) or "none"
            raise DemoImportError(
                f"{path}: no JointState message on {topic} (topics: {have}); name the joint states' topic with --topic"
            )
        if info["type"] != TYPE_JOINT_STATE:
            raise DemoImportError(
                f"{path}: {topic} holds {info['type']}, not {TYPE_JOINT_STATE}; "
                "name the joint states' topic with --topic"
            )
        raw = [(ts, msgtype, data) for _, msgtype, ts, data in reader.messages([topic])]
    except BagError as exc:
        raise DemoImportError(f"cannot read the recording: {exc}") from exc
    if not raw:
        raise DemoImportError(f"{path}: the storage holds no message on {topic}, though the bag lists some")
    t0 = raw[0][0]
    stamps = np.array([(ts - t0) / 1e9 for ts, _, _ in raw])
    series: dict[str, tuple[list[float], list[float]]] = {}
    for (_, msgtype, data), t in zip(raw, stamps, strict=True):
        try:
            msg = deserialize(data, msgtype)
        except Exception as exc:
            raise DemoImportError(
                f"{path}: the message on {topic} at {t:.6g} s is not a valid {msgtype} ({exc})"
            ) from exc
        names, position = list(msg.name), np.asarray(msg.position, float)
        if position.size == 0:
            continue
        if position.size != len(names):
            raise DemoImportError(
                f"{path}: the JointState on {topic} at {t:.6g} s has {position.size} positions for {len(names)} names"
            )
        for name, q in zip(names, position, strict=True):
            if np.isfinite(q):
                times, values = series.setdefault(name, ([], []))
                if times and times[-1] == t:  # two samples at one time: keep the later
                    values[-1] = float(q)
                else:
                    times.append(float(t))
                    values.append(float(q))
    samples = {n: (np.array(ts), np.array(vs)) for n, (ts, vs) in series.items()}
    return Recording(path, topic, stamps, samples)


def task_joints(task: Task, recording: Recording, joint_map: dict[str, str] | None = None) -> dict[str, str]:
    """Task joint -> the recorded joint that drives it: by `joint_map` (recorded -> model) where
    given, else the same name. Raises DemoImportError naming a task joint the recording lacks, or
    a map onto a joint the task does not have."""
    joint_map = dict(joint_map or {})
    wanted = task.joint_names
    unknown = [f"{r}:{m}" for r, m in joint_map.items() if m not in wanted]
    if unknown:
        raise DemoImportError(
            f"--joint-map: {', '.join(unknown)}: task {task.name} has no such joint (its joints: {', '.join(wanted)})"
        )
    by_model = {m: r for r, m in joint_map.items()}
    chosen = {j: by_model.get(j, j) for j in wanted}
    missing = [j for j in wanted if chosen[j] not in recording.samples]
    if missing:
        names = ", ".join(f"{j} (mapped from {chosen[j]})" if chosen[j] != j else j for j in missing)
        raise DemoImportError(
            f"{recording.path}: the recording on {recording.topic} has no position of task "
            f"{task.name}'s joint {names}; it has: {recording.joints_text()}; "
            "map names with --joint-map recorded:model,..."
        )
    return chosen


def motion_span(recording: Recording, joints: Sequence[str]) -> tuple[float, float] | None:
    """When `joints` first leave their first posture and last leave their final one (s), by more
    than a millirad (or a millimetre); None when they never move."""
    first, last = np.inf, -np.inf
    for name in joints:
        times, values = recording.samples[name]
        away = np.flatnonzero(np.abs(values - values[0]) > _MOVING)
        if away.size:
            first = min(first, float(times[max(away[0] - 1, 0)]))
        away = np.flatnonzero(np.abs(values - values[-1]) > _MOVING)
        if away.size:
            last = max(last, float(times[min(away[-1] + 1, len(times) - 1)]))
    return None if not np.isfinite(first) else (first, last)


def resample(
    task: Task, recording: Recording, joints: dict[str, str], start: float = 0.0, end: float | None = None
) -> tuple[np.ndarray, float, int]:
    """The recorded posture (T, m) at start + (k+1) * control_dt for k = 0..T-1, each task joint
    interpolated linearly on its own samples; the end of the cut (s); and how many steps lie past
    it and so hold its last posture. Refuses a cut longer than the task's horizon."""
    dt = scene_facts(task).control_dt
    horizon = task.steps * dt
    if start < 0 or not np.isfinite(start):
        raise DemoImportError(f"--start must be >= 0 seconds from the first message, got {start:g}")
    if start >= recording.duration:
        raise DemoImportError(
            f"--start {start:g} s is not before the recording's end ({recording.duration:.4g} s "
            "after its first message)"
        )
    stop = recording.duration if end is None else min(float(end), recording.duration)
    if end is not None and not end > start:
        raise DemoImportError(f"--end ({end:g} s) must be after --start ({start:g} s)")
    if stop - start > horizon + _FIT_S:
        hint = ""
        span = motion_span(recording, [joints[j] for j in task.joint_names])
        if span is not None and span[1] - span[0] <= horizon:  # start a little before the motion
            margin = min((horizon - (span[1] - span[0])) / 2, 0.1)
            lead = max(0.0, np.floor((span[0] - margin) * 1e3) / 1e3)
            hint = (
                f"; its joints move from {span[0]:.3f} s to {span[1]:.3f} s, e.g. --start {lead:.3f} "
                f"--end {np.floor((lead + horizon) * 1e3) / 1e3:.3f}"
            )
        raise DemoImportError(
            f"{recording.path}: the recording from {start:.4g} s to {stop:.4g} s lasts "
            f"{stop - start:.4g} s, longer than task {task.name}'s horizon of {horizon:.4g} s "
            f"({task.steps} steps x {dt:g} s): cut it with --start/--end{hint}"
        )
    at = start + dt * np.arange(1, task.steps + 1)
    held = int(np.count_nonzero(at > stop + _FIT_S))
    at = np.minimum(at, stop)
    postures = np.stack([np.interp(at, *recording.samples[joints[j]]) for j in task.joint_names], axis=1)
    return postures, stop, held


def actuator_targets(task: Task, postures: np.ndarray) -> np.ndarray:
    """The position actuators' targets that hold each posture (T, m) at rest: the posture plus its
    gravity load over the actuator's stiffness (`demos.gravity_targets`; none without gravity)."""
    m = load_model(task)
    info = scene_info(task, m)
    d = mujoco.MjData(m)
    q0 = initial_qpos(task, m, info)
    out = np.empty_like(postures)
    for k, q in enumerate(postures):
        d.qpos[:] = q0
        out[k] = gravity_targets(m, d, info.arm_qpos, info.arm_dof, q)
    return out


def _home_offset(task: Task, first: np.ndarray) -> tuple[float, str, str]:
    """The largest |first - home| over the task's joints, that joint and its unit (rad or m)."""
    m = load_model(task)
    info = scene_info(task, m)
    gap = np.abs(np.asarray(first, float) - task.home)
    k = int(np.argmax(gap))
    slide = m.jnt_type[m.dof_jntid[info.arm_dof[k]]] == mujoco.mjtJoint.mjJNT_SLIDE
    return float(gap[k]), task.joint_names[k], "m" if slide else "rad"


def import_demo(
    bag: str | os.PathLike[str],
    task: Task,
    *,
    topic: str = DEFAULT_TOPIC,
    joint_map: dict[str, str] | None = None,
    start: float = 0.0,
    end: float | None = None,
) -> ImportedDemo:
    """A recording's JointState stream made into `task`'s demonstration and judged by its replay
    (see the module's docstring); nothing is written."""
    recording = read_recording(bag, topic)
    joints = task_joints(task, recording, joint_map)
    postures, stop, held = resample(task, recording, joints, start, end)
    first = np.array([np.interp(start, *recording.samples[joints[j]]) for j in task.joint_names])
    offset, joint, unit = _home_offset(task, first)
    actions = executed(task, actuator_targets(task, postures))
    rep = replay(task, actions, np.zeros(6))
    verdict = None
    if task.benchmark is not None:
        verdict = judge(task, actions, np.zeros(6), scene_facts(task).control_dt)
    inside = int(np.count_nonzero((recording.stamps >= start - _FIT_S) & (recording.stamps <= stop + _FIT_S)))
    return ImportedDemo(
        task,
        recording,
        joints,
        float(start),
        float(stop),
        inside,
        postures,
        actions,
        held,
        offset,
        joint,
        unit,
        float(rep.distance),
        bool(rep.success),
        verdict,
    )


def demo_path(task: Task, out: str | os.PathLike[str] | None = None) -> Path:
    """Where an imported demonstration goes: the task's own demonstration bag, or
    `out`/<task>_source."""
    return task.source_bag if out is None else Path(out) / f"{task.name}_source"


def check_writable(path: Path, force: bool = False) -> None:
    """Refuse to replace an existing bag unless `force`, before any work is done."""
    if os.path.lexists(path) and not force:
        raise FileExistsError(
            f"{path} already exists: pass --force to replace it, or --out DIR to write the demonstration elsewhere"
        )


def save_imported(demo: ImportedDemo, path: Path, *, force: bool = False) -> Path:
    """Write the demonstration bag (`demos.save_demo`), which `transfer --source` and the planner's
    `source_bag` take. Refuses a demonstration that does not complete the task, and an existing
    bag, unless `force`."""
    check_writable(path, force)
    if not demo.completes and not force:
        raise DemoImportError(
            f"the recording does not complete task {demo.task.name}: {demo.failure()}; "
            "nothing written (pass --force to write it anyway)"
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    return save_demo(demo.task, demo.actions, path, force=force)
