"""Config dataclass fields declare their type and range once; untyped values (``--set learner.lr=abc``, a config
file) are checked against them before any work starts.

A field declares its range in its annotation with the aliases below (``lr: PositiveFloat = 1e-3``), which are plain
`typing.Annotated` types that pydantic understands; `build_config` validates each value against its field's type
with pydantic's `TypeAdapter`, so every config (learner, MDP, physics) is checked by the same rules and a bad value
becomes one `ConfigError` line naming the option, what it must be and what it got.  A field with no range is still
checked against its type (``bool``, ``Literal[...]``, ``float | None``...).

Configs nest: a field whose type is itself a config dataclass (``learner: DQNConfig``) is a *section*, given as a
mapping of its own fields, and its options are named by dotted keys (``learner.lr``).  The same values come from
three places that compose: a starting config (``base``), a file (`read_config_file`: JSON, YAML or TOML) and dotted
``KEY=VALUE`` assignments (`parse_assignments` + `nest`); `merge` lays them over each other, later ones winning.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import json
import types
import typing
from collections.abc import Iterable, Mapping
from pathlib import Path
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
Seed = Annotated[int, Ge(0), Le(2**32 - 1)]
"""A random seed: what every generator the project seeds (NumPy, torch, the envs) takes alike."""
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


def nest(flat: Mapping[str, Any], flag: str) -> dict[str, Any]:
    """Dotted keys as nested sections: ``{"learner.lr": 3e-4}`` -> ``{"learner": {"lr": 3e-4}}``."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        *sections, name = key.split(".")
        node = out
        for depth, section in enumerate(sections):
            node = node.setdefault(section, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{flag} {key}: {'.'.join(sections[:depth + 1])} is given both as an option and as "
                                  "a section")
        if isinstance(node.get(name), dict):
            raise ConfigError(f"{flag} {key}: {key} is given both as an option and as a section")
        node[name] = value
    return out


def merge(*layers: Mapping[str, Any]) -> dict[str, Any]:
    """Nested mappings laid over each other, a later layer's value winning (sections merge key by key)."""
    out: dict[str, Any] = {}
    for layer in layers:
        for key, value in layer.items():
            if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
                out[key] = merge(out[key], value)
            else:
                out[key] = dict(value) if isinstance(value, Mapping) else value
    return out


def read_config_file(path: str | Path, flag: str = "--config") -> dict[str, Any]:
    """A config file's top-level mapping, chosen by suffix: ``.json``, ``.yaml``/``.yml`` (PyYAML's safe loader)
    or ``.toml`` (`tomllib`; TOML has no null, so leave an option out to keep its default).  A missing, unreadable
    or malformed file is one `ConfigError` line naming `flag`, the file and, where the parser gives it, the line."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in CONFIG_SUFFIXES:
        raise ConfigError(f"{flag} {path}: a config file ends in {', '.join(CONFIG_SUFFIXES)}")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{flag} {path}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{flag} {path} is a directory, not a file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{flag} {path}: cannot read it ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        data = _parse(text, suffix)
    except ValueError as exc:
        raise ConfigError(f"{flag} {path}: not valid {suffix.lstrip('.').upper()} ({' '.join(str(exc).split())})"
                          ) from None
    if not isinstance(data, dict):
        raise ConfigError(f"{flag} {path}: expected a mapping of options at the top, got {type(data).__name__}")
    return data


CONFIG_SUFFIXES = (".json", ".yaml", ".yml", ".toml")


def _parse(text: str, suffix: str) -> Any:
    """The file's data; every parser's error as a ValueError."""
    if suffix == ".json":
        return json.loads(text)  # JSONDecodeError is a ValueError with line and column
    if suffix == ".toml":
        import tomllib

        return tomllib.loads(text)  # TOMLDecodeError is a ValueError with line and column
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ValueError(f"{getattr(exc, 'problem', None) or exc}{where}") from None


def check_values(cls: type, values: Mapping[str, Any], flag: str, prefix: str = "") -> None:
    """Every key of `values` an option of `cls` and every value of its field's type and range, sections checked
    recursively; `ConfigError` naming `flag` and the dotted option otherwise.  Rules across fields are the
    class's own and apply when it is built (`build_config`)."""
    hints = field_types(cls)
    unknown = sorted(set(values) - set(hints))
    if unknown:
        raise ConfigError(f"{flag}: unknown option{'s' if len(unknown) > 1 else ''} "
                          f"{', '.join(prefix + name for name in unknown)}{_suggestion(unknown[0], hints, prefix)} "
                          f"(known: {', '.join(prefix + name for name in hints)})")
    for name, value in values.items():
        section = section_class(hints[name])
        if section is None:
            check_value(cls, name, _spelled(hints[name], value), flag, prefix)
        elif isinstance(value, Mapping):
            check_values(section, value, flag, f"{prefix}{name}.")
        elif not (value is None and _allows_none(hints[name])):
            raise ConfigError(f"{flag} {prefix}{name}={_show(value)}: {prefix}{name} is a section of options; set "
                              f"them as {prefix}{name}.KEY=VALUE (or a mapping in a config file)")


