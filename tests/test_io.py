"""Tests for trackkit.io: atomic writes leave either the old or the new file, never a partial one."""

from __future__ import annotations

import hashlib
import os
import stat

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trackkit.io import atomic_path, atomic_write_bytes, atomic_write_text, file_sha256


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if ".tmp" in p.name)


def test_write_bytes_and_text_round_trip(tmp_path):
    target = atomic_write_bytes(tmp_path / "a.bin", b"\x00\x01abc")
    assert target.read_bytes() == b"\x00\x01abc"
    atomic_write_text(tmp_path / "b.csv", "t,x\r\n0,1\n")
    # No newline translation: bytes are exactly the text.
    assert (tmp_path / "b.csv").read_bytes() == b"t,x\r\n0,1\n"
    assert _leftovers(tmp_path) == []


def test_overwrite_replaces_content_and_keeps_mode(tmp_path):
    target = tmp_path / "out.toml"
    target.write_text("old")
    os.chmod(target, 0o640)
    atomic_write_text(target, "new")
    assert target.read_text() == "new"
    assert stat.S_IMODE(target.stat().st_mode) == 0o640


def test_new_file_gets_umask_mode_not_0600(tmp_path):
    target = atomic_write_text(tmp_path / "n.txt", "x")
    umask = os.umask(0o022)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask


@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt()])
def test_atomic_path_exception_leaves_old_file_and_no_temp(tmp_path, exc):
    target = tmp_path / "summary.png"
    target.write_bytes(b"old")
    with pytest.raises(type(exc)):
        with atomic_path(target) as tmp:
            assert tmp.parent == tmp_path
            assert tmp.suffix == ".png"
            tmp.write_bytes(b"partial")
            raise exc
    assert target.read_bytes() == b"old"
    assert _leftovers(tmp_path) == []


def test_atomic_path_exception_on_new_target_creates_nothing(tmp_path):
    target = tmp_path / "new.rrd"
    with pytest.raises(ValueError, match="bad"):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"partial")
            raise ValueError("bad")
    assert list(tmp_path.iterdir()) == []


def test_missing_folder_named(tmp_path):
    missing = tmp_path / "nope" / "x.csv"
    with pytest.raises(FileNotFoundError, match="nope"):
        atomic_write_text(missing, "x")


def test_directory_target_rejected(tmp_path):
    with pytest.raises(IsADirectoryError, match=str(tmp_path.name)):
        atomic_write_bytes(tmp_path, b"x")


def test_type_errors_name_the_file(tmp_path):
    with pytest.raises(TypeError, match="f.bin"):
        atomic_write_bytes(tmp_path / "f.bin", "not bytes")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="f.txt"):
        atomic_write_text(tmp_path / "f.txt", b"not text")  # type: ignore[arg-type]


@settings(max_examples=30, deadline=None)
@given(data=st.binary(max_size=5000), chunk=st.integers(min_value=1, max_value=4096))
def test_sha256_matches_hashlib_for_any_chunk(tmp_path_factory, data, chunk):
    path = tmp_path_factory.mktemp("h") / "f.bin"
    path.write_bytes(data)
    assert file_sha256(path, chunk=chunk) == hashlib.sha256(data).hexdigest()


def test_sha256_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="ghost.bin"):
        file_sha256(tmp_path / "ghost.bin")
    (tmp_path / "f").write_bytes(b"x")
    with pytest.raises(ValueError, match="chunk"):
        file_sha256(tmp_path / "f", chunk=0)
    with pytest.raises(TypeError, match="chunk"):
        file_sha256(tmp_path / "f", chunk=1.5)  # type: ignore[arg-type]
