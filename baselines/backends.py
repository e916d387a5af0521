"""Running a pure function over many argument tuples on a local Ray instance or a cluster.

`ray_map(fn, calls, workers, address)` yields fn(*args) for every args of `calls` as the tasks
finish (one CPU each). Ray is started here (a local instance with `workers` CPUs, or the cluster
at `address`) and shut down again, unless the caller had started it. Used by `fluidgrip sweep`
and `fluidgrip train-matrix`; their local backends are process pools of their own.
"""

from __future__ import annotations

from collections.abc import Iterator


def ray_map(fn, calls, workers: int, address: str | None = None,
            max_retries: int = 0) -> Iterator:
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs Ray: pip install 'fluidgrip-env[ray]'") from None
    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1, max_retries=max_retries)(fn)
        pending = [remote.remote(*args) for args in calls]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started:
            ray.shutdown()
