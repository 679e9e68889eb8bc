"""Per-group normalisation with the channel weights folded in.

`normalised = (raw - mean) / scale` with `scale = group_std / weight`, where group_std is the mean of
the per-column standard deviations over the group's columns, raised to the group's floor where a manifest
sets one: an absolute `min_std`, or `min_std_ratio` times another group's own std (a floor relative to the
reference's spread, so the trade between the two groups holds across corpora). The search cost is then the
plain squared distance of normalised vectors, each group contributing in proportion to its weight squared.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
import numpy.typing as npt

from engine.database.model import FeatureLayout

# A group with (near) zero spread, e.g. a bone that never moves, is left unscaled instead of dividing by 0.
_MIN_STD = 1e-8


def normalisation(
    raw: npt.NDArray[np.float64], layout: FeatureLayout, min_std: Mapping[str, float] | None = None,
    relative_min_std: Mapping[str, tuple[str, float]] | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(mean (D,), scale (D,)) of raw features (F, D) for the layout's groups and weights; `min_std`: a floor
    on a group's std by group name (a manifest feature's `min_std`; absent or 0: none); `relative_min_std`:
    group -> (reference group, ratio), a floor of ratio times the reference group's own (unfloored) std."""
    raw = np.asarray(raw, dtype=np.float64)
    mean = raw.mean(axis=0) if len(raw) else np.zeros(raw.shape[1])
    std = raw.std(axis=0) if len(raw) else np.ones(raw.shape[1])
    scale = np.ones(raw.shape[1], dtype=np.float64)
    groups: dict[str, list[int]] = {}
    for c in layout.channels:
        groups.setdefault(c.group, []).extend(range(c.start, c.stop))
    floors = dict(min_std or {})
    own_std = {g: float(std[cols].mean()) for g, cols in groups.items()}
    for g, (reference, ratio) in (relative_min_std or {}).items():
        if reference not in own_std:
            raise ValueError(f"no normalisation group {reference!r} for {g!r}'s relative floor; "
                             f"groups are: {', '.join(own_std)}")
        floors[g] = max(floors.get(g, 0.0), float(ratio) * own_std[reference])
    group_std = {g: max(s, float(floors.get(g, 0.0))) for g, s in own_std.items()}
    for c in layout.channels:
        s = group_std[c.group]
        scale[c.columns] = (s if s > _MIN_STD else 1.0) / c.weight
    return mean, scale
