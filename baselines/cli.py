"""`fluidgrip` command line: evaluate policies on the paper's scenarios (Tables III/IV)."""

from __future__ import annotations

import argparse
import errno
import json
import os
import re
import shutil
import sqlite3
import sys
import textwrap
import time
import warnings

import numpy as np

from fluidgrip_env import ENV_IDS, LATEST
from fluidgrip_env.baselines.backends import check_address
from fluidgrip_env.baselines.evaluate import evaluate
from fluidgrip_env.baselines.results_store import LOCK, locked
from fluidgrip_env.baselines.specs import SCRIPTED
from fluidgrip_env.baselines.sweep import AXES, DEFAULT_AXES
from fluidgrip_env.metrics import claims, paper_agreement, paper_comparison, yardsticks

CM = 0.01
CLAIMS_FILE = "fluidgrip_env/data/paper_tables.json"
MAX_EPISODES = 100_000
WIDTH = 100  # columns of evaluate's tables


def _fmt_phases(ph) -> str:
    return "[" + " ".join(str(p) for p in ph) + "]"


def _entry(c, key, fmt, ours) -> str:
    """ours/paper (ratio or difference), '*' where outside the tolerance."""
    if c is None:
        return format(ours, fmt)
    e = c[key]
    rel = f"x{e['ratio']:.2f}" if "ratio" in e else f"{e['difference']:+.2f}"
    return f"{format(e['ours'], fmt)}/{format(e['paper'], fmt)} {rel}{'' if e['within'] else '*'}"


def _summary(records, policy: str) -> str:
    """One policy's episodes in a line: success with its Wilson 95 % interval, the means of
    Q_e, n_uV, n_uP and the object's movement."""
    from fluidgrip_env.baselines.benchmark import wilson

    ok = [r for r in records if "failure" not in r]
    k, n = sum(bool(r.get("is_success")) for r in records), len(records)  # failed: no grasp
    lo, hi = wilson(k, n)

    def mean(key):
        return sum(r[key] for r in ok) / len(ok)

    head = f"{policy}: success {k}/{n} = {k / n:.3f} [{lo:.3f}, {hi:.3f}] (Wilson 95 %)"
    if not ok:
        return head + "; every episode failed (left the physical bounds)"
    of = "" if len(ok) == n else f" (over the {len(ok)} episodes that did not fail)"
    return (f"{head}; means{of} Q_e {mean('q_e'):.2f}, n_uV {mean('n_uv'):.1f}, "
            f"n_uP {mean('n_up'):.1f}, movement {mean('moved_cm'):.2f} cm")


def _phases(ph) -> str:
    return "".join(str(p) for p in ph) or "-"


LEGEND = ("each cell: ours/paper, then xR, our ratio to the paper (counts, Q_e), or +D, our "
          "difference\n(cm); * marks an entry outside the tolerance: a factor of 2, 0.25 cm, "
          "equal phases")


TITLES = {"petri-net": ("Table III: with low-level coordination", "With low-level coordination"),
          "no-coordination": ("Table IV: without coordination", "Without coordination")}


