"""Compiling rover_model's kernels with numba, and the switch back to the numpy reference.

The exact-contact posture solve (:mod:`rover_model.contact_kernel`) and the torque distribution
(:mod:`rover_model.statics_kernel`) are plain Python functions written for numba. :func:`compile_kernel` compiles a
module's list of them, callees first, into numba's on-disk cache (``__pycache__`` beside the module;
``scripts/setup.sh`` builds it once, a process then loads it in about a second), or returns None, so that the
callers take the numpy reference, when ``ROVER_MODEL_COMPILED=0`` is set or numba is missing or fails (with a
warning).
"""

from __future__ import annotations

import os
import warnings

__all__ = ["ENABLED", "compile_kernel"]

#: Whether rover_model uses its compiled kernels (False: the numpy reference); ``ROVER_MODEL_COMPILED=0`` in the
#: environment sets it to False.
ENABLED = os.environ.get("ROVER_MODEL_COMPILED", "1") != "0"


def compile_kernel(namespace: dict, functions, entry: str, warm_up, what: str, **options):
    """The numba-compiled ``namespace[entry]``, or None (see the module docstring).

    Parameters
    ----------
    namespace : dict
        The kernel module's globals; each name of ``functions`` is replaced by its compiled dispatcher (callers
        look their callees up there when they are compiled), or restored to the Python function on failure.
    functions : sequence of str
        The kernel's functions, callees first.
    entry : str
        The function returned.
    warm_up : callable
        Called with the compiled entry: compiles (or loads) it for the argument types its callers pass.
    what : str
        The kernel's name in the warning.
    **options
        Further ``numba.njit`` options.
    """
    if not ENABLED:
        return None
    try:
        import numba

        for name in functions:
            if not hasattr(namespace[name], "py_func"):
                namespace[name] = numba.njit(cache=True, nogil=True, **options)(namespace[name])
        kernel = namespace[entry]
        warm_up(kernel)
        return kernel
    except Exception as error:                     # numba missing or failing: the reference is used
        warnings.warn(f"rover_model: {what} is not available ({error!r}); using the numpy reference",
                      RuntimeWarning, stacklevel=3)
        for name in functions:
            if hasattr(namespace[name], "py_func"):
                namespace[name] = namespace[name].py_func
        return None
