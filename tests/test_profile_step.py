"""scripts/profile_step.py reads callgrind's files as callgrind writes them."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("profile_step", ROOT / "scripts" / "profile_step.py")
ps = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ps)

# callgrind's compressed names: a function is named in full once, then by its number alone
CALLGRIND = """events: Ir
fn=(1) closed_loop_sample
0 10
cfn=(2) fluidgrip_env::plant::integrator::integrate_sample[abi:v1]
calls=3 0
0 900
cfn=(3) control
calls=1 0
0 40
fn=(4) closed_loop_sample'2
cfn=(2)
calls=2 0
0 600
"""


def test_the_calls_of_a_function_are_summed_over_its_callers(tmp_path):
    f = tmp_path / "cg.out"
    f.write_text(CALLGRIND)
    # the second caller names the callee by its number only, and `control` does not count
    assert ps._calls(str(f), ps.PLANT) == 5
    assert ps._calls(str(f), "control") == 1


def test_a_function_cost_is_the_sum_over_the_names_that_hold_it():
    costs = {"a.c:integrator::integrate_sample[abi:v1]": 7,
             "a.c:integrator::integrate_sample[abi:v2]": 5, "b.c:control": 3}
    assert ps._one(costs, ps.PLANT) == 12
