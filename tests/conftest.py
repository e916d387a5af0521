import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def paper_runs():
    """Both scripted baselines on the six Table II scenarios, with histories (run once)."""
    from fluidgrip_env.baselines.evaluate import evaluate

    records = evaluate(["petri-net", "no-coordination"], [1, 2, 3, 4, 5, 6], seed=0,
                       keep_history=True)
    return {(r["policy"], r["scenario"]): r for r in records}
