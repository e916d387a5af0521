"""`env.step` of this checkout against the fixed reference release, 0.8.0 (commit 531c963).

    python scripts/bench_step_ab.py [--pairs 5] [--instructions] [--out benchmarks]
    python scripts/bench_step_ab.py --base /tmp/other      # any other built checkout

Without `--base` the reference is checked out (`git worktree`) into a cache folder and its kernels
are built there once (`--cache`, default ~/.cache/fluidgrip_env/ref-531c963).

Two measures, each in fresh processes, the reference's and this checkout's alternating:
- time (always): the Petri net's episodes on scenarios 1 and 5 and on random objects, `env.step`
  alone timed (the policy and the reset are not), the median over rounds of 20 episodes;
  the ratio new/ref of each alternating pair, then their median;
- instructions (`--instructions`, needs valgrind): the instructions a step executes, counted by
  callgrind, which no load on the machine changes. Each tree first records its own Petri net's
  actions, then replays them under callgrind for 2 and for 12 episodes (the two at once); the
  difference over the 10 extra episodes' steps is a step's count (its reset's share included,
  1/70 of a reset). OpenBLAS runs on one thread in every process (its idle threads' spinning
  would count), and every process has the same hash seed.

Writes nothing unless `--out DIR` (then DIR/step_ab.json and DIR/step_ab.md, with the command).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REFERENCE = "531c963"  # 0.8.0: 27 µs a step on the machine the design note names
SCENARIOS = ("1", "5", "random")

# common to both timers: the tree's env and Petri net (0.8.0 had its baselines at the top level)
SETUP = r"""
import os, sys, warnings
import numpy as np
warnings.simplefilter("error", UserWarning)  # an AOT mismatch (JIT fallback) must not pass
CPU = os.environ.get("BENCH_HOST_CPU")
if CPU:  # under valgrind: the host CPU as it is outside, so that the built kernels are taken
    import llvmlite.binding as ll
    _name, _feat = CPU.split(":", 1)
    class _Features:
        def flatten(self):
            return _feat
    ll.get_host_cpu_name = lambda: _name
    ll.get_host_cpu_features = lambda: _Features()
from fluidgrip_env import FluidGripEnv
scenario = sys.argv[1]
env = FluidGripEnv(scenario=scenario if scenario == "random" else int(scenario))
"""

# the tree's Petri net (its JIT-compiled helpers stay out of the callgrind replay)
POLICY = r"""
import importlib
try:
    import fluidgrip_env.policies as P
    assert os.path.dirname(os.path.dirname(P.__file__)) == os.environ["PYTHONPATH"]
except (ImportError, AssertionError):  # 0.8.0: the tree's top-level package of that name
    P = importlib.import_module("baselines.policies")
policy = P.PetriNetCoordination(env)
"""

TIMER = SETUP + POLICY + r"""
import time
clock = time.perf_counter
def episode(seed):
    obs, _ = env.reset(seed=seed)
    spent = 0.0
    for _ in range(env.k_max):
        a, _ = policy.predict(obs)
        t0 = clock()
        obs, _, te, tr, _ = env.step(a)
        spent += clock() - t0
        if te or tr:
            break
    return spent, env.k
for i in range(10):
    episode(i)
rounds = []
for r in range(12):
    spent = steps = 0
    for i in range(20):
        s, k = episode(100 + 20 * r + i)
        spent += s
        steps += k
    rounds.append(spent / steps * 1e6)
print(float(np.median(rounds)))
"""

RECORD = SETUP + POLICY + r"""
out = []
for i in range(12):
    obs, _ = env.reset(seed=i)
    acts = []
    for _ in range(env.k_max):  # 0.8.0's env did not truncate at k_max itself
        a, _ = policy.predict(obs)
        acts.append(np.asarray(a, np.float32))
        obs, _, te, tr, _ = env.step(a)
        if te or tr:
            break
    out.append(np.array(acts))
