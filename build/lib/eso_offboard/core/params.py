"""Declared ranges for parameter dataclasses, checked in one place.

Parameter dataclasses (``ESOParams``, ``ControllerParams``, the config sections) declare their
valid ranges in field metadata with :func:`bounded`; :func:`check_params` walks a dataclass and
raises :class:`ParamError` naming the field and the reason. The core classes call it on
construction, and the YAML loader (``eso_offboard.config``) calls it at load so that a bad value
is refused with the file and the dotted key. Pure: no I/O.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any


class ParamError(ValueError):
    """A parameter is out of range. ``key`` is the dotted field path, ``reason`` the message."""

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"{key}: {reason}" if key else reason)
        self.key = key
        self.reason = reason


def bounded(
    default: Any = dataclasses.MISSING,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: tuple[Any, ...] | None = None,
    default_factory: Callable[[], Any] | Any = dataclasses.MISSING,
    doc: str = "",
) -> Any:
    """A dataclass field with a declared range (applied element-wise to tuples and lists)."""
    meta = {"gt": gt, "ge": ge, "lt": lt, "le": le, "choices": choices, "doc": doc}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _fmt(x: float) -> str:
    return f"{x:g}"


def _check_value(name: str, value: Any, meta: dict[str, Any]) -> str | None:
    """The reason ``value`` violates ``meta``, or None."""
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        return f"must be one of {', '.join(map(str, choices))}, got {value!r}"
    if isinstance(value, (tuple, list)):
        for i, item in enumerate(value):
            reason = _check_value(f"{name}[{i}]", item, meta)
            if reason:
                return f"element {i}: {reason}"
        return None
    if value is None or isinstance(value, (bool, str)) or not isinstance(value, (int, float)):
        return None
    gt, ge, lt, le = meta.get("gt"), meta.get("ge"), meta.get("lt"), meta.get("le")
    if gt is None and ge is None and lt is None and le is None:
        return None if math.isfinite(value) else f"must be finite, got {value!r}"
    lo = f"{_fmt(gt)} < " if gt is not None else (f"{_fmt(ge)} <= " if ge is not None else "")
    hi = f" < {_fmt(lt)}" if lt is not None else (f" <= {_fmt(le)}" if le is not None else "")
    ok = math.isfinite(value)
    if ok and gt is not None and not value > gt:
        ok = False
    if ok and ge is not None and not value >= ge:
        ok = False
    if ok and lt is not None and not value < lt:
        ok = False
    if ok and le is not None and not value <= le:
        ok = False
    return None if ok else f"must satisfy {lo}{name}{hi}, got {value!r}"


def check_params(obj: Any, prefix: str = "") -> None:
    """Check every declared range of dataclass ``obj`` (recursing into nested dataclasses).

    Also calls ``obj._check()`` if defined (cross-field rules), which raises ``ParamError``
    with a key relative to ``obj``.
    """
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            check_params(value, key + ".")
            continue
        reason = _check_value(f.name, value, dict(f.metadata)) if f.metadata else None
        if reason:
            raise ParamError(key, reason)
    extra = getattr(obj, "_check", None)
    if extra is not None:
        try:
            extra()
        except ParamError as err:
            raise ParamError(f"{prefix}{err.key}", err.reason) from None
