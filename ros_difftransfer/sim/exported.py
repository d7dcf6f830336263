"""Jitted functions whose traced form is kept on disk (``jax.export``), beside the compilation cache.

Before its first gradient a fresh process pays for tracing MJX's step through the rollout's scan
and its transpose, lowering the result, and loading the executable from the persistent
compilation cache (Open Drawer's value_and_grad on the 2-core VM: 10.6 s, 1.8 s and 4.6 s). The
cache saves only the last; an exported module saves the first two: a later process reads it in
milliseconds and lowers it in a quarter of a second, then the cache supplies the executable.

One file per function and argument signature, named by a key that the caller derives from
everything the trace depends on (code, versions, model, task); a stale or unreadable file is
rebuilt, never trusted, so a corrupt file costs one warning and one trace.
"""

from __future__ import annotations

import hashlib
import os
import threading
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import jax

#: Bump when the file layout changes.
FORMAT = 1


def signature(args: Sequence[Any]) -> tuple[tuple[tuple[int, ...], str], ...]:
    """The (shape, dtype) of every argument: one exported module (and executable) per signature."""
    return tuple((tuple(jax.numpy.shape(a)), str(jax.numpy.result_type(a))) for a in args)


class Exported:
    """`jax.jit(fn)` whose traced form per argument signature is read from, or written to, `directory`
    (None: a plain jit, nothing on disk)."""

    def __init__(self, fn: Callable[..., Any], name: str, key: str, directory: Path | None) -> None:
        self.name, self.key, self.directory = name, key, directory
        self._jit = jax.jit(fn)
        self._by_signature: dict[tuple, Callable[..., Any]] = {}
        self._lock = threading.Lock()

    def __call__(self, *args: Any) -> Any:
        return self.function(args)(*args)

    def function(self, args: Sequence[Any]) -> Callable[..., Any]:
        """The jitted callable for these arguments' signature (reading or writing its file once)."""
        sig = signature(args)
        found = self._by_signature.get(sig)
        if found is not None:
            return found
        with self._lock:
            if sig not in self._by_signature:
                self._by_signature[sig] = self._load(sig)
            return self._by_signature[sig]

    def path(self, sig: tuple) -> Path | None:
        """The file of signature `sig` (None without a directory)."""
        if self.directory is None:
            return None
        digest = hashlib.sha256(repr((FORMAT, self.key, jax.default_backend(), sig)).encode()).hexdigest()[:24]
        return self.directory / f"{self.name}-{digest}.jaxexport"

    def _load(self, sig: tuple) -> Callable[..., Any]:
        path = self.path(sig)
        if path is None:
            return self._jit
        if path.exists():
            try:
                return jax.jit(jax.export.deserialize(bytearray(path.read_bytes())).call)
            except Exception as exc:  # noqa: BLE001 - any unreadable file is rebuilt
                warnings.warn(
                    f"ros_difftransfer: rebuilding the traced {self.name} ({path}): {type(exc).__name__}: {exc}",
                    RuntimeWarning,
                    stacklevel=4,
                )
        specs = [jax.ShapeDtypeStruct(shape, dtype) for shape, dtype in sig]
        exported = jax.export.export(self._jit)(*specs)
        try:
            blob = exported.serialize()
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.{threading.get_ident()}.tmp")
            tmp.write_bytes(blob)
            os.replace(tmp, path)
        except (OSError, ImportError) as exc:  # a read-only cache, or no flatbuffers: traced each process
            warnings.warn(
                f"ros_difftransfer: could not keep the traced {self.name} in {path.parent}: {exc}",
                RuntimeWarning,
                stacklevel=4,
            )
        return jax.jit(exported.call)

    def cache_size(self) -> int:
        """How many executables this function holds over all its signatures."""
        return sum(f._cache_size() for f in self._by_signature.values())
