"""What a run's numbers depend on besides its seed: the host, its CPU and cores, the JAX backend and device.

One description, recorded with every protocol run, benchmark and MAML checkpoint.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

import jax


def cpu_model() -> str:
    """The host CPU's model name (a VM's host name says nothing of its CPU, which may change)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict[str, Any]:
    """What a run's numbers depend on besides its seed: host, CPU, cores, JAX backend and device."""
    device = jax.devices()[0]
    return {
        "host": platform.node(),
        "cpu": cpu_model(),
        "cpus": os.cpu_count(),
        "backend": jax.default_backend(),
        "device": getattr(device, "device_kind", str(device)),
        "jax": jax.__version__,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
    }


def in_words(info: dict[str, Any]) -> str:
    """A `machine()` record as one line: CPU, cores and JAX's backend and device."""
    return f"{info['cpu']}, {info['cpus']} cores, JAX {info['jax']} on {info['backend']} ({info['device']})"
