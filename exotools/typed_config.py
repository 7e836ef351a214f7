"""The one loader of every configuration file: TOML into frozen, typed dataclasses.

A table becomes the dataclass its keys describe. Each value is checked against the field's
annotation (bool, int, float, str, Literal, tuple[...], dict[str, float], a nested dataclass,
or an optional one of those); an unknown key, a missing key, a wrong type or a non-finite number
fails at load with the file and the key named. A number annotated `Annotated[float, Range(...)]`
is also held to its range. A dataclass with a `check(where)` method adds the checks that tie its
fields together; one with `SCALAR_FILLS_ALL = True` also takes a single value for every key.
Every number is bounded in size (`MAX_ABS`): a 1e308 is a typo, not a gain.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from exotools.errors import ExotoolsError

#: the largest magnitude any configuration number may have
MAX_ABS = 1e9
#: the largest configuration file read (bytes)
MAX_FILE_BYTES = 1 << 20


@dataclass(frozen=True)
class Range:
    """The bounds of an annotated number: `Annotated[float, Range(0.0, 2.0, open_low=True)]`
    is a float in (0, 2]. A missing bound is unbounded (within `MAX_ABS`)."""

    low: float | None = None
    high: float | None = None
    open_low: bool = False
    unit: str = ""

    def holds(self, value: float, where: str) -> None:
        """Raise ExotoolsError naming `where` unless `value` is within the range."""
        below = self.low is not None and (value <= self.low if self.open_low else value < self.low)
        above = self.high is not None and value > self.high
        if below or above:
            low = "-inf" if self.low is None else f"{self.low:g}"
            high = "inf" if self.high is None else f"{self.high:g}"
            bounds = f"{'(' if self.open_low else '['}{low}, {high}]"
            unit = f" {self.unit}" if self.unit else ""
            raise ExotoolsError(f"{where} must be in {bounds}{unit}, not {value!r}")


def require(condition: bool, message: str) -> None:
    """Raise ExotoolsError(message) unless `condition`."""
    if not condition:
        raise ExotoolsError(message)


def key_path(where: str, name: str) -> str:
    """`where.name`, or `name` at the top level."""
    return f"{where}.{name}" if where else name


def read_toml(path: str | Path, what: str, error: type[ExotoolsError] = ExotoolsError) -> dict:
    """A TOML file as a dict; a missing, unreadable, oversized or malformed file is one
    `error` naming `what` and the file."""
    return read_toml_bytes(path, what, error)[0]


def read_toml_bytes(
    path: str | Path, what: str, error: type[ExotoolsError] = ExotoolsError
) -> tuple[dict, bytes]:
    """:func:`read_toml`, and the bytes it read (one read, for a hash of what was parsed)."""
    from exotools.safe_read import read_regular

    path = Path(path)
    data = read_regular(path, MAX_FILE_BYTES, what, error)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(f"{what} {str(path)!r} is not valid TOML: {e}") from None
    return parse_toml(text, f"{what} {str(path)!r}", error), data


def parse_toml(text: str, what: str, error: type[ExotoolsError] = ExotoolsError) -> dict:
    """TOML text as a dict; malformed text, or tables and arrays nested more than MAX_NESTING
    deep, is one `error` naming `what`."""
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise error(f"{what} is not valid TOML: {e}") from None
    except RecursionError:
        table = None
    if table is None or nesting_depth(table) > MAX_NESTING:
        raise error(f"{what} nests its tables or arrays more than {MAX_NESTING} deep")
    return table


#: the deepest nesting of tables and arrays a configuration file may hold (the project's own
#: files nest 4 deep)
MAX_NESTING = 32


def nesting_depth(value) -> int:
    """How deep `value`'s dicts and lists nest (a scalar: 0), counted without recursion."""
    deepest, stack = 0, [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict | list):
            depth += 1
            deepest = max(deepest, depth)
            if depth > MAX_NESTING:
                return depth
            stack.extend((v, depth) for v in (item.values() if isinstance(item, dict) else item))
    return deepest


def number(value, where: str, low: float | None = None, high: float | None = None) -> float:
    """A finite number (not a bool) within [low, high]; anything else names `where`."""
    require(
        isinstance(value, int | float) and not isinstance(value, bool),
        f"{where} must be a number, not {value!r}",
    )
    require(math.isfinite(value), f"{where} must be finite, not {value!r}")
    require(abs(value) <= MAX_ABS, f"{where} is out of range: {value!r}")
    if (low is not None and value < low) or (high is not None and value > high):
        raise ExotoolsError(f"{where} must be in [{low}, {high}], not {value!r}")
    return float(value)


