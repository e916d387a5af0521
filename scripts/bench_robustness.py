"""The controller's robustness yardsticks for one env id, in one command (the controller issue).

    python scripts/bench_robustness.py [--env FluidGrip-v7] [--quick] [--workers 2] [--out DIR]

Runs `fluidgrip_env.baselines.robustness.measure` on its fixed object and seed sets (none of
them a set the calibration, scripts/fit_robustness.py, scores on): information (the Petri net
and the plan, each with the plan made for the planned and for the true object, paired), the
trivial policies, the four perturbed-reference channels, the +-10 % stencil of the controller
gains with 20 random combinations, Tables III/IV per kind and the noise statistics over 20
seeds. robustness.json and robustness.md, with the command, go into --out (default: a new
temporary folder; benchmarks/ holds the committed run). --quick takes fewer objects and seeds
and no random combinations (about a minute).
"""

from __future__ import annotations

import argparse
import sys
import time

from fluidgrip_env import ENV_IDS, LATEST
from fluidgrip_env.baselines import robustness as R
from fluidgrip_env.baselines.results_store import out_or_temporary, write_report
from fluidgrip_env.versions import params_of


def markdown(env_id: str, out: dict, command: str, wall: float) -> str:
    p, info, noise = out["paper"], out["information"], out["noise"]
    r = R.region_summary(out["region"])
    tv, nv = info["true_vs_planned"], info["no_coordination_vs_petri_net"]
    lines = [f"# Robustness of {env_id}", "", f"Command: `{command}` ({wall:.0f} s).", "",
             "| yardstick | figure |", "|---|---|",
             f"| Petri net, objects {info['objects'][0]}-{info['objects'][1] - 1} | "
             f"{info['petri_net']:.3f} |",
             f"| Petri net, plan made for the true object | {info['petri_net_true_plan']:.3f} "
             f"(true plan only {tv['a_only']}, planned only {tv['b_only']}, McNemar p = "
             f"{tv['p']:.3g}) |",
             f"| the plan | {info['no_coordination']:.3f} (against the Petri net: plan only "
             f"{nv['a_only']}, Petri net only {nv['b_only']}, p = {nv['p']:.3g}) |",
             f"| the plan, made for the true object | {info['no_coordination_true_plan']:.3f} |",
             "| trivial policies | " + ", ".join(f"{k} {v:.3f}" for k, v in out["trivial"].items())
             + " |"]
    lines += [f"| perturbed references, {k}, objects {out['perturbed']['objects'][0]}-"
              f"{out['perturbed']['objects'][1] - 1} | {out['perturbed'][k]:.3f} |"
              for k in (f"{h} {kind}" for h, kind in R.CHANNELS)]
    lines += [f"| gains x0.9 / x1.1 one at a time: every hard claim holds | {r['held']} of "
              f"{r['one_at_a_time']} (with ideal detection too: {r['held_ideal']}) |",
              f"| random +-10 % combinations: every hard claim holds | {r['random_held']} of "
              f"{r['random']} |",
              f"| least entries in a one-at-a-time perturbation | {r['entries_min']} |",
              "| perturbations where the true plan grasps significantly less | "
              + (", ".join(r["true_below"]) or "none") + " |",
              f"| Tables III/IV within tolerance | {p['entries']} of 72: " + ", ".join(
                  f"{k} {v[0]}/{v[1]}" for k, v in p["kinds"].items())
              + f"; S2 {p['s2'][0]}/{p['s2'][1]}; Δy offset {p['dy_offset_cm']:+.2f} cm |",
              f"| hard claims broken | model: {'; '.join(p['broken']) or 'none'}; ideal: "
              f"{'; '.join(p['broken_ideal']) or 'none'} |",
              f"| noise seeds {out['noise_seeds'][0]}-{out['noise_seeds'][1] - 1}: phase claims "
              f"hold | {noise['phase_claims_held']} of {noise['seeds']} |",
              "| noise: LC's Q_e minus no-LC's, paired 95 % CI | " + ", ".join(
                  f"S{s} [{lo:+.2f}, {hi:+.2f}]" for s, (lo, hi) in noise["q_e_ci"].items())
              + " |",
              "| noise: LC's mean n_uV minus no-LC's | " + ", ".join(
                  f"S{s} {v:+.2f}" for s, v in noise["n_uv_mean_difference"].items()) + " |",
              "", "Missed: " + ("; ".join(out["missed"]) if out["missed"] else "none") + ".", "",
              "Every perturbation of the region (objects "
              f"{out['region']['objects'][0]}-{out['region']['objects'][1] - 1}):", "",
              "| perturbation | entries | claims broken (model / ideal) | planned | true plan | "
              "McNemar p |", "|---|---|---|---|---|---|"]
    for label, v in out["region"]["points"].items():
        if "error" in v:
            lines.append(f"| {label} | - | {v['error']} | - | - | - |")
            continue
        lines.append(f"| {label} | {v['entries']} | {len(v['broken'])} / "
                     f"{len(v['broken_ideal'])} | {v['planned']:.2f} | {v['true_plan']:.2f} | "
                     f"{v['true_vs_planned']['p']:.3g} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default=LATEST, choices=ENV_IDS)
    ap.add_argument("--quick", action="store_true", help="fewer objects and seeds")
    ap.add_argument("--workers", type=int, default=2, help="processes for the region (1..64)")
    ap.add_argument("--out", help="folder of the results (default: a new temporary one)")
    args = ap.parse_args()
    if not 1 <= args.workers <= 64:
        sys.exit(f"error: --workers must be in 1..64, got {args.workers}")
    out_dir = out_or_temporary(args.out, "bench_robustness")
    sets = R.QUICK if args.quick else R.FULL
    t0 = time.perf_counter()
    out = R.measure(params_of(args.env), sets, args.workers)
    wall = time.perf_counter() - t0
    command = "python scripts/bench_robustness.py " + " ".join(sys.argv[1:])
    out = {"env": args.env, "command": command.strip(), "wall_s": wall,
           "noise_seeds": [sets.noise.start, sets.noise.stop], **out}
    text = markdown(args.env, out, command.strip(), wall)
    write_report(out_dir, "robustness", out, text)
    print(text)
    print(f"written to {out_dir}")


if __name__ == "__main__":
    main()
