"""Diff-Transfer: transfer a manipulation skill to a new object pose by differentiable physics.

The package root sets the process-wide JAX settings that every part depends on before JAX is
imported anywhere: float64 (float32 gives NaN gradients through MJX's line search) and the
CPU compiler flag that makes MJX scenes 50-100x faster on CPUs.
"""

import os

if "jax" not in __import__("sys").modules:
    os.environ.setdefault("JAX_ENABLE_X64", "1")
    _flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_use_fusion_emitters" not in _flags:
        os.environ["XLA_FLAGS"] = (_flags + " --xla_cpu_use_fusion_emitters=false").strip()

__version__ = "0.1.0"