def format_tables(records) -> str:
    """Tables III/IV beside the paper's, within 100 columns (wider only for long object
    labels): ours/paper and ratio (counts, Q_e) or difference (cm), '*' where outside the
    tolerance; then our own columns per object. Objects that are not Table II's scenarios get
    no paper columns and a closing summary per policy (`_summary`)."""
    paper_run = any(paper_comparison(r) is not None for r in records)
    lines = [LEGEND, ""] if paper_run else []
    w = max([4, *(len(str(r["scenario"])) for r in records)])
    policies = list(dict.fromkeys(r["policy"] for r in records))
    for pol in policies:
        table, plain = TITLES.get(pol, (f"Policy {pol}", f"Policy {pol}"))
        lines.append(f"{table if paper_run else plain} ({pol})" if pol in TITLES else table)
        lines.append(f"{'scen':>{w}} {'phases':<13} {'n_uP':>12} {'n_uV':>13} {'dx cm':>16} "
                     f"{'dy cm':>16} {'Q_e':>18}")
        lines.append("-" * (94 + w))
        ours = []
        for r in (r for r in records if r["policy"] == pol):
            if "failure" in r:
                lines.append(f"{str(r['scenario']):>{w}} FAILED at k = {r['k']}: {r['failure']}")
                continue
            c = paper_comparison(r)
            ph = _phases(r["phases"])
            if c is not None:
                ph += "/" + _phases(c["phases"]["paper"]) + ("" if c["phases"]["within"]
                                                             else "*")
            lines.append(
                f"{str(r['scenario']):>{w}} {ph:<13} {_entry(c, 'n_up', 'g', r['n_up']):>12} "
                f"{_entry(c, 'n_uv', 'd', r['n_uv']):>13} "
                f"{_entry(c, 'dx', '.2f', r['dx_cm']):>16} "
                f"{_entry(c, 'dy', '.2f', r['dy_cm']):>16} "
                f"{_entry(c, 'Q_e', '.2f', r['q_e']):>18}")
            ours.append(f"{str(r['scenario']):>{w}} {'yes' if r['is_success'] else 'no':>7} "
                        f"{r['return']:8.2f} {r['push_impulse_ns'] * 1e3:8.1f}")
        if ours:
            lines += ["", f"{'scen':>{w}} {'success':>7} {'return':>8} {'push mNs':>8}", *ours]
        lines.append("")
    if any(r["scenario"] not in range(1, 7) for r in records):
        lines += [_summary([r for r in records if r["policy"] == pol], pol)
                  for pol in policies] + [""]
    within, total = paper_agreement(records)
    if total:
        lines.append(f"Entries within tolerance of the paper: {within} of {total}")
        y = yardsticks(records)
        if y is not None:
            kinds = ", ".join(f"{k} {w}/{n}" for k, (w, n) in y.kinds.items())
            lines += textwrap.wrap(
                f"Per kind: {kinds}; S2 {y.s2[0]}/{y.s2[1]}; dy mean offset "
                f"{y.dy_offset_cm:+.2f} cm; n_uV with/without LC, ours/paper: "
                + ", ".join(f"S{s} {a:.2f}/{b:.2f}" for s, (a, b) in y.n_uv_ratios.items()),
                WIDTH, subsequent_indent="  ")
        lines.append("")
    judged = claims(records)
    if judged:
        lines.append(f"Claims ({CLAIMS_FILE}) on this run (* reported, not required):")
        for c in judged:
            mark = "reproduced    " if c.holds else "NOT reproduced"
            lines += textwrap.wrap(f"[{mark}]{' ' if c.hard else '*'}{c.text}", WIDTH,
                                   initial_indent="  ", subsequent_indent=" " * 19)
            lines += textwrap.wrap(c.detail, WIDTH, initial_indent=" " * 6,
                                   subsequent_indent=" " * 6)
    return "\n".join(lines)


def _scenarios(args):
    """The objects of `evaluate`: a Table II scenario, all six, a custom object (cm) or
    --episodes random objects (env seeds from --seed)."""
    from fluidgrip_env.params import ObjectParams

    if args.episodes is not None and args.scenario != "random":
        raise ValueError("--episodes needs --scenario random")
    if args.radius_cm is not None or args.position_cm is not None:
        if args.scenario is not None:
            raise ValueError(f"--scenario {args.scenario} and a custom object (--radius-cm, "
                             "--position-cm) exclude each other")
        if args.radius_cm is None or args.position_cm is None:
            raise ValueError("a custom object needs both --radius-cm and --position-cm")
        if not 0.0 < args.radius_cm <= 10.0:
            raise ValueError(f"--radius-cm must be in (0, 10] cm, got {args.radius_cm:g}")
        for v in args.position_cm:
            if not -50.0 <= v <= 50.0:
                raise ValueError(f"--position-cm must be in [-50, 50] cm each, got {v:g}")
        obj = ObjectParams(radius=args.radius_cm * CM,
                           position=(args.position_cm[0] * CM, args.position_cm[1] * CM))
        return [obj]
    if args.scenario in (None, "all"):
        return [1, 2, 3, 4, 5, 6]
    if args.scenario == "random":
        from fluidgrip_env.baselines.benchmark import heldout_objects

        return heldout_objects(args.episodes or 1, start=args.seed)
    try:
        s = int(args.scenario)
    except ValueError:
        raise ValueError(f"--scenario must be 1-6, 'all' or 'random', got "
                         f"{args.scenario!r}") from None
    if not 1 <= s <= 6:
        raise ValueError(f"--scenario must be 1-6, 'all' or 'random', got {s}")
    return [s]


