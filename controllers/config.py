"""The controller gains file (controllers/gains.toml)."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

from exotools.errors import ExotoolsError

GAINS_FILE = Path(__file__).with_name("gains.toml")
ESTIMATOR_FILE = Path(__file__).with_name("estimator.toml")


def load_estimator_config(path: str | Path | None = None) -> dict:
    """IMU noise and filter settings (controllers/estimator.toml, or `path`)."""
    try:
        with open(path or ESTIMATOR_FILE, "rb") as f:
            return tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ExotoolsError(f"cannot read estimator settings {str(path)!r}: {e}") from None


def load_gains(path: str | Path | None = None) -> dict:
    """The default gains, or those of `path` (same layout, every section optional)."""
    with open(GAINS_FILE, "rb") as f:
        gains = tomllib.load(f)
    if path is None:
        return gains
    try:
        with open(path, "rb") as f:
            user = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ExotoolsError(f"cannot read gains {str(path)!r}: {e}") from None
    merged = copy.deepcopy(gains)
    for section, table in user.items():
        if section not in merged:
            raise ExotoolsError(f"{path}: unknown gains section [{section}]")
        for key, value in table.items():
            if key not in merged[section]:
                raise ExotoolsError(f"{path}: unknown gain {section}.{key}")
            merged[section][key] = value
    return merged
