"""Diff-Transfer: transfer a manipulation skill to a new object pose by differentiable physics.

The package root sets the process-wide JAX settings that every part depends on before JAX
computes anything: float64 (float32 gives NaN gradients through MJX's line search) and, where the
installed XLA knows it, the CPU compiler flag that makes MJX scenes 10-100x faster on CPUs
(jaxlib 0.10; jaxlib 0.11 dropped the flag, aborts on it, and is fast without it). XLA reads
XLA_FLAGS when JAX first starts a backend, not at ``import jax``: a process that imported JAX
first still gets the flag, one that has already computed with JAX is warned.
"""

import os
import sys
import warnings
from importlib import metadata

FUSION_FLAG = "--xla_cpu_use_fusion_emitters=false"
#: The first jaxlib release whose XLA no longer knows FUSION_FLAG (measured: 0.10.2 knows it, 0.11.2 aborts on it).
FUSION_FLAG_GONE = (0, 11)


def xla_knows_fusion_flag(jaxlib_version: str | None) -> bool:
    """Whether jaxlib `jaxlib_version` (None: not installed) accepts FUSION_FLAG in XLA_FLAGS."""
    if not jaxlib_version:
        return False
    parts = []
    for piece in jaxlib_version.split(".")[:2]:
        digits = "".join(c for c in piece if c.isdigit())
        parts.append(int(digits or 0))
    return tuple(parts) < FUSION_FLAG_GONE


def _installed_jaxlib() -> str | None:
    try:
        return metadata.version("jaxlib")
    except metadata.PackageNotFoundError:
        return None


def _jax_backend_started() -> bool:
    """Whether JAX has already started a backend in this process (XLA_FLAGS then no longer counts)."""
    if "jax" not in sys.modules:
        return False
    bridge = sys.modules.get("jax._src.xla_bridge")
    return bool(getattr(bridge, "_backends", None))


def _configure_xla() -> None:
    os.environ.setdefault("JAX_ENABLE_X64", "1")
    flags = os.environ.get("XLA_FLAGS", "").split()
    name = FUSION_FLAG.split("=")[0]
    given = [f for f in flags if f.split("=")[0] == name]
    version = _installed_jaxlib()
    if not xla_knows_fusion_flag(version):
        if given:
            # XLA would abort at its first computation ("Unknown flag in XLA_FLAGS").
            os.environ["XLA_FLAGS"] = " ".join(f for f in flags if f.split("=")[0] != name)
            warnings.warn(
                f"ros_difftransfer: removed {' '.join(given)} from XLA_FLAGS: jaxlib {version} does not "
                "know it and would abort",
                RuntimeWarning,
                stacklevel=3,
            )
        return
    if given:
        return
    if _jax_backend_started():
        warnings.warn(
            f"ros_difftransfer: JAX computed before ros_difftransfer was imported, without "
            f"XLA_FLAGS={FUSION_FLAG}: MJX now runs 10-100x slower on the CPU. Import ros_difftransfer "
            f"before any JAX computation, or export XLA_FLAGS={FUSION_FLAG}",
            RuntimeWarning,
            stacklevel=3,
        )
        return
    os.environ["XLA_FLAGS"] = " ".join([*flags, FUSION_FLAG])


_configure_xla()

__version__ = "0.1.0"
