"""Mesh files: reading binary/ASCII STL and converting it to Wavefront OBJ.

example-robot-data ships the mannequin as STL. Pinocchio and most URDF readers take STL, but
Drake's Meshcat shows only OBJ/glTF, so Drake gets an OBJ copy converted once into the cache.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from exotools import paths
from exotools.atomic import atomic_write_text


def read_stl(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and triangles (m, 3) of an STL file, with shared vertices merged."""
    data = Path(path).read_bytes()
    count = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0]) if len(data) >= 84 else 0
    if len(data) == 84 + 50 * count:
        record = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
        corners = np.frombuffer(data, dtype=record, count=count, offset=84)["v"].reshape(-1, 3)
    else:
        text = data.decode("ascii", errors="replace")
        corners = np.array(
            re.findall(r"vertex\s+(\S+)\s+(\S+)\s+(\S+)", text), dtype=np.float64
        ).reshape(-1, 3)
    vertices, inverse = np.unique(corners.astype(np.float64), axis=0, return_inverse=True)
    return vertices, inverse.reshape(-1, 3)


def write_obj(path: str | Path, vertices: np.ndarray, triangles: np.ndarray) -> Path:
    """Write a triangle mesh as OBJ (1-based indices), atomically."""
    lines = [f"v {x:.6g} {y:.6g} {z:.6g}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles]
    return atomic_write_text(path, "\n".join(lines) + "\n")


def obj_copy(stl_path: str | Path) -> Path:
    """Path of an OBJ copy of `stl_path` in the cache, converting it on first use."""
    stl_path = Path(stl_path)
    out_dir = paths.cache_dir() / "meshes"
    out = out_dir / f"{stl_path.stem}_{stl_path.stat().st_size}.obj"
    if not out.exists():
        out_dir.mkdir(parents=True, exist_ok=True)
        write_obj(out, *read_stl(stl_path))
    return out
