"""The closed sets a config field may take, as ``Literal`` types: a type checker flags a typo where it is
typed, and ``check_choice`` flags it at run time with the field's name and the allowed values
(``check_fields`` does the same for the keys of a config file's table).

Tests hold each set equal to the registry it names (policies, presets, tasks, rules), so they cannot drift.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Literal, get_args

Method = Literal["act", "conceptact", "conceptact-heads", "lav-act"]
Preset = Literal["paper", "cpu"]
TaskName = Literal["sorting", "ordering"]
Rule = Literal["prose", "formula", "default"]  # sorting's two variants; ordering has one rule set, "default"
Split = Literal["train", "eval", "all"]


def check_choice(where: str, value: Any, choices: Any, optional: bool = False) -> None:
    """Raise ``ValueError`` naming ``where`` unless ``value`` is one of the ``Literal`` type ``choices``."""
    if optional and value is None:
        return
    allowed = get_args(choices)
    if value not in allowed:
        raise ValueError(f"{where}={value!r}: expected one of {list(allowed)}" + (" or None" if optional else ""))


MAX_NOISE_DEG = 10.0  # demonstrator noise (collect --noise): beyond a few degrees the demonstrator fails


def check_noise(where: str, value: Any) -> float:
    """Demonstrator noise in degrees as a float, or ``ValueError`` naming ``where`` (``"--noise "``,
    ``"sweep [data] noise="``) unless it is a number between 0 (off) and ``MAX_NOISE_DEG``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= MAX_NOISE_DEG:
        raise ValueError(f"{where}{value!r}: expected degrees between 0 (off) and {MAX_NOISE_DEG:g}")
    return float(value)


def check_fields(where: str, data: Any, cls: type, what: str = "field") -> None:
    """Raise ``ValueError`` naming ``where`` and every key of ``data`` that is not a field of dataclass ``cls``."""
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"{where}: unknown {what}(s) {unknown}; known: {sorted(known)}")


def check_overrides(where: str, overrides: dict[str, Any], cls: type, what: str = "field") -> None:
    """Raise ``ValueError`` in one line for the first override that names no field of dataclass ``cls`` (with
    the closest field names) or whose value does not fit the field's annotated type (``where.FIELD=VALUE``).
    """
    import difflib
    import typing

    hints = typing.get_type_hints(cls)
    known = [f.name for f in dataclasses.fields(cls)]
    for name, value in overrides.items():
        if name not in known:
            close = difflib.get_close_matches(name, known, n=3, cutoff=0.6)
            hint = f"; did you mean {' or '.join(close)}?" if close else f"; {what}s: {', '.join(sorted(known))}"
            raise ValueError(f"{where}.{name}: no such {what} of {cls.__name__}{hint}")
        expected = hints.get(name, Any)
        if not _fits(value, expected):
            raise ValueError(f"{where}.{name}={value!r}: expected {_describe(expected)}")


def check_literal_fields(config: Any) -> None:
    """Raise ``ValueError`` (``Class.FIELD=VALUE: expected one of …``) for the first field of dataclass instance
    ``config`` annotated with a ``Literal`` (or an optional one) whose value is not among its choices, so that a
    config's closed sets are checked where they are declared, once for every field.
    """
    for name, hint in _literal_hints(type(config)).items():
        value = getattr(config, name)
        if not _fits(value, hint):
            raise ValueError(f"{type(config).__name__}.{name}={value!r}: expected {_describe(hint)}")


@functools.cache
def _literal_hints(cls: type) -> dict[str, Any]:
    import types
    import typing

    def literal(hint: Any) -> bool:
        origin = typing.get_origin(hint)
        if origin in (typing.Union, types.UnionType):
            return any(literal(a) for a in typing.get_args(hint))
        return origin is Literal

    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls) if literal(hints.get(f.name))}


def _fits(value: Any, hint: Any) -> bool:
    """Whether ``value`` (as JSON or a CLI parses it) fits the annotation ``hint``; unknown kinds pass."""
    import types
    import typing

    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any or isinstance(hint, typing.TypeVar):
        return True
    if origin in (typing.Union, types.UnionType):
        return any(_fits(value, a) for a in args)
    if origin is Literal:
        return value in args
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    if origin in (tuple, list) or hint in (tuple, list):
        if not isinstance(value, (list, tuple)):
            return False
        if origin is tuple and args and args[-1] is not Ellipsis:
            return len(value) == len(args) and all(_fits(v, a) for v, a in zip(value, args))
        return not args or all(_fits(v, args[0]) for v in value)
    if origin is dict or hint is dict:
        return isinstance(value, dict)
    return True


def _describe(hint: Any) -> str:
    import types
    import typing

    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in args)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    names = {bool: "true or false", int: "a whole number", float: "a number", str: "a string", type(None): "null"}
    if hint in names:
        return names[hint]
    if origin in (tuple, list):
        inner = ", ".join(_describe(a) for a in args if a is not Ellipsis)
        return f"a list ({inner})" if inner else "a list"
    return getattr(hint, "__name__", str(hint))
