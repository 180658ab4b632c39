"""numba's start without importing ``scipy.linalg``: its BLAS check made by file, not by import.

The first compiled function a process loads (even from numba's on-disk cache) starts numba's CPU
target context, which imports every implementation module; one of them, ``numba.np.arraymath``,
checks at import whether a BLAS is there by importing ``scipy.linalg.cython_blas``, i.e. all of
``scipy.linalg`` (~0.17 s of CPU here, a sixth of a cold 1 s ``usv-mj run``), although no
usv_mj kernel calls numba's BLAS (``np.dot``, ``@``, ``np.linalg``).

:func:`blas_check_by_file` makes that one check find the module's file instead of running it:
while numba's implementation modules are imported, ``numba.np.linalg.ensure_blas`` is a probe
that raises the same ``ImportError`` when ``scipy.linalg.cython_blas`` is not installed and runs
numba's own LP64/ILP64 check (``_check_lapack_int_width``, which reads ``scipy.__config__``)
when it is, so ``numba.np.arraymath._HAVE_BLAS`` comes out as numba's own check would say.
Numba's function is put back in both modules when the block ends; the BLAS kernels call it again
when they are compiled, and their code loads ``cython_blas`` at run time as always.

Guarded: nothing is changed unless ``numba.np.arraymath`` is not imported yet and
``numba.np.linalg`` has ``ensure_blas`` and ``_check_lapack_int_width`` (numba 0.68 has both;
the check by import is older). A numba that stops checking at import runs the block unchanged.
``tests/test_numba_start.py`` checks the result against numba's own check in a fresh process,
that ``scipy.linalg`` stays unimported, that numba's function is back, and that a kernel
using ``np.dot`` still compiles and matches numpy.
"""
from __future__ import annotations

import contextlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys

__all__ = ["blas_check_by_file", "probe_blas"]


def probe_blas() -> None:
    """``numba.np.linalg.ensure_blas`` without executing ``scipy.linalg``: ImportError if
    ``scipy.linalg.cython_blas`` is not installed, else numba's LP64/ILP64 check."""
    from numba.np import linalg
    try:
        package = importlib.util.find_spec("scipy.linalg")  # imports scipy (numba has), not scipy.linalg
    except ImportError:
        package = None
    found = package is not None and package.submodule_search_locations is not None and \
        importlib.machinery.PathFinder.find_spec("scipy.linalg.cython_blas", package.submodule_search_locations)
    if not found:
        raise ImportError("scipy 0.16+ is required for linear algebra")
    linalg._check_lapack_int_width()


class _AfterImport:
    """A meta-path finder that runs ``then(module)`` right after ``name`` is executed, wherever
    numba imports it (numba's own import order is kept)."""

    def __init__(self, name: str, then):
        self.name, self.then = name, then

    def find_spec(self, name, path=None, target=None):
        if name != self.name:
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or not hasattr(spec.loader, "exec_module"):
            return spec
        loader, then = spec.loader, self.then

        class Loader(importlib.abc.Loader):
            def create_module(self, spec):
                return loader.create_module(spec)

            def exec_module(self, module):
                loader.exec_module(module)
                then(module)
        spec.loader = Loader()
        return spec


def _usable(linalg) -> bool:
    return callable(getattr(linalg, "ensure_blas", None)) and callable(getattr(linalg, "_check_lapack_int_width", None))


@contextlib.contextmanager
def blas_check_by_file():
    """Within the block, numba's import-time BLAS check is :func:`probe_blas` (see the module).
    ``numba.np.linalg`` is patched as numba itself imports it (numba's import order is kept)."""
    if "numba.np.arraymath" in sys.modules:
        yield
        return
    saved = {}

    def patch(linalg) -> None:
        if _usable(linalg) and "ensure_blas" not in saved:
            saved["ensure_blas"] = linalg.ensure_blas
            linalg.ensure_blas = probe_blas
    finder = None
    if "numba.np.linalg" in sys.modules:
        patch(sys.modules["numba.np.linalg"])
    else:
        finder = _AfterImport("numba.np.linalg", patch)
        sys.meta_path.insert(0, finder)
    try:
        yield
    finally:
        if finder is not None:
            sys.meta_path.remove(finder)
        if saved:
            original = saved["ensure_blas"]
            sys.modules["numba.np.linalg"].ensure_blas = original
            arraymath = sys.modules.get("numba.np.arraymath")
            if arraymath is not None and getattr(arraymath, "ensure_blas", None) is probe_blas:
                arraymath.ensure_blas = original
