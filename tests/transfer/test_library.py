"""The library of solved transfers: what it stores and finds again (only for the same task, scene,
task file and robot), pruning, two writer processes at once, a real transfer that a nearby
request starts from, and the `difftransfer library` commands. No DDS."""

import json
import re
import sqlite3
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from ros_difftransfer import cli
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.task_space import DEFAULT_SCALE, scaled_norm
from ros_difftransfer.tasks import get_task
from ros_difftransfer.transfer.library import (
    ENV_VAR,
    Key,
    Library,
    LibraryError,
    default_path,
    open_library,
    scaled_distance,
)

KEY = Key(task="open_door", scene_sha256="a" * 64, task_file="", task_sha256="b" * 64, robot="panda_arm")
SHAPE = (150, 7)


def add(lib: Library, key: Key, delta, value: float = 0.0, **kw) -> int:
    """An entry of `key` at `delta` whose actions are all `value`."""
    kw.setdefault("iterations", 3)
    return lib.add(
        key, delta, np.full(kw.pop("shape", SHAPE), value), distance=1.0, unit="deg", method="diff-transfer", **kw
    )


# --------------------------------------------------------------------------- storing and finding


def test_a_shape_tasks_entry_keeps_its_shape_and_is_found_by_it(tmp_path: Path) -> None:
    """A task point is Δs then σ: the shape comes back, counts in the distance, and an entry of
    another number of shape values is not this task's."""
    scale = (*DEFAULT_SCALE, 0.05, 0.05)
    with Library(tmp_path / "lib.sqlite3") as lib:
        wide = add(lib, KEY, [0, 0, 0, 0, 0, 0, 0.10, 0.0])
        narrow = add(lib, KEY, [0, 0, 0, 0, 0, 0, -0.10, 0.0])
        add(lib, KEY, [0, 0, 0, 0, 0, 0])  # Δs alone: not a point of this task
        np.testing.assert_array_equal(lib.get(wide).delta, [0, 0, 0, 0, 0, 0, 0.10, 0.0])
        entry, distance = lib.nearest(KEY, [0, 0, 0, 0, 0, 0, 0.08, 0.0], scale, SHAPE)
        assert entry.id == wide and distance == pytest.approx(0.4)
        assert lib.nearest(KEY, [0, 0, 0, 0, 0, 0, -0.05, 0.0], scale, SHAPE)[0].id == narrow
        assert lib.nearest(KEY, [0, 0, 0, 0, 0, 0.1], DEFAULT_SCALE, SHAPE)[0].delta.size == 6


def test_a_schema_1_file_is_brought_to_2_and_keeps_its_entries(tmp_path: Path) -> None:
    path = tmp_path / "old.sqlite3"
    with Library(path) as lib:
        add(lib, KEY, [0.01, 0, 0, 0, 0, 0.2], value=1.5)
    db = sqlite3.connect(path)  # as schema 1 wrote it: no shape column
    db.execute("ALTER TABLE transfers DROP COLUMN shape")
    db.execute("PRAGMA user_version=1")
    db.commit()
    db.close()
    with Library(path) as lib:
        assert lib.schema_version == 2
        (entry,) = lib.entries()
        np.testing.assert_array_equal(entry.delta, [0.01, 0, 0, 0, 0, 0.2])
        assert np.all(entry.actions == 1.5)
        add(lib, KEY, [0, 0, 0, 0, 0, 0, 0.05])
        assert lib.count() == 2


def test_an_entry_comes_back_as_stored(tmp_path: Path) -> None:
    actions = np.random.default_rng(0).normal(size=SHAPE)
    with open_library(tmp_path / "sub" / "lib.sqlite3") as lib:  # a missing file (and folder) is created
        i = lib.add(
            KEY,
            [0.01, 0.02, 0, 0, 0, 0.3],
            actions,
            iterations=7,
            distance=2.5,
            unit="deg",
            method="cem",
            seed=4,
            source_bag=tmp_path / "src",
            source_actions=np.zeros(SHAPE),
        )
        e = lib.get(i)
    assert e is not None and e.key == KEY and e.iterations == 7 and e.method == "cem" and e.seed == 4
    np.testing.assert_array_equal(e.actions, actions)
    np.testing.assert_array_equal(e.delta, [0.01, 0.02, 0, 0, 0, 0.3])
    assert e.source_bag == str((tmp_path / "src").resolve()) and len(e.source_sha256) == 64
    assert e.created.endswith("Z") and e.created[:4].isdigit()
    with Library(tmp_path / "sub" / "lib.sqlite3") as again:  # reopened: the schema is checked, not remade
        assert again.count() == 1 and again.schema_version == 2


