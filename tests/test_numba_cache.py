"""The compiled loops' cache follows their sources: numba alone keys a function by its own file,
and would keep running an inlined helper's old code after an edit of the helper's file."""

from beltlab.integrators.numba_cache import refresh


def test_a_changed_source_clears_the_cache_and_an_unchanged_one_keeps_it(tmp_path):
    (tmp_path / "loop.py").write_text("def f(): pass\n")
    (tmp_path / "helper.py").write_text("x = 1\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    entries = [cache / "loop.f-1.py311.nbi", cache / "loop.f-1.py311.1.nbc"]
    bytecode = cache / "loop.cpython-311.pyc"
    bytecode.write_bytes(b"python's own")
    for f in entries:
        f.write_bytes(b"cached")
    assert refresh(tmp_path)  # no stamp yet: the cache cannot be trusted
    assert not any(f.exists() for f in entries)
    for f in entries:
        f.write_bytes(b"cached")
    assert not refresh(tmp_path) and all(f.exists() for f in entries)
    (tmp_path / "helper.py").write_text("x = 2\n")  # the inlined helper's file, not the loop's
    assert refresh(tmp_path)
    assert not any(f.exists() for f in entries)
    assert bytecode.exists()  # only numba's files go


def test_editor_locks_and_links_to_nowhere_are_not_sources_and_never_fail_an_import(tmp_path):
    """An editor's lock file is a dangling symlink named .#x.py; reading it used to raise."""
    (tmp_path / "loop.py").write_text("def f(): pass\n")
    assert refresh(tmp_path)
    (tmp_path / ".#loop.py").symlink_to(tmp_path / "nowhere")
    (tmp_path / "gone.py").symlink_to(tmp_path / "nowhere")
    assert not refresh(tmp_path)  # neither changes the digest, nor raises
