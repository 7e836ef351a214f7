"""Strict JSON and the hashes that identify a run."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from exotools.provenance import code_sha256, file_sha256, strict_json


def test_strict_json_turns_nan_and_infinities_into_null():
    text = strict_json({"a": math.nan, "b": [1.0, math.inf, {"c": -math.inf}], "d": 2})
    assert json.loads(
        text, parse_constant=lambda name: (_ for _ in ()).throw(ValueError(name))
    ) == {
        "a": None,
        "b": [1.0, None, {"c": None}],
        "d": 2,
    }


def test_hashes_change_with_the_bytes(tmp_path):
    path = tmp_path / "f"
    path.write_bytes(b"one")
    first = file_sha256(path)
    path.write_bytes(b"two")
    assert file_sha256(path) != first
    assert len(code_sha256()) == 64 and code_sha256() == code_sha256()


def test_an_output_folder_is_probed_before_any_work(tmp_path):
    import pytest

    from exotools.atomic import check_writable_folder
    from exotools.errors import ExotoolsError

    assert check_writable_folder(tmp_path / "a" / "b" / "c") == tmp_path / "a" / "b" / "c"
    assert not (tmp_path / "a").exists()  # probing creates nothing
    (tmp_path / "file").write_text("x")
    with pytest.raises(ExotoolsError, match="not a folder"):
        check_writable_folder(tmp_path / "file")
    with pytest.raises(ExotoolsError, match="cannot write in '/proc'"):
        check_writable_folder("/proc/exotools/run")


def test_what_a_command_writes_into_the_checkout_does_not_dirty_its_own_record(tmp_path):
    """The cross-check wrote into tracked results/ and then read the tree: every row it wrote
    said "+dirty". The commit is read once per process, before the work, so a file the
    process writes afterwards is not in its record."""
    from exotools.provenance import commit_id

    root = Path(__file__).resolve().parents[1]
    commit_id.cache_clear()
    before = commit_id()
    written = root / f".provenance_probe_{os.getpid()}"
    try:
        written.write_text("a file this process wrote")
        assert commit_id() == before
    finally:
        written.unlink()
        commit_id.cache_clear()
    if before != "unknown":  # a checkout: a fresh process reads the tree as it is now
        assert commit_id().removesuffix("+dirty") == before.removesuffix("+dirty")
