"""The transfer methods, one module each, behind one signature and one table (see :mod:`.registry`)."""

from ros_difftransfer.methods.registry import DEFAULT_METHOD, METHODS, Method, Problem, get_method, method_names

__all__ = ["DEFAULT_METHOD", "METHODS", "Method", "Problem", "get_method", "method_names"]
