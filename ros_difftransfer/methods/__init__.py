"""The transfer methods, one module each, behind one signature (see :mod:`.registry`).

Importing this package registers them all; ``get_method(name)`` refuses an unknown name and
lists the known ones. DEFAULT_METHOD is what a request without a method runs.
"""

from ros_difftransfer.methods.registry import Method, Problem, get_method, method_names, register

from ros_difftransfer.methods import diff_transfer  # noqa: F401, E402  (the default, registered first)
from ros_difftransfer.methods import algorithm2, direct, dmp, linear, maml, sampling_peers  # noqa: F401, E402

DEFAULT_METHOD = "diff-transfer"

__all__ = ["DEFAULT_METHOD", "Method", "Problem", "get_method", "method_names", "register"]