def test_nearest_is_in_the_path_searchs_scaled_norm_and_only_of_the_same_key(tmp_path: Path) -> None:
    target = np.array([0.0, 0.1, 0.0, 0.0, 0.0, 0.2])
    with Library(tmp_path / "lib.sqlite3") as lib:
        assert lib.nearest(KEY, target, DEFAULT_SCALE) is None
        far = add(lib, KEY, [0.0, 0.02, 0.0, 0.0, 0.0, 0.2])  # 8 cm away: 0.8 scaled
        near = add(lib, KEY, [0.0, 0.1, 0.0, 0.0, 0.0, 0.0])  # 0.2 rad of yaw away: 0.38 scaled
        # exactly at the target, but each of another scene, task file, task content, robot, task or shape
        for other in (
            dict(scene_sha256="c" * 64),
            dict(task_file="/elsewhere/open_door.yaml"),
            dict(task_sha256="d" * 64),
            dict(robot="franka_panda"),
            dict(task="close_grill"),
        ):
            add(lib, Key(**{**KEY.__dict__, **other}), target)
        add(lib, KEY, target, shape=(100, 7))
        entry, distance = lib.nearest(KEY, target, DEFAULT_SCALE, SHAPE)
        assert entry.id == near != far
        assert distance == pytest.approx(scaled_norm(entry.delta - target, DEFAULT_SCALE))
        assert scaled_distance([[0.0, 0.02, 0, 0, 0, 0.2]], target, DEFAULT_SCALE)[0] == pytest.approx(0.8)
        # another scale changes which is nearer: yaw counts 100 times less
        entry, _ = lib.nearest(KEY, target, (0.1, 0.1, 0.1, 50.0, 50.0, 50.0), SHAPE)
        assert entry.id == near
        entry, _ = lib.nearest(KEY, target, (0.1, 0.1, 0.1, 0.01, 0.01, 0.01), SHAPE)
        assert entry.id == far
        # without a shape, the (100, 7) entry at the target itself is the nearest
        assert lib.nearest(KEY, target, DEFAULT_SCALE)[0].actions.shape == (100, 7)


def test_a_tasks_key_names_its_scene_task_file_and_robot(
    registered_tasks, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import shutil

    import yaml

    from ros_difftransfer import tasks
    from ros_difftransfer.engine.scene import scene_facts
    from ros_difftransfer.engine.task_files import register_task_file

    builtin = Key.of_task(get_task("open_door"))
    assert builtin.task_file == "" and builtin.robot == "panda_arm"
    assert builtin.scene_sha256 == scene_facts(get_task("open_door")).sha256 and len(builtin.task_sha256) == 64
    for f in tasks.ASSETS_DIR.glob("*.xml"):
        shutil.copy(f, tmp_path / f.name)
    doc = yaml.safe_load((tasks.ASSETS_DIR / "open_door.yaml").read_text())
    path = tmp_path / "my_door.yaml"
    path.write_text(yaml.safe_dump({**doc, "name": "my_door"}))
    mine = Key.of_task(register_task_file(path))
    assert mine.task_file == str(path.resolve()) and mine.scene_sha256 == builtin.scene_sha256
    path.write_text(yaml.safe_dump({**doc, "name": "my_door", "success_threshold": 4.0}))
    assert Key.of_task(tasks.get_task("my_door")).task_sha256 != mine.task_sha256  # an edited task file


def test_a_file_that_is_not_a_library_is_refused_in_one_line(tmp_path: Path) -> None:
    import sqlite3

    junk = tmp_path / "junk.sqlite3"
    junk.write_bytes(b"not a database at all" * 100)
    with pytest.raises(LibraryError, match="is not a usable library") as err:
        Library(junk)
    assert str(junk) in str(err.value) and "\n" not in str(err.value)
    other = tmp_path / "other.sqlite3"
    with sqlite3.connect(other) as db:
        db.execute("CREATE TABLE t (x)")
    with pytest.raises(LibraryError, match="another program"):
        Library(other)
    newer = tmp_path / "newer.sqlite3"
    Library(newer).close()
    with sqlite3.connect(newer) as db:
        db.execute("PRAGMA user_version=99")
    with pytest.raises(LibraryError, match="schema version 99, newer"):
        Library(newer)
    with pytest.raises(LibraryError, match="is a directory"):
        Library(tmp_path)


def test_the_default_location(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "mine.sqlite3"))
    assert default_path() == tmp_path / "mine.sqlite3"
    monkeypatch.setenv(ENV_VAR, "off")
    assert default_path() is None
    with pytest.raises(LibraryError, match="turned off"):
        open_library()
    monkeypatch.delenv(ENV_VAR)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    assert default_path() == tmp_path / "data" / "ros_difftransfer" / "library.sqlite3"
    monkeypatch.setenv("XDG_DATA_HOME", "relative/dir")  # the XDG spec: ignored
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_path() == tmp_path / "home" / ".local" / "share" / "ros_difftransfer" / "library.sqlite3"


