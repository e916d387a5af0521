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
its redo count one each), and the plant's right-hand-side evaluations per step: the same 10
episodes replayed in this process, each sample advanced once more from a copy of the state
before it with `simulation.sample.advance_plant` (which counts them; the copy must end equal
to the env's state bit for bit), split by the sample's path; and the evaluations the same
paths would take at RK4's stability limits (docs/calibration.md, appendix §5: 19 steps clear of the
stops, 30 on them), a floor for this integrator on this plant. Writes nothing unless
`--out DIR` (then DIR/step_profile.json and .md).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# its sibling, imported as the file runs (python scripts/profile_step.py) or as scripts.profile_step
ab = importlib.import_module(f"{__package__}.bench_step_ab" if __package__ else "bench_step_ab")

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


# RK4 steps a sample at the stability limits (docs/calibration.md, appendix §5), 50 ms sample
FLOOR_CLEAR, FLOOR_STOPS, FLOOR_SAMPLE = 19, 30, 0.05


def _decode(evals: int, ncl: int, nsub: int) -> tuple[int, int, int]:
    """Which of advance_plant's parts a sample took, from its evaluations: the rest test (1),
    the steps clear of the stops (4 ncl + 1), those on them (4 nsub + 1)."""
    found = [(r, c, s) for r in (0, 1) for c in (0, 1) for s in (0, 1)
             if r + c * (4 * ncl + 1) + s * (4 * nsub + 1) == evals and (r or c or s)]
    if len(found) != 1:
        raise RuntimeError(f"{evals} evaluations: no unique path for {ncl}/{nsub} steps")
    return found[0]


def evaluations(scenario: str, episodes, seeds) -> dict:
    """The right-hand-side evaluations per step of the `episodes` (their actions) replayed from
    the reset `seeds` (module docstring), and the shares of the steps by path: a rest kept,
    the steps clear of the stops, those redone on the stops, on the stops."""
    from fluidgrip_env import FluidGripEnv
    from fluidgrip_env.control.layout import CONTROL
    from fluidgrip_env.plant.bundles import Held, Plant, Scratch
    from fluidgrip_env.plant.layout import O_SUBSTEPS, S_NCLEAR, S_NSUB, S_TA
    from fluidgrip_env.simulation.sample import advance_plant

    env = FluidGripEnv(scenario=scenario if scenario == "random" else int(scenario))
    core = env.core
    paths = {"rest": 0, "clear": 0, "redone": 0, "stops": 0}
    evals = floor = steps = 0
    for i, acts in zip(seeds, episodes, strict=True):
        env.reset(seed=i)
        st, t = core.state, core.tables
        cs = CONTROL.views(st.cs, int(t.first[-1]), st.flags.shape[1])  # named, in place
        for a in acts:
            x = st.x.copy()
            work = Scratch(st.sc.copy(), st.aux.copy(), st.stages.copy())
            uv_prev = cs["valve"].copy()
            env.step(np.asarray(a, np.float32))
            u = Held(float(cs["up"][0]), uv_prev, cs["valve"].copy())
            e = advance_plant(x, Plant(t.J, t.F, t.S, st.O, t.first), u, work)
            if not np.array_equal(x, st.x):
                raise RuntimeError(f"scenario {scenario}, episode {i}: the replayed sample "
                                   "differs from the env's")
            f = int(st.O[O_SUBSTEPS])
            ncl, nsub = int(t.S[S_NCLEAR]) * f, int(t.S[S_NSUB]) * f
            r, c, s_ = _decode(e, ncl, nsub)
            path = "redone" if c and s_ else "clear" if c else "stops" if s_ else "rest"
            scale = t.S[S_TA] / FLOOR_SAMPLE  # the same step length at another sample time
            low = (r + c * (4 * round(FLOOR_CLEAR * scale) * f + 1)
                   + s_ * (4 * round(FLOOR_STOPS * scale) * f + 1))
            paths[path] += 1
            evals += e
            floor += low
            steps += 1
    return {"evaluations_per_step": evals / steps, "floor_per_step": floor / steps,
            "paths": {k: v / steps for k, v in paths.items()}}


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
    ev = evaluations(scenario, episodes[2:12], range(2, 12))
    # the plant at the floor: the same instructions an evaluation, fewer evaluations
    floor_total = total - plant + plant * ev["floor_per_step"] / ev["evaluations_per_step"]
    return {"steps": steps, "total": total, "compiled_step": entry, "plant": plant,
            "python": total - entry, "integrate_calls_per_step": calls, **ev,
            "plant_per_evaluation": plant / ev["evaluations_per_step"],
            "total_at_floor": floor_total}


def _reference_instructions() -> dict[str, float]:
    """The reference release's instructions a step per scenario (benchmarks/step_ab.json), or
    {} where that file has none."""
    path = os.path.join(ROOT, "benchmarks", "step_ab.json")
    if not os.path.isfile(path):
        return {}
    with open(path) as fh:
        ab_result = json.load(fh)
    return {k: v["ref_instructions"] for k, v in ab_result["scenarios"].items()
            if "ref_instructions" in v}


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
    lines += ["", "Right-hand-side evaluations a step (the same episodes replayed; the share "
              "of the steps by path: a rest kept, clear of the stops, redone on them, on them) and "
              f"the step at RK4's stability floor ({FLOOR_CLEAR} steps a "
              f"{FLOOR_SAMPLE * 1e3:.0f} ms sample clear of the stops, {FLOOR_STOPS} on them: "
              "docs/calibration.md, appendix §5) with the same instructions an evaluation",
              "", "| scenario | evaluations a step | rest / clear / redone / stops | "
              "instructions an evaluation | evaluations at the floor | step at the floor |",
              "|---|---|---|---|---|---|"]
    for scenario, r in result["scenarios"].items():
        shares = " / ".join(f"{r['paths'][k]:.2f}" for k in ("rest", "clear", "redone", "stops"))
        lines.append(f"| {scenario} | {r['evaluations_per_step']:.1f} | {shares} | "
                     f"{r['plant_per_evaluation']:.0f} | {r['floor_per_step']:.1f} | "
                     f"{r['total_at_floor']:.0f} |")
    ref = _reference_instructions()
    if ref:
        # shares of the reference's step, recorded with the counts they were taken against; with
        # the trajectories kept bit for bit the evaluations stay, so plant and compiled step are
        # floors of any such change
        result["of_reference"] = {
            s: {"reference": ref[s], **{k: r[k] / ref[s] for k in
                                       ("total_at_floor", "plant", "compiled_step")}}
            for s, r in result["scenarios"].items() if s in ref}
        share = {k: [v[k] for v in result["of_reference"].values()]
                 for k in ("total_at_floor", "plant", "compiled_step")}
        floor = share["total_at_floor"]
        verdict = ("this integrator's step sizes alone cannot bring a step to 0.8 of them"
                   if max(floor) > 0.8 else "step sizes could bring every step to 0.8 of them")
        lines += ["", f"Against the reference release's instructions a step (`step_ab.json`), "
                  f"the step at the floor is {min(floor):.2f}-{max(floor):.2f} of them: "
                  f"{verdict}.", "",
                  "With every trajectory kept bit for bit (the same evaluations at the same "
                  "instructions), the plant alone executes "
                  f"{min(share['plant']):.2f}-{max(share['plant']):.2f} of them and the compiled "
                  f"step {min(share['compiled_step']):.2f}-{max(share['compiled_step']):.2f}, "
                  "without any Python around it."]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        from fluidgrip_env.baselines.results_store import write_report

        write_report(args.out, "step_profile", result, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
