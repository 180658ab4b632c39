"""The compiled loops cached on disk, one specialization per (observer kernel, controller kernel).

numba does not cache a function that takes other jitted functions as arguments (a dispatcher's
type is the dispatcher itself), so :func:`usv_mj.fastloop.control_block` and
:func:`usv_mj.fastloop_plant.plant_block` would be compiled anew in every process (7-12 s). Here
each is written out, once per kernel pair, as a small module whose two kernels are imported
globals and whose signature takes only their states; that module is compiled with
``cache=True``, so a second process loads the machine code from numba's cache. The module's name
hashes the loop's source, the kernels' names and the source files of every module involved (the
loops, the plant kernels, the laws' modules) and numba's version: editing any of them gives a new
module, never stale code. Loops of kernels that cannot be imported by name are compiled
in-process as before (:func:`specialized` returns None).
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import os
import sys
from pathlib import Path

import numba

_LOADED: dict[str, object] = {}
_BOUND: dict[tuple, object] = {}  # (loop, observer kernel, controller kernel) -> specialized loop or None


def cache_dir() -> Path:
    """Where the generated modules go: ``$USV_MJ_CACHE/fastloop``, else ``$XDG_CACHE_HOME/usv_mj/fastloop``
    (``~/.cache``); the same root as the generated vessel MJCF (:func:`usv_mj.vessel_mjcf.cache_root`)."""
    root = os.environ.get("USV_MJ_CACHE") or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "usv_mj"
    return Path(root) / "fastloop"


def _importable(kernel) -> bool:
    func = getattr(kernel, "py_func", None)
    module = sys.modules.get(getattr(func, "__module__", ""), None)
    return func is not None and getattr(module, func.__name__, None) is kernel and "<" not in func.__qualname__


def _source(loop) -> str:
    """The loop's source with the two kernels as the generated module's globals."""
    text = inspect.getsource(loop.py_func)
    body = text[text.index("def "):]
    body = body.replace("obs_kernel, obs_state, ctl_kernel, ctl_state", "obs_state, ctl_state", 1)
    if "obs_kernel(" not in body or "ctl_kernel(" not in body:
        raise ValueError(f"{loop.__name__}: expected calls obs_kernel(...) and ctl_kernel(...)")
    return body.replace("obs_kernel(", "_OBS_KERNEL(").replace("ctl_kernel(", "_CTL_KERNEL(")


def specialized(loop, obs_kernel, ctl_kernel):
    """``loop`` with the kernels bound, disk-cached; call it without the two kernel arguments.
    None if a kernel is not importable by its module and name."""
    key = (loop, obs_kernel, ctl_kernel)
    if key not in _BOUND:
        _BOUND[key] = _specialize(loop, ((obs_kernel, ctl_kernel),), grouped=False)
    return _BOUND[key]


def specialized_groups(loop, pairs):
    """``loop`` for several groups of vessels: its two kernel calls become one call of a generated
    ``_LAWS(eta, nu, tau_applied, ref, dt, delta_hat, tau, laws)`` that, per group g (``pairs[g]`` =
    (observer kernel, controller kernel); ``laws[g]`` = :func:`usv_mj.fastloop_plant.group_laws`'s
    tuple), gathers the group's rows, runs its observer, scatters Delta_hat, runs its controller
    and scatters tau, as the Python loop does; call it with ``laws`` in place of the kernel
    arguments. None if a kernel is not importable."""
    key = (loop, *pairs)
    if key not in _BOUND:
        _BOUND[key] = _specialize(loop, tuple(pairs), grouped=True)
    return _BOUND[key]


def _laws_source(count: int) -> str:
    lines = ["@numba.njit", "def _LAWS(eta, nu, tau_applied, ref, dt, delta_hat, tau, laws):"]
    for g in range(count):
        lines += [f"    g{g} = laws[{g}]", f"    gather_group(g{g}, eta, nu, tau_applied, ref)",
                  f"    _OBS_{g}(g{g}[1], g{g}[2], g{g}[3], dt, g{g}[5], *g{g}[7])",
                  f"    scatter_rows(g{g}[0], g{g}[5], delta_hat)",
                  f"    _CTL_{g}(g{g}[1], g{g}[2], g{g}[4], g{g}[5], dt, g{g}[6], *g{g}[8])",
                  f"    scatter_rows(g{g}[0], g{g}[6], tau)"]
    return "\n".join(lines) + "\n\n\n"


def _specialize(loop, pairs, grouped):
    if not all(_importable(k) for pair in pairs for k in pair):
        return None
    funcs = [(o.py_func, c.py_func) for o, c in pairs]
    modules = {loop.py_func.__module__, "usv_mj.fastloop", "usv_mj.fastloop_kernels", "usv_mj.fastloop_plant",
               "usv_mj.coupling", "usv_mj.fastloop_guidance", "usv_mj.fastloop_borrow", "usv_mj.fastloop_contacts"} | {f.__module__ for pair in funcs for f in pair}
    try:
        body = _source(loop)
    except (OSError, TypeError, ValueError):  # no source to read (e.g. edited under a running process)
        return None
    names = ([("_OBS_KERNEL", funcs[0][0]), ("_CTL_KERNEL", funcs[0][1])] if not grouped else
             [(f"_{role}_{g}", f) for g, pair in enumerate(funcs) for role, f in zip(("OBS", "CTL"), pair)])
    laws = ""
    if grouped:
        if "_OBS_KERNEL(eta, nu, tau_applied, dt, delta_hat, *obs_state)" not in body:
            return None
        body = body.replace("_OBS_KERNEL(eta, nu, tau_applied, dt, delta_hat, *obs_state)",
                            "_LAWS(eta, nu, tau_applied, ref_table[ref_row + j], dt, delta_hat, tau, laws)")
        body = body.replace("            _CTL_KERNEL(eta, nu, ref_table[ref_row + j], delta_hat, dt, tau, *ctl_state)\n", "")
        body = body.replace("obs_state, ctl_state", "laws", 1)
        body = body.replace("obs_state, ctl_state = borrowed((obs_state, ctl_state))", "laws = borrowed(laws)", 1)
        laws = _laws_source(len(funcs))
    digest = hashlib.sha256(numba.__version__.encode() + body.encode() + laws.encode())
    for name in sorted(modules):
        digest.update(name.encode() + Path(importlib.import_module(name).__file__).read_bytes())
    digest.update(" ".join(f"{alias}={f.__module__}.{f.__name__}" for alias, f in names).encode())
    key = f"usv_mj_fastloop_{loop.__name__}_{digest.hexdigest()[:20]}"
    if key in _LOADED:
        return _LOADED[key]
    imports = "".join(f"from {f.__module__} import {f.__name__} as {alias}\n" for alias, f in names)
    text = (f'"""Generated by usv_mj.fastloop_cache: {loop.__name__} with '
            f'{", ".join(f"{f.__module__}.{f.__name__}" for _, f in names)}."""\n'
            f"import numba\nimport {loop.py_func.__module__} as _loop_module\n{imports}"
            f"globals().update({{k: v for k, v in vars(_loop_module).items() if not k.startswith('__')}})\n\n\n"
            f"{laws}@numba.njit(cache=True, nogil=True)\n{body}")
    return _load(key, text, loop.__name__)


def _load(key: str, text: str, name: str):
    folder = cache_dir()
    path = folder / f"{key}.py"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if not path.exists() or path.read_text() != text:
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(text)
            tmp.replace(path)
    except OSError:
        return None  # no writable cache: compile in-process
    spec = importlib.util.spec_from_file_location(key, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[key] = module  # numba's cache finds the function's module by name
    spec.loader.exec_module(module)
    _LOADED[key] = getattr(module, name)
    return _LOADED[key]