def convert(kind, value, where: str):
    """`value` as the annotated `kind`, or an error naming `where`."""
    origin = typing.get_origin(kind)
    if origin is Annotated:
        inner, *marks = typing.get_args(kind)
        converted = convert(inner, value, where)
        for mark in marks:
            if isinstance(mark, Range):
                mark.holds(converted, where)
        return converted
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(kind)
        if value is None and type(None) in options:
            return None
        (inner,) = [o for o in options if o is not type(None)]
        return convert(inner, value, where)
    if dataclasses.is_dataclass(kind):
        if getattr(kind, "SCALAR_FILLS_ALL", False) and not isinstance(value, dict | bool):
            value = {f.name: value for f in dataclasses.fields(kind)}  # one value for every key
        return build(kind, value, where, defaults=True)
    if origin is Literal:
        allowed = typing.get_args(kind)
        require(
            not isinstance(value, bool) and value in allowed,
            f"{where} must be one of {list(allowed)}, not {value!r}",
        )
        return value
    if origin is tuple:
        require(isinstance(value, list | tuple), f"{where} must be a list, not {value!r}")
        args = typing.get_args(kind)
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * len(value)
        require(len(value) == len(args), f"{where} must be a list of {len(args)}, not {value!r}")
        return tuple(
            convert(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    if origin is dict:
        require(isinstance(value, dict), f"{where} must be a table, not {value!r}")
        _, inner = typing.get_args(kind)
        return {str(k): convert(inner, v, key_path(where, k)) for k, v in value.items()}
    if kind is dict:  # a free-form table, checked by its consumer
        require(isinstance(value, dict), f"{where} must be a table, not {value!r}")
        return copy.deepcopy(value)
    if kind is bool:
        require(isinstance(value, bool), f"{where} must be true or false, not {value!r}")
        return value
    if kind is int:
        require(
            isinstance(value, int) and not isinstance(value, bool) and abs(value) < 2**63,
            f"{where} must be an integer, not {value!r}",
        )
        return value
    if kind is float:
        return number(value, where)
    if kind is str:
        require(isinstance(value, str), f"{where} must be a string, not {value!r}")
        return value
    raise TypeError(f"unsupported settings type {kind!r}")


def build(cls, table, where: str = "", defaults: bool = False):
    """Instantiate the dataclass `cls` from a TOML table, checking every key.

    With `defaults`, a key the table leaves out takes the field's default.
    """
    require(isinstance(table, dict), f"[{where}] must be a table")
    hints = typing.get_type_hints(cls, include_extras=True)
    fields = [f for f in dataclasses.fields(cls) if f.init]
    names = [f.name for f in fields]
    unknown = sorted(set(table) - set(names))
    require(
        not unknown,
        f"unknown key {key_path(where, unknown[0] if unknown else '')!r} "
        f"(known: {', '.join(names)})",
    )
    values = {}
    for f in fields:
        if f.name in table:
            values[f.name] = convert(hints[f.name], table[f.name], key_path(where, f.name))
        else:
            has_default = (
                f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
            )
            require(defaults and has_default, f"missing key {key_path(where, f.name)!r}")
    obj = cls(**values)
    if hasattr(obj, "check"):
        obj.check(where)
    return obj


def load(cls, path: str | Path, what: str, error: type[ExotoolsError] = ExotoolsError):
    """The TOML file at `path` as the dataclass `cls`, every key checked; an error is one
    `error` naming `what`, the file and the key."""
    return load_with_bytes(cls, path, what, error)[0]


def load_with_bytes(
    cls, path: str | Path, what: str, error: type[ExotoolsError] = ExotoolsError
) -> tuple:
    """:func:`load`, and the bytes it read."""
    table, data = read_toml_bytes(path, what, error)
    try:
        return build(cls, table, defaults=True), data
    except ExotoolsError as e:
        raise error(f"{what} {str(path)!r}: {e}") from None


def merge(base: dict, user: dict, where: str = "", spread: tuple[str, ...] = ()) -> dict:
    """`base` with `user`'s keys laid over it, recursively; keys must already exist in `base`.

    A number in `base` that `user` replaces by a table is first spread to a table over the
    keys `spread` (one gain for every joint role, then per-role overrides).
    """
    require(isinstance(user, dict), f"[{where}] must be a table")
    merged = copy.deepcopy(base)
    for key, value in user.items():
        require(key in merged, f"unknown key {key_path(where, key)!r}")
        if isinstance(value, dict) and isinstance(merged[key], int | float) and spread:
            merged[key] = dict.fromkeys(spread, merged[key])
        if isinstance(merged[key], dict) and isinstance(value, dict):
            merged[key] = merge(merged[key], value, key_path(where, key), spread)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def as_table(obj) -> dict:
    """A typed config back as plain TOML/JSON types (tuples as lists)."""

    def plain(value):
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [plain(v) for v in value]
        return value

    return plain(dataclasses.asdict(obj))
