"""Which sensor-noise channel turns the paper's hard claims? The Table II runs of both baselines
under angle noise alone, pressure noise alone and both, over reset seeds.

    python scripts/noise_claims.py [--seeds 10] [--out benchmarks]

Per noise setting (angle sigma, pressure sigma): on how many seeds every hard claim of
`metrics.claims` holds, which claims fail, and the Q_e of both policies in scenarios 1 and 5
(where "LC lowers Q_e" fails). The first seed at which a valve command departs from the
noise-free run of the Petri net in scenario 5 shows where the noise acts. Results go to
<out>/noise_claims.json and noise_claims.md with the command.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from fluidgrip_env import LATEST, metrics
from fluidgrip_env.baselines.evaluate import evaluate
from fluidgrip_env.baselines.results_store import out_or_temporary
from fluidgrip_env.params import DEG

POLICIES = (metrics.LC, metrics.NC)  # the paper's runs with and without coordination
# (angle sigma in degrees, pressure sigma in Pa); (0.1, 200) is `sensor_noise=True`
SETTINGS = ((0.1, 200.0), (0.0, 200.0), (0.1, 0.0), (0.05, 200.0), (0.025, 200.0),
            (0.01, 200.0), (0.001, 200.0))


def first_valve_departure(r, base) -> int | None:
    """The first sample at which the valve commands of record `r` differ from those of the
    noise-free record `base` (None: never)."""
    a, b = np.asarray(base["_history"]["u_v"]), np.asarray(r["_history"]["u_v"])
    k = np.nonzero((a != b).any(axis=1))[0]
    return int(k[0]) if k.size else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--out",
                    help="folder of the results (default: a new temporary one; "
                         "benchmarks holds the committed ones)")
    args = ap.parse_args()
    args.out = out_or_temporary(args.out, "noise_claims")
    if not 1 <= args.seeds <= 1000:
        sys.exit(f"error: --seeds must be in 1..1000, got {args.seeds}")
    t0 = time.perf_counter()
    base = evaluate(["petri-net"], [5], seed=0, keep_history=True)[0]
    rows = []
    for angle_deg, pressure in SETTINGS:
        noise = (angle_deg * DEG, pressure)
        held, failing, q, departs = 0, {}, {}, []
        for s in range(args.seeds):
            recs = evaluate(POLICIES, range(1, 7), seed=s, env_kwargs={"sensor_noise": noise},
                            keep_history=True)
            hard = [c for c in metrics.claims(recs) if c.hard]
            held += all(c.holds for c in hard)
            for c in hard:
                if not c.holds:
                    failing[c.text] = failing.get(c.text, 0) + 1
            for r in recs:
                if r["scenario"] in (1, 5):
                    q.setdefault(f"S{r['scenario']} {r['policy']}", []).append(r["q_e"])
            s5 = next(r for r in recs if r["scenario"] == 5 and r["policy"] == "petri-net")
            departs.append(first_valve_departure(s5, base))
        row = {"angle_deg": angle_deg, "pressure_pa": pressure, "seeds": args.seeds,
               "held": held, "failing": failing,
               "q_e": {k: [min(v), float(np.median(v)), max(v)] for k, v in q.items()},
               "s5_petri_first_valve_departure": departs}
        rows.append(row)
        print(row, flush=True)
    wall = time.perf_counter() - t0
    cmd = "python scripts/noise_claims.py " + " ".join(sys.argv[1:])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "noise_claims.json").write_text(json.dumps(
        {"command": cmd, "env_id": LATEST, "wall_s": wall, "rows": rows}, indent=2) + "\n")
    lines = [f"Command: `{cmd.strip()}` ({wall:.0f} s)", "",
             f"Table II runs of both baselines, reset seeds 0-{args.seeds - 1}. Q_e: min / "
             "median / max over the seeds. Departure: the first sample at which the Petri "
             "net's valve commands in scenario 5 differ from the noise-free run (- : never).",
             "",
             "| angle σ ° | pressure σ Pa | hard claims hold | failing claims (seeds) | "
             "S1 Q_e LC | S1 Q_e no LC | S5 Q_e LC | S5 Q_e no LC | S5 departure |",
             "|---|---|---|---|---|---|---|---|---|"]
    def spread(r, key):
        lo, med, hi = r["q_e"][key]
        return f"{lo:.1f} / {med:.1f} / {hi:.1f}"

    for r in rows:
        fails = "; ".join(f"{t} ({n})" for t, n in r["failing"].items()) or "-"
        dep = " ".join("-" if d is None else str(d) for d in r["s5_petri_first_valve_departure"])
        lines.append(f"| {r['angle_deg']} | {r['pressure_pa']:.0f} | {r['held']}/{r['seeds']} | "
                     f"{fails} | {spread(r, 'S1 petri-net')} | {spread(r, 'S1 no-coordination')} | "
                     f"{spread(r, 'S5 petri-net')} | {spread(r, 'S5 no-coordination')} | {dep} |")
    (out / "noise_claims.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
