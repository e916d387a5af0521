"""The install's time and size, the env alone's, and the suite's time, for the README.

    python scripts/bench_install.py --out benchmarks

Times `FORCE=1 bash scripts/install.sh` (a reinstall into this Python), sums the files of the
installed distributions that `fluidgrip-env[rl,ray,dev]` needs, installs the env alone
(`pip install .`) into a new temporary venv and measures it, and times `python -m pytest -q`.
"""

from __future__ import annotations

import argparse
import importlib.metadata as md
import os
import platform
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _timed(cmd, **kw) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **kw)
    return time.perf_counter() - t0


def closure_bytes(name: str, extras: tuple) -> int:
    """Bytes of the installed files of `name` and every distribution it needs with `extras`."""
    from packaging.requirements import Requirement

    seen: dict = {}
    todo = [(name, extras)]
    while todo:
        n, ex = todo.pop()
        key = n.lower().replace("_", "-")
        if key in seen:
            continue
        try:
            seen[key] = dist = md.distribution(n)
        except md.PackageNotFoundError:
            continue
        for r in dist.requires or []:
            req = Requirement(r)
            if req.marker is None or any(req.marker.evaluate({"extra": e}) for e in ("", *ex)):
                todo.append((req.name, tuple(req.extras)))
    return sum(os.path.getsize(d.locate_file(f)) for k, d in seen.items() if k != name
               for f in d.files or [] if os.path.isfile(d.locate_file(f)))


def du(path: str) -> int:
    return sum(os.path.getsize(os.path.join(r, f)) for r, _, fs in os.walk(path) for f in fs
               if os.path.isfile(os.path.join(r, f)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", help="folder of install.{json,md} (default: a temporary one)")
    args = ap.parse_args(argv)
    from fluidgrip_env.baselines.results_store import out_or_temporary, write_report

    out = out_or_temporary(args.out, "bench_install")
    install = _timed(["bash", "scripts/install.sh"], cwd=ROOT, env={**os.environ, "FORCE": "1"})
    size = closure_bytes("fluidgrip-env", ("rl", "ray", "dev"))
    with tempfile.TemporaryDirectory() as tmp:
        venv = os.path.join(tmp, "venv")
        subprocess.run([sys.executable, "-m", "venv", venv], check=True)
        alone = _timed([os.path.join(venv, "bin", "pip"), "install", "-q", ROOT])
        alone_size = du(os.path.join(venv, "lib"))
    suite = _timed([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"], cwd=ROOT)
    result = {"command": "python scripts/bench_install.py " + " ".join(argv or sys.argv[1:]),
              "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python "
                         f"{platform.python_version()}",
              "install_s": install, "install_gib": size / 2**30, "env_alone_s": alone,
              "env_alone_gib": alone_size / 2**30, "suite_s": suite}
    text = (f"Command: `{result['command'].strip()}`\n\nMachine: {result['machine']}.\n\n"
            f"| what | time | size |\n|---|---|---|\n"
            f"| `scripts/install.sh` (rl, ray, dev) | {install:.0f} s | {size / 2**30:.2f} GiB |\n"
            f"| `pip install .` into a new venv | {alone:.0f} s | {alone_size / 2**30:.2f} GiB |\n"
            f"| `python -m pytest -q` | {suite:.0f} s | |\n")
    write_report(out, "install", result, text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