def build_config(cls: type[Config], values: Mapping[str, Any], flag: str, base: Config | None = None,
                 prefix: str = "") -> Config:
    """`cls` (or `base` with some fields replaced) from untyped `values`, each checked against its field's declared
    type and range (`check_values`); raises `ConfigError` ("--set learner.lr=-1: must be > 0") before anything
    runs.  A section given as a mapping is built over the section the config holds once its other fields are set
    (so a class whose ``__post_init__`` derives a section's starting value from another field, as `TrainConfig`
    takes the learner from its preset, gets that value and then the mapping over it)."""
    check_values(cls, values, flag, prefix)
    hints = field_types(cls)
    sections = {name: value for name, value in values.items()
                if section_class(hints[name]) is not None and isinstance(value, Mapping)}
    typed = {name: value if section_class(hints[name]) is not None
             else check_value(cls, name, _spelled(hints[name], value), flag, prefix)
             for name, value in values.items() if name not in sections}
    config = _construct(cls, typed, base, flag)
    if not sections:
        return config
    built = {name: build_config(section_class(hints[name]), value, flag, getattr(config, name), f"{prefix}{name}.")
             for name, value in sections.items()}
    return _construct(cls, built, config, flag)


def _construct(cls: type[Config], typed: Mapping[str, Any], base: Config | None, flag: str) -> Config:
    try:
        return dataclasses.replace(base, **typed) if base is not None else cls(**typed)
    except (TypeError, ValueError) as exc:  # a rule that spans fields, in the class's __post_init__
        raise ConfigError(f"{flag}: {' '.join(str(exc).split())}") from None


def check_value(cls: type, name: str, value: Any, flag: str, prefix: str = "") -> Any:
    """`value` converted to field `name`'s type (an int for a float field, a tuple for a list) or `ConfigError`."""
    from pydantic import ValidationError

    try:
        return _adapter(cls, name).validate_python(value)
    except ValidationError as exc:
        error = exc.errors()[0]
        where = "".join(f"[{part}]" for part in error["loc"] if not isinstance(part, str) or part.isdigit())
        raise ConfigError(f"{flag} {prefix}{name}{where}={_show(value)}: {_reason(error)} "
                          f"(expected {describe(field_types(cls)[name])})") from None


def _spelled(hint: Any, value: Any) -> Any:
    """A string naming one of a ``Literal`` field's choices in its other English spelling becomes that choice
    (``--set replay=prioritised`` is ``prioritized``, `agv_mujoco.core.spelling`); anything else is left as it is.
    Only for untyped input (`build_config`): a config built in code must use the field's own spelling."""
    if isinstance(value, str) and typing.get_origin(hint) is typing.Literal:
        return canonical_choice(value, [choice for choice in typing.get_args(hint) if isinstance(choice, str)]) or value
    return value


def check_fields(config: Any, flag: str | None = None, prefix: str = "") -> None:
    """Validate an already built config's fields (for ``__post_init__``): the library refuses what the CLI does.
    A section must hold an instance of its class, whose fields are checked in turn (named ``section.field``)."""
    flag = flag or type(config).__name__
    hints = field_types(type(config))
    for field in dataclasses.fields(config):
        value, section = getattr(config, field.name), section_class(hints[field.name])
        if section is None:
            check_value(type(config), field.name, value, flag, prefix)
        elif isinstance(value, section):
            check_fields(value, flag, f"{prefix}{field.name}.")
        elif not (value is None and _allows_none(hints[field.name])):
            raise ConfigError(f"{flag} {prefix}{field.name}: expected a {section.__name__}, got "
                              f"{type(value).__name__}")


def config_dict(config: Any) -> dict[str, Any]:
    """A config as plain JSON-ready data, sections nested, tuples as lists: what `build_config` reads back."""
    return json.loads(json.dumps(dataclasses.asdict(config)))


def section_class(hint: Any) -> type | None:
    """The config dataclass a field's type names (``DQNConfig``, ``PhysicsConfig | None``), or None for a value."""
    if typing.get_origin(hint) is Annotated:
        hint = typing.get_args(hint)[0]
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        classes = [arg for arg in typing.get_args(hint) if dataclasses.is_dataclass(arg)]
        return classes[0] if len(classes) == 1 else None
    return hint if isinstance(hint, type) and dataclasses.is_dataclass(hint) else None


def _allows_none(hint: Any) -> bool:
    return typing.get_origin(hint) in (typing.Union, types.UnionType) and type(None) in typing.get_args(hint)


@functools.cache
def field_types(cls: type) -> dict[str, Any]:
    """Each field's declared type, `Annotated` ranges kept."""
    hints = typing.get_type_hints(cls, include_extras=True)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


@functools.cache
def _adapter(cls: type, name: str) -> Any:
    from pydantic import ConfigDict, TypeAdapter

    return TypeAdapter(field_types(cls)[name], config=ConfigDict(allow_inf_nan=False, strict=False))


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


def describe(hint: Any) -> str:
    """A short human name for a field type: 'a number > 0', 'one of greedy, softmax', 'an integer >= 1 or null'."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is Annotated:
        bounds = {type(meta): meta for meta in hint.__metadata__}
        base = describe(args[0])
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
        return " or ".join("null" if a is type(None) else describe(a) for a in args)
    if origin is tuple:
        return f"a list, each {describe(args[0])}"
    if dataclasses.is_dataclass(hint):
        return f"a {hint.__name__} section"
    return {int: "an integer", float: "a number", bool: "true or false", str: "a string"}.get(hint, str(hint))


def _suggestion(name: str, known: Iterable[str], prefix: str = "") -> str:
    close = difflib.get_close_matches(name, list(known), n=1)
    return f"; did you mean {prefix}{close[0]}?" if close else ""
