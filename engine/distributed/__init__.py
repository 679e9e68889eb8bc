"""Layer 6: evals, rollouts and tuning spread over Ray (the optional `distributed` extra).

The serial paths stay in `engine.eval`; this package only fans their public functions out over a local
Ray (processes on this machine) or a cluster, and gathers the results in the order the serial run
produces them. Ray is imported lazily: without the extra, asking for workers is one clear error.
"""

from __future__ import annotations

from typing import Any

from engine.core.errors import StatematchError

INSTALL_HINT = 'pip install ".[distributed]"'


def require_ray() -> Any:
    """The `ray` module, or a StatematchError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise StatematchError(f"--workers needs Ray, which is not installed; run: {INSTALL_HINT}") from None
    return ray

