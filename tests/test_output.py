"""Atomic writes: a failure leaves neither a partial target nor a temporary file."""

import pytest

from experiments.output import atomic_path, write_text


def test_failed_write_leaves_old_file(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert target.read_text() == "old"
    assert list(tmp_path.iterdir()) == [target]


def test_write_replaces_and_keeps_normal_permissions(tmp_path):
    target = tmp_path / "sub" / "out.txt"
    write_text(target, "new")
    assert target.read_text() == "new"
    assert target.stat().st_mode & 0o044  # readable by others, unlike mkstemp's 0600