# --------------------------------------------------------------------------- pruning


def test_prune_by_task_by_age_and_keeping_the_newest(tmp_path: Path) -> None:
    grill = Key(**{**KEY.__dict__, "task": "close_grill"})
    old, new = "2020-01-01T00:00:00.000000Z", None
    with Library(tmp_path / "lib.sqlite3") as lib:
        door_ids = [add(lib, KEY, [0, 0, 0, 0, 0, 0.01 * i], created=old if i < 3 else new) for i in range(6)]
        grill_ids = [add(lib, grill, [0, 0, 0, 0, 0, 0.01 * i], created=old if i < 2 else new) for i in range(4)]
        with pytest.raises(ValueError, match="needs a criterion"):
            lib.prune()
        assert lib.prune(keep=5) == 1  # the door's oldest; the grill has 4
        assert [e.id for e in lib.entries(task="open_door")] == door_ids[1:]
        assert lib.prune(task="close_grill", older_than_days=30) == 2  # the grill's two old ones
        assert [e.id for e in lib.entries(task="close_grill")] == grill_ids[2:]
        assert lib.prune(older_than_days=30, keep=1) == 2  # the door's old ones left; none of the newest
        assert lib.count("open_door") == 3 and lib.count("close_grill") == 2
        assert lib.prune(task="open_door") == 3 and lib.count() == 2


# --------------------------------------------------------------------------- two writers


WRITER = textwrap.dedent("""
    import sys, time
    import numpy as np
    from ros_difftransfer.transfer.library import Key, Library
    from pathlib import Path
    path, name = sys.argv[1], sys.argv[2]
    key = Key("open_door", "a" * 64, "", "b" * 64, "panda_arm")
    ready = Path(path).parent
    (ready / f"{name}.ready").touch()
    deadline = time.time() + 60
    while len(list(ready.glob("*.ready"))) < 2 and time.time() < deadline:  # both imported: go together
        time.sleep(0.001)
    began = time.time()
    lib = Library(path)  # both open the new file at once: one makes the schema, the other waits
    for i in range(200):
        if i % 50 == 49:  # a fresh connection now and then
            lib.close()
            lib = Library(path)
        lib.add(key, [0, 0, 0, 0, 0, i * 1e-3], np.full((150, 7), i), iterations=i, distance=0.0, unit="deg",
                method=name)
    lib.close()
    print(began, time.time())
""")


def test_two_writer_processes_at_once_lose_nothing(tmp_path: Path) -> None:
    path = tmp_path / "lib.sqlite3"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", WRITER, str(path), name], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for name in ("first", "second")
    ]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [err for _, err in outs]
    (a0, a1), (b0, b1) = ([float(v) for v in out.split()] for out, _ in outs)
    assert max(a0, b0) < min(a1, b1)  # each began writing before the other had finished
    with Library(path) as lib:
        entries = list(lib.entries())
    assert len(entries) == 400 and len({e.id for e in entries}) == 400
    for name in ("first", "second"):
        mine = [e for e in entries if e.method == name]
        assert sorted(e.iterations for e in mine) == list(range(200))
        assert all(np.all(e.actions == e.iterations) for e in mine)


# --------------------------------------------------------------------------- a real transfer

TASK = "open_door"
SOLVED = (0.0, 0.10, 0.0, 0.0, 0.0, 0.20)
NEARBY = (0.0, 0.11, 0.0, 0.0, 0.0, 0.22)
CONFIG = PathSearchConfig(budget=300)


