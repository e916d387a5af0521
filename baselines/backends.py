"""Running a pure function over many argument tuples on a local Ray instance or a cluster.

`ray_map(fn, calls, workers, address)` yields fn(*args) for every args of `calls` as the tasks
finish (one CPU each). Ray is started here (a local instance with `workers` CPUs, or the cluster
at `address`) and shut down again, unless the caller had started it. Used by `fluidgrip sweep`
and `fluidgrip train-matrix`; their local backends are process pools of their own.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator

CONNECT_TIMEOUT = 10.0  # s: a cluster's head answers on its port at once, or is not there


def check_address(address: str) -> None:
    """ConnectionError unless something listens at a Ray address "host:port" or
    "ray://host:port" within CONNECT_TIMEOUT ("auto" is Ray's own lookup, left to it); ray.init
    retries a dead address for many minutes before it says so."""
    if address == "auto":
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not (sep and host and port.isdigit() and 1 <= int(port) <= 65535):
        raise ValueError(f"--address {address!r} must be host:port (port 1-65535), "
                         "ray://host:port or auto")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ConnectionError(f"--address {address}: no Ray cluster answers there "
                              f"({reason})") from None


def ray_map(fn, calls, workers: int, address: str | None = None,
            max_retries: int = 0) -> Iterator:
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs Ray: pip install 'fluidgrip-env[ray]'") from None
    calls = list(calls)
    started = not ray.is_initialized()
    if started:
        if address:
            check_address(address)
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=max(1, min(workers, len(calls))), include_dashboard=False,
                     log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1, max_retries=max_retries)(fn)
        pending = [remote.remote(*args) for args in calls]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started:
            ray.shutdown()
