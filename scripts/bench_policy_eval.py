"""Time per episode of a saved model in the benchmark against the Petri net's, in one run.

    python scripts/bench_policy_eval.py [--model PATH] [--objects 128] [--rounds 3] [--out DIR]

Each round times, on the same held-out objects (env seeds from 2000000) and in turn: the Petri
net one episode at a time (`evaluate`), the saved model one episode at a time (`evaluate`, the
model loaded once), the saved model in batches on the native vector env
(`batched.batched_records`, as `fluidgrip benchmark` runs it), and the model loaded again for
every episode. The medians over the rounds, as
ratios to the Petri net's time per episode. Also counts the objects where the batched episodes
differ from the one-by-one ones (the network's batched float32 rounding).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

DEFAULT_MODEL = "benchmarks/learned/v7/models/ppo-residual-r0.1_s0"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default=DEFAULT_MODEL, help=f"a policy SPEC ({DEFAULT_MODEL})")
    ap.add_argument("--objects", type=int, default=128, help="held-out objects a round (128)")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds (3)")
    ap.add_argument("--out", help="folder of policy_eval.{json,md} (default: a temporary one)")
    args = ap.parse_args(argv)
    for flag, v, hi in (("--objects", args.objects, 100_000), ("--rounds", args.rounds, 100)):
        if not 1 <= v <= hi:
            ap.error(f"{flag} must be in 1..{hi}, got {v}")
    from fluidgrip_env import LATEST
    from fluidgrip_env.baselines.batched import BATCH, batched_records
    from fluidgrip_env.baselines.benchmark import BENCH_SEED, heldout_objects
    from fluidgrip_env.baselines.evaluate import evaluate
    from fluidgrip_env.baselines.results_store import out_or_temporary, write_report
    from fluidgrip_env.baselines.specs import resolve

    out = out_or_temporary(args.out, "bench_policy_eval")
    spec = resolve(args.model)
    env_id = spec.record.get("env_id", LATEST)
    n = args.objects
    objects = heldout_objects(n, BENCH_SEED)
    runs = {
        "petri-net, one by one": lambda: evaluate(["petri-net"], objects, env_id=env_id),
        "model, one by one": lambda: evaluate([spec], objects, env_id=env_id),
        "model, batched": lambda: batched_records(spec, n, BENCH_SEED, env_id),
        # evaluate called once per object: the model is loaded for every episode
        "model, loaded every episode": lambda: [r for o in objects for r in evaluate(
            [spec], [o], env_id=env_id)],
    }
    # warm: imports, torch, the vector kernels
    evaluate(["petri-net", spec], objects[:2], env_id=env_id)
    batched_records(spec, 2, BENCH_SEED, env_id)
    times: dict[str, list[float]] = {k: [] for k in runs}
    recs = {}
    for _ in range(args.rounds):
        for name, run in runs.items():
            t0 = time.perf_counter()
            recs[name] = run()
            times[name].append((time.perf_counter() - t0) / n)
    med = {k: statistics.median(v) for k, v in times.items()}
    pn = med["petri-net, one by one"]
    serial, batched = recs["model, one by one"], recs["model, batched"]
    differ = sum(a["is_success"] != b["is_success"] for a, b in zip(serial, batched, strict=True))
    exact = sum(a["q_e"] == b["q_e"] for a, b in zip(serial, batched, strict=True))
    result = {"command": "python scripts/bench_policy_eval.py " + " ".join(argv or sys.argv[1:]),
              "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python "
                         f"{platform.python_version()}",
              "model": args.model, "env_id": env_id, "objects": n, "rounds": args.rounds,
              "batch": BATCH, "ms_per_episode": {k: v * 1e3 for k, v in med.items()},
              "ms_per_episode_rounds": {k: [x * 1e3 for x in v] for k, v in times.items()},
              "ratio_to_petri_net": {k: v / pn for k, v in med.items()},
              "success_differs_batched": differ, "q_e_bit_equal_batched": exact}
    lines = [f"Command: `{result['command'].strip()}`", "",
             f"Machine: {result['machine']}. {n} held-out objects of {env_id}, the model "
             f"`{args.model}`, median of {args.rounds} alternating rounds.", "",
             "| run | ms an episode | / the Petri net's |", "|---|---|---|"]
    lines += [f"| {k} | {v * 1e3:.2f} | {v / pn:.2f} |" for k, v in med.items()]
    lines += ["", f"Batched ({BATCH} rows a batch) against one by one: success differs on "
              f"{differ} of {n} objects; Q_e is bit-equal on {exact} (the network's batched "
              "float32 matmul rounds differently from its one-row predict).", ""]
    write_report(out, "policy_eval", result, "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
