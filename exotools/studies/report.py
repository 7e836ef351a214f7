"""One self-contained HTML page over study folders: each study's figures, table and recordings."""

from __future__ import annotations

import base64
import html
from pathlib import Path

from exotools.errors import ExotoolsError

_STYLE = (
    "body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
    "td,th{border:1px solid #bbb;padding:3px 8px}img{max-width:100%}"
)


def _markdown_table_html(text: str) -> str:
    """The rows of a results.md's tables as one HTML table."""
    rows = [
        line for line in text.splitlines() if line.startswith("|") and not line.startswith("|---")
    ]
    cells = [[html.escape(c.strip()) for c in row.strip("|").split("|")] for row in rows]
    if not cells:
        return ""
    head = "".join(f"<th>{c}</th>" for c in cells[0])
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in cells[1:])
    return f"<table><tr>{head}</tr>{body}</table>"


#: the largest table or figure a report embeds (bytes)
MAX_EMBEDDED_BYTES = 32 << 20


def _study_section(folder: Path, out_parent: Path) -> list[str]:
    """One study folder's heading, embedded figures, table, recordings and case count."""
    from exotools.studies.running import load_results

    results_md = folder / "results.md"
    if not results_md.is_file():
        if (folder / "results.json").is_file():  # stopped between the records and the table
            raise ExotoolsError(
                f"{folder}: its runs are recorded (results.json) but not tabled: `exotools study "
                f"render STUDY.toml --out {folder}` draws the table and figures from them"
            )
        raise ExotoolsError(f"{folder}: no results.md (run the study first)")
    from exotools.safe_read import read_regular

    # a report is meant to be shared: what it embeds is the folder's own regular files, never
    # what a symlink points at, and never a FIFO or a device
    raw = read_regular(results_md, MAX_EMBEDDED_BYTES, "results table", follow_symlinks=False)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ExotoolsError(f"cannot read {results_md}: {e}") from None
    title = text.splitlines()[0].lstrip("# ") if text else folder.name
    parts = [f"<h2>{html.escape(title)}</h2>"]
    from exotools.studies.tables import figure_files

    for png in figure_files(folder, text):
        image = read_regular(png, MAX_EMBEDDED_BYTES, "figure", follow_symlinks=False)
        data = base64.b64encode(image).decode()
        parts.append(f"<img src='data:image/png;base64,{data}'>")
    parts.append(_markdown_table_html(text))
    for rec in sorted(folder.glob("*/recording.html")):
        rec = rec.resolve()
        parts.append(
            f"<p><a href='{html.escape(_link(rec, out_parent))}'>recording: "
            f"{html.escape(rec.parent.name)}</a></p>"
        )
    count = len(load_results(folder)) if (folder / "results.json").exists() else 0
    parts.append(f"<p>{count} cases.</p>")
    return parts


def _link(path: Path, base: Path) -> str:
    """A link to `path` from a page in `base`: relative and percent-encoded ("./" first, so a
    folder named "javascript:..." is a path, never a URL scheme), or a file URI."""
    from urllib.parse import quote

    if path.is_relative_to(base):
        return "./" + quote(path.relative_to(base).as_posix())
    return path.as_uri()


def write_report(folders: list[Path], output: Path) -> int:
    """Write one HTML page over the study `folders` to `output`; return how many it holds.

    Paths that are not folders (the report itself, picked up by a shell glob such as
    `out/studies/*`) are skipped; a folder without a results.md is an error.
    """
    from exotools.atomic import atomic_write_text, check_writable

    check_writable(output)
    out_parent = output.resolve().parent
    from exotools.atomic_folder import check_apart

    studies = [f for f in folders if f.is_dir()]
    missing = [f for f in folders if not f.exists()]
    if missing:
        raise ExotoolsError(f"{missing[0]}: no such folder")
    if not studies:
        raise ExotoolsError(
            f"{folders[0]} is not a folder: give study folders (exotools study run --out DIR)"
            if folders
            else "no study folder given"
        )
    check_apart(studies, output, "the report")
    parts = [
        f"<html><head><meta charset='utf-8'><title>exotools studies</title><style>{_STYLE}"
        "</style></head><body>",
        "<h1>exotools studies</h1>",
    ]
    for folder in studies:
        parts += _study_section(folder, out_parent)
    parts.append("</body></html>")
    atomic_write_text(output, "\n".join(parts))
    return len(studies)
