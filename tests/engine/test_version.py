"""ENGINE_VERSION keys the caches of beds and runs, and its digest the compiled cache: it must
follow the engine's code and only its code."""
import shutil
from pathlib import Path

import soilbin.engine
from soilbin.engine.version import CODE_DIGEST, ENGINE_VERSION, RELEASE, code_digest

ENGINE = Path(soilbin.engine.__file__).resolve().parent


def _copy(tmp_path):
    folder = tmp_path / "engine"
    for path in ENGINE.rglob("*.py"):
        target = folder / path.relative_to(ENGINE)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, target)
    return folder


def _edit(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def test_version_names_the_release_and_the_code():
    assert CODE_DIGEST == code_digest()
    assert ENGINE_VERSION == f"{RELEASE}+{CODE_DIGEST[:12]}"


def test_docstrings_comments_and_layout_do_not_change_the_digest(tmp_path):
    folder = _copy(tmp_path)
    before = code_digest(folder)
    assert before == code_digest(ENGINE)
    _edit(folder / "contact" / "normal.py", '"""Normal slot', '"""The normal slot')
    _edit(folder / "contact" / "normal.py", "    return kn * (un - unp)\n",
          "    # the normal spring\n    return (kn\n            * (un - unp))\n")
    assert code_digest(folder) == before


def test_a_change_of_code_changes_the_digest(tmp_path):
    folder = _copy(tmp_path)
    before = code_digest(folder)
    _edit(folder / "contact" / "normal.py", "    return kn * (un - unp)\n",
          "    return kn * (un - unp) * 1.0\n")
    assert code_digest(folder) != before


def test_a_new_module_changes_the_digest(tmp_path):
    folder = _copy(tmp_path)
    before = code_digest(folder)
    (folder / "extra.py").write_text("X = 1\n")
    assert code_digest(folder) != before


def test_the_compiled_cache_is_cleared_when_the_code_digest_changes(tmp_path, monkeypatch):
    from soilbin.engine import _jit_cache

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(_jit_cache, "_HERE", tmp_path)
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    stamp = cache / "soilbin-sources.sha256"
    stamp.write_text("the digest of an older engine")
    stale = [cache / "forces.sphere_pair_forces-1.py311.nbi", cache / "forces.x.nbc"]
    for f in stale:
        f.write_bytes(b"machine code")
    _jit_cache.clear_stale_cache()
    assert not any(f.exists() for f in stale)
    assert stamp.read_text() == code_digest()
    fresh = cache / "forces.y.nbi"
    fresh.write_bytes(b"machine code")
    _jit_cache.clear_stale_cache()  # same code: the cache stays
    assert fresh.exists()


def test_the_caches_of_sub_packages_are_cleared_too(tmp_path, monkeypatch):
    # a kernel of engine/contact/ that inlines an edited function of engine/ (or the reverse)
    # must not run stale code: every package's cache shares the one digest
    from soilbin.engine import _jit_cache

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(_jit_cache, "_HERE", tmp_path)
    (tmp_path / "contact").mkdir()
    (tmp_path / "contact" / "__init__.py").write_text("")
    cache = tmp_path / "contact" / "__pycache__"
    cache.mkdir()
    (cache / _jit_cache.STAMP).write_text("the digest of an older engine")
    stale = cache / "passes.sphere_pair_forces-1.py311.nbi"
    stale.write_bytes(b"machine code")
    _jit_cache.clear_stale_cache()
    assert not stale.exists()
    assert (cache / _jit_cache.STAMP).read_text() == code_digest()


def test_the_cache_under_numba_cache_dir_is_checked_too(tmp_path, monkeypatch):
    from soilbin.engine import _jit_cache

    here = tmp_path / "engine"
    here.mkdir()
    monkeypatch.setattr(_jit_cache, "_HERE", here)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba-cache"))
    user = _jit_cache.cache_folders(here)[1]
    user.mkdir(parents=True)
    (user / _jit_cache.STAMP).write_text("the digest of the other math mode")
    stale = user / "forces.sphere_pair_forces-1.py311.nbi"
    stale.write_bytes(b"machine code")
    _jit_cache.clear_stale_cache()
    assert not stale.exists()
    assert (user / _jit_cache.STAMP).read_text() == code_digest()
    assert (here / "__pycache__" / _jit_cache.STAMP).read_text() == code_digest()