def _model_options(args) -> dict:
    """How saved models load (evaluate's `model`): --action-mode and --vecnormalize, refused
    where every policy is scripted (they would change nothing)."""
    if all(p in SCRIPTED for p in args.policy or SCRIPTED):
        for flag, value in (("--action-mode", args.action_mode),
                            ("--vecnormalize", args.vecnormalize)):
            if value is not None:
                raise ValueError(f"{flag} is for a saved model (--policy PATH); every policy "
                                 "here is scripted")
    return {"action_mode": args.action_mode, "vecnormalize": args.vecnormalize}


def nonnegative_int(text: str) -> int:
    """argparse type: an integer >= 0 (seeds)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}") from None
    if not 0 <= v < 2**63:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, 2**63), got {v}")
    return v


def positive_int(upper: int):
    """argparse type: an integer in [1, upper]."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer in [1, {upper}], got "
                                             f"{text!r}") from None
        if not 1 <= v <= upper:
            raise argparse.ArgumentTypeError(f"must be an integer in [1, {upper}], got {v}")
        return v
    parse.__name__ = "integer"
    return parse


def writable_dir(path: str, flag: str) -> None:
    """ValueError unless `path` is, or can be made, a directory this process can write into
    (checked before any episode runs)."""
    import tempfile

    if os.path.exists(path) and not os.path.isdir(path):
        raise ValueError(f"{flag} {path}: is a file, not a directory")
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise ValueError(f"{flag} {path}: cannot write there ({exc.strerror})") from None


def cmd_evaluate(args) -> int:
    policies = args.policy or list(SCRIPTED)
    env_kwargs = {"detection": args.detection, "detection_delay": args.detection_delay,
                  "detector_model_error": args.model_error}
    if args.noise:
        env_kwargs["sensor_noise"] = True
    t0 = time.perf_counter()
    try:
        scenarios, model = _scenarios(args), _model_options(args)
        if args.overwrite and not args.plots:
            raise ValueError("--overwrite replaces figures of --plots DIR; no --plots given")
        if args.plots:
            from fluidgrip_env.baselines.plots import existing_plots

            if (found := existing_plots(args.plots)) and not args.overwrite:
                raise ValueError(f"--plots {args.plots}: holds figures already "
                                 f"({', '.join(found[:3])}{', ...' if len(found) > 3 else ''}); "
                                 "pass --overwrite to replace them, or another folder")
            writable_dir(args.plots, "--plots")
        records = evaluate(policies, scenarios, seed=args.seed, env_kwargs=env_kwargs,
                           keep_history=bool(args.plots), model=model,
                           env_id=args.env)
        if args.scenario == "random":
            # records come object by object, a record per policy: each object named by its
            # env seed, so that two objects' records (and their --plots) never share a name
            for j, r in enumerate(records):
                r["scenario"] = f"random-{args.seed + j // len(policies)}"
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - t0
    if args.plots:
        from fluidgrip_env.baselines.plots import write_plots

        for path in write_plots(records, args.plots):
            print(f"wrote {path}", file=sys.stderr)
    for r in records:
        for k in [k for k in r if k.startswith("_")]:
            del r[k]
    if args.json:
        for r in records:
            c = paper_comparison(r)
            if c is not None:
                r["paper_comparison"] = c
            print(json.dumps(r))
    else:
        print(format_tables(records))
        n = len(records)
        print(f"\n{n} episode{'' if n == 1 else 's'} in {wall:.2f} s")
    return 0


