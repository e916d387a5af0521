"""An optuna study's remaining trials on spawned processes that share its journal file."""

from __future__ import annotations

import multiprocessing as mp
import signal
import threading


def run_remaining(study, trials: int, workers: int, target, args_of) -> None:
    """Run `trials` less those the study has run (its enqueued, waiting ones are part of the
    share) on up to `workers` processes: process i runs `target(*args_of(i, n))` for its n.
    A worker that fails is an error, not a study with fewer trials; a SIGTERM or Ctrl-C here
    stops the workers before this returns."""
    import optuna

    done = sum(t.state != optuna.trial.TrialState.WAITING for t in study.trials)
    todo = max(0, trials - done)
    per = [todo // workers + (i < todo % workers) for i in range(workers)]
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=target, args=args_of(i, n)) for i, n in enumerate(per) if n]
    for p in procs:
        p.start()

    def stop(signum, frame):
        raise SystemExit(f"error: stopped by signal {signum}; the search workers were stopped "
                         "with it, and the journal keeps the trials they finished")

    # a SIGTERM to this process stops its workers too: orphaned, they would go on writing
    # trials into the journal
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, stop) if main else None
    try:
        for p in procs:
            p.join()
    except BaseException:
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join()
        raise
    finally:
        if main:
            signal.signal(signal.SIGTERM, previous)
    failed = [p.exitcode for p in procs if p.exitcode != 0]
    if failed:
        raise RuntimeError(f"{len(failed)} of {len(procs)} search workers failed (exit codes "
                           f"{failed}); the journal keeps the trials they finished")
