"""Pictures of a result bag: the C-engine replays of its source and final actions, side by side.

Both replays are at the bag's Δs_target, so the left panel shows what the demonstration does to
the moved object and the right one what the transferred actions do; the object at its goal is
drawn as a translucent ghost in both. MuJoCo's own offscreen renderer draws them (OpenGL through
EGL by default, ``MUJOCO_GL`` picks another backend) from the task's fixed camera
(``Task.camera``), over a floor and a sky, with a key light; imageio writes MP4 (its ffmpeg), GIF
or PNG (Pillow). Where no OpenGL context can be made, :class:`RenderError` says so in one line.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import imageio.v3 as iio
import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ros_difftransfer.bags import TOPIC_SOURCE_ACTIONS, ActionRecord, BagError, read_actions
from ros_difftransfer.engine.kitchen_scene import build_spec
from ros_difftransfer.engine.replay import Replay, replay
from ros_difftransfer.engine.scene import scene_info
from ros_difftransfer.engine.shape import shape_spec_at, sigma_of
from ros_difftransfer.tasks import Task, get_task
from ros_difftransfer.tasks.pose import base_pose

FORMATS: tuple[str, ...] = (".mp4", ".gif", ".png")
GHOST_GROUP = 5  # the geom group the object's moving part is copied into for its ghost
GHOST_ALPHA = 0.3
_BACKENDS = ("egl", "osmesa", "glfw")
_TEXTURE, _BUILTIN = mujoco.mjtTexture, mujoco.mjtBuiltin
#: The textures a drawing adds (name, type, builtin, its two colours, pixels a side): a
#: gradient sky and a checkered floor.
_TEXTURES = (
    ("dt_sky", _TEXTURE.mjTEXTURE_SKYBOX, _BUILTIN.mjBUILTIN_GRADIENT, [0.93, 0.95, 0.98], [0.55, 0.62, 0.72], 64),
    ("dt_floor", _TEXTURE.mjTEXTURE_2D, _BUILTIN.mjBUILTIN_CHECKER, [0.78, 0.78, 0.76], [0.70, 0.70, 0.68], 128),
)


class RenderError(RuntimeError):
    """Rendering is not possible here (no OpenGL) or was asked for wrongly: one line to act on."""


@dataclass(frozen=True)
class Panel:
    """One side of the picture: a title, the replay it shows and the task point whose object it
    draws (None: the picture's; a shape task's source and target objects differ)."""

    title: str
    replay: Replay
    point: tuple[float, ...] | None = None


def _gl_context(width: int, height: int):
    """An OpenGL context for offscreen rendering, from MUJOCO_GL's backend (default EGL).

    Chosen here rather than at ``import mujoco`` so that the rest of the package never needs GL;
    RenderError, naming the backend and the fix, when none can be made."""
    backend = (os.environ.get("MUJOCO_GL") or "egl").strip().lower()
    if backend not in _BACKENDS:
        raise RenderError(f"cannot render: MUJOCO_GL={backend!r} is not one of {', '.join(_BACKENDS)}")
    try:
        if backend == "egl":
            os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
            from mujoco.egl import GLContext
        elif backend == "osmesa":
            os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
            from mujoco.osmesa import GLContext
        else:
            from mujoco.glfw import GLContext
        context = GLContext(width, height)
        context.make_current()
    except Exception as exc:  # ImportError, OSError, RuntimeError, GLError: all mean "no GL here"
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RenderError(
            f"cannot render: no OpenGL context through MUJOCO_GL={backend} ({reason}); "
            "install Mesa's EGL (apt-get install libegl1 libgl1-mesa-dri) or set MUJOCO_GL "
            "to a backend this machine has (egl, osmesa, glfw)"
        ) from None
    return context


def render_model(task: Task, delta: np.ndarray) -> tuple[mujoco.MjModel, np.ndarray]:
    """The task's scene for drawing at the task point `delta` (its base moved by Δs, a shape
    task's object at σ): with a floor, a sky and a key light, and the geoms of the object's
    moving part (the object joint's subtree) also in GHOST_GROUP.

    The additions are visual only (no joints, no contacts), so the physics replay's qpos fits it.
    Returns the model and the ids of the moving part's geoms."""
    if task.shape:
        spec = shape_spec_at(task, sigma_of(task, delta), visual=True)
    elif task.kitchen is not None:
        spec = build_spec(task, visual=True)
    else:
        spec = mujoco.MjSpec.from_file(str(task.scene_path))
    for name, kind, builtin, rgb1, rgb2, size in _TEXTURES:
        spec.add_texture(name=name, type=kind, builtin=builtin, rgb1=rgb1, rgb2=rgb2, width=size, height=size)
    material = spec.add_material(name="dt_floor", texrepeat=[8, 8], specular=0.0, shininess=0.0)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "dt_floor"
    spec.worldbody.add_geom(
        name="dt_floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[2.0, 2.0, 0.05],
        material="dt_floor",
        contype=0,
        conaffinity=0,
    )
    spec.worldbody.add_light(
        name="dt_key",
        pos=[-0.6, -1.2, 2.0],
        dir=[0.4, 0.5, -0.8],
        diffuse=[0.35, 0.35, 0.35],
        specular=[0.05, 0.05, 0.05],
        castshadow=False,
    )
    m = spec.compile()
    m.vis.headlight.ambient = [0.3, 0.3, 0.3]
    m.vis.headlight.diffuse = [0.45, 0.45, 0.45]
    m.vis.headlight.specular = [0.1, 0.1, 0.1]
    info = scene_info(task, m)
    m.body_pos[info.base_body], m.body_quat[info.base_body] = base_pose(info.base_pos0, info.base_quat0, delta[:6])
    root = int(m.jnt_bodyid[m.joint(task.object_joint).id])
    moving = [b for b in range(m.nbody) if _descends(m, b, root)]
    geoms = np.array([g for g in range(m.ngeom) if m.geom_bodyid[g] in moving and m.geom_rgba[g][3] > 0], int)
    return m, geoms


def _descends(m: mujoco.MjModel, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = int(m.body_parentid[body])
    return False


def _camera(task: Task) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = task.camera.lookat
    cam.distance = task.camera.distance
    cam.azimuth = task.camera.azimuth
    cam.elevation = task.camera.elevation
    return cam


def frame_steps(steps: int, control_dt: float, fps: float) -> np.ndarray:
    """The control steps drawn for a video at `fps`: one every 1 / (fps dt) steps, the last always."""
    stride = max(1, int(round(1.0 / (fps * control_dt))))
    picks = list(range(stride - 1, steps, stride))
    if not picks or picks[-1] != steps - 1:
        picks.append(steps - 1)
    return np.array(picks, int)


def render_frames(
    task: Task,
    delta: np.ndarray,
    panels: Sequence[Panel],
    steps: Sequence[int],
    *,
    width: int = 320,
    height: int = 240,
    labels: bool = True,
) -> np.ndarray:
    """RGB frames (F, height, width x panels, 3) uint8: the panels' replays at the given control
    steps, side by side, each with the object's goal pose ghosted and (with `labels`) its title;
    each panel's object at its own task point where it has one, else at `delta`."""
    if width < 16 or height < 16 or width % 2 or height % 2:
        raise RenderError(f"cannot render {width}x{height}: width and height must be even and at least 16")
    goal_q = task.from_unit(task.goal)
    context = _gl_context(width, height)
    con = None
    option = mujoco.MjvOption()
    option.geomgroup[GHOST_GROUP] = 1
    ghost_option = mujoco.MjvOption()
    ghost_option.geomgroup[:] = 0
    ghost_option.geomgroup[GHOST_GROUP] = 1
    camera = _camera(task)
    rect = mujoco.MjrRect(0, 0, width, height)
    pixels = np.empty((height, width, 3), np.uint8)
    out = np.empty((len(steps), height, width * len(panels), 3), np.uint8)
    models: dict[tuple[float, ...], tuple[mujoco.MjModel, np.ndarray]] = {}
    try:
        for p, panel in enumerate(panels):
            point = tuple(float(v) for v in (delta if panel.point is None else panel.point))
            if point not in models:  # panels at one task point share its model
                models[point] = render_model(task, np.asarray(point))
            m, ghost_geoms = models[point]
            m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), width)
            m.vis.global_.offheight = max(int(m.vis.global_.offheight), height)
            for g in ghost_geoms:  # drawn twice: as themselves (group 5 is shown) and as the ghost
                m.geom_group[g] = GHOST_GROUP
            obj = m.joint(task.object_joint)
            if con is not None:
                con.free()
            con = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, con)
            scene = mujoco.MjvScene(m, maxgeom=2 * m.ngeom + 100)
            data, ghost = mujoco.MjData(m), mujoco.MjData(m)
            if panel.replay.qpos is None or panel.replay.qpos.shape[1] != m.nq:
                raise ValueError(f"panel {panel.title!r}: its replay has no qpos of this scene")
            for f, t in enumerate(steps):
                data.qpos[:] = panel.replay.qpos[t]
                mujoco.mj_fwdPosition(m, data)
                ghost.qpos[:] = panel.replay.qpos[t]
                ghost.qpos[obj.qposadr[0]] = goal_q
                mujoco.mj_fwdPosition(m, ghost)
                mujoco.mjv_updateScene(m, data, option, None, camera, mujoco.mjtCatBit.mjCAT_ALL, scene)
                first = scene.ngeom
                mujoco.mjv_addGeoms(m, ghost, ghost_option, mujoco.MjvPerturb(), mujoco.mjtCatBit.mjCAT_ALL, scene)
                for i in range(first, scene.ngeom):
                    scene.geoms[i].rgba[3] = GHOST_ALPHA
                mujoco.mjr_render(rect, scene, con)
                mujoco.mjr_readPixels(pixels, None, rect, con)
                out[f, :, p * width : (p + 1) * width] = np.flipud(pixels)
    finally:
        if con is not None:
            con.free()
        context.free()
    if labels:
        _label(out, task, panels, steps, width)
    return out