def cmd_train(args) -> int:
    from fluidgrip_env.baselines.train import train

    made = not os.path.exists(args.out)
    try:
        writable_dir(args.out, "--out")
        with locked(args.out, "training run"):
            meta = train(args.algo, args.timesteps, args.seed, args.out, scenario=args.scenario,
                         action_mode=args.action_mode, progress=not args.no_progress,
                         hyperparams=args.hyperparams, n_envs=args.n_envs, threads=args.threads,
                         residual_scale=args.residual_scale, frame_stack=args.frame_stack,
                         overwrite=args.overwrite, verbose=int(args.verbose), env_id=args.env,
                         dagger_rounds=args.dagger, dagger_episodes=args.dagger_episodes,
                         vec=args.vec, trained_agent=args.trained_agent)
    except (ValueError, FileNotFoundError) as exc:
        if made and os.path.isdir(args.out) and set(os.listdir(args.out)) <= {LOCK}:
            shutil.rmtree(args.out)  # a failed run leaves no empty folder behind
        print(f"error: {exc}", file=sys.stderr)
        return 2
    d = meta.get("dagger")
    clone = (f"cloned the Petri net by DAgger ({d['rounds']} rounds, {d['env_steps']} env-steps, "
             f"{d['wall_s']:.1f} s)" if d else "")
    ran = meta.get("timesteps_run", meta["timesteps"])
    hp = meta.get("hyperparams") or {}
    why = (f" (asked {meta['timesteps']}: whole rollouts of {meta['n_envs']} envs x "
           f"{hp['n_steps']} steps)" if ran != meta["timesteps"] and "n_steps" in hp else
           f" (asked {meta['timesteps']})" if ran != meta["timesteps"] else "")
    rl = (f"trained {meta['algo']} seed {meta['seed']} for {ran} steps{why} in "
          f"{meta['wall_s']:.1f} s" if meta["timesteps"] else "")
    print(", then ".join(x for x in (clone, rl) if x) + f" -> {args.out}/model.zip")
    return 0


POLICY_HELP = ("petri-net | no-coordination | a `fluidgrip train` run folder | a saved SB3 "
               "model .zip | an RL Zoo log folder | package.module:attr (a class built with the "
               "env, or an object with SB3's predict); repeatable")


def cmd_benchmark(args) -> int:
    from fluidgrip_env.baselines.benchmark import (
        check_out,
        default_out,
        format_summary,
        resolve_policies,
        run_benchmark,
    )
    from fluidgrip_env.baselines.paired import format_paired

    out = args.out or default_out()
    policies = [*args.runs, *(args.policy or [])]
    model = {"action_mode": args.action_mode, "vecnormalize": args.vecnormalize}
    bar = None
    try:
        if not policies and (args.action_mode or args.vecnormalize):
            raise ValueError("--action-mode and --vecnormalize are for saved models; only the "
                             "scripted baselines are benchmarked here")
        resolve_policies(policies, args.env, args.action_mode)
        writable_dir(out, "--out")
        with locked(out, "benchmark"):
            check_out(out, args.overwrite)
            bar, progress = _benchmark_progress(args.no_progress)
            summary = run_benchmark(policies, args.heldout, out, workers=args.workers,
                                    overwrite=args.overwrite, env_id=args.env,
                                    heldout_seed=args.heldout_seed, model=model,
                                    progress=progress)
    except (ValueError, FileNotFoundError) as exc:
        if bar is not None:
            bar.close()
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if bar is not None:
        bar.close()
    print(format_summary(summary))
    with open(os.path.join(out, "benchmark.json")) as fh:
        paired = json.load(fh)["paired"]
    if paired:
        print("\nOn the held-out objects, against the Petri net on the same objects:\n")
        print(format_paired(paired))
    print(f"\nwrote {out}", file=sys.stderr)
    return 0


def _benchmark_progress(quiet: bool):
    """(bar, callback): a tqdm bar over the episodes, with its ETA, where stderr is a terminal;
    else a line per policy and set as each finishes; (None, None) with --no-progress."""
    if quiet:
        return None, None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=0, unit="episode", desc="benchmark", file=sys.stderr)

        def update(t: dict) -> None:
            bar.total = t["total"]
            bar.set_postfix_str(f"{t['group']} {t['member']} {t['set']}", refresh=False)
            bar.update(t["episodes"])
        return bar, update

    def line(t: dict) -> None:
        print(f"{t['group']} {t['member']}: {t['episodes']} {t['set']} episodes, success "
              f"{t['success']:.3f} ({t['done']}/{t['total']} episodes, {t['wall_s']:.0f} s)",
              file=sys.stderr, flush=True)
    return None, line


