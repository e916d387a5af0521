"""Rendering cost: rgb_array frames of one Petri-net episode of scenario 5.

    python scripts/bench_render.py [--width 480] [--height 480] [--out benchmarks]

Times the first frame (it draws the static background with matplotlib), the median of the
others, and a whole episode's frames (reset to the last step, 71 frames) as RecordVideo would
take them. Writes render.{json,md} with the command into --out (default: a temporary folder).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from fluidgrip_env.baselines.results_store import out_or_temporary, write_report


def main() -> int:
    import gymnasium as gym

    import fluidgrip_env
    from fluidgrip_env.policies import PetriNetCoordination

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--width", type=int, default=480)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--out",
                    help="folder of the results (default: a new temporary one; "
                         "benchmarks holds the committed ones)")
    args = ap.parse_args()
    args.out = out_or_temporary(args.out, "bench_render")
    env = gym.make(fluidgrip_env.LATEST, scenario=5, render_mode="rgb_array", width=args.width,
                   height=args.height)
    pol = PetriNetCoordination(env.unwrapped)
    t_episode = time.perf_counter()
    obs, info = env.reset(seed=0)
    pol.reset(info)
    times = []
    while True:
        t0 = time.perf_counter()
        env.render()
        times.append(time.perf_counter() - t0)
        a, _ = pol.predict(obs)
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            break
    t0 = time.perf_counter()
    env.render()
    times.append(time.perf_counter() - t0)
    episode = time.perf_counter() - t_episode
    result = {"command": "python scripts/bench_render.py " + " ".join(sys.argv[1:]),
              "env_id": fluidgrip_env.LATEST,
              "size": [args.width, args.height], "frames": len(times),
              "first_frame_s": times[0], "median_frame_ms": statistics.median(times[1:]) * 1e3,
              "max_frame_ms": max(times[1:]) * 1e3, "episode_with_frames_s": episode,
              "frames_only_s": sum(times)}
    text = (f"Command: `{result['command'].strip()}`\n\n"
            f"{args.width} x {args.height}, {len(times)} frames of one episode (scenario 5, "
            f"Petri net): first frame {times[0]:.3f} s (the static background), then median "
            f"{result['median_frame_ms']:.2f} ms, max {result['max_frame_ms']:.2f} ms; all "
            f"frames {result['frames_only_s']:.2f} s, the episode with its frames "
            f"{episode:.2f} s.\n")
    write_report(args.out, "render", result, text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
