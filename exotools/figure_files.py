"""A matplotlib figure written to disk: each file whole or not at all (exotools.atomic), and
the same bytes from the same figure (no date in the SVG, its element ids from a fixed salt)."""

from __future__ import annotations

import io
from pathlib import Path


def save_figure(fig, out_dir: Path, stem: str, formats: tuple[str, ...] = ("png", "svg")) -> None:
    """`fig` as `stem`.<format> in `out_dir`, for each of `formats`."""
    import matplotlib

    from exotools.atomic import atomic_write_bytes

    for ext in formats:
        buffer = io.BytesIO()
        with matplotlib.rc_context({"svg.hashsalt": "exotools"}):
            fig.savefig(buffer, format=ext, dpi=120, metadata={"Date": None})
        atomic_write_bytes(Path(out_dir) / f"{stem}.{ext}", buffer.getvalue())