def cmd_train_matrix(args) -> int:
    from fluidgrip_env.baselines.matrix import matrix, run_matrix

    try:
        runs = matrix(args.algos, args.modes, args.seeds, args.timesteps, args.frame_stacks,
                      args.env, args.dagger)
        if args.backend == "ray" and args.address:
            check_address(args.address)
        writable_dir(args.out, "--out")
        bar, log, progress = _matrix_progress()
        with locked(args.out, "train-matrix"):
            try:
                done = run_matrix(runs, args.out, backend=args.backend, workers=args.workers,
                                  address=args.address, retrain=args.retrain, log=log,
                                  progress=progress)
            finally:
                if bar is not None:
                    bar.close()
    except (ValueError, ConnectionError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished runs are kept in {args.out}; the same command trains "
              "the rest", file=sys.stderr)
        return 130
    print(f"{len(done['finished'])} runs were finished, {len(done['trained'])} trained now")
    return 0


def _matrix_progress():
    """(bar, log, progress): on a terminal a tqdm bar over the runs with its ETA, the lines
    above it; else the lines alone, one as each run ends."""
    if not sys.stderr.isatty():
        return None, lambda line: print(line, flush=True), None
    from tqdm import tqdm

    bar = tqdm(total=0, unit="run", desc="train-matrix", file=sys.stderr)

    def progress(k: int, n: int) -> None:
        bar.total = n
        bar.n = k
        bar.refresh()
    return bar, bar.write, progress


def cmd_sweep(args) -> int:
    from fluidgrip_env.baselines.sweep import load_maps, parse_axis, read_results, select, sweep
    from fluidgrip_env.baselines.sweep_plots import write_maps

    policies = args.policy or list(SCRIPTED)
    bar = None
    try:
        axes = {a: parse_axis(a, getattr(args, a) or DEFAULT_AXES[a]) for a in AXES}
        model = _model_options(args)
        if args.backend == "ray" and args.address:
            check_address(args.address)
        writable_dir(args.out, "--out")
        if not args.no_progress:
            from tqdm import tqdm

            bar = tqdm(total=0, unit="episode", desc="sweep", file=sys.stderr)

        def progress(done, total):
            if bar is not None:
                bar.total = total
                bar.n = done
                bar.refresh()

        summary = sweep(policies, axes, args.out, seed=args.seed, backend=args.backend,
                        workers=args.workers, address=args.address, progress=progress,
                        model=model, env_id=args.env)
        if bar is not None:
            bar.close()
    except (ValueError, FileNotFoundError, ConnectionError) as exc:  # ConnectionError: Ray
        if bar is not None:
            bar.close()
            print(file=sys.stderr)  # the error on a line of its own, not after the bar
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished cells are in {args.out}/results.sqlite (and "
              "results.csv); the same command runs the rest", file=sys.stderr)
        return 130
    rows = select(read_results(args.out), policies, axes)
    paths = write_maps(load_maps(rows, axes), args.out)
    print(f"{summary['cells']} cells x {summary['policies']} policies: ran {summary['ran']}, "
          f"skipped {summary['skipped']} already in {summary['store']}, "
          f"{summary['wall_s']:.1f} s ({args.backend}, {args.workers or 'all'} workers)")
    for p in policies:
        sel = [r for r in rows if r["policy"] == p]
        ok = [r for r in sel if r["status"] == "ok"]
        n_failed = sum(r["status"] == "failed" for r in sel)
        n_overlap = sum(r["status"] == "overlap" for r in sel)
        means = (f"success {np.mean([r['is_success'] for r in ok]):.2f} over {len(ok)} cells, "
                 f"mean Q_e {np.mean([r['q_e'] for r in ok]):.2f}, mean n_uV "
                 f"{np.mean([r['n_uv'] for r in ok]):.1f}") if ok else "no completed cell"
        print(f"  {p}: {means}; {n_failed} failed (left the physical bounds), {n_overlap} "
              "touching a finger at rest, none in the means")
    for path in paths:
        print(f"wrote {path}")
    return 0