@pytest.fixture(scope="module")
def solved(tmp_path_factory: pytest.TempPathFactory):
    """A real transfer to SOLVED added to a fresh library (a missing file), and its library path."""
    from ros_difftransfer.transfer.run import run_transfer

    path = tmp_path_factory.mktemp("library") / "lib.sqlite3"
    result = run_transfer(get_task(TASK), SOLVED, config=CONFIG, write_bag=False, library=path)
    return result, path


def test_a_success_is_added_and_says_it_started_from_the_source(solved) -> None:
    result, path = solved
    assert result.success, result.reason
    assert result.library["start"] == "source" and result.library["added"] == 1 and not result.library["error"]
    out = result.to_json()
    assert out["start"]["from"] == "source" and out["library"] == {"path": str(path), "added": 1, "error": None}
    with Library(path) as lib:
        (entry,) = lib.entries()
    assert entry.key == Key.of_task(get_task(TASK)) and entry.iterations == result.iterations
    np.testing.assert_array_equal(entry.actions, result.actions)
    np.testing.assert_array_equal(entry.delta, SOLVED)


def test_a_nearby_request_starts_from_the_solved_transfer_never_from_another_scenes(solved, tmp_path: Path) -> None:
    from ros_difftransfer.bags import read_summary
    from ros_difftransfer.search.result import run_json
    from ros_difftransfer.transfer.run import run_transfer

    first, path = solved
    key = Key.of_task(get_task(TASK))
    with Library(path) as lib:  # decoys at the very target: zero actions of another scene, task file and robot
        for other in (dict(scene_sha256="0" * 64), dict(task_file="/other/open_door.yaml"), dict(robot="other_arm")):
            add(lib, Key(**{**key.__dict__, **other}), NEARBY)
    result = run_transfer(get_task(TASK), NEARBY, config=CONFIG, out_dir=tmp_path, library=path)
    assert result.success, result.reason  # judged by the C replay
    assert result.library["start"] == 1 and result.library["start_delta"] == list(SOLVED)
    assert result.library["start_distance"] < result.library["source_distance"]
    assert result.path[0].tolist() == list(SOLVED)
    assert result.iterations <= first.iterations
    out = result.to_json()
    assert out["start"] == {
        "from": "library",
        "entry": 1,
        "delta": list(SOLVED),
        "distance": pytest.approx(scaled_norm(np.subtract(SOLVED, NEARBY), CONFIG.scale)),
    }
    assert "library" not in out["params"]
    assert run_json(read_summary(result.bag), result.hops, result.bag)["start"] == out["start"]  # the bag says so
    with Library(path) as lib:
        assert lib.get(result.library["added"]).key == key


def test_of_the_nearer_entries_the_run_starts_from_the_one_that_leaves_the_lowest_loss(solved, tmp_path: Path) -> None:
    """A decoy of the same task at the very target whose actions (the arm held still) do nothing: the
    nearest entry, but its rollout at the target leaves the door shut, so the run starts from the
    real solved transfer farther away."""
    from ros_difftransfer.sim.simulator import get_simulator
    from ros_difftransfer.transfer.run import run_transfer

    first, _ = solved
    path, key = tmp_path / "lib.sqlite3", Key.of_task(get_task(TASK))
    sim = get_simulator(get_task(TASK))
    still = np.tile(sim.qpos0[sim.info.arm_qpos], (sim.T, 1))
    with Library(path) as lib:
        real = lib.add(
            key,
            SOLVED,
            first.actions,
            iterations=first.iterations,
            distance=first.distance,
            unit="deg",
            method="diff-transfer",
        )
        decoy = lib.add(key, NEARBY, still, iterations=1, distance=1.0, unit="deg", method="diff-transfer")
        assert lib.nearest(key, NEARBY, CONFIG.scale)[0].id == decoy
    result = run_transfer(get_task(TASK), NEARBY, config=CONFIG, write_bag=False, library=path)
    assert result.success, result.reason
    assert result.library["start"] == real and result.library["screened"] == 2
    decoy_loss = sim.rollout(still, np.asarray(NEARBY)).loss
    solved_loss = sim.rollout(first.actions, np.asarray(NEARBY)).loss
    assert result.library["start_loss"] == pytest.approx(solved_loss) and solved_loss < decoy_loss


