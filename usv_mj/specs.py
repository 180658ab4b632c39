"""Typed, frozen, validated specs: what every kind of component is configured with.

A spec is a frozen, keyword-only dataclass whose fields carry their unit, their bounds and a
line of documentation in the field's metadata (:func:`field`). :func:`parse` turns a TOML table
into a spec, checking every key against the annotation and the bounds, and raises
:class:`SpecError` with the whole key path; building a spec directly in Python runs the same
checks (``__post_init__``), so no spec that exists is out of range::

    @spec
    class CircleSpec:
        radius: float = field(5.0, unit="m", gt=0, doc="radius of the circle")
        center: tuple[float, float] = field((0.0, 0.0), unit="m")

    parse(CircleSpec, {"radius": -1.0}, "vessels[0].reference")
    # SpecError: vessels[0].reference.radius = -1.0: expected a number > 0

Supported annotations: ``float`` (ints accepted, bools refused, finite unless ``allow_inf``),
``int``, ``bool``, ``str``, ``Literal[...]``, fixed tuples ``tuple[float, float, float]``,
variable tuples ``tuple[float, ...]`` (``min_len``/``max_len``), nested tuples (matrices), tables
by name ``dict[str, X]`` (kept as a read-only, hashable :class:`FrozenMap`), other spec classes,
``X | None``, and fields whose value is a spec of a registered family
(``field(family="references")``, see :mod:`usv_mj.registry`). A class may add cross-field checks
in a ``check(self)`` method that raises :class:`SpecError`.

Pure Python: imports neither numpy nor MuJoCo.
"""
from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, Literal, Union, get_args, get_origin

__all__ = ["SpecError", "FrozenMap", "field", "spec", "parse", "to_table", "describe", "MAX_ITEMS"]

MAX_ITEMS = 100_000  # longest list any spec field accepts (waypoints, offsets, ...)
# family name -> parse(value, where): filled by each usv_mj.registry.Registry as it is created.
FAMILIES: dict[str, Any] = {}
_NO_VALUE = object()
_REPR_LIMIT = 80


class SpecError(ValueError):
    """A spec value that is refused: ``path = value: expected ...`` (``path``: the whole key path)."""

    def __init__(self, key: str, value: Any, expected: str):
        self.key, self.value, self.expected = key, value, expected
        super().__init__(self._text())

    def _text(self) -> str:
        if self.value is _NO_VALUE:
            return f"{self.key}: {self.expected}" if self.key else self.expected
        return f"{self.key} = {short_repr(self.value)}: {self.expected}"

    def at(self, prefix: str) -> "SpecError":
        """The same error under ``prefix`` (``vessels[0].controller`` + ``k_s``)."""
        return SpecError(join(prefix, self.key), self.value, self.expected)

    @classmethod
    def missing(cls, key: str, expected: str) -> "SpecError":
        return cls(key, _NO_VALUE, expected)


class FrozenMap(Mapping):
    """A read-only, hashable table by name: the value of a ``dict[str, X]`` field."""

    def __init__(self, items=()):
        self._items = dict(items)

    def __getitem__(self, key):
        return self._items[key]

    def __iter__(self):
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(tuple(self._items.items()))

    def __repr__(self) -> str:
        return repr(self._items)


def short_repr(value: Any) -> str:
    try:
        text = repr(value)
    except RecursionError:
        text = f"<deeply nested {type(value).__name__}>"
    return text if len(text) <= _REPR_LIMIT else text[:_REPR_LIMIT - 5] + " ...]"


def join(prefix: str, key: str) -> str:
    if not prefix:
        return key
    if not key:
        return prefix
    return prefix + key if key.startswith("[") else f"{prefix}.{key}"


def field(default=dataclasses.MISSING, *, unit: str = "", doc: str = "", gt=None, ge=None, lt=None, le=None,
          odd: bool = False, min_len: int = 0, max_len: int = MAX_ITEMS, allow_inf: bool = False,
          family: str | None = None, default_factory=dataclasses.MISSING):
    """A spec field: its default, unit, one line of documentation and its bounds.

    ``gt/ge/lt/le`` bound a number (each element of a tuple of numbers); ``odd`` asks for an odd
    integer; ``min_len/max_len`` bound a variable-length tuple; ``family`` makes the value a spec
    of that registry family (a table with a ``kind``).
    """
    meta = dict(unit=unit, doc=doc, gt=gt, ge=ge, lt=lt, le=le, odd=odd, min_len=min_len, max_len=max_len,
                allow_inf=allow_inf, family=family)
    return dataclasses.field(default=default, default_factory=default_factory, metadata={"spec": meta})


