"""docs/results.md, generated from the committed benchmark JSON: one set of current figures.

    python scripts/results_doc.py            # print the page
    python scripts/results_doc.py --write    # write docs/results.md (and README's headline)

Every figure on the page comes from a file under benchmarks/, named in its section with the
command that made it; tests/test_results_doc.py fails when the committed page, or the headline
block of the README, differs from what the JSON gives.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from fluidgrip_env.metrics import LC, NC

ROOT = Path(__file__).resolve().parents[1]
SCRIPTED = (LC, NC)  # the baselines' names in the benchmark JSON
HEAD, TAIL = "<!-- headline: scripts/results_doc.py -->", "<!-- /headline -->"
INSTALL_HEAD, INSTALL_TAIL = "<!-- install -->", "<!-- /install -->"


def _load(name: str) -> dict:
    return json.loads((ROOT / "benchmarks" / name).read_text())


def _ph(phases) -> str:
    return "[" + " ".join(map(str, phases)) + "]"


def _source(name: str, d: dict) -> str:
    # the files made before FluidGrip-v5 was registered carry no env id: they are v4's
    return (f"From [`benchmarks/{name}`](../benchmarks/{name}), made by `{d['command']}` on "
            f"{d.get('env_id', 'FluidGrip-v4')}.")


def paper() -> list[str]:
    d = _load("paper.json")
    by = {(r["policy"], r["scenario"]): r for r in d["records"]}
    out = ["## The paper's comparison (Tables III/IV)", "", _source("paper.json", d),
           "Seed 0, model-based detection, no sensor noise; ours / the paper's.", "",
           "| scen. | LC phases | LC n_uV | LC Q_e | no-LC phases | no-LC n_uV | no-LC Q_e |",
           "|---|---|---|---|---|---|---|"]
    for s in range(1, 7):
        cells = []
        for pol in SCRIPTED:
            c = by[(pol, s)]["paper_comparison"]
            cells += [f"{_ph(c['phases']['ours'])} / {_ph(c['phases']['paper'])}",
                      f"{c['n_uv']['ours']:g} / {c['n_uv']['paper']:g}",
                      f"{c['Q_e']['ours']:.2f} / {c['Q_e']['paper']:.2f}"]
        out.append(f"| {s} | " + " | ".join(cells) + " |")
    out += ["", f"{d['within']} of the {d['total']} Table III/IV entries agree within the "
            "tolerance that `fluidgrip evaluate` prints (n_uP, n_uV and Q_e within a factor of "
            "2; Δx, Δy within 0.25 cm; phases equal). The paper's claims on these runs:", ""]
    for c in d["claims"]:
        mark = "reproduced" if c["holds"] else "not reproduced"
        out.append(f"- {mark}{'' if c['hard'] else ' (reported, not required)'}: {c['text']} "
                   f"({c['detail']})")
    push = [f"S{s} {by[('petri-net', s)]['push_impulse_ns'] * 1e3:.1f} against "
            f"{by[('no-coordination', s)]['push_impulse_ns'] * 1e3:.1f} mN s" for s in (5, 6)]
    out += ["", "Push impulse before every finger touches, with coordination against without: "
            + "; ".join(push) + ". Why the figures differ where they do: "
            "[`calibration.md`](calibration.md), appendix §2 and §4.", ""]
    return out


def yardsticks() -> list[str]:
    d = _load("yardsticks.json")
    out = ["## Success, and what trivial policies get", "", _source("yardsticks.json", d),
           f"{d['objects']} random objects (reset seeds 0-{d['objects'] - 1}), the same for "
           "every policy; means over the objects.", "",
           "| policy | success | phases 1, 3, 5 | Q_e | n_uV | n_uP | moved cm | return |",
           "|---|---|---|---|---|---|---|---|"]
    for name, p in d["policies"].items():
        out.append(f"| {name} | {p['is_success']:.3f} | {p['phases_complete']:.3f} | "
                   f"{p['q_e']:.2f} | {p['n_uv']:.1f} | {p['n_up']:.1f} | {p['moved_cm']:.2f} | "
                   f"{p['return']:.2f} |")
    out += ["", f"The Petri net lowers Q_e and the object's movement against the plan on "
            f"{d['coordination_lowers_q_e_and_movement']:.3f} of the objects (Q_e alone "
            f"{d['coordination_lowers_q_e']:.3f}, movement alone "
            f"{d['coordination_lowers_movement']:.3f}).", ""]
    return out


def candidates() -> list[str]:
    d = _load("candidates/candidates.json")
    a = d["args"]
    out = ["## The registered ids against v4, and the candidates", "",
           f"From [`benchmarks/candidates/candidates.json`](../benchmarks/candidates/"
           f"candidates.json), made by `{d['command']}`. Entries per kind as issue 31 counts "
           f"them; noise seeds {a['seed0']}-{a['seed0'] + a['seeds'] - 1} (the documented "
           f"sensor noise); the Petri net's and the plan's success on random objects "
           f"{a['object0']}-{a['object0'] + a['objects'] - 1}" + (
               f"; the Petri net's with the plan made for the true object on objects "
               f"{a['true_plan_object0']}-{a['true_plan_object0'] + a['true_plan_objects'] - 1}"
               if a.get("true_plan_objects") else "")
           + ".", "",
           "| candidate | entries | phases | Q_e | n_uV | n_uP | Δy | S2 | noise: every hard "
           "claim / the phase claims (seeds) | Petri net | plan | Petri net, true plan |",
           "|---" * 12 + "|"]
    for name, f in d["candidates"].items():
        k = f["kinds"]
        out.append(f"| {name} | {f['entries']} | " + " | ".join(
            f"{k[x][0]}/{k[x][1]}" for x in ("phases", "Q_e", "n_uV", "n_uP", "dy")) +
            f" | {f['s2'][0]}/{f['s2'][1]} | {f['noise']['claims']} / "
            f"{f['noise']['phase_claims']} | {f['success']['petri-net']:.3f} | "
            f"{f['success']['no-coordination']:.3f} | "
            + ("-" if f.get("true_plan_success") is None else f"{f['true_plan_success']:.3f}")
            + " |")
    first = next(iter(d["candidates"]))
    out += ["", f"The Petri net against {first}'s on the same objects (objects only it grasps / "
            f"only {first}'s grasps, exact McNemar p): " + "; ".join(
                f"{n} {v['only']} / {v['only_reference']}, p = {v['p']:.2g}"
                for n, v in d["paired"].items()) + ".", ""]
    latest = d.get("latest")
    for key, what in (("paired_latest", "with the planned object"),
                      ("paired_latest_true_plan", "with the plan made for the true object")):
        if d.get(key):
            out += [f"Against {latest}'s, {what}: " + "; ".join(
                f"{n} {v['only']} / {v['only_reference']}, p = {v['p']:.2g}"
                for n, v in d[key].items()) + ".", ""]
    return out


def ceiling() -> list[str]:
    d = _load("ceiling.json")
    runs = "; ".join(f"{n} {x['success']:.3f} ({x['gap_closed']:.2f} of the gap)"
                     for n, x in d["runs"].items())
    vs = "; ".join(f"{n}: {v['only']} / {v['only_reference']}, p = {v['p']:.2g}"
                   for n, v in d["petri_net_against"].items())
    return ["## How much success there is: the privileged ceiling", "", _source("ceiling.json", d),
            f"{d['objects']} random objects (seeds {d['object0']}-"
            f"{d['object0'] + d['objects'] - 1}). A privileged run is given the true object: "
            f"its plan w_r is made for it. The ceiling, the objects that some run grasps: "
            f"{d['ceiling']:.3f} ({d['only_privileged']} only by a privileged run; "
            f"{len(d['nothing_grasps'])} by none). Success, and the fraction of the plan's gap "
            f"to the ceiling it closes: {runs}. The Petri net against the privileged runs "
            f"(objects only it grasps / only the other, exact McNemar): {vs}.", ""]


def noise() -> list[str]:
    d = _load("noise_claims.json")
    out = ["## Under sensor noise", "", _source("noise_claims.json", d),
           "Table II runs of both baselines over reset seeds; the hard claims' seeds.", "",
           "| angle σ ° | pressure σ Pa | seeds where the hard claims hold | failing claims |",
           "|---|---|---|---|"]
    for r in d["rows"]:
        failing = "; ".join(f"{k} ({n})" for k, n in r["failing"].items()) or "-"
        out.append(f"| {r['angle_deg']:g} | {r['pressure_pa']:g} | {r['held']}/{r['seeds']} | "
                   f"{failing} |")
    return [*out, ""]


def learned() -> list[str]:
    d = _load("learned/benchmark.json")
    rows = [r for r in d["summary"] if r["set"] == "heldout"]
    out = ["## Learned agents on FluidGrip-v4 (0.13.0)", "",
           "From [`benchmarks/learned/benchmark.json`](../benchmarks/learned/benchmark.json) "
           "(commands, budgets and pilots: [`benchmarks/learned/`]"
           f"(../benchmarks/learned/README.md)), on {d.get('env_id', 'FluidGrip-v4')}.",
           f"{d['heldout']} held-out random objects; mean ± 95 % CI across training seeds "
           "(across objects for a policy of one member).", "",
           "| policy | members | success | Q_e | n_uV | n_uP | movement cm | return |",
           "|---|---|---|---|---|---|---|---|"]
    def cell(r, m, fmt):
        ci = r[m + "_ci"]
        return f"{r[m]:{fmt}}" + ("" if ci != ci else f" ± {ci:{fmt}}")  # NaN: no interval

    for r in rows:
        out.append(f"| {r['group']} | {r['members']} | {cell(r, 'success', '.3f')} | "
                   f"{cell(r, 'q_e', '.1f')} | {cell(r, 'n_uv', '.0f')} | "
                   f"{cell(r, 'n_up', '.1f')} | {cell(r, 'movement_cm', '.3f')} | "
                   f"{cell(r, 'return', '.1f')} |")
    return [*out, ""]


# the folders of the learned agents paired with the Petri net (issue 34), newest id first
PAIRED = ("learned/v7", "learned/v7/longer/3M", "learned/v7/longer/6M", "learned/v7/phase",
          "learned/v6", "learned/v5")
# benchmarks of models chosen among a run's checkpoints: in results.md, not in the headline
SELECTED = ("learned/v7/longer/selected",)
# the titles of the sections whose members differ in budget
TITLES = {"learned/v7/longer/selected": ", the 6·10⁶ runs' checkpoints chosen on validation "
                                        "objects",
          "learned/v7/phase": ", the phase mode: PPO from a random start (4·10⁶ env-steps a "
                              "run) and the DAgger clone of the Petri net"}


def budget(d: dict, short: bool = False, group: str | None = None) -> str:
    """", 6·10⁶ env-steps a run" (short: "6M steps") where every trained member of a benchmark
    (of `group`, if named) had that budget (its benchmark.json's "timesteps"), else "";
    nothing for a group of clones (0 steps of RL)."""
    steps = {v for k, v in (d.get("timesteps") or {}).items()
             if group is None or k.rsplit(" ", 1)[0] == group}
    if group is not None and steps == {0}:
        return ""
    if not steps:  # a benchmark.json older than the key: its models' train.json
        for run in d.get("policies") or d.get("runs") or []:
            record = ROOT / run / "train.json"
            if record.is_file():
                steps.add(json.loads(record.read_text()).get("timesteps"))
    if len(steps) != 1 or None in steps:
        return ""
    (n,) = steps
    return f"{n / 1e6:.3g}M steps" if short else f", {n / 1e6:.3g}·10⁶ env-steps a run"


def learned_paired(folder: str) -> list[str]:
    """One env id's learned agents, each paired with the Petri net (issue 34)."""
    name = f"{folder}/benchmark.json"
    if not (ROOT / "benchmarks" / name).is_file():
        return []
    d = _load(name)
    # a group's verdict: its pooled row, or its only member's
    multi = {r["group"] for r in d["paired"] if r["member"] == "pooled"}
    pooled = [r for r in d["paired"] if r["member"] == "pooled" or r["group"] not in multi]
    out = ["## Learned agents on " + d["env_id"] + (TITLES.get(folder) or budget(d)), "",
           f"From [`benchmarks/{name}`](../benchmarks/{name}) (commands and models: "
           f"[`benchmarks/{folder}/`](../benchmarks/{folder}/README.md)). "
           f"{d['heldout']} held-out random objects (env seeds from {d['heldout_seed']}); each "
           "policy against the Petri net on the same objects: exact McNemar for a seed's "
           "success, paired 95 % CIs of the differences; a pooled row counts objects, each "
           "object's mean over the seeds against the Petri net's episode on it (the exact "
           "sign-flip permutation test, the CIs over the objects).", "",
           "| policy | member | success (Petri net) | objects it / the Petri net grasps more "
           "often | p | "
           "verdict | ΔQ_e | Δmovement cm | Δn_uV |", "|---" * 9 + "|"]
    for r in d["paired"]:
        diffs = " | ".join(f"{r[f'd_{m}']:+.2f} [{r[f'd_{m}_lo']:+.2f}, {r[f'd_{m}_hi']:+.2f}]"
                           for m in ("q_e", "movement_cm", "n_uv"))
        out.append(f"| {r['group']} | {r['member']} | {r['success']:.3f} "
                   f"({r['reference_success']:.3f}) | {r['only']} / {r['only_reference']} | "
                   f"{r['p']:.2g} | {r['verdict']} the Petri net | {diffs} |")
    words = []
    for r in pooled:
        if r["member"] == "pooled":
            words.append(_per_seed(d["paired"], r["group"]) + f"; over the objects, "
                         f"{r['verdict']} it (p = {r['p']:.2g})")
        else:
            words.append(f"{r['group']} ({r['member']}) {r['verdict']} the Petri net in "
                         f"success (p = {r['p']:.2g})")
    return [*out, "", "In words: " + "; ".join(words) + ".", ""]


def sweep() -> list[str]:
    d = _load("sweep.json")
    cells = ", ".join(f"{k} {v} of {d['cells']}" for k, v in d["success_cells"].items())
    return ["## Success maps", "", _source("sweep.json", d),
            f"A {d['grid']} grid of object radius and sideways offset, {d['episodes']} "
            f"episodes: {d['wall_local_s']:.1f} s on {d['workers']} local workers, "
            f"{d['wall_ray_s']:.1f} s on a local Ray instance, the rows "
            f"{'equal' if d['ray_equals_local_cell_for_cell'] else 'not equal'} cell for cell. "
            f"Successful cells: {cells}.", ""]


def controller_robustness() -> list[str]:
    d = _load("robustness.json")
    info, pert, noise = d["information"], d["perturbed"], d["noise"]
    pts = d["region"]["points"]
    oat = [v for k, v in pts.items() if not k.startswith("random")]
    rnd = [v for k, v in pts.items() if k.startswith("random")]

    def held(vs, ideal=False):
        return sum(1 for v in vs if "error" not in v and not v["broken"]
                   and (not ideal or not v["broken_ideal"]))

    below = [k for k, v in pts.items() if "error" in v or v["true_vs_planned"]["below"]]
    tv = info["true_vs_planned"]
    p = d["paper"]
    return ["## The controller's robustness: information, perturbed references, the region", "",
            f"From [`benchmarks/robustness.json`](../benchmarks/robustness.json), made by "
            f"`{d['command']}` on {d['env']}.",
            f"On random objects {info['objects'][0]}-{info['objects'][1] - 1}: the Petri net "
            f"grasps {info['petri_net']:.3f}, and {info['petri_net_true_plan']:.3f} with the plan "
            f"made for the true object (that run alone grasps {tv['a_only']} objects, the planned "
            f"one alone {tv['b_only']}; exact McNemar p = {tv['p']:.2g}); the plan grasps "
            f"{info['no_coordination']:.3f}, and {info['no_coordination_true_plan']:.3f} made for "
            "the true object. Trivial policies: " + ", ".join(
                f"{k} {v:.3f}" for k, v in d["trivial"].items()) + ".",
            f"References perturbed as a residual policy perturbs them (a = a_PN + 0.25 r on one "
            f"half of the action, objects {pert['objects'][0]}-{pert['objects'][1] - 1}): "
            + ", ".join(f"{k} {pert[k]:.3f}" for k in pert if k != "objects") + ".",
            f"The region (objects {d['region']['objects'][0]}-{d['region']['objects'][1] - 1}): "
            f"with each of the {len(d['region']['gains'])} positive controller gains x0.9 or "
            f"x1.1 alone, every hard claim holds in {held(oat)} of {len(oat)} perturbations "
            f"({held(oat, True)} with ideal detection too), in {held(rnd)} of {len(rnd)} random "
            f"+-10 % combinations; the entries stay at "
            f"{min(v.get('entries', 0) for v in oat)}-{max(v.get('entries', 0) for v in oat)}; "
            "the true plan grasps significantly less in "
            + (", ".join(below) if below else "none of them") + ".",
            f"The paper: {p['entries']} of 72 entries (" + ", ".join(
                f"{k} {v[0]}/{v[1]}" for k, v in p["kinds"].items())
            + f"); under the documented noise (seeds {d['noise_seeds'][0]}-"
            f"{d['noise_seeds'][1] - 1}) the phase claims hold on {noise['phase_claims_held']} "
            f"of {noise['seeds']}, LC's Q_e minus no-LC's has the paired 95 % CIs "
            + ", ".join(f"S{s} [{lo:+.2f}, {hi:+.2f}]" for s, (lo, hi) in noise["q_e_ci"].items())
            + ", and LC's mean n_uV minus no-LC's is " + ", ".join(
                f"S{s} {v:+.2f}" for s, v in noise["n_uv_mean_difference"].items()) + ".",
            "Missed: " + ("; ".join(d["missed"]) if d["missed"] else "none") + ".", ""]


def robustness() -> list[str]:
    f, s = _load("fuzz.json"), _load("soak.json")
    w = f["worst"]
    return ["## Extreme actions and long runs", "", _source("fuzz.json", f),
            f"{f['episodes']} episodes of extreme actions ({f['refused_overlap']} objects "
            f"refused: they touch a finger at rest), {f['episodes_with_findings']} with "
            f"findings ({'; '.join(f'{k}: {n}' for k, n in f['findings'].items())}). Worst "
            f"chamber pressure {w['p_max'] / 1e5:.2f} bar, joint speed {w['omega_max']:.1f} "
            f"rad/s, object speed {w['object_speed']:.2f} m/s, fluid balance "
            f"{w['fluid_error']:.1e} m³.", "", _source("soak.json", s),
            f"{s['steps']} steps ({s['episodes']} episodes) in {s['wall_s']:.0f} s in one "
            f"process; resident memory growth after the warm-up "
            f"{s['growth_mb_after_warmup']:.2f} MB.", ""]


def step_profile() -> list[str]:
    """Where a step's instructions go (callgrind), against the fixed reference release."""
    out = ["## Where a step's instructions go", ""]
    pr = _load("step_profile.json")
    out += [_source("step_profile.json", pr),
            "Where a step's instructions go (callgrind's inclusive counts): the compiled "
            "step with its argument unboxing, of it the plant's RK4 with the right-hand "
            "side inlined, and the Python around it; the plant's evaluations a step, and "
            "at RK4's stability limits (19 steps a 50 ms sample clear of the stops, 30 on "
            "them: docs/calibration.md, appendix §5) with the same instructions an evaluation:", "",
            "| episodes | instructions a step | compiled step | of it the plant | Python "
            "| right-hand-side evaluations a step | at RK4's stability floor | step at "
            "the floor |", "|---|---|---|---|---|---|---|---|"]
    for name, x in pr["scenarios"].items():
        label = f"scenario {name}" if name.isdigit() else f"{name} objects"
        t = x["total"]
        out.append(f"| {label} | {t:.0f} | {x['compiled_step'] / t:.0%} | "
                   f"{x['plant'] / t:.0%} | {x['python'] / t:.0%} | "
                   f"{x['evaluations_per_step']:.1f} | {x['floor_per_step']:.1f} | "
                   f"{x['total_at_floor']:.0f} |")
    if pr.get("of_reference"):
        plant = [v["plant"] for v in pr["of_reference"].values()]
        compiled = [v["compiled_step"] for v in pr["of_reference"].values()]
        out += ["", "With every trajectory kept bit for bit, the plant alone executes "
                f"{min(plant):.2f}-{max(plant):.2f} of the reference's instructions a step "
                f"and the compiled step {min(compiled):.2f}-{max(compiled):.2f}: 0.8 of "
                "them needs fewer evaluations, a change of results (docs/calibration.md, "
                "appendix §5)."]
    return [*out, ""]


def speed() -> list[str]:
    sp, ab = _load("speed.json"), _load("step_ab.json")
    r, v = _load("render.json"), _load("vector_threads.json")
    out = ["## Speed", "", "Timings are ratios against a peer in the same run.", "",
           _source("step_ab.json", ab),
           f"A step against the fixed reference release {ab['reference']}, new / reference "
           "(instructions: callgrind's counts, which no load changes); that release has "
           f"{ab.get('env_id', 'FluidGrip-v4')} only, so both trees run its episodes:", "",
           "| episodes | instructions | time (median of pairs) |", "|---|---|---|"]
    for name, s in ab["scenarios"].items():
        label = f"scenario {name}" if name.isdigit() else f"{name} objects"
        counted = f"{s['instruction_ratio']:.3f}" if "instruction_ratio" in s else "not counted"
        out.append(f"| {label} | {counted} | {s['ratio_median']:.3f} |")
    step = sp["median_step_us"][sp.get("env_id", "FluidGrip-v4")]
    out += ["", _source("speed.json", sp),
            f"{sp['machine']}: a step {step:.1f} µs, "
            f"{sp['ratio_to']['CartPole-v1']:.2f}× CartPole-v1's in the same run; SB3 PPO at "
            f"{sp['ppo_ratio_fluidgrip_to_cartpole']:.2f}× its CartPole env-steps/s.", "",
            _source("vector_threads.json", v)]
    for load, x in v["loads"].items():
        busy = int(load.split()[0])
        out.append(f"- {v['envs']} envs, {busy} core{'' if busy == 1 else 's'} busy with "
                   "other work: the native vector env "
                   f"{x['speedup_one_thread']:.2f}× SyncVectorEnv on one thread, "
                   f"{x['speedup_all_cores']:.2f}× on all cores.")
    if (ROOT / "benchmarks" / "train_vec.json").is_file():
        tv = _load("train_vec.json")
        out += ["", _source("train_vec.json", tv),
                f"PPO's training wall time on the native vector env ({tv['n_envs']} rows, "
                f"{tv['timesteps']} env-steps, the same weights) against SB3's DummyVecEnv, "
                "the median of alternating pairs: " + ", ".join(
                    f"{m} mode {x['ratio_median']:.2f}×" for m, x in tv["modes"].items()) + "."]
    if (ROOT / "benchmarks" / "policy_eval.json").is_file():
        pe = _load("policy_eval.json")
        ms, ratio = pe["ms_per_episode"], pe["ratio_to_petri_net"]
        out += ["", _source("policy_eval.json", pe),
                f"A saved model's episode in the benchmark against the Petri net's "
                f"({ms['petri-net, one by one']:.1f} ms), on {pe['objects']} held-out objects: "
                + ", ".join(f"{k} {ratio[k]:.2f}×" for k in ratio if k != "petri-net, one by one")
                + f"; batched, success differs from one by one on {pe['success_differs_batched']}"
                  f" of {pe['objects']} objects (float32 rounding of the batched network)."]
    out += ["", _source("render.json", r),
            f"A {r['size'][0]} × {r['size'][1]} frame {r['median_frame_ms']:.2f} ms (the first "
            f"{r['first_frame_s']:.2f} s), an episode with its frames "
            f"{r['episode_with_frames_s']:.2f} s.", ""]
    return out


def headline() -> str:
    """The README's few figures, between its headline markers."""
    y, p = _load("yardsticks.json"), _load("paper.json")
    pol = y["policies"]
    trivial = max(v["is_success"] for k, v in pol.items()
                  if k not in SCRIPTED)
    text = (f"On {y['env_id']}'s random objects of reset seeds 0-{y['objects'] - 1} the Petri "
            f"net grasps {pol['petri-net']['is_success']:.3f}, the uncoordinated plan "
            f"{pol['no-coordination']['is_success']:.3f}, no trivial policy more than "
            f"{trivial:.3f}. Of the paper's {p['total']} Table III/IV entries, {p['within']} "
            "agree within tolerance.")
    if (ROOT / "benchmarks" / "robustness.json").is_file():
        r = _load("robustness.json")
        i, tv = r["information"], r["information"]["true_vs_planned"]
        text += (f" On objects {i['objects'][0]}-{i['objects'][1] - 1}, given the plan made for "
                 f"the true object, it grasps {i['petri_net_true_plan']:.3f} "
                 f"({i['petri_net']:.3f} with the planned one, McNemar p = {tv['p']:.2g}).")
    found = [_load(f"{f}/benchmark.json") for f in PAIRED
             if (ROOT / "benchmarks" / f / "benchmark.json").is_file()]
    # the newest id's learned agents, every budget of theirs, on the same held-out objects
    latest = [d for d in found if d["env_id"] == found[0]["env_id"]
              and (d["heldout"], d["heldout_seed"]) == (found[0]["heldout"],
                                                        found[0]["heldout_seed"])] if found else []
    # each group at its largest budget: the later folder of PAIRED holds it
    last = {r["group"]: d for d in latest for r in d["paired"] if r["member"] == "pooled"}
    parts = [_per_seed(d["paired"], g, budget(d, short=True, group=g)) for g, d in last.items()]
    if parts:
        d = latest[0]
        first = d["heldout_seed"]
        text += (f" Learned agents against its {d['paired'][0]['reference_success']:.3f} on "
                 f"held-out objects {first}-{first + d['heldout'] - 1} (exact McNemar per "
                 "seed): " + "; ".join(parts) + ".")
    return f"{HEAD}\n{text}\n{TAIL}"


def _per_seed(rows: list[dict], group: str, label: str = "") -> str:
    """A group's verdicts seed by seed, e.g. "ppo-residual 0.865: loses to it on 5 of 5 seeds
    (p <= 0.00075 each)"; the unit of evidence is the seed's paired test, not a pool."""
    seeds = [r for r in rows if r["group"] == group and r["member"] != "pooled"]
    mean = sum(r["success"] for r in seeds) / len(seeds)
    parts = []
    for verdict in ("beats", "loses to", "no significant difference from"):
        hit = [r for r in seeds if r["verdict"] == verdict]
        if hit:
            p = (f" (p <= {max(r['p'] for r in hit):.2g} each)"
                 if verdict in ("beats", "loses to") else "")
            parts.append(f"{verdict} it on {len(hit)} of {len(seeds)} seeds{p}")
    return f"{group}{f' ({label})' if label else ''} {mean:.3f}: " + ", ".join(parts)


def generate() -> str:
    """docs/results.md: the current id's figures, each section naming its objects."""
    head = ["# Results", "",
            "Generated by `python scripts/results_doc.py --write` from the benchmark JSON under "
            "`benchmarks/`; do not edit by hand. The model behind the figures: "
            "[`model.md`](model.md); how each release changed them: "
            "[`CHANGELOG.md`](../CHANGELOG.md); the material of development (the candidates of "
            "a release, instruction profiles, older ids' learned agents): "
            "[`development.md`](development.md).", ""]
    parts = [head, paper(), yardsticks(), controller_robustness(), ceiling(), noise(),
             *(learned_paired(f) for f in (*PAIRED[:4], *SELECTED, *PAIRED[4:])), sweep(),
             robustness(), speed()]
    return "\n".join(line for part in parts for line in part).rstrip() + "\n"


def generate_development() -> str:
    """docs/development.md: what served the development, not a user's comparison."""
    head = ["# Development material", "",
            "Generated by `python scripts/results_doc.py --write` from the benchmark JSON under "
            "`benchmarks/`; do not edit by hand. The current figures: [`results.md`](results.md).",
            ""]
    parts = [head, candidates(), step_profile(), learned()]
    return "\n".join(line for part in parts for line in part).rstrip() + "\n"


def install_line() -> str:
    """The README's install figures, between their markers (benchmarks/install.json)."""
    d = _load("install.json")
    return (f"{INSTALL_HEAD}Here: {d['install_s']:.0f} s, {d['install_gib']:.1f} GiB; the "
            f"env alone (`pip install .`) {d['env_alone_s']:.0f} s, "
            f"{d['env_alone_gib']:.2f} GiB; the tests {d['suite_s']:.0f} s "
            f"([`benchmarks/install.md`](benchmarks/install.md)).{INSTALL_TAIL}")


def readme_with_headline(text: str) -> str:
    before, rest = text.split(HEAD, 1)
    text = before + headline() + rest.split(TAIL, 1)[1]
    before, rest = text.split(INSTALL_HEAD, 1)
    return before + install_line() + rest.split(INSTALL_TAIL, 1)[1]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true",
                   help="write docs/results.md, docs/development.md and the README's "
                        "headline (default: print results.md)")
    args = p.parse_args(argv)
    page = generate()
    if not args.write:
        sys.stdout.write(page)
        return 0
    from fluidgrip_env.baselines.results_store import atomic_write

    atomic_write(str(ROOT / "docs" / "results.md"), page)
    atomic_write(str(ROOT / "docs" / "development.md"), generate_development())
    readme = ROOT / "README.md"
    atomic_write(str(readme), readme_with_headline(readme.read_text()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
