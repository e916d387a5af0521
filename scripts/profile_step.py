"""Where the instructions of one `env.step` go, counted by callgrind (no load changes them).

    python scripts/profile_step.py [--out benchmarks]

The Petri net's actions are recorded (as `bench_step_ab.py` records them), then replayed under
callgrind for 2 and for 12 episodes, both at once; the difference over the 10 extra episodes'
steps is a step's count. Split by callgrind's inclusive costs:
- the compiled step: numba's entry point `step_sample` with its argument unboxing;
- of it, the plant: `integrate_sample` (RK4 with the right-hand side inlined, the sines and
  cosines it calls);
- Python around it: the rest of `env.step` (the env's and the core's methods, the info, the
  copies of the action and the observation).
Also the calls of `integrate_sample` per step (the rest test, the step clear of the stops and
its redo count one each). Writes nothing unless `--out DIR` (then DIR/step_profile.json and .md).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_spec = importlib.util.spec_from_file_location("bench_step_ab",
                                               os.path.join(ROOT, "scripts", "bench_step_ab.py"))
ab = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ab)

ENTRY = "_pycc_method_step_sample"  # numba's AOT wrapper of episode.step_sample
PLANT = "integrator::integrate_sample"


def _costs(path: str) -> dict[str, int]:
    """Inclusive instructions per function of a callgrind file (callgrind_annotate)."""
    out = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", path],
                         capture_output=True, text=True, check=True).stdout
    costs = {}
    for line in out.splitlines():
        m = re.match(r"\s*([\d,]+) \(\s*[\d.]+%\)\s+(.*)", line)
        if m:
            name = m.group(2)
            costs[name] = costs.get(name, 0) + int(m.group(1).replace(",", ""))
    return costs


def _calls(path: str, needle: str) -> int:
    """Calls of the functions whose name holds `needle` (the callgrind file's calls= lines)."""
    names, total, callee = {}, 0, None
    with open(path) as fh:
        for line in fh:
            m = re.match(r"c?fn=\((\d+)\)(?: (.*))?", line)
            if m and m.group(2):
                names[m.group(1)] = m.group(2)
            m = re.match(r"cfn=\((\d+)\)", line)
            if m:
                callee = names.get(m.group(1), "")
            elif line.startswith("calls=") and callee and needle in callee:
                total += int(line.split()[0][6:])
    return total


def _one(costs: dict, needle: str) -> int:
    return sum(v for k, v in costs.items() if needle in k)


def profile(scenario: str, work: str) -> dict:
    actions = os.path.join(work, f"actions-{scenario}.npy")
    ab.run(ROOT, ab.RECORD, scenario, actions)
    files = {n: os.path.join(work, f"cg-{scenario}-{n}.out") for n in (2, 12)}
    procs = {n: ab.start(ROOT, ab.REPLAY, scenario, actions, str(n),
                         prefix=("valgrind", "--tool=callgrind", f"--callgrind-out-file={f}"),
                         extra_env={"BENCH_HOST_CPU": ab.host_cpu()})
             for n, f in files.items()}
    for proc in procs.values():
        ab.finish(ROOT, proc)
    episodes = np.load(actions, allow_pickle=True)
    steps = sum(len(a) for a in episodes[2:12])
    c = {n: _costs(f) for n, f in files.items()}

    def per_step(needle):
        return (_one(c[12], needle) - _one(c[2], needle)) / steps

    total = per_step("PROGRAM TOTALS")
    entry, plant = per_step(ENTRY), per_step(PLANT)
    calls = (_calls(files[12], PLANT) - _calls(files[2], PLANT)) / steps
    return {"steps": steps, "total": total, "compiled_step": entry, "plant": plant,
            "python": total - entry, "integrate_calls_per_step": calls}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", help="write step_profile.json and step_profile.md into this folder")
    args = ap.parse_args()
    for tool in ("valgrind", "callgrind_annotate"):
        if shutil.which(tool) is None:
            ap.error(f"needs {tool} (apt-get install valgrind)")
    result = {"command": "python scripts/profile_step.py " + " ".join(sys.argv[1:]),
              "scenarios": {}}
    with tempfile.TemporaryDirectory() as work:
        for scenario in ab.SCENARIOS:
            result["scenarios"][scenario] = profile(scenario, work)
    lines = [f"Command: `{result['command']}`", "",
             "Instructions per `env.step` (callgrind, the Petri net's actions replayed; the "
             "share of the step in brackets)", "",
             "| scenario | step | compiled step | of it the plant (RK4 + rhs) | Python around "
             "it | integrate_sample calls a step |", "|---|---|---|---|---|---|"]
    for scenario, r in result["scenarios"].items():
        t = r["total"]
        lines.append(f"| {scenario} | {t:.0f} | {r['compiled_step']:.0f} "
                     f"({r['compiled_step'] / t:.0%}) | {r['plant']:.0f} ({r['plant'] / t:.0%}) "
                     f"| {r['python']:.0f} ({r['python'] / t:.0%}) | "
                     f"{r['integrate_calls_per_step']:.2f} |")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        from fluidgrip_env.baselines.results_store import write_report

        write_report(args.out, "step_profile", result, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
