"""Config dataclass fields declare their type and range once; untyped values (``--set lr=abc``) are checked against
them before any work starts.

A field declares its range in its annotation with the aliases below (``lr: PositiveFloat = 1e-3``), which are plain
`typing.Annotated` types that pydantic understands; `build_config` validates each value against its field's type
with pydantic's `TypeAdapter`, so every config (learner, MDP, physics) is checked by the same rules and a bad value
becomes one `ConfigError` line naming the option, what it must be and what it got.  A field with no range is still
checked against its type (``bool``, ``Literal[...]``, ``float | None``...).
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import json
import types
import typing
from collections.abc import Iterable, Mapping
from typing import Annotated, Any, TypeVar

from annotated_types import Ge, Gt, Le, MinLen

from agv_mujoco.core.spelling import canonical_choice

PositiveFloat = Annotated[float, Gt(0)]
"""A rate, a duration, a temperature: > 0."""
NonNegativeFloat = Annotated[float, Ge(0)]
"""A noise level, a priority exponent: >= 0."""
UnitFloat = Annotated[float, Ge(0), Le(1)]
"""A probability or a discount in [0, 1]."""
PositiveInt = Annotated[int, Ge(1)]
"""A count of things that must exist: a batch, a window, a buffer."""
NonNegativeInt = Annotated[int, Ge(0)]
"""A count that may be zero: warm-up steps, floor episodes."""
LayerSizes = Annotated[tuple[PositiveInt, ...], MinLen(1)]
"""Hidden layer widths: at least one layer, each at least one unit."""

Config = TypeVar("Config")


class ConfigError(ValueError):
    """A config value of the wrong type or out of range; its message is one line naming the option."""


def parse_assignments(items: Iterable[str], flag: str) -> dict[str, Any]:
    """``KEY=VALUE`` pairs; VALUE is read as JSON when it parses (numbers, true/false, null, [lists]), else kept as
    a string, so that the field's type decides what it may be."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{flag} expects KEY=VALUE, got {item!r}")
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out


def build_config(cls: type[Config], values: Mapping[str, Any], flag: str, base: Config | None = None) -> Config:
    """`cls` (or `base` with some fields replaced) from untyped `values`, each checked against its field's declared
    type and range; raises `ConfigError` ("--set lr=-1: must be > 0") before anything runs."""
    hints = _field_types(cls)
    unknown = sorted(set(values) - set(hints))
    if unknown:
        raise ConfigError(f"{flag}: unknown option{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}"
                          f"{_suggestion(unknown[0], hints)} (known: {', '.join(hints)})")
    typed = {name: check_value(cls, name, _spelled(hints[name], value), flag) for name, value in values.items()}
    try:
        return dataclasses.replace(base, **typed) if base is not None else cls(**typed)
    except (TypeError, ValueError) as exc:  # a rule that spans fields, in the class's __post_init__
        raise ConfigError(f"{flag}: {exc}") from None


def check_value(cls: type, name: str, value: Any, flag: str) -> Any:
    """`value` converted to field `name`'s type (an int for a float field, a tuple for a list) or `ConfigError`."""
    from pydantic import ValidationError

    try:
        return _adapter(cls, name).validate_python(value)
    except ValidationError as exc:
        error = exc.errors()[0]
        where = "".join(f"[{part}]" for part in error["loc"] if not isinstance(part, str) or part.isdigit())
        raise ConfigError(f"{flag} {name}{where}={_show(value)}: {_reason(error)} "
                          f"(expected {_describe(_field_types(cls)[name])})") from None


def _spelled(hint: Any, value: Any) -> Any:
    """A string naming one of a ``Literal`` field's choices in its other English spelling becomes that choice
    (``--set replay=prioritised`` is ``prioritized``, `agv_mujoco.core.spelling`); anything else is left as it is.
    Only for untyped input (`build_config`): a config built in code must use the field's own spelling."""
    if isinstance(value, str) and typing.get_origin(hint) is typing.Literal:
        return canonical_choice(value, [choice for choice in typing.get_args(hint) if isinstance(choice, str)]) or value
    return value


def check_fields(config: Any) -> None:
    """Validate an already built config's fields (for ``__post_init__``): the library refuses what the CLI does."""
    for field in dataclasses.fields(config):
        check_value(type(config), field.name, getattr(config, field.name), type(config).__name__)


@functools.cache
def _field_types(cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(cls, include_extras=True)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


@functools.cache
def _adapter(cls: type, name: str) -> Any:
    from pydantic import ConfigDict, TypeAdapter

    return TypeAdapter(_field_types(cls)[name], config=ConfigDict(allow_inf_nan=False, strict=False))


def _reason(error: dict) -> str:
    message = error["msg"]
    return message[0].lower() + message[1:] if message else error["type"]


def _show(value: Any) -> str:
    """A value as the error line shows it; a string with a newline or another control character as its repr, so
    the message stays one line."""
    if isinstance(value, (int, float, bool, type(None), list)):
        return json.dumps(value)
    text = str(value)
    return text if text.isprintable() else repr(text)


def _describe(hint: Any) -> str:
    """A short human name for a field type: 'a number > 0', 'one of greedy, softmax', 'an integer >= 1 or null'."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is Annotated:
        bounds = {type(meta): meta for meta in hint.__metadata__}
        base = _describe(args[0])
        if MinLen in bounds:
            return f"a non-empty {base.removeprefix('a ')}"
        if Ge in bounds and Le in bounds:
            return f"{base} from {bounds[Ge].ge} to {bounds[Le].le}"
        rules = [f"{symbol} {getattr(bounds[kind], attr)}" for kind, attr, symbol in
                 ((Gt, "gt", ">"), (Ge, "ge", ">="), (Le, "le", "<=")) if kind in bounds]
        return " ".join([base, *rules])
    if origin is typing.Literal:
        return "one of " + ", ".join(str(a) for a in args)
    if origin in (typing.Union, types.UnionType):
        return " or ".join("null" if a is type(None) else _describe(a) for a in args)
    if origin is tuple:
        return f"a list, each {_describe(args[0])}"
    return {int: "an integer", float: "a number", bool: "true or false", str: "a string"}.get(hint, str(hint))


def _suggestion(name: str, known: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(known), n=1)
    return f"; did you mean {close[0]}?" if close else ""
