"""Keeps numba's on-disk cache of the compiled kernels consistent with their sources.

numba invalidates a cached function only when its own file changes, yet the cached machine code
includes every jitted function it calls from other files (numba's docs, "Cache invalidation fails
to recognize changes in functions defined in a different file"). Editing `plant/dynamics.py`
alone would leave `closed_loop_sample` running the old right-hand side. So at import, before any
kernel loads, the cache files of this package are deleted whenever the hash over all kernel
sources differs from the one recorded beside them.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]  # fluidgrip_env/
# every module with @njit code, and the layouts they read constants from
KERNEL_SOURCES = ("simulation/sample.py", "plant/bundles.py", "plant/dynamics.py",
                  "plant/integrator.py", "plant/layout.py", "control/controller.py",
                  "control/detection.py", "control/layout.py", "coordination/petri.py",
                  "envs/encoding.py", "envs/episode.py", "task.py", "layout.py", "jit.py")
STAMP = "kernel-sources.sha1"


def sources_digest() -> str:
    h = hashlib.sha1()
    for name in KERNEL_SOURCES:
        h.update(name.encode())
        h.update((PACKAGE / name).read_bytes())
    return h.hexdigest()


def cache_dirs() -> tuple[list[Path], Path]:
    """Where numba keeps the kernels' cache files, and where the stamp goes: __pycache__ beside
    each source, or with NUMBA_CACHE_DIR one directory per source directory, named as numba's
    `_CacheLocator.get_suitable_cache_subpath` names it (directory name + SHA1 of its path)."""
    src_dirs = sorted({(PACKAGE / name).parent for name in KERNEL_SOURCES})
    custom = os.environ.get("NUMBA_CACHE_DIR")
    if custom:
        root = Path(custom).absolute()
        dirs = [root / f"{d.name}_{hashlib.sha1(str(d).encode()).hexdigest()}" for d in src_dirs]
        tag = hashlib.sha1(str(PACKAGE).encode()).hexdigest()[:12]
        return dirs, root / f"{PACKAGE.name}-{tag}-{STAMP}"
    return [d / "__pycache__" for d in src_dirs], PACKAGE / "__pycache__" / STAMP


def ensure_fresh() -> bool:
    """Delete stale kernel caches; True if any were deleted. Never raises: where the cache is
    not writable numba's own per-file invalidation is all there is."""
    try:
        digest = sources_digest()
        dirs, stamp = cache_dirs()
        if stamp.is_file() and stamp.read_text().strip() == digest:
            return False
        removed = False
        for d in dirs:
            if not d.is_dir():
                continue
            for f in list(d.glob("*.nbi")) + list(d.glob("*.nbc")):
                f.unlink(missing_ok=True)
                removed = True
        stamp.parent.mkdir(parents=True, exist_ok=True)
        tmp = stamp.with_name(f"{stamp.name}.{os.getpid()}.tmp")
        tmp.write_text(digest + "\n")
        os.replace(tmp, stamp)  # atomic: a process starting meanwhile never reads half a stamp
        return removed
    except OSError:
        return False
