"""Publishing a study's run folder into results/: its small files copied byte for byte, a
manifest of their hashes, and the check that a published folder is still what was published."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

from exotools.atomic import atomic_write_text
from exotools.errors import ExotoolsError
from exotools.provenance import strict_json
from exotools.safe_read import read_regular
from exotools.studies.running import MANIFEST, load_results
from exotools.studies.tables import figure_files

#: the files of a study folder that `publish` commits: results, table, figures
PUBLISHED = ("results.json", "results.md", "*.png", "*.svg")
MANIFEST_FORMAT = "exotools.published_study"


def _check_committable(folder: Path, records: list[dict]) -> None:
    """Refuse results that name another machine's files: an absolute path in a record, or a
    study file in results.md that is absolute or not committed."""
    from exotools.provenance import absolute_paths, tracked

    found = sorted(absolute_paths(records))
    if found:
        raise ExotoolsError(
            f"{folder}: the runs record absolute paths ({found[0]!r}); results hold paths "
            "relative to the checkout: run the study from its root with relative paths"
        )
    table = folder / "results.md"
    text = (
        read_regular(table, MAX_PAGE_BYTES, "results table").decode("utf-8", "replace")
        if table.exists()
        else ""
    )
    source = re.search(r"Study file: `([^`]*)`", text)
    if source:
        name = source.group(1)
        if Path(name).is_absolute() or tracked(name) is False or not Path(name).exists():
            raise ExotoolsError(
                f"{table} names the study file {name!r}, which is not a committed file of this "
                "checkout (relative to it): commit the study file and run it from there"
            )


#: the largest results table or manifest a publish or a check reads
MAX_PAGE_BYTES = 16 << 20

#: the largest table or figure `publish` copies
MAX_PUBLISHED_BYTES = 32 << 20


def publish(folder: Path, results_dir: Path) -> Path:
    """Copy a study folder's small files (results without tracebacks, table, figures) into
    results/<study>/, replacing that folder whole (exotools.atomic_folder): an interrupted
    publish leaves the old published study or the new one. The table and figures are copied
    byte for byte; MANIFEST records the folder they came from, the commit that published them
    and every file's SHA-256 (`check_published` holds them to it).

    Into a git checkout (results/ to commit), results that name absolute paths or
    uncommitted study files are refused."""
    from exotools.atomic_folder import check_apart, check_replaceable, staging_folder, swap_in
    from exotools.provenance import commit_id, file_sha256, in_checkout, relative_path

    target = results_dir / folder.resolve().name
    if target.resolve() == folder.resolve():
        raise ExotoolsError(
            f"{folder} is already the published folder {target}: publish a study's run folder "
            "(exotools study run --out DIR) into it"
        )
    check_apart([folder], target, "the published folder")
    records = load_results(folder)
    clean = [{k: v for k, v in r.items() if k not in ("trace", "resumed")} for r in records]
    if in_checkout(results_dir):
        _check_committable(folder, clean)
    check_replaceable(target, _published_names(target))
    published_at = commit_id()  # before the staging folder, which would make the tree dirty
    staging = staging_folder(target)
    try:
        atomic_write_text(staging / "results.json", strict_json(clean))
        for path in _published_files(folder):
            # the folder's own regular files: never a symlink's target or a FIFO
            data = read_regular(path, MAX_PUBLISHED_BYTES, "a study's file", follow_symlinks=False)
            (staging / path.name).write_bytes(data)
        manifest = {
            "format": MANIFEST_FORMAT,
            "version": 1,
            "published_from": relative_path(folder),
            "published_at_commit": published_at,
            "files": {p.name: file_sha256(p) for p in sorted(staging.iterdir())},
        }
        atomic_write_text(staging / MANIFEST, strict_json(manifest))
        swap_in(staging, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return target


def _published_files(folder: Path) -> list[Path]:
    """What a publish copies from a run's folder besides its records: results.md and the
    figures it lists, each as PNG and, where drawn, SVG."""
    table = folder / "results.md"
    if not table.is_file():
        raise ExotoolsError(f"{folder}: no results.md (`exotools study render` writes it)")
    text = read_regular(table, MAX_PAGE_BYTES, "results table", follow_symlinks=False)
    try:
        pngs = figure_files(folder, text.decode())
    except UnicodeDecodeError as e:
        raise ExotoolsError(f"cannot read {table}: {e}") from None
    svgs = [png.with_suffix(".svg") for png in pngs]
    return [table, *pngs, *(svg for svg in svgs if svg.exists() or svg.is_symlink())]


def _published_names(folder: Path) -> set[str]:
    """The files of `folder` that a publish writes (what PUBLISHED matches, and MANIFEST)."""
    return {path.name for pattern in PUBLISHED for path in folder.glob(pattern)} | {MANIFEST}


def check_published(folder: Path) -> None:
    """Refuse a published folder whose files are not the copies its MANIFEST lists (edited,
    re-rendered, added or removed after publishing); a folder without one (published before
    manifests) passes."""
    import json

    from exotools.provenance import file_sha256

    path = folder / MANIFEST
    if not path.exists():
        return
    try:
        manifest = json.loads(read_regular(path, MAX_PAGE_BYTES, "manifest"))
        files = manifest["files"]
        if manifest.get("format") != MANIFEST_FORMAT or not isinstance(files, dict):
            raise ValueError("not a manifest")
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as e:
        raise ExotoolsError(f"cannot read {path}: {e}") from None
    held = _published_names(folder) - {MANIFEST}
    changed = sorted(
        name
        for name in held | set(files)
        if name not in files
        or not (folder / name).exists()
        or file_sha256(folder / name) != files[name]
    )
    if changed:
        raise ExotoolsError(
            f"{folder}: {', '.join(changed)} differ from what was published "
            f"({MANIFEST}: copies of {manifest.get('published_from')}); publish the run's "
            "folder again instead of editing or re-rendering the published one"
        )