def _label(frames: np.ndarray, task: Task, panels: Sequence[Panel], steps: Sequence[int], width: int) -> None:
    """Write each panel's title and object joint (and the goal) into its top-left corner, in place."""

    size = max(10, frames.shape[1] // 18)
    font = ImageFont.load_default(size=size)
    unit = "°" if task.unit == "deg" else " m"
    fmt = "{:.1f}" if task.unit == "deg" else "{:.3f}"
    for f, t in enumerate(steps):
        image = Image.fromarray(frames[f])
        draw = ImageDraw.Draw(image)
        for p, panel in enumerate(panels):
            value = fmt.format(task.to_unit(panel.replay.object_joint[t]))
            goal = fmt.format(task.goal)
            text = f"{panel.title}\n{task.object_joint} {value}{unit} (goal {goal}{unit})"
            draw.multiline_text((p * width + 6, 4), text, fill=(20, 20, 20), font=font, spacing=2)
        frames[f] = np.asarray(image)


def bag_panels(bag: str | Path) -> tuple[Task, np.ndarray, list[Panel], ActionRecord]:
    """A result bag's task, Δs_target, its panels (source and final actions replayed at Δs_target;
    a shape task's demonstration on the source object first) and its final actions; a
    demonstration bag's actions alone."""
    final = read_actions(bag)
    task = get_task(final.task)
    try:
        source = read_actions(bag, TOPIC_SOURCE_ACTIONS)
    except BagError:  # no source actions on the bag: a demonstration bag
        source = None
    delta = final.delta
    panels = []
    if source is not None and task.shape:
        # A shape task: the demonstration on its own (source) object, then the target object
        # with the source actions and with the transferred ones.
        home = tuple(np.pad(source.delta, (0, task.dim - source.delta.size)))
        panels += [
            Panel(
                "source object: demonstration",
                replay(task, source.actuator_targets, home, source.initial_qpos, source.initial_qvel),
                home,
            ),
            Panel(
                "target object: source actions",
                replay(task, source.actuator_targets, delta, source.initial_qpos, source.initial_qvel),
            ),
            Panel(
                "target object: transferred",
                replay(task, final.actuator_targets, delta, final.initial_qpos, final.initial_qvel),
            ),
        ]
    elif source is not None:
        panels.append(
            Panel(
                "source actions", replay(task, source.actuator_targets, delta, source.initial_qpos, source.initial_qvel)
            )
        )
        panels.append(
            Panel(
                "transferred actions",
                replay(task, final.actuator_targets, delta, final.initial_qpos, final.initial_qvel),
            )
        )
    else:  # a demonstration bag: its actions alone
        panels.append(
            Panel("demonstration", replay(task, final.actuator_targets, delta, final.initial_qpos, final.initial_qvel))
        )
    return task, delta, panels, final


def write_frames(out: Path, frames: np.ndarray, fps: float) -> Path:
    """Write frames as MP4, GIF (all frames) or PNG (the last) by `out`'s suffix."""

    suffix = out.suffix.lower()
    out.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".png":
        iio.imwrite(out, frames[-1])
    elif suffix == ".gif":
        iio.imwrite(out, frames, extension=".gif", duration=1000.0 / fps, loop=0)
    elif suffix == ".mp4":
        iio.imwrite(out, frames, plugin="FFMPEG", fps=fps, codec="libx264", quality=6, macro_block_size=2)
    else:
        raise RenderError(f"cannot write {out}: the output must end in {', '.join(FORMATS)}")
    return out


def default_render_path(bag: str | Path) -> Path:
    """Where `render BAG` writes without --out: next to the bag, `<bag>.gif`."""
    bag = Path(bag)
    return bag.with_name(bag.name.removesuffix(".mcap") + ".gif")


def render_bag(
    bag: str | Path,
    out: str | Path,
    *,
    width: int = 320,
    height: int = 240,
    fps: float = 25.0,
    frame: int | None = None,
    max_steps: int | None = None,
) -> Path:
    """Render a result bag to `out` (.mp4, .gif or .png) and return its path.

    A video shows the replays at `fps` (real time); a PNG one frame, the last unless `frame`
    (a control step) is given. `max_steps` cuts the replay short (tests)."""
    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise RenderError(f"cannot write {out}: the output must end in {', '.join(FORMATS)}")
    if fps <= 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    task, delta, panels, final = bag_panels(bag)
    steps = final.steps if max_steps is None else min(final.steps, int(max_steps))
    if out.suffix.lower() == ".png":
        t = steps - 1 if frame is None else int(frame)
        if not 0 <= t < final.steps:
            raise ValueError(f"frame {t} is not a control step of this bag (0..{final.steps - 1})")
        picks = np.array([t])
    else:
        picks = frame_steps(steps, final.control_dt, fps)
    frames = render_frames(task, delta, panels, picks, width=width, height=height)
    return write_frames(out, frames, fps)
