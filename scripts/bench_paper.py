"""The paper's comparison (Tables III/IV) as `fluidgrip evaluate` gives it, stored as JSON.

    python scripts/bench_paper.py [--out benchmarks]

Both scripted baselines on the six Table II scenarios, seed 0, model-based detection, no sensor
noise: every record with its comparison to the paper, the count of entries within tolerance and
the claims. Written only with --out (benchmarks/paper.json); docs/results.md is generated from
it (`scripts/results_doc.py`), and tests/test_results_doc.py checks that it is current.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import fluidgrip_env
from fluidgrip_env.baselines.evaluate import evaluate
from fluidgrip_env.baselines.specs import SCRIPTED
from fluidgrip_env.metrics import claims, paper_agreement, paper_comparison

COMMAND = "python scripts/bench_paper.py --out benchmarks"


def measure() -> dict:
    records = evaluate(list(SCRIPTED), [1, 2, 3, 4, 5, 6], seed=0)
    for r in records:
        r["paper_comparison"] = paper_comparison(r)
    within, total = paper_agreement(records)
    return {"command": COMMAND, "version": fluidgrip_env.__version__,
            "env_id": fluidgrip_env.ENV_IDS[-1], "within": within, "total": total,
            "claims": [c._asdict() for c in claims(records)], "records": records}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", help="directory for paper.json (default: print it)")
    args = p.parse_args(argv)
    text = json.dumps(measure(), indent=1) + "\n"
    if args.out is None:
        sys.stdout.write(text)
        return 0
    from fluidgrip_env.baselines.results_store import atomic_write

    atomic_write(str(Path(args.out) / "paper.json"), text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
