"""Options of the gait optimization, read from TOML (gait_opt/defaults.toml)."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any

from exotools.errors import ExotoolsError

DEFAULTS_FILE = Path(__file__).with_name("defaults.toml")


def load_options(
    path: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
    base: dict[str, dict] | None = None,
    base_source: str = "robot description",
) -> dict:
    """Default options, updated in turn by `base` (a robot's own, {section: table}, read from
    `base_source`), a TOML file and {"section.key": value} overrides."""
    with open(DEFAULTS_FILE, "rb") as f:
        options = tomllib.load(f)
    for section, table in (base or {}).items():
        try:
            _merge(options, section, table)
        except ExotoolsError as e:
            raise ExotoolsError(f"{base_source}: [gait.{section}]: {e}") from None
    if path is not None:
        try:
            with open(path, "rb") as f:
                user = tomllib.load(f)
        except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise ExotoolsError(f"cannot read gait options {str(path)!r}: {e}") from None
        for section, table in user.items():
            _merge(options, section, table)
    for dotted, value in (overrides or {}).items():
        section, _, key = dotted.partition(".")
        _merge(options, section, {key: value})
    return options


def _merge(options: dict, section: str, table: dict) -> None:
    if section not in options or not isinstance(table, dict):
        raise ExotoolsError(f"unknown gait option section [{section}]")
    for key, value in table.items():
        if key not in options[section]:
            raise ExotoolsError(f"unknown gait option {section}.{key}")
        options[section][key] = copy.deepcopy(value)
