"""usv_mj.numba_start: numba's start without importing scipy.linalg gives numba's own BLAS check."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from usv_mj import numba_start

ROOT = Path(__file__).resolve().parents[1]

_PATCHED = """
import json, sys
import numpy as np
import usv_mj.coupling  # numba starts here (its first load), within blas_check_by_file
import numba
from numba.np import arraymath, linalg
scipy_linalg_at_start = "scipy.linalg" in sys.modules
restored = linalg.ensure_blas.__module__ == "numba.np.linalg" and arraymath.ensure_blas is linalg.ensure_blas

@numba.njit
def dot(a, b):
    return np.dot(a, b)

a = np.arange(12.0).reshape(3, 4)
b = np.arange(8.0).reshape(4, 2) - 3.0
print(json.dumps({"scipy_linalg_at_start": scipy_linalg_at_start, "restored": restored,
                  "have_blas": arraymath._HAVE_BLAS, "dot_equal": bool(np.array_equal(dot(a, b), a @ b))}))
"""
_NUMBA_OWN = "import numba.np.arraymath as m; print(m._HAVE_BLAS)"


def _python(code: str) -> str:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)}
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
                          cwd=ROOT).stdout.strip().splitlines()[-1]


def test_numba_starts_without_scipy_linalg_and_keeps_its_blas():
    got = json.loads(_python(_PATCHED))
    assert got["scipy_linalg_at_start"] is False  # the cut: scipy.linalg is not imported by numba's start
    assert got["restored"] is True  # numba's own ensure_blas is back in both modules
    assert got["have_blas"] is (_python(_NUMBA_OWN) == "True")  # what numba's own check says
    assert got["have_blas"] is True  # scipy is a dependency: BLAS is there
    assert got["dot_equal"] is True  # a BLAS kernel compiles after the start and computes a @ b exactly


def test_the_probe_finds_cython_blas_and_runs_numbas_width_check(monkeypatch):
    from numba.np import linalg
    calls = []
    monkeypatch.setattr(linalg, "_check_lapack_int_width", lambda: calls.append(1))
    numba_start.probe_blas()
    assert calls == [1]


def test_the_probe_raises_numbas_import_error_without_cython_blas(monkeypatch):
    import importlib.machinery
    monkeypatch.setattr(importlib.machinery.PathFinder, "find_spec", classmethod(lambda cls, *a, **k: None))
    with pytest.raises(ImportError, match="scipy 0.16\\+ is required"):
        numba_start.probe_blas()


def test_nothing_changes_once_numba_has_started():
    from numba.np import arraymath, linalg  # started in this process (pytest imported the kernels)
    before = linalg.ensure_blas
    with numba_start.blas_check_by_file():
        assert linalg.ensure_blas is before and arraymath.ensure_blas is before
    assert linalg.ensure_blas is before
    assert not any(isinstance(f, numba_start._AfterImport) for f in sys.meta_path)

