"""One Ray session for a command: a local Ray of N worker processes, or a cluster at an address.

A Ray that is already running in this process (a notebook, a test fixture) is used as it is and left
running; one started here is shut down when the block ends.
"""

from __future__ import annotations

import contextlib
import logging
from typing import Any, Iterator

from engine.core.errors import StatematchError
from engine.distributed import require_ray


def check_workers(workers: int) -> int:
    """`--workers` must be a whole number >= 1."""
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise StatematchError(f"--workers must be a whole number >= 1, got {workers!r}",
                              hint="--workers 2 runs two worker processes on this machine")
    return workers


@contextlib.contextmanager
def ray_session(workers: int, address: str | None = None) -> Iterator[Any]:
    """Yield the `ray` module with a session up: `ray.init(num_cpus=workers)` on this machine, or
    `ray.init(address=address)` for a cluster (its own CPUs; `workers` then caps concurrency)."""
    ray = require_ray()
    check_workers(workers)
    started = False
    if not ray.is_initialized():
        options: dict[str, Any] = {"include_dashboard": False, "logging_level": logging.WARNING,
                                   "configure_logging": True, "log_to_driver": False}
        try:
            if address:
                ray.init(address=address, **options)
            else:
                ray.init(num_cpus=workers, **options)
        except (ConnectionError, ValueError, RuntimeError) as error:
            where = f"the Ray cluster at {address}" if address else "a local Ray"
            raise StatematchError(f"could not start {where}: {error}",
                                  hint="check --address (e.g. ray://HOST:10001 or auto), or leave it out "
                                       "for processes on this machine") from None
        started = True
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()