def spec(cls=None, /):
    """Make ``cls`` a frozen, keyword-only dataclass whose construction checks every field."""
    def wrap(cls):
        if "__post_init__" in cls.__dict__:
            raise TypeError(f"{cls.__name__}: a spec checks itself in check(self), not __post_init__")
        cls.__post_init__ = _post_init
        return dataclasses.dataclass(frozen=True, kw_only=True)(cls)
    return wrap if cls is None else wrap(cls)


def _post_init(self) -> None:
    for f, hint in _fields(type(self)):
        value = getattr(self, f.name)
        if get_origin(hint) is Literal and value not in get_args(hint):
            raise SpecError(f.name, value, f"expected {describe(hint)}")
        if not (f.metadata.get("spec", {}).get("family") or _is_spec(hint)):
            _check_bounds(f.name, value, _meta(f), _innermost(hint))
    check = getattr(self, "check", None)
    if check is not None:
        check()


_PLAIN = dict(gt=None, ge=None, lt=None, le=None, odd=False, min_len=0, max_len=MAX_ITEMS, allow_inf=False,
              family=None, unit="", doc="")


def _meta(f) -> dict:
    return f.metadata.get("spec") or _PLAIN


def _fields(cls) -> list[tuple[dataclasses.Field, Any]]:
    cached = cls.__dict__.get("_spec_fields")
    if cached is None:
        hints = typing.get_type_hints(cls)
        cached = [(f, hints[f.name]) for f in dataclasses.fields(cls) if f.init]
        setattr(cls, "_spec_fields", cached)
    return cached


def _is_spec(hint) -> bool:
    return isinstance(hint, type) and getattr(hint, "__post_init__", None) is _post_init


def parse(cls, value: Any, where: str = "", *, ignore: tuple[str, ...] = ()):
    """``cls`` from a table: unknown keys, wrong types and out-of-range values raise
    :class:`SpecError` naming ``where.key``; keys in ``ignore`` (e.g. ``kind``) are skipped."""
    if not isinstance(value, dict):
        raise SpecError(where, value, "expected a table")
    fields = _fields(cls)
    names = [f.name for f, _ in fields]
    for key in value:
        if key not in names and key not in ignore:
            raise SpecError.missing(join(where, str(key)),
                                    f"unknown key; expected one of {', '.join(names) or '(none)'}")
    kwargs = {}
    for f, hint in fields:
        if f.name not in value:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise SpecError.missing(join(where, f.name), f"missing; expected {describe(hint, _meta(f))}")
            continue
        kwargs[f.name] = _convert(hint, value[f.name], join(where, f.name), _meta(f))
    try:
        return cls(**kwargs)
    except SpecError as exc:
        raise exc.at(where) from None


