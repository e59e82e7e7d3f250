"""pymgran/__init__.py: the numba cache folder."""


def test_numba_cache_follows_the_kernels_sources(tmp_path, monkeypatch):
    """numba's cache folder is keyed by the content of every kernel source: an edit to
    any of them (here a stand-in file) gives a new folder, under PYMGRAN_CACHE."""
    import pymgran

    monkeypatch.setenv("PYMGRAN_CACHE", str(tmp_path))
    src = tmp_path / "kernel.py"
    src.write_text("a = 1\n")
    monkeypatch.setattr(pymgran, "_NUMBA_SOURCES", (*pymgran._NUMBA_SOURCES, str(src)))
    first = pymgran._numba_cache_dir()
    assert first.startswith(str(tmp_path / "numba"))
    assert pymgran._numba_cache_dir() == first
    src.write_text("a = 2\n")
    assert pymgran._numba_cache_dir() != first
