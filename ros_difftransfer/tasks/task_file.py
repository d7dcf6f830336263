"""How a task file makes a `Task`: YAML read, every field checked, one line naming the field on error.

A task file is a YAML mapping next to its MJCF scene (`assets/<task>.yaml`, or a user's own):
see docs/own-task.md for every field. This module only parses; whether the scene compiles and
fits the task is the engine's check (:func:`ros_difftransfer.engine.task_files.load_task_file`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ros_difftransfer.tasks.fields import Fields, TaskFileError
from ros_difftransfer.tasks.paths import ASSETS_DIR
from ros_difftransfer.tasks.robots import PANDA_ARM, ROBOTS, Robot
from ros_difftransfer.tasks.types import (
    DELTA_NAMES,
    Camera,
    Grasp,
    KitchenScene,
    RosFrame,
    ShapeEffect,
    ShapeParameter,
    Task,
    Waypoint,
    validate_delta,
)

_REQUIRED = (
    "name",
    "scene",
    "object_joint",
    "unit",
    "initial",
    "goal",
    "success_threshold",
    "bounds",
    "hard_target",
    "steps",
)


_OPTIONAL = (
    "description",
    "learning_rate",
    "waypoints",
    "source_bag",
    "camera",
    "robot",
    "home",
    "base_body",
    "substeps",
    "benchmark",
    "grasp",
    "vary",
    "budget",
    "ros",
    "shape",
)


#: libyaml's safe loader where PyYAML was built with it (ten times the pure-Python one).
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")


class _Fields(Fields):
    """The fields of a task file: a kitchen scene, a grasp, the robot, its ROS names, waypoints."""

    def kitchen(self, value: Any) -> KitchenScene:
        """`scene: {franka_kitchen: {joints, contact, timestep, iterations, pads, near, guard}}`."""
        k = self.mapping(
            value,
            "scene.franka_kitchen",
            ("joints", "contact", "timestep", "iterations", "pads", "near", "guard"),
            ("joints", "contact", "timestep", "iterations"),
        )
        pads = k.get("pads", [])
        if not isinstance(pads, list) or any(
            isinstance(i, bool) or not isinstance(i, int) or not 0 <= i <= 12 for i in pads
        ):
            raise self.error("scene.franka_kitchen.pads", f"must be a list of indices 0-12, got {pads!r}")
        guard = k.get("guard", False)
        if not isinstance(guard, bool):
            raise self.error("scene.franka_kitchen.guard", f"must be true or false, got {guard!r}")
        if guard and "near" not in k:
            raise self.error("scene.franka_kitchen.guard", "guards the neighbours: it needs `near`")
        names = {}
        for key in ("joints", "contact"):
            v = k[key]
            if not isinstance(v, list) or not v or not all(isinstance(x, str) and x for x in v):
                raise self.error(f"scene.franka_kitchen.{key}", f"must be a non-empty list of names, got {v!r}")
            names[key] = tuple(v)
        return KitchenScene(
            names["joints"],
            names["contact"],
            self.positive(k["timestep"], "scene.franka_kitchen.timestep"),
            self.integer(k["iterations"], "scene.franka_kitchen.iterations"),
            tuple(sorted(set(pads))),
            self.positive(k["near"], "scene.franka_kitchen.near") if "near" in k else 0.0,
            guard,
        )

    def grasp(self, value: Any, steps: int) -> Grasp:
        keys = (
            "body",
            "position",
            "approach",
            "fingers",
            "sweep",
            "reach",
            "close",
            "sweep_step",
            "standoff",
            "follow",
            "open",
            "closed",
            "ready",
            "ready_step",
        )
        g = self.mapping(value, "grasp", keys, keys[:8])
        approach = np.asarray(self.vector(g["approach"], "grasp.approach", 3))
        fingers = np.asarray(self.vector(g["fingers"], "grasp.fingers", 3))
        if not (
            np.isclose(np.linalg.norm(approach), 1, atol=1e-3)
            and np.isclose(np.linalg.norm(fingers), 1, atol=1e-3)
            and abs(approach @ fingers) < 1e-3
        ):
            raise self.error("grasp.fingers", "approach and fingers must be orthogonal unit vectors")
        marks = [self.integer(g[k], f"grasp.{k}") for k in ("reach", "close", "sweep_step")]
        if not marks[0] < marks[1] < marks[2] <= steps:
            raise self.error(
                "grasp.sweep_step", f"reach < close < sweep_step <= steps ({steps}) must hold, got {marks}"
            )
        ready_step = self.integer(g.get("ready_step", 0), "grasp.ready_step", low=0)
        if not 0 <= ready_step < marks[0]:
            raise self.error("grasp.ready_step", f"0 <= ready_step < reach ({marks[0]}) must hold, got {ready_step}")
        if ready_step and "ready" not in g:
            raise self.error("grasp.ready", "missing: a ready_step needs the ready posture's seven arm joints")
        ready = tuple(self.vector(g["ready"], "grasp.ready", 7)) if "ready" in g else ()
        return Grasp(
            body=self.text(g["body"], "grasp.body"),
            position=self.vector(g["position"], "grasp.position", 3),  # type: ignore[arg-type]
            approach=tuple(approach),
            fingers=tuple(fingers),  # type: ignore[arg-type]
            sweep=self.number(g["sweep"], "grasp.sweep"),
            reach=marks[0],
            close=marks[1],
            sweep_step=marks[2],
            standoff=self.number(g.get("standoff", 0.10), "grasp.standoff"),
            follow=self.number(g.get("follow", 1.0), "grasp.follow"),
            open=self.number(g.get("open", 0.04), "grasp.open"),
            closed=self.number(g.get("closed", 0.0), "grasp.closed"),
            ready=ready,
            ready_step=ready_step,
        )

    def robot(self, value: Any, home: Any) -> Robot:
        """`robot: <name>` (one of ROBOTS), with an optional `home` posture of its joints."""
        if value not in ROBOTS:
            raise self.error("robot", f"must be one of {', '.join(ROBOTS)}, got {value!r}")
        robot = ROBOTS[value]
        if home is None:
            return robot
        return replace(robot, home=self.vector(home, "home", len(robot.joints)))

    def ros(self, value: Any, joints: int) -> RosFrame:
        """`ros: {frame, source_pose: {position, orientation}, joint_names}`."""
        r = self.mapping(value, "ros", ("frame", "source_pose", "joint_names"))
        frame = self.text(r.get("frame", "world"), "ros.frame")
        position = orientation = None
        if "source_pose" in r:
            p = self.mapping(
                r["source_pose"], "ros.source_pose", ("position", "orientation"), ("position", "orientation")
            )
            position = self.vector(p["position"], "ros.source_pose.position", 3)
            orientation = self.vector(p["orientation"], "ros.source_pose.orientation", 4)
            if not math.isclose(float(np.linalg.norm(orientation)), 1.0, abs_tol=1e-3):
                raise self.error(
                    "ros.source_pose.orientation",
                    f"must be a unit quaternion (x, y, z, w), its norm is {np.linalg.norm(orientation):.4g}",
                )
        elif frame != "world":
            raise self.error("ros.source_pose", f"missing: poses in frame {frame!r} need the object base's pose in it")
        names = r.get("joint_names", [])
        if (
            not isinstance(names, list)
            or not all(isinstance(n, str) and n for n in names)
            or len(names) not in (0, joints)
            or len(set(names)) != len(names)
        ):
            raise self.error(
                "ros.joint_names",
                f"must be {joints} distinct names (the robot's, in the order of the task's actuators), got {names!r}",
            )
        return RosFrame(frame, position, orientation, tuple(names))  # type: ignore[arg-type]

    def shape(self, value: Any) -> tuple[ShapeParameter, ...]:
        """`shape: {NAME: {unit, bounds: [low, high], description, effects, hard_target, scale}}`:
        each effect `{geom: NAME}` or `{body: NAME}` with `size` and/or `pos`, 3 coefficients each
        (the field += coefficient × σ; a body has no size)."""
        if not isinstance(value, Mapping) or not value:
            raise self.error("shape", f"must be a mapping of shape parameters by name, got {value!r}")
        out = []
        for name, entry in value.items():
            where = f"shape.{name}"
            if not isinstance(name, str) or not _NAME_RE.match(name) or name in DELTA_NAMES:
                raise self.error(
                    where, "a shape parameter's name must be lower case letters, digits and _, and not a Δs name"
                )
            p = self.mapping(
                entry,
                where,
                ("unit", "bounds", "description", "effects", "hard_target", "scale"),
                ("unit", "bounds", "description", "effects"),
            )
            if p["unit"] != "m":
                raise self.error(f"{where}.unit", f"must be m (a length change), got {p['unit']!r}")
            low, high = self.vector(p["bounds"], f"{where}.bounds", 2)
            if not low <= 0.0 <= high or low == high:
                raise self.error(
                    f"{where}.bounds",
                    "must be [low, high] with low <= 0 <= high and low < high (the source shape is 0), "
                    f"got {p['bounds']!r}",
                )
            hard = self.number(p.get("hard_target", 0.0), f"{where}.hard_target")
            if not low <= hard <= high:
                raise self.error(f"{where}.hard_target", f"{hard:.4g} is not in the bounds [{low:.4g}, {high:.4g}]")
            effects = p["effects"]
            if not isinstance(effects, list) or not effects:
                raise self.error(f"{where}.effects", f"must be a non-empty list of edits, got {effects!r}")
            out.append(
                ShapeParameter(
                    name=name,
                    unit="m",
                    low=low,
                    high=high,
                    description=self.text(p["description"], f"{where}.description"),
                    effects=tuple(
                        e for i, raw in enumerate(effects) for e in self.effect(raw, f"{where}.effects[{i}]")
                    ),
                    hard_target=hard,
                    scale=self.positive(p.get("scale", 0.1), f"{where}.scale"),
                )
            )
        return tuple(out)

    def effect(self, value: Any, where: str) -> tuple[ShapeEffect, ...]:
        """One entry of a shape parameter's `effects`: a geom or a body, and its fields' coefficients."""
        e = self.mapping(value, where, ("geom", "body", "size", "pos"))
        kinds = [k for k in ("geom", "body") if k in e]
        if len(kinds) != 1:
            raise self.error(where, "must name exactly one geom or one body (geom: NAME or body: NAME)")
        kind = kinds[0]
        fields = [f for f in ("size", "pos") if f in e]
        if not fields:
            raise self.error(where, "must change size or pos (3 coefficients: the field += coefficient x value)")
        if kind == "body" and "size" in e:
            raise self.error(f"{where}.size", "a body has no size; resize its geoms")
        name = self.text(e[kind], f"{where}.{kind}")
        return tuple(
            ShapeEffect(kind, name, f, self.vector(e[f], f"{where}.{f}", 3))  # type: ignore[arg-type]
            for f in fields
        )

    def vary(self, value: Any, shape: bool = False) -> tuple[int, ...]:
        if not isinstance(value, list) or (not value and not shape) or any(v not in DELTA_NAMES for v in value):
            raise self.error(
                "vary",
                f"must be a list of Δs names ({', '.join(DELTA_NAMES)}; empty only with shape), got {value!r}",
            )
        return tuple(sorted({DELTA_NAMES.index(v) for v in value}))

    def waypoints(self, value: Any, steps: int) -> tuple[Waypoint, ...]:
        """Waypoints: each `{step, position, frame}` or `{arc: {hinge, axis, radius, angles_deg, steps}}`."""
        if not isinstance(value, list):
            raise self.error("waypoints", f"must be a list, got {value!r}")
        out: list[Waypoint] = []
        for i, entry in enumerate(value):
            where = f"waypoints[{i}]"
            if isinstance(entry, Mapping) and "arc" in entry:
                self.mapping(entry, where, ("arc",))
                a = self.mapping(
                    entry["arc"],
                    f"{where}.arc",
                    ("hinge", "axis", "radius", "angles_deg", "steps"),
                    ("hinge", "axis", "radius", "angles_deg", "steps"),
                )
                if a["axis"] not in ("x", "y", "z"):
                    raise self.error(f"{where}.arc.axis", f"must be x, y or z, got {a['axis']!r}")
                angles, arc_steps = a["angles_deg"], a["steps"]
                if (
                    not isinstance(angles, list)
                    or not isinstance(arc_steps, list)
                    or len(angles) != len(arc_steps)
                    or not angles
                ):
                    raise self.error(f"{where}.arc", "angles_deg and steps must be lists of the same, non-zero length")
                out += arc(
                    self.vector(a["hinge"], f"{where}.arc.hinge", 3),
                    a["axis"],
                    self.vector(a["radius"], f"{where}.arc.radius", 3),
                    tuple(self.number(v, f"{where}.arc.angles_deg[{k}]") for k, v in enumerate(angles)),
                    tuple(self.integer(v, f"{where}.arc.steps[{k}]") for k, v in enumerate(arc_steps)),
                )
            else:
                w = self.mapping(entry, where, ("step", "position", "frame"), ("step", "position"))
                frame = w.get("frame", "object")
                if frame not in ("object", "world"):
                    raise self.error(f"{where}.frame", f"must be object or world, got {frame!r}")
                out.append(
                    Waypoint(
                        self.integer(w["step"], f"{where}.step"),
                        self.vector(w["position"], f"{where}.position", 3),
                        frame,
                    )
                )  # type: ignore[arg-type]
        last = 0
        for i, w in enumerate(out):
            if not last < w.step <= steps:
                raise self.error(
                    "waypoints", f"waypoint {i} is at step {w.step}: steps must increase, within 1..{steps}"
                )
            last = w.step
        return tuple(out)


def parse_task(doc: Any, path: Path, scene_dir: Path | None) -> Task:
    """The Task of a parsed task file (`scene_dir`: where its scene is; None for ASSETS_DIR)."""
    f = _Fields(path)
    if not isinstance(doc, Mapping):
        raise TaskFileError(f"{path}: a task file must be a YAML mapping of fields, got {type(doc).__name__}")
    for key in doc:
        if key not in _REQUIRED + _OPTIONAL:
            raise f.error(str(key), f"unknown field (known: {', '.join(_REQUIRED + _OPTIONAL)})")
    for key in _REQUIRED:
        if key not in doc:
            raise f.error(key, "missing")
    name = f.text(doc["name"], "name")
    if not _NAME_RE.match(name):
        raise f.error(
            "name", f"must be lower case letters, digits and _ (it names bags and ROS requests), got {name!r}"
        )
    unit = doc["unit"]
    if unit not in ("deg", "m"):
        raise f.error("unit", f"must be deg (a hinge) or m (a slide), got {unit!r}")
    kitchen = None
    if isinstance(doc["scene"], Mapping):
        f.mapping(doc["scene"], "scene", ("franka_kitchen",), ("franka_kitchen",))
        kitchen = f.kitchen(doc["scene"]["franka_kitchen"])
        scene = "kitchen_env_model.xml"
    else:
        scene = f.text(doc["scene"], "scene")
        if not ((ASSETS_DIR if scene_dir is None else scene_dir) / scene).is_file():
            raise f.error("scene", f"no MJCF file {scene!r} next to the task file")
    steps = f.integer(doc["steps"], "steps")
    bounds = f.mapping(doc["bounds"], "bounds", ("low", "high"), ("low", "high"))
    low, high = f.delta(bounds["low"], "bounds.low"), f.delta(bounds["high"], "bounds.high")
    for i, (lo, hi) in enumerate(zip(low, high, strict=True)):
        if lo > hi:
            raise f.error(f"bounds.{DELTA_NAMES[i]}", f"low {lo:.4g} is above high {hi:.4g}")
    waypoints = f.waypoints(doc["waypoints"], steps) if "waypoints" in doc else ()
    grasp = f.grasp(doc["grasp"], steps) if "grasp" in doc else None
    source_bag = None
    if "source_bag" in doc:
        source_bag = (path.parent / f.text(doc["source_bag"], "source_bag")).resolve()
    if not waypoints and grasp is None and source_bag is None:
        raise f.error("waypoints", "missing: a task needs demonstration waypoints, a grasp or a source_bag")
    robot = f.robot(doc.get("robot", PANDA_ARM.name), doc.get("home"))
    benchmark = None
    if "benchmark" in doc:
        benchmark = f.text(doc["benchmark"], "benchmark")
        if kitchen is None:
            raise f.error("benchmark", "a benchmark check needs a franka_kitchen scene")
    camera = Camera()
    if "camera" in doc:
        c = f.mapping(doc["camera"], "camera", ("lookat", "distance", "azimuth", "elevation"))
        camera = Camera(
            lookat=f.vector(c.get("lookat", camera.lookat), "camera.lookat", 3),  # type: ignore[arg-type]
            distance=f.positive(c.get("distance", camera.distance), "camera.distance"),
            azimuth=f.number(c.get("azimuth", camera.azimuth), "camera.azimuth"),
            elevation=f.number(c.get("elevation", camera.elevation), "camera.elevation"),
        )
    shape = f.shape(doc["shape"]) if "shape" in doc else ()
    base = f.text(doc.get("base_body", "object_base"), "base_body")
    for p in shape:
        if any(e.kind == "body" and e.name == base for e in p.effects):
            raise f.error(f"shape.{p.name}.effects", f"body {base!r} is the base that Δs moves; move its geoms instead")
    task = Task(
        name=name,
        scene=scene,
        object_joint=f.text(doc["object_joint"], "object_joint"),
        unit=unit,
        initial=f.number(doc["initial"], "initial"),
        goal=f.number(doc["goal"], "goal"),
        success_threshold=f.positive(doc["success_threshold"], "success_threshold"),
        bounds_low=low,
        bounds_high=high,
        hard_target=f.delta(doc["hard_target"], "hard_target") + tuple(p.hard_target for p in shape),
        steps=steps,
        learning_rate=f.positive(doc.get("learning_rate", 0.02), "learning_rate"),
        waypoints=waypoints,
        description=str(doc.get("description", "")).strip(),
        camera=camera,
        robot=robot,
        base_body=base,
        substeps=f.integer(doc.get("substeps", 1), "substeps"),
        kitchen=kitchen,
        benchmark=benchmark,
        grasp=grasp,
        vary=f.vary(doc["vary"], bool(shape)) if "vary" in doc else (0, 1, 5),
        budget=f.integer(doc["budget"], "budget") if "budget" in doc else 0,
        scene_dir=scene_dir,
        source_bag_path=source_bag,
        task_file=path,
        ros=f.ros(doc["ros"], len(robot.joints)) if "ros" in doc else RosFrame(),
        shape=shape,
    )
    try:
        validate_delta(task, task.hard_target)
    except ValueError as exc:
        raise f.error("hard_target", str(exc)) from None
    return task


def read_yaml(path: Path) -> Any:
    try:
        return yaml.load(path.read_text(encoding="utf-8"), Loader=_LOADER)
    except FileNotFoundError:
        raise FileNotFoundError(f"no task file {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TaskFileError(f"{path}: cannot read the task file: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise TaskFileError(f"{path}: not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None


def arc(
    hinge: tuple[float, float, float],
    axis: str,
    radius_vec: tuple[float, float, float],
    angles_deg: tuple[float, ...],
    steps: tuple[int, ...],
) -> tuple[Waypoint, ...]:
    """Waypoints on a circle about a hinge: `radius_vec` turned by each angle about `axis`."""
    return tuple(
        Waypoint(s, tuple(float(v) for v in np.asarray(hinge, float) + _turned(radius_vec, axis, a)))
        for a, s in zip(angles_deg, steps, strict=True)
    )


def _turned(v: tuple[float, float, float], axis: str, degrees: float) -> np.ndarray:
    """`v` turned by `degrees` about the coordinate axis `axis` (right-handed)."""
    i = "xyz".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    out = np.asarray(v, float).copy()
    out[j], out[k] = c * v[j] - s * v[k], s * v[j] + c * v[k]
    return out
