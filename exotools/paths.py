"""Where the project's data lives: parameter files, mesh caches, example-robot-data."""

from __future__ import annotations

import os
import sys
import sysconfig
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def _models_dir() -> Path:
    """models/ of a checkout, else the copy an installed wheel ships (`exotools_models`);
    EXOTOOLS_MODELS_DIR overrides both."""
    if "EXOTOOLS_MODELS_DIR" in os.environ:
        return Path(os.environ["EXOTOOLS_MODELS_DIR"])
    if (REPO_ROOT / "models").is_dir():
        return REPO_ROOT / "models"
    from importlib.resources import files

    return Path(str(files("exotools_models")))


MODELS_DIR = _models_dir()
DEVICE_FILE = MODELS_DIR / "atalante.toml"
PATIENT_FILE = MODELS_DIR / "patient.toml"


def example_robot_data_dir() -> Path:
    """The `share/example-robot-data` folder of the installed example-robot-data wheel: in
    this environment's site-packages, or in any site folder on the path (a system or user
    site, a `--system-site-packages` venv)."""
    sites = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], *sys.path]
    candidates = [
        Path(site) / "cmeel.prefix" / "share" / "example-robot-data"
        for site in sites
        if site and Path(site).is_absolute()  # never the working folder's
    ]
    for path in candidates:
        if path.is_dir():
            return path
    raise FileNotFoundError(
        "example-robot-data is not installed (pip package 'example-robot-data')"
    )


def cache_dir() -> Path:
    """A per-user cache for derived files (converted meshes)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "exotools"