GRID_FLAGS = tuple("--" + a.replace("_", "-") for a in AXES)


def _join_negative_values(argv: list[str]) -> list[str]:
    """`--x-cm -1.0:1.0:5` -> `--x-cm=-1.0:1.0:5`: argparse takes '-1.0:1.0:5' for an option."""
    out, i = [], 0
    while i < len(argv):
        tok = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else ""
        if tok in GRID_FLAGS and nxt[:1] == "-" and (nxt[1:2].isdigit() or nxt[1:2] == "."):
            out.append(f"{tok}={nxt}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line (argparse prints the usage first)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The `fluidgrip` command line (every option with its help text)."""
    from fluidgrip_env import __version__

    parser = _Parser(prog="fluidgrip", description=__doc__)
    parser.add_argument("--version", action="version", version=f"fluidgrip {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    ev = sub.add_parser("evaluate", help="run policies on scenarios and print Tables III/IV")
    ev.add_argument("--policy", action="append", metavar="SPEC",
                    help=POLICY_HELP + " (default: both scripted baselines)")
    ev.add_argument("--scenario",
                    help="1-6 (Table II), 'all' (default) or 'random' (see --episodes)")
    ev.add_argument("--episodes", type=positive_int(MAX_EPISODES), metavar="N",
                    help="with --scenario random: N random objects, from env seeds --seed, "
                         "--seed + 1, ... (default 1)")
    ev.add_argument("--radius-cm", type=float, help="custom object radius, cm")
    ev.add_argument("--position-cm", type=float, nargs=2, metavar=("X", "Y"),
                    help="custom object position in the world frame, cm")
    ev.add_argument("--seed", type=nonnegative_int, default=0, help="reset seed (default 0)")
    _model_flags(ev)
    ev.add_argument("--detection", choices=["model", "ideal"], default="model",
                    help="model-based contact detection (default) or the true contacts")
    ev.add_argument("--noise", action="store_true",
                    help="Gaussian sensor noise (0.1 deg, 200 Pa) drawn from the env's RNG")
    ev.add_argument("--detection-delay", type=int, default=0, metavar="D",
                    help="contact flags reach controller and policy D samples late (0-10)")
    ev.add_argument("--model-error", type=float, default=0.0, metavar="E",
                    help="relative error of the detector's elastic-return model (-0.5..0.5)")
    ev.add_argument("--json", action="store_true", help="one JSON record per episode")
    ev.add_argument("--plots", metavar="DIR", help="write Fig. 3 and Fig. 5 style PNGs to DIR "
                    "(refused where it holds such figures, unless --overwrite)")
    ev.add_argument("--overwrite", action="store_true",
                    help="with --plots: replace the figures already in DIR")
    _env_flag(ev)
    ev.set_defaults(func=cmd_evaluate)
    tr = sub.add_parser("train", help="train an SB3 agent (PPO, SAC, TD3, RecurrentPPO)")
    tr.add_argument("--algo", required=True, choices=["ppo", "sac", "td3", "rppo"],
                    help="rppo: sb3-contrib's RecurrentPPO (LSTM)")
    tr.add_argument("--action-mode", default="reference",
                    choices=["reference", "phase", "residual"],
                    help="references w_s (default), one grasp phase per finger (discrete "
                         "actions: ppo and rppo only), or a correction of the Petri net's w_s")
    tr.add_argument("--frame-stack", type=positive_int(16), default=1, metavar="K",
                    help="observe the last K observations side by side (1-16; default 1)")
    tr.add_argument("--residual-scale", type=float, default=0.25, metavar="S",
                    help="residual mode: the env gets petri + S * action (0 < S <= 2; "
                         "default 0.25)")
    tr.add_argument("--scenario", default="random", help="'random' (default) or 1-6")
    tr.add_argument("--timesteps", type=nonnegative_int, required=True,
                    help="env-steps to train for (1-1e10; 0 with --dagger: the clone alone)")
    tr.add_argument("--seed", type=nonnegative_int, default=0,
                    help="seed of the agent and of the training envs (default 0)")
    tr.add_argument("--out", required=True,
                    help="run directory (model, logs, checkpoints); a directory that holds a "
                         "run is refused, see --overwrite")
    tr.add_argument("--overwrite", action="store_true",
                    help="replace the run that --out holds (its model, train.json, "
                         "statistics, checkpoints, eval and tb)")
    tr.add_argument("--dagger", type=nonnegative_int, default=0, metavar="R",
                    help="first fit the policy to the Petri net by DAgger, R rounds after "
                         "cloning (0-20; phase and reference modes; default 0: none)")
    tr.add_argument("--dagger-episodes", type=positive_int(10_000), default=50, metavar="E",
                    help="episodes a DAgger round (1-10000; default 50)")
    tr.add_argument("--trained-agent", metavar="RUN",
                    help="go on from this run's weights and observation statistics (its folder "
                         "or model.zip; same algo, action mode, env and spaces) for --timesteps "
                         "more env-steps, under these hyperparameters (RL Zoo's -i)")
    tr.add_argument("--vec", default="auto", choices=["auto", "native", "dummy"],
                    help="training envs: the native vector env (one compiled step for all "
                         "rows) or SB3's DummyVecEnv; the same trajectories either way; auto "
                         "(default): native unless --frame-stack > 1")
    tr.add_argument("--verbose", action="store_true",
                    help="print SB3's log table and each held-out evaluation as it is made")
    tr.add_argument("--hyperparams", help="RL Zoo YAML (default: the packaged one)")
    tr.add_argument("--n-envs", type=positive_int(1024),
                    help="override n_envs of the hyperparameters (1-1024)")
    tr.add_argument("--threads", type=positive_int(256), default=1,
                    help="torch threads (default 1)")
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    _env_flag(tr)
    tr.set_defaults(func=cmd_train)
    tm = sub.add_parser("train-matrix", help="train algorithms x action modes x seeds, "
                        "resumable, on a process pool or Ray")
    tm.add_argument("--algos", nargs="+", default=["ppo"],
                    choices=["ppo", "sac", "td3", "rppo"],
                    help="algorithms to train (default ppo)")
    tm.add_argument("--modes", nargs="+", default=["reference"],
                    choices=["reference", "phase", "residual"],
                    help="action modes (default reference; phase only with ppo and rppo)")
    tm.add_argument("--seeds", nargs="+", type=nonnegative_int, default=[0, 1, 2],
                    help="training seeds (default 0 1 2)")
    tm.add_argument("--frame-stacks", nargs="+", type=positive_int(16), default=[1],
                    metavar="K", help="observation stack depths (default 1: none)")
    tm.add_argument("--timesteps", type=nonnegative_int, required=True,
                    help="env-steps of every run (1-1e10; 0 with --dagger: the clones alone)")
    tm.add_argument("--dagger", type=nonnegative_int, default=0, metavar="R",
                    help="every run starts as a DAgger clone of the Petri net, R rounds after "
                         "cloning (0-20; phase and reference modes; default 0: none)")
    tm.add_argument("--out", required=True, help="directory of the runs")
    tm.add_argument("--retrain", action="store_true",
                    help="set aside and train again a finished run trained otherwise (another "
                         "budget, hyperparameter file or env); without it such a run is "
                         "refused")
    tm.add_argument("--backend", default="local", choices=["local", "ray"],
                    help="local: a process pool (default); ray: tasks on a Ray cluster")
    tm.add_argument("--workers", type=positive_int(1024), default=1,
                    help="runs at a time (default 1)")
    tm.add_argument("--address", help="Ray cluster address (default: a local Ray instance)")
    _env_flag(tm)
    tm.set_defaults(func=cmd_train_matrix)
    be = sub.add_parser("benchmark", help="scripted baselines vs trained agents, with CIs")
    be.add_argument("--policy", action="append", metavar="SPEC",
                    help=POLICY_HELP + "; the Petri net and the plan always run")
    be.add_argument("--runs", nargs="*", default=[], metavar="SPEC",
                    help="the same as --policy, several at once (run folders, say)")
    be.add_argument("--heldout", type=positive_int(100_000), default=200,
                    help="held-out random objects (200)")
    be.add_argument("--heldout-seed", type=nonnegative_int, default=2_000_000, metavar="S",
                    help="env seed of the first held-out object (default 2000000, where "
                         "training never draws)")
    be.add_argument("--out", help="directory of the results (default: a new folder "
                                   "runs/benchmark-<UTC time>); one that holds a benchmark is "
                                   "refused, see --overwrite")
    be.add_argument("--overwrite", action="store_true",
                    help="replace the benchmark results that --out holds")
    be.add_argument("--workers", type=positive_int(4096), default=1,
                    help="processes (default 1)")
    be.add_argument("--no-progress", action="store_true",
                    help="no progress bar (or, off a terminal, no line per finished policy)")
    _model_flags(be)
    _env_flag(be)
    be.set_defaults(func=cmd_benchmark)

    sw = sub.add_parser("sweep", help="success maps over object radius x position (x stiffness)")
    sw.add_argument("--policy", action="append", metavar="SPEC",
                    help=POLICY_HELP + " (default: both scripted baselines)")
    for name, unit in (("radius_cm", "cm"), ("x_cm", "cm"), ("y_cm", "cm"),
                       ("stiffness", "N/m, the object's radial k_r")):
        sw.add_argument("--" + name.replace("_", "-"), dest=name, metavar="A:B:N|V[,V...]",
                        help=f"grid values, {unit} (default {DEFAULT_AXES[name]})")
    sw.add_argument("--seed", type=nonnegative_int, default=0,
                    help="reset seed of every cell (default 0)")
    _model_flags(sw)
    sw.add_argument("--out", required=True,
                    help="directory: results.sqlite (exported as results.csv), sweep.json, PNGs")
    sw.add_argument("--backend", choices=["local", "ray"], default="local",
                    help="local: a process pool (default); ray: tasks on a Ray cluster")
    sw.add_argument("--address", help="Ray cluster address for ray.init (default: start a "
                                      "local Ray instance with --workers CPUs)")
    sw.add_argument("--workers", type=int, help="processes / Ray CPUs (default: all cores)")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    _env_flag(sw)
    sw.set_defaults(func=cmd_sweep)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(_join_negative_values(sys.argv[1:] if argv is None else argv))
    warnings.showwarning = _one_line_warning
    if sys.stdout is None:  # started with stdout closed (`>&-`): Python gives no stream
        print("error: standard output is closed; fluidgrip prints its results there (redirect "
              "it to a file or to /dev/null)", file=sys.stderr)
        return 2
    try:
        code = args.func(args)
        sys.stdout.flush()
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (`| head`): stop quietly, as other command-line tools do
        _silence_stdout()
        return 141
    except sqlite3.Error as exc:  # a sweep's store: its transactions roll back whole
        print(f"error: {getattr(args, 'out', '.')}/results.sqlite: cannot write the results "
              f"({(str(exc).splitlines() or ['?'])[0]}); what was stored before stays",
              file=sys.stderr)
        return 1
    except OSError as exc:
        if exc.errno in (errno.ENOSPC, errno.EIO, errno.EDQUOT):
            _silence_stdout()
        name = exc.filename2 or exc.filename  # a rename's destination, else the file
        where = f"{name}: " if name else ""
        print(f"error: {where}cannot write the output ({exc.strerror or exc})", file=sys.stderr)
        return 1
    return code


def _env_flag(p) -> None:
    p.add_argument("--env", choices=ENV_IDS, default=LATEST,
                   help=f"the env id ({', '.join(ENV_IDS)}; default {LATEST})")


def _model_flags(p) -> None:
    p.add_argument("--action-mode", choices=["reference", "phase", "residual"],
                   help="how a saved model acts, where no train.json (in its zip or beside "
                        "it) says so; must agree with one that does")
    p.add_argument("--vecnormalize", metavar="PATH",
                   help="the observation statistics of a saved model (SB3's VecNormalize .pkl "
                        "or vecnormalize.json), over those found in its zip or beside it")


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line on stderr, as the errors are (without the terminal colours that
    Gymnasium's logger adds: "WARN: FluidGrip-v4 is out of date")."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(message)).removeprefix("WARN: ")
    print(f"warning: {text}", file=sys.stderr if file is None else file)


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush writes nothing."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(main())