np.save(sys.argv[2], np.array(out, dtype=object), allow_pickle=True)
"""

REPLAY = SETUP + r"""
episodes = [np.asarray(e, np.float32) for e in np.load(sys.argv[2], allow_pickle=True)]
for i, acts in enumerate(episodes[:int(sys.argv[3])]):
    env.reset(seed=i)
    for a in acts:
        env.step(a)
"""


def start(tree: str, script: str, *args, prefix=(), extra_env=None) -> subprocess.Popen:
    # one hash seed for every process: dict layouts follow it, and with them the instruction
    # count of the same tree (CHANGELOG 0.17.0)
    env = {**os.environ, "PYTHONPATH": tree, "OPENBLAS_NUM_THREADS": "1", "PYTHONHASHSEED": "0",
           **(extra_env or {})}
    env.pop("FLUIDGRIP_JIT", None)
    return subprocess.Popen([*prefix, sys.executable, "-c", script, *args], env=env, cwd=tree,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(tree: str, proc: subprocess.Popen) -> str:
    out, err = proc.communicate()
    if proc.returncode != 0:
        raise RuntimeError(f"{tree}: {err[-1500:]}")
    return out + err


def run(tree: str, script: str, *args, **kw) -> str:
    return finish(tree, start(tree, script, *args, **kw))


def host_cpu() -> str:
    import llvmlite.binding as ll

    return f"{ll.get_host_cpu_name()}:{ll.get_host_cpu_features().flatten()}"


def instructions(tree: str, scenario: str, work: str) -> float:
    """Instructions per step (callgrind, the 12- minus the 2-episode replay)."""
    actions = os.path.join(work, f"actions-{abs(hash(tree))}-{scenario}.npy")
    run(tree, RECORD, scenario, actions)
    counts, steps = [], []
    # the two replays at once, one a core
    procs = {n: start(tree, REPLAY, scenario, actions, str(n),
                      prefix=("valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null"),
                      extra_env={"BENCH_HOST_CPU": host_cpu()}) for n in (2, 12)}
    for n, proc in procs.items():
        line = [x for x in finish(tree, proc).splitlines() if "Collected" in x][-1]
        counts.append(int(line.split(":")[-1].replace(",", "").strip()))
        steps.append(sum(len(a) for a in np.load(actions, allow_pickle=True)[:n]))
    return (counts[1] - counts[0]) / (steps[1] - steps[0])


def reference_tree(cache: str) -> str:
    """The reference release checked out and built in `cache` (once)."""
    marker = os.path.join(cache, ".built")
    if os.path.exists(marker):
        return cache
    if os.path.exists(cache):
        subprocess.run(["git", "-C", ROOT, "worktree", "remove", "--force", cache])
        shutil.rmtree(cache, ignore_errors=True)
    subprocess.run(["git", "-C", ROOT, "worktree", "add", "--detach", cache, REFERENCE],
                   check=True, capture_output=True)
    build = ("fluidgrip_env.aot_build" if os.path.exists(
        os.path.join(cache, "fluidgrip_env", "aot_build.py")) else "fluidgrip_env.compiled.build")
    subprocess.run([sys.executable, "-m", build], cwd=cache, check=True,
                   env={**os.environ, "PYTHONPATH": cache}, capture_output=True)
    open(marker, "w").close()
    return cache


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", help="a built checkout to compare with instead of the reference")
    ap.add_argument("--cache", default=os.path.expanduser(
        f"~/.cache/fluidgrip_env/ref-{REFERENCE}"), help="where the reference is checked out")
    ap.add_argument("--pairs", type=int, default=5, help="alternating process pairs per "
                    "scenario for the time (1-50, default 5)")
    ap.add_argument("--instructions", action="store_true",
                    help="also count instructions per step with valgrind (deterministic)")
    ap.add_argument("--out", help="write step_ab.json and step_ab.md into this folder")
    args = ap.parse_args()
    if not 1 <= args.pairs <= 50:
        ap.error(f"--pairs must be 1-50, got {args.pairs}")
    if args.instructions and shutil.which("valgrind") is None:
        ap.error("--instructions needs valgrind (apt-get install valgrind)")
    base = args.base or reference_tree(args.cache)
    label = "0.8.0 (531c963)" if args.base is None else args.base
    result = {"command": "python scripts/bench_step_ab.py " + " ".join(sys.argv[1:]),
              "reference": label, "scenarios": {}}
    with tempfile.TemporaryDirectory() as work:
        for scenario in SCENARIOS:
            pairs = []
            for _ in range(args.pairs):
                ref = float(run(base, TIMER, scenario).split()[-1])
                new = float(run(ROOT, TIMER, scenario).split()[-1])
                pairs.append({"ref_us": ref, "new_us": new, "ratio": new / ref})
            row = {"pairs": pairs,
                   "ratio_median": statistics.median(p["ratio"] for p in pairs)}
            if args.instructions:
                ref_i, new_i = instructions(base, scenario, work), instructions(ROOT, scenario,
                                                                                 work)
                row |= {"ref_instructions": ref_i, "new_instructions": new_i,
                        "instruction_ratio": new_i / ref_i}
            result["scenarios"][scenario] = row
    lines = [f"Command: `{result['command']}`; reference: {label}", "",
             "`env.step` alone, the Petri net's episodes, alternating fresh processes "
             "(µs: the median over rounds of 20 episodes)", "",
             "| scenario | ref µs (per pair) | new µs (per pair) | new/ref, median of the pairs |"
             + (" instructions ref / new | ratio |" if args.instructions else ""),
             "|---|---|---|---|" + ("---|---|" if args.instructions else "")]
    for scenario, row in result["scenarios"].items():
        ref = ", ".join(f"{p['ref_us']:.1f}" for p in row["pairs"])
        new = ", ".join(f"{p['new_us']:.1f}" for p in row["pairs"])
        line = f"| {scenario} | {ref} | {new} | {row['ratio_median']:.3f} |"
        if args.instructions:
            line += (f" {row['ref_instructions']:.0f} / {row['new_instructions']:.0f} | "
                     f"{row['instruction_ratio']:.3f} |")
        lines.append(line)
    result["version"] = checkout_version()
    lines += ["", f"Measured on {result['version']}." + (
        f" {_previous(args.out, args.instructions)}" if args.out else "")]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        from fluidgrip_env.baselines.results_store import write_report

        write_report(args.out, "step_ab", result, text)
    return 0


def checkout_version() -> str:
    """This checkout's package version (pyproject.toml), and its commit where git knows it."""
    with open(os.path.join(ROOT, "pyproject.toml")) as fh:  # tomllib is Python 3.11's
        version = re.search(r'^version = "([^"]+)"', fh.read(), re.M).group(1)
    git = ["git", "-C", ROOT]
    commit = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    if commit and subprocess.run([*git, "status", "--porcelain", "--untracked-files=no"],
                                 capture_output=True, text=True).stdout.strip():
        commit += " with uncommitted changes"
    return f"{version} ({commit})" if commit else version


def _previous(out: str, instructions: bool) -> str:
    """What the run this one replaces in `out` gave, so that a drift shows in the diff."""
    path = os.path.join(out, "step_ab.json")
    if not os.path.isfile(path):
        return "No earlier run in this folder."
    with open(path) as fh:
        old = json.load(fh)
    key = "instruction_ratio" if instructions else "ratio_median"
    ratios = [row.get(key) for row in old.get("scenarios", {}).values()]
    if not ratios or None in ratios:
        return "The run it replaces has no such ratios."
    what = "instructions" if instructions else "time"
    return (f"The run it replaces ({old.get('version', 'its version not recorded')}, against "
            f"{old.get('reference', '?')}) gave {what} " + " / ".join(f"{r:.3f}" for r in ratios)
            + ".")


if __name__ == "__main__":
    sys.exit(main())
