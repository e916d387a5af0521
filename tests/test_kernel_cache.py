"""The kernel cache is dropped when any kernel source changes, not only the cached function's."""

import hashlib
import shutil

import fluidgrip_env.compiled.cache as kc


def _fake_package(tmp_path):
    pkg = tmp_path / "fluidgrip_env"
    for name in kc.KERNEL_SOURCES:
        (pkg / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(kc.PACKAGE / name, pkg / name)
    cache = pkg / "__pycache__"
    cache.mkdir()
    return pkg, cache


def test_stale_cache_is_removed_once_and_again_after_an_edit(tmp_path, monkeypatch):
    pkg, cache = _fake_package(tmp_path)
    monkeypatch.setattr(kc, "PACKAGE", pkg)
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    (cache / "closed_loop.closed_loop_sample-1.py311.nbi").write_text("x")
    (cache / "closed_loop.closed_loop_sample-1.py311.1.nbc").write_text("x")
    assert kc.ensure_fresh()  # no stamp yet: whatever is cached may be stale
    assert not list(cache.glob("*.nb?"))
    (cache / "closed_loop.closed_loop_sample-1.py311.nbi").write_text("x")
    assert not kc.ensure_fresh()  # sources unchanged: the cache stays
    assert (cache / "closed_loop.closed_loop_sample-1.py311.nbi").exists()
    # an edit in a callee's file (numba itself only watches the caller's file)
    dyn = pkg / "plant" / "dynamics.py"
    dyn.write_text(dyn.read_text() + "\n# edited\n")
    assert kc.ensure_fresh()
    assert not (cache / "closed_loop.closed_loop_sample-1.py311.nbi").exists()


def test_custom_cache_dir(tmp_path, monkeypatch):
    pkg, _ = _fake_package(tmp_path / "src")
    root = tmp_path / "numba-cache"
    # numba's name for the cache directory of plant/*.py
    sub = root / f"plant_{hashlib.sha1(str(pkg / 'plant').encode()).hexdigest()}"
    sub.mkdir(parents=True)
    other = root / "someone_else"
    other.mkdir()
    (sub / "dynamics.rhs-1.py311.nbi").write_text("x")
    (other / "dynamics.rhs-1.py311.nbi").write_text("x")
    monkeypatch.setattr(kc, "PACKAGE", pkg)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(root))
    assert kc.ensure_fresh()
    assert not (sub / "dynamics.rhs-1.py311.nbi").exists()
    assert (other / "dynamics.rhs-1.py311.nbi").exists()  # another package's cache is kept
    assert not kc.ensure_fresh()
