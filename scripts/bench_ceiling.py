"""The ceiling of success on the random objects (issue 34): privileged runs given the true object.

    python scripts/bench_ceiling.py [--objects 400] [--object0 2000000] [--env FluidGrip-v5] \
        [--workers 2] [--out DIR]

Per object (reset seeds object0 .. object0 + objects - 1, by default `fluidgrip benchmark`'s
held-out objects): the Petri net and the plan with the plan w_r made for the planned object, and
both again with w_r made for the true object (`baselines/ceiling.py`). The ceiling is the
fraction of objects that some run grasps; each run's success is also given as the fraction of
the plan's gap to the ceiling that it closes, with the Petri net's against each privileged run
(exact McNemar). ceiling.json and ceiling.md, with the command, go to --out (default: a new
temporary folder).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

import fluidgrip_env
from fluidgrip_env.baselines.benchmark import BENCH_SEED
from fluidgrip_env.baselines.ceiling import RUNS, object_runs, random_objects, summarise
from fluidgrip_env.baselines.paired import mcnemar
from fluidgrip_env.baselines.results_store import atomic_write, out_or_temporary


def _chunk(job):
    seeds, env_id = job
    return [object_runs(o, s, env_id) for s, o in zip(seeds, random_objects(seeds, env_id),
                                                       strict=True)]


def markdown(r: dict) -> str:
    lines = [f"Command: `{r['command']}` (package {r['version']}, {r['wall_s']:.0f} s)", "",
             f"{r['env_id']}, {r['objects']} random objects (reset seeds {r['object0']}-"
             f"{r['object0'] + r['objects'] - 1}). \"True plan\": w_r made for the true object "
             "instead of the planned one (privileged). The ceiling: objects that some run "
             f"grasps, {r['ceiling']:.3f}; {r['only_privileged']} of them only a privileged run "
             "grasps.", "",
             "| run | success | of the plan's gap to the ceiling |", "|---|---|---|"]
    for name, x in r["runs"].items():
        lines.append(f"| {name} | {x['success']:.3f} | {x['gap_closed']:.2f} |")
    lines += ["", "The Petri net against each privileged run on the same objects (only the "
              "Petri net grasps / only the other, exact McNemar p): " + "; ".join(
                  f"{n} {v['only']} / {v['only_reference']}, p = {v['p']:.2g}"
                  for n, v in r["petri_net_against"].items()) + ".", "",
              f"Objects that no run grasps ({len(r['nothing_grasps'])}):", "",
              "| seed | radius cm | x, y cm | mass g | k_r N/m | mu_s |", "|---" * 6 + "|"]
    for o in r["nothing_grasps"]:
        lines.append(f"| {o['seed']} | {o['radius'] * 100:.2f} | {o['position'][0] * 100:.2f}, "
                     f"{o['position'][1] * 100:.2f} | {o['mass'] * 1000:.0f} | "
                     f"{o['stiffness']:.0f} | {o['static_friction']:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=400)
    ap.add_argument("--object0", type=int, default=BENCH_SEED)
    ap.add_argument("--env", choices=fluidgrip_env.ENV_IDS, default=fluidgrip_env.LATEST)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", help="folder of the results (default: a new temporary one; "
                                  "benchmarks holds the committed ones)")
    args = ap.parse_args(argv)
    for name, lo, hi in (("objects", 1, 10**5), ("object0", 0, 10**9), ("workers", 1, 64)):
        if not lo <= getattr(args, name) <= hi:
            print(f"error: --{name} must be in {lo}..{hi}, got {getattr(args, name)}",
                  file=sys.stderr)
            return 2
    args.out = out_or_temporary(args.out, "bench_ceiling")
    t0 = time.perf_counter()
    seeds = list(range(args.object0, args.object0 + args.objects))
    chunks = [seeds[i::args.workers] for i in range(args.workers)]
    if args.workers == 1:
        parts = [_chunk((seeds, args.env))]
    else:  # fork: the workers find this script's functions without importing it
        with mp.get_context("fork").Pool(args.workers) as pool:
            parts = pool.map(_chunk, [(c, args.env) for c in chunks])
    by_seed = {s: r for c, p in zip(chunks, parts, strict=True) for s, r in zip(c, p,
                                                                                 strict=True)}
    wins = {name: [by_seed[s][name] for s in seeds] for name, _, _ in RUNS}
    result = summarise(wins, random_objects(seeds, args.env), seeds)
    result["petri_net_against"] = {n: mcnemar([float(w) for w in wins["petri-net"]],
                                              [float(w) for w in wins[n]])
                                   for n, _, privileged in RUNS if privileged}
    cmd = "python scripts/bench_ceiling.py " + " ".join(sys.argv[1:] if argv is None else argv)
    result = {"command": cmd.strip(), "version": fluidgrip_env.__version__, "env_id": args.env,
              "object0": args.object0, "wall_s": time.perf_counter() - t0, **result,
              "wins": wins}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(str(out / "ceiling.json"), json.dumps(result, indent=1) + "\n")
    atomic_write(str(out / "ceiling.md"), markdown(result))
    print(markdown(result))
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
