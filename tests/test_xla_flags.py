"""The package's XLA CPU flag: set only where the installed jaxlib knows it, and a warning where it
comes too late (JAX already computed)."""

import os
import subprocess
import sys

import pytest

from ros_difftransfer import FUSION_FLAG, xla_knows_fusion_flag


@pytest.mark.parametrize(
    ("version", "known"),
    [("0.10.2", True), ("0.10.0", True), ("0.11.2", False), ("0.12.0.1", False), ("1.0.0rc1", False), (None, False)],
)
def test_the_flag_is_known_by_version(version, known) -> None:
    assert xla_knows_fusion_flag(version) is known


def _python(code: str, xla_flags: str | None = None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    if xla_flags is not None:
        env["XLA_FLAGS"] = xla_flags
    return subprocess.run(
        [sys.executable, "-W", "always", "-c", code], env=env, capture_output=True, text=True, timeout=120
    )


def test_jax_imported_first_still_gets_the_flag_and_no_warning() -> None:
    from importlib import metadata

    out = _python(
        "import os, jax, ros_difftransfer, jax.numpy as jnp; jnp.ones(1) + 1; print(os.environ.get('XLA_FLAGS', ''))"
    )
    assert out.returncode == 0, out.stderr
    assert (FUSION_FLAG in out.stdout) is xla_knows_fusion_flag(metadata.version("jaxlib"))
    assert "RuntimeWarning" not in out.stderr


def test_a_late_import_is_warned_about() -> None:
    from importlib import metadata

    if not xla_knows_fusion_flag(metadata.version("jaxlib")):
        pytest.skip("this jaxlib has no such flag: nothing to warn about")
    out = _python("import jax.numpy as jnp; jnp.ones(1) + 1; import ros_difftransfer")
    assert out.returncode == 0, out.stderr
    assert "RuntimeWarning" in out.stderr and "10-100x slower" in out.stderr and FUSION_FLAG in out.stderr


def test_a_flag_this_jaxlib_does_not_know_is_removed(monkeypatch) -> None:
    import ros_difftransfer

    monkeypatch.setattr(ros_difftransfer, "_installed_jaxlib", lambda: "0.11.2")
    monkeypatch.setenv("XLA_FLAGS", f"--xla_dump_to=/tmp/x {FUSION_FLAG}")
    with pytest.warns(RuntimeWarning, match="does not know it"):
        ros_difftransfer._configure_xla()
    assert os.environ["XLA_FLAGS"] == "--xla_dump_to=/tmp/x"


def test_a_known_flag_is_added_once(monkeypatch) -> None:
    import ros_difftransfer

    monkeypatch.setattr(ros_difftransfer, "_installed_jaxlib", lambda: "0.10.2")
    monkeypatch.setattr(ros_difftransfer, "_jax_backend_started", lambda: False)
    monkeypatch.setenv("XLA_FLAGS", "--xla_dump_to=/tmp/x")
    ros_difftransfer._configure_xla()
    ros_difftransfer._configure_xla()
    assert os.environ["XLA_FLAGS"] == f"--xla_dump_to=/tmp/x {FUSION_FLAG}"
