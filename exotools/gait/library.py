"""The gait library (docs/gait_optimization.md, "The gait library file"): the gaits of one model,
indexed by velocity, with the model (its URDF embedded), the contact geometry and the
optimization options they were made with.

A library holds stored gaits only. Between them, `exotools.gait.retiming.Retimer` re-times the
nearest stored gait to walk at v. The file's format and its validator are in
:mod:`exotools.gait.library_file`.
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from exotools import __version__
from exotools.atomic import atomic_write_text
from exotools.gait.gait_types import Gait
from exotools.gait.library_file import (
    FORMAT,
    VERSION,
    GaitLibraryError,
    SoleContact,
    library_fields,
    read_fields,
)

#: the fields of a gait's `solver` record that measure the machine, not the gait: left out of
#: the library's content hash
WALL_CLOCK_FIELDS = ("time_s",)


class EditedLibraryWarning(UserWarning):
    """A library file whose recorded content hash is not its content's."""


class VelocityClampedWarning(UserWarning):
    """A gait was asked for a speed outside the library's range, and the range's end given."""


@dataclass
class GaitLibrary:
    """A velocity-indexed set of gaits for one model."""

    model: dict
    joint_names: list[str]
    contact: SoleContact
    options: dict
    gaits: list[Gait] = field(default_factory=list)
    created_by: str = f"exotools {__version__}"

    @property
    def velocities(self) -> list[float]:
        """The velocities of the stored gaits, ascending."""
        return [g.velocity for g in self.gaits]

    def add(self, gait: Gait) -> None:
        """Insert or replace the gait at its velocity, keeping the list sorted."""
        self.gaits = [
            g for g in self.gaits if not math.isclose(g.velocity, gait.velocity, abs_tol=1e-9)
        ]
        self.gaits.append(gait)
        self.gaits.sort(key=lambda g: g.velocity)

    def gait(self, velocity: float) -> Gait:
        """The stored gait at exactly this velocity."""
        for g in self.gaits:
            if math.isclose(g.velocity, velocity, abs_tol=1e-9):
                return g
        raise GaitLibraryError(f"no gait at {velocity:g} m/s (the library has {self._range()})")

    def _range(self) -> str:
        if not self.gaits:
            return "no gaits"
        return f"{self.velocities[0]:g} to {self.velocities[-1]:g} m/s"

    def within_range(self, velocity: float, clamp: bool = False) -> float:
        """`velocity`, which must be finite and within the stored range; with `clamp`, a
        velocity outside it is moved to the range's nearest end, and a VelocityClampedWarning
        says so."""
        if not self.gaits:
            raise GaitLibraryError("the library holds no gaits")
        if not math.isfinite(velocity):
            raise GaitLibraryError(f"velocity {velocity!r} m/s is not a finite number")
        vs = self.velocities
        if vs[0] - 1e-9 <= velocity <= vs[-1] + 1e-9:
            return velocity
        if not clamp:
            raise GaitLibraryError(
                f"velocity {velocity:g} m/s is outside the library's range ({self._range()})"
            )
        clamped = min(max(velocity, vs[0]), vs[-1])
        warnings.warn(
            f"velocity {velocity:g} m/s is outside the library's range "
            f"({self._range()}): walking at {clamped:g} m/s",
            VelocityClampedWarning,
            stacklevel=3,
        )
        return clamped

    def nearest(self, velocity: float) -> Gait:
        """The stored gait nearest `velocity` (the faster of two as near)."""
        return min(reversed(self.gaits), key=lambda g: abs(g.velocity - velocity))

    def content_sha256(self) -> str:
        """SHA-256 of what a run reads: the model, joint names, contact, options and the gaits,
        less what differs between two builds of the same gaits: `created_by`, the solver's wall
        times (WALL_CLOCK_FIELDS) and the return-map stability records (analyses stored beside
        the gaits, with their own commit). Two builds of the same gaits share it; the file's own
        SHA-256 differs between them."""
        content = {
            "format": FORMAT,
            "version": VERSION,
            "model": self.model,
            "joint_names": list(self.joint_names),
            "contact": self.contact.to_json(),
            "options": self.options,
            "gaits": [
                {
                    **{k: v for k, v in g.to_json().items() if k != "stability"},
                    "solver": {k: v for k, v in g.solver.items() if k not in WALL_CLOCK_FIELDS},
                }
                for g in self.gaits
            ],
        }
        text = json.dumps(content, sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()

    # ------------------------------------------------------------------ files
    def to_json(self) -> dict:
        """The whole library as plain JSON types, with its content hash."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "created_by": self.created_by,
            "content_sha256": self.content_sha256(),
            "model": self.model,
            "joint_names": list(self.joint_names),
            "contact": self.contact.to_json(),
            "options": self.options,
            "gaits": [g.to_json() for g in self.gaits],
        }

    def save(self, path: str | Path) -> Path:
        """Write the library atomically (temporary file + rename)."""
        return atomic_write_text(path, json.dumps(self.to_json(), separators=(",", ":")) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> GaitLibrary:
        """Read and validate a library file; any problem is a GaitLibraryError naming it
        (exotools.gait.library_file)."""
        return cls._from_fields(*read_fields(path))

    @classmethod
    def from_json(cls, raw: Any) -> GaitLibrary:
        """Validate and convert parsed JSON (exotools.gait.library_file.library_fields)."""
        return cls._from_fields(*library_fields(raw))

    @classmethod
    def _from_fields(cls, fields: dict, recorded: str | None) -> GaitLibrary:
        library = cls(**fields)
        # the hash is always computed from the content (older files record none); a recorded
        # one that differs is a file edited after it was written
        if recorded is not None and recorded != library.content_sha256():
            warnings.warn(
                f"the library records content_sha256 {str(recorded)[:12]}, but its content "
                f"hashes to {library.content_sha256()[:12]} (edited after it was written?); "
                "the content's hash is the one used",
                EditedLibraryWarning,
                stacklevel=3,
            )
        return library