def test_an_entry_that_already_reaches_the_target_is_the_answer_when_the_c_replay_agrees(
    solved, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Asked again for SOLVED (a decoy entry beside it, so the entries are screened), the run returns
    the stored actions after the screening batch alone: N = 1; where the C replay rejects them, it
    searches from them instead."""
    import dataclasses

    import ros_difftransfer.transfer.run as run_module
    from ros_difftransfer.engine.replay import replay
    from ros_difftransfer.sim.simulator import get_simulator
    from ros_difftransfer.transfer.run import resolve_config

    first, _ = solved
    sim = get_simulator(get_task(TASK))
    loss = sim.rollout(first.actions, np.asarray(SOLVED)).loss
    eps_t = resolve_config(get_task(TASK), CONFIG).eps_t
    assert loss < eps_t
    config = dataclasses.replace(CONFIG, eps_final=min(2.0 * loss, 0.5 * (loss + eps_t)))
    path, key = tmp_path / "lib.sqlite3", Key.of_task(get_task(TASK))
    still = np.tile(sim.qpos0[sim.info.arm_qpos], (sim.T, 1))
    with Library(path) as lib:
        real = lib.add(
            key,
            SOLVED,
            first.actions,
            iterations=first.iterations,
            distance=first.distance,
            unit="deg",
            method="diff-transfer",
        )
        lib.add(key, NEARBY, still, iterations=1, distance=1.0, unit="deg", method="diff-transfer")
    hit = run_module.run_transfer(get_task(TASK), SOLVED, config=config, write_bag=False, library=path)
    assert hit.success and hit.iterations == 1 and hit.library["start"] == real and hit.library["answered"]
    assert hit.cost.rollouts == config.hop_population and hit.replay is not None and hit.replay.success
    # the stored actions, as the robot's limit filter runs them: the same to rounding
    np.testing.assert_allclose(hit.actions, first.actions, rtol=0, atol=1e-9)
    assert hit.to_json()["start"]["answered"] is True
    assert hit.library["added"] is None  # the same actions at the same Δs are not stored twice
    import ros_difftransfer.transfer.library_start as library_start

    monkeypatch.setattr(
        library_start,
        "replay",
        lambda task, actions, delta: (
            dataclasses.replace(replay(task, actions, delta), success=False)
            if np.array_equal(actions, first.actions)
            else replay(task, actions, delta)
        ),
    )
    searched = run_module.run_transfer(get_task(TASK), SOLVED, config=config, write_bag=False, library=path)
    assert "answered" not in searched.library and searched.iterations > 1


def test_no_library_or_a_farther_entry_starts_from_the_source(solved) -> None:
    from ros_difftransfer.transfer.run import run_transfer

    _, path = solved
    off = run_transfer(get_task(TASK), NEARBY, config=CONFIG, write_bag=False)
    assert off.success and off.library == {} and off.to_json()["start"] == {"from": "source"}
    assert off.to_json()["library"] is None and off.path[0].tolist() == [0.0] * 6
    near_source = (0.0, 0.01, 0.0, 0.0, 0.0, 0.0)  # the source is nearer than any entry
    r = run_transfer(get_task(TASK), near_source, config=CONFIG, write_bag=False, library=path)
    assert r.library["start"] == "source" and r.path[0].tolist() == [0.0] * 6


def test_an_unusable_library_is_reported_in_one_line_and_the_run_goes_on(solved, tmp_path: Path, caplog) -> None:
    from ros_difftransfer.transfer.run import run_transfer

    junk = tmp_path / "junk.sqlite3"
    junk.write_bytes(b"\x00garbage" * 512)
    with caplog.at_level("WARNING", logger="ros_difftransfer.transfer.run"):
        r = run_transfer(get_task(TASK), NEARBY, config=CONFIG, write_bag=False, library=junk)
    (line,) = [rec.getMessage() for rec in caplog.records]
    assert str(junk) in line and "going on without the library" in line and "\n" not in line
    assert r.success and r.library["start"] == "source" and r.library["added"] is None
    assert r.to_json()["library"]["error"] and junk.read_bytes() == b"\x00garbage" * 512


def test_every_target_of_run_transfer_many_uses_the_library(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from types import SimpleNamespace

    import ros_difftransfer.transfer.many
    from ros_difftransfer.search.result import Cost
    from ros_difftransfer.transfer.many import run_transfer_many

    seen: list = []

    def fake(task, delta, **kwargs):
        seen.append(kwargs.get("library"))
        raise RuntimeError("not run")

    monkeypatch.setattr(ros_difftransfer.transfer.many, "run_transfer", fake)
    port = SimpleNamespace(cost=Cost())  # never asked: the fake runs simulate nothing
    many = run_transfer_many(
        get_task(TASK),
        [SOLVED, NEARBY],
        port=port,
        schedule="hops",
        pretrain_workers=0,
        write_bag=False,
        library=tmp_path / "lib.sqlite3",
    )
    assert seen == [tmp_path / "lib.sqlite3"] * 2 and all(o.error for o in many.outcomes)


# --------------------------------------------------------------------------- the commands


def test_transfer_with_a_library_and_with_no_library(solved, capsys, tmp_path: Path) -> None:
    _, path = solved
    near = (*SOLVED[:5], SOLVED[5] + 0.002)  # beside the solved Δs, so a success is stored even when answered
    args = ["transfer", "--task", TASK, "--delta", *map(str, near), "--budget", "300", "--out", str(tmp_path), "--json"]
    assert cli.main([*args, "--library", str(path)]) == 0
    out = json.loads(capsys.readouterr().out)
    # from an entry beside it (SOLVED's or the earlier tests' NEARBY, whichever leaves the lower loss)
    assert out["start"]["from"] == "library" and out["start"]["distance"] < 0.15 and out["library"]["added"]
    # the answer was in the library: a few calls at most (the screening batch, the probe's batches)
    assert out["iterations"] <= 3
    assert cli.main([*args, "--no-library"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["start"] == {"from": "source"} and out["library"] is None
    assert cli.main([*args[:-1], "--library", str(path)]) == 0  # the printed result says it too
    printed = capsys.readouterr().out
    # the first run stored its answer at `near`: asked again, that entry is the answer, not stored twice
    assert re.search(
        r"start      library entry \d+ at scaled distance 0 from the target, its actions the answer", printed
    ), printed
    assert f"library    {path}\n" in printed
    assert cli.main([*args, "--library", str(path), "--no-library"]) == 2
    assert "not allowed with argument" in capsys.readouterr().err
    assert cli.main([*args, "--via-ros", "--no-library"]) == 2
    assert "use_library" in capsys.readouterr().err
    many = cli.parse_args(["transfer-many", "--task", TASK, "--random", "2", "--library", str(path)])
    assert many.library == path and not many.no_library


def test_library_list_info_and_prune(tmp_path: Path, capsys) -> None:
    path = tmp_path / "lib.sqlite3"
    assert cli.main(["library", "info", "--library", str(path)]) == 2
    assert "no library at" in capsys.readouterr().err
    grill = Key(**{**KEY.__dict__, "task": "close_grill"})
    with Library(path) as lib:
        for i in range(3):
            add(lib, KEY, [0, 0.01 * i, 0, 0, 0, 0], created="2020-01-01T00:00:00.000000Z" if i == 0 else None)
        add(lib, grill, [0.05, 0, 0, 0, 0, 0])
    assert cli.main(["library", "list", "--library", str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 5 and "open_door" in lines[1] and "close_grill" in lines[4] and "2020-01-01" in lines[1]
    assert cli.main(["library", "list", "--task", "close_grill", "--json", "--library", str(path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [e["task"] for e in out["entries"]] == ["close_grill"] and out["entries"][0]["delta"][0] == 0.05
    assert cli.main(["library", "info", "--json", "--library", str(path)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["entries"] == {"close_grill": 1, "open_door": 3} and info["total"] == 4 and info["size_bytes"] > 0
    assert cli.main(["library", "info", "--library", str(path)]) == 0
    assert str(path) in capsys.readouterr().out
    assert cli.main(["library", "prune", "--library", str(path)]) == 2
    assert "give --task, --older-than or --keep" in capsys.readouterr().err
    assert cli.main(["library", "prune", "--older-than", "30", "--library", str(path)]) == 0
    assert "deleted 1 entry; 3 left" in capsys.readouterr().out
    assert cli.main(["library", "prune", "--keep", "1", "--library", str(path)]) == 0
    assert "deleted 1 entry; 2 left" in capsys.readouterr().out
    assert cli.main(["library", "prune", "--task", "close_grill", "--library", str(path)]) == 0
    assert "1 left" in capsys.readouterr().out
    assert cli.main(["library", "list"]) == 2  # the test run's default library is off
    assert "turned off" in capsys.readouterr().err
