"""Strict JSON and the hashes that identify a run."""

from __future__ import annotations

import json
import math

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
