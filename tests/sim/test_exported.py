"""Traced functions kept on disk: read back instead of traced, per signature and key, rebuilt when unreadable."""

import os
import subprocess
import sys
import warnings
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import ros_difftransfer  # noqa: F401  (float64)
from ros_difftransfer.sim.exported import Exported

TRACES: list[tuple] = []


def new_f():
    """A new function object each call, so that JAX's own in-process trace cache never answers."""

    def f(x: jnp.ndarray, y: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
        TRACES.append(x.shape)  # runs only while JAX traces
        return jnp.sin(x) * y, (x**2).sum()

    return f


@pytest.fixture(autouse=True)
def _clear() -> None:
    TRACES.clear()


def test_a_second_instance_reads_the_trace_instead_of_tracing(tmp_path: Path) -> None:
    x, y = jnp.arange(3.0), jnp.asarray(2.0)
    first = Exported(new_f(), "f", "key", tmp_path)(x, y)
    assert TRACES == [(3,)]
    assert len(list(tmp_path.glob("f-*.jaxexport"))) == 1
    second = Exported(new_f(), "f", "key", tmp_path)(x, y)
    assert TRACES == [(3,)]  # read from the file, not traced
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], np.sum(np.arange(3.0) ** 2))


def test_a_new_signature_or_key_traces_again(tmp_path: Path) -> None:
    fn = Exported(new_f(), "f", "key", tmp_path)
    fn(jnp.arange(3.0), jnp.asarray(2.0))
    fn(jnp.arange(3.0) + 1, jnp.asarray(5.0))  # same signature: no trace, no file
    assert TRACES == [(3,)]
    fn(jnp.arange(4.0), jnp.asarray(2.0))
    Exported(new_f(), "f", "other code", tmp_path)(jnp.arange(3.0), jnp.asarray(2.0))
    assert TRACES == [(3,), (4,), (3,)]
    assert len(list(tmp_path.glob("f-*.jaxexport"))) == 3
    assert fn.cache_size() == 2


def test_a_corrupt_file_is_rebuilt_with_one_warning(tmp_path: Path) -> None:
    x, y = jnp.arange(3.0), jnp.asarray(2.0)
    Exported(new_f(), "f", "key", tmp_path)(x, y)
    (path,) = tmp_path.glob("f-*.jaxexport")
    path.write_bytes(b"not a traced function")
    with pytest.warns(RuntimeWarning, match="rebuilding the traced f"):
        out = Exported(new_f(), "f", "key", tmp_path)(x, y)
    np.testing.assert_allclose(out[0], np.sin(np.arange(3.0)) * 2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Exported(new_f(), "f", "key", tmp_path)(x, y)  # the rebuilt file reads back


def test_no_directory_means_a_plain_jit_and_no_file(tmp_path: Path) -> None:
    fn = Exported(new_f(), "f", "key", None)
    fn(jnp.arange(3.0), jnp.asarray(2.0))
    fn(jnp.arange(3.0), jnp.asarray(2.0))
    assert TRACES == [(3,)]
    assert not list(tmp_path.iterdir())


def test_a_fresh_process_gets_the_same_rollout_from_the_exported_trace(tmp_path: Path) -> None:
    """The Simulator through its exported functions, in two fresh processes sharing a cache, and with
    no cache (a plain jit): the same L_task and gradient to the last bit."""
    code = (
        "import numpy as np; from ros_difftransfer.sim.simulator import get_simulator; "
        "from ros_difftransfer.engine.demos import load_source; from ros_difftransfer.tasks import get_task; "
        "s = get_simulator(get_task('close_grill')); a = load_source(s.task).actuator_targets; "
        "l, g, _ = s.value_and_grad(a, np.array([0.02, 0, 0, 0, 0, 0.1])); "
        "print(repr(l), repr(float(np.abs(g).sum())))"
    )

    def run(cache: str) -> str:
        env = {**os.environ, "DIFFTRANSFER_JAX_CACHE": cache}
        return subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True, timeout=600
        ).stdout.strip()

    writes = run(str(tmp_path))
    files = sorted(p.name for p in (tmp_path / "exported").iterdir())
    assert [n.split("-")[1] for n in files] == ["value_and_grad"]
    mtime = (tmp_path / "exported" / files[0]).stat().st_mtime_ns
    assert run(str(tmp_path)) == writes
    assert (tmp_path / "exported" / files[0]).stat().st_mtime_ns == mtime  # read, not rewritten
    assert run("0") == writes