def _convert(hint, value, where: str, meta: dict):
    """``value`` checked against ``hint`` and converted (lists -> tuples, ints -> floats)."""
    if meta.get("family"):
        return FAMILIES[meta["family"]](value, where)
    origin, args = get_origin(hint), get_args(hint)
    if origin in (Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        if value is None and len(options) < len(args):
            return None
        errors = []
        for option in options:
            try:
                return _convert(option, value, where, meta)
            except SpecError as exc:
                errors.append(exc)
        raise errors[0] if len(errors) == 1 else SpecError(where, value, f"expected {describe(hint, meta)}")
    if origin is Literal:
        if value in args and type(value) in {type(a) for a in args}:
            return value
        raise SpecError(where, value, f"expected one of {', '.join(repr(a) for a in args)}")
    if origin is tuple:
        return _tuple(args, value, where, meta)
    if origin is dict:
        if not (isinstance(value, dict) and all(isinstance(k, str) for k in value)
                and meta["min_len"] <= len(value) <= meta["max_len"]):
            raise SpecError(where, value, f"expected {describe(hint, meta)}")
        inner = dict(meta, min_len=0, max_len=MAX_ITEMS)
        return FrozenMap((k, _convert(args[1], v, join(where, k), inner)) for k, v in value.items())
    if _is_spec(hint):
        return parse(hint, value, where)
    return _scalar(hint, value, where, meta)


def _tuple(args, value, where, meta):
    if not isinstance(value, (list, tuple)):
        raise SpecError(where, value, f"expected {describe(tuple[args], meta)}")
    if len(args) == 2 and args[1] is Ellipsis:
        if not meta["min_len"] <= len(value) <= meta["max_len"]:
            raise SpecError(where, value, f"expected {describe(tuple[args], meta)}")
        kinds = [args[0]] * len(value)
    else:
        if len(value) != len(args):
            raise SpecError(where, value, f"expected {describe(tuple[args], meta)}")
        kinds = args
    inner = dict(meta, min_len=0, max_len=MAX_ITEMS)
    return tuple(_convert(k, v, f"{where}[{i}]", inner) for i, (k, v) in enumerate(zip(kinds, value)))


def _scalar(hint, value, where, meta):
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SpecError(where, value, f"expected {describe(float, meta)}")
        if not meta["allow_inf"] and not math.isfinite(value) or math.isnan(value):
            raise SpecError(where, value, f"expected {describe(float, meta)}")
        _check_bounds(where, value, meta, float)  # the value as written, in the message
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SpecError(where, value, f"expected {describe(int, meta)}")
        _check_bounds(where, value, meta, int)
        return value
    if hint is bool or hint is str:
        if not isinstance(value, hint):
            raise SpecError(where, value, f"expected {describe(hint, meta)}")
        return value
    if hint is Any:
        return value
    raise TypeError(f"{where}: unsupported spec annotation {hint!r}")


def _innermost(hint):
    """The scalar type inside ``X | None`` and (nested) tuples: what a bound applies to."""
    while get_origin(hint) in (Union, types.UnionType, tuple, dict):
        args = get_args(hint)[1:] if get_origin(hint) is dict else get_args(hint)
        hint = next(a for a in args if a is not type(None) and a is not Ellipsis)
    return hint


def _check_bounds(name: str, value, meta: dict, scalar=float) -> None:
    """Bounds of ``meta`` on a number or on every number of a (nested) tuple."""
    if isinstance(value, tuple):
        if not meta["min_len"] <= len(value) <= meta["max_len"]:
            raise SpecError(name, value, f"expected {_length(meta)} items")
        inner = dict(meta, min_len=0, max_len=MAX_ITEMS)
        for i, v in enumerate(value):
            _check_bounds(f"{name}[{i}]", v, inner, scalar)
        return
    if isinstance(value, Mapping):
        inner = dict(meta, min_len=0, max_len=MAX_ITEMS)
        for k, v in value.items():
            _check_bounds(join(name, str(k)), v, inner, scalar)
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return
    bad = (math.isnan(value) or (not meta["allow_inf"] and math.isinf(value))
           or (meta["gt"] is not None and not value > meta["gt"]) or (meta["ge"] is not None and not value >= meta["ge"])
           or (meta["lt"] is not None and not value < meta["lt"]) or (meta["le"] is not None and not value <= meta["le"])
           or (meta["odd"] and not (isinstance(value, int) and value % 2 == 1)))
    if bad:
        raise SpecError(name, value, f"expected {describe(scalar if scalar in (int, float) else type(value), meta)}")


def _length(meta) -> str:
    lo, hi = meta["min_len"], meta["max_len"]
    return f"{lo} to {hi}" if hi < MAX_ITEMS else f"at least {lo}"


def describe(hint, meta: dict | None = None) -> str:
    """What a field expects, in words: ``a number > 0``, ``a list of 3 numbers``, ..."""
    meta = _PLAIN if meta is None else meta
    if meta.get("family"):
        return f"a table with a 'kind' (a {meta['family'][:-1]})"
    origin, args = get_origin(hint), get_args(hint)
    if origin is dict:
        return f"a table of {_plural(args[1], dict(meta, min_len=0, max_len=MAX_ITEMS))} by name"
    if origin in (Union, types.UnionType):
        return " or ".join("none" if a is type(None) else describe(a, meta) for a in args)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            count = _length(meta) if (meta["min_len"] or meta["max_len"] < MAX_ITEMS) else "any number of"
            return f"a list of {count} {_plural(args[0], meta)}"
        if len(set(args)) == 1:
            return f"a list of {len(args)} {_plural(args[0], meta)}"
        return "a list of " + ", ".join(describe(a, meta) for a in args)
    if _is_spec(hint):
        return "a table"
    bounds = [f"{op} {meta[k]:g}" for k, op in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))
              if meta.get(k) is not None]
    if hint is int:
        word = "an odd integer" if meta.get("odd") else "an integer"
    elif hint is float:
        word = "a number" if meta.get("allow_inf") or bounds else "a finite number"
    elif hint is bool:
        return "true or false"
    elif hint is str:
        return "a string"
    else:
        word = getattr(hint, "__name__", str(hint))
    return f"{word} {' and '.join(bounds)}" if bounds else word


def _plural(hint, meta) -> str:
    text = describe(hint, meta)
    for single, many in (("a finite number", "finite numbers"), ("a number", "numbers"),
                         ("an integer", "integers"), ("an odd integer", "odd integers"), ("a string", "strings"),
                         ("a table", "tables"), ("a list of", "lists of")):
        if text.startswith(single):
            return many + text[len(single):]
    return text


def to_table(value) -> Any:
    """A spec (or nested specs, tuples) as plain TOML/JSON data; a spec of a family keeps its ``kind``."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {"kind": value.kind} if isinstance(getattr(type(value), "kind", None), str) else {}
        out.update({f.name: to_table(getattr(value, f.name)) for f in dataclasses.fields(value) if f.init})
        return out
    if isinstance(value, tuple):
        return [to_table(v) for v in value]
    if isinstance(value, Mapping):
        return {k: to_table(v) for k, v in value.items()}
    return value
