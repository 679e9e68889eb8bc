"""The one way a frame's cost is computed, shared by every backend so exact backends agree bit for bit.

cost(f) = m_f * sum_d w_d * (F[f, d] - q_d)^2 + b_f, accumulated in float64 in dimension order,
where w are the channel-weight multipliers, m_f the favour-tag multiplier and b_f the `cost_bias` mark.
Every backend (numpy and compiled) uses exactly these operations in this order, so ties and
near-ties resolve identically; bounds only prune, they never produce a reported cost.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from engine.database.model import FeatureLayout

# Lower bounds are shaved by this relative amount of their terms (plus a tiny absolute one) so that
# round-off can never prune the true best; reported costs never come from bounds.
BOUND_REL = 1e-7
BOUND_ABS = 1e-12


def weighted_sq_distance(
    rows: npt.NDArray[np.float32], q: npt.NDArray[np.float64], w: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """(N,) sum_d w_d (rows[:, d] - q_d)^2 for rows (N, D) float32, in float64 and dimension order."""
    if rows.shape[0] <= 64:
        # Few rows: one accumulate along the dimension axis is the same left-to-right float64 sum.
        t = rows.astype(np.float64) - q
        terms = w * (t * t)
        if terms.shape[1] == 0:
            return np.zeros(rows.shape[0], dtype=np.float64)
        return np.add.accumulate(terms, axis=1)[:, -1]
    acc = np.zeros(rows.shape[0], dtype=np.float64)
    for d in range(rows.shape[1]):
        t = rows[:, d].astype(np.float64) - q[d]
        acc += w[d] * (t * t)
    return acc


def weighted_sq_distance_columns(
    columns: npt.NDArray[np.float32], q: npt.NDArray[np.float64], w: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Same as `weighted_sq_distance` for rows given transposed, columns (D, N) contiguous (faster scans)."""
    acc = np.zeros(columns.shape[1], dtype=np.float64)
    t = np.empty(columns.shape[1], dtype=np.float64)
    for d in range(columns.shape[0]):
        np.subtract(columns[d], q[d], out=t, dtype=np.float64)
        np.multiply(t, t, out=t)
        np.multiply(t, w[d], out=t)
        acc += t
    return acc


def frame_costs(
    rows: npt.NDArray[np.float32],
    q: npt.NDArray[np.float64],
    w: npt.NDArray[np.float64],
    mult: npt.NDArray[np.float64] | None,
    bias: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]:
    """(N,) full costs of rows (N, D) with per-row favour multipliers (or None) and cost biases (N,)."""
    acc = weighted_sq_distance(rows, q, w)
    if mult is not None:
        acc = mult * acc
    return acc + bias


def channel_costs(
    rows: npt.NDArray[np.float32], q: npt.NDArray[np.float64], w: npt.NDArray[np.float64], layout: FeatureLayout
) -> npt.NDArray[np.float64]:
    """(N, C) weighted squared distance of each channel of the layout (before favour and bias terms).

    q is (D,) or (N, D). Channels are summed left to right (reduceat) when they tile the vector, as
    the builder's layouts do; any other layout is summed channel by channel.
    """
    t = rows.astype(np.float64) - q
    terms = w * (t * t)
    starts = _tiling_starts(layout, rows.shape[1])
    if starts is not None:
        return np.add.reduceat(terms, starts, axis=1)
    out = np.empty((rows.shape[0], len(layout.channels)), dtype=np.float64)
    for i, channel in enumerate(layout.channels):
        out[:, i] = np.add.reduce(terms[:, channel.start : channel.stop], axis=1)
    return out


def _tiling_starts(layout: FeatureLayout, dims: int) -> npt.NDArray[np.intp] | None:
    """Channel start columns when the channels tile [0, dims) in order with no empty channel, else None."""
    stop = 0
    for channel in layout.channels:
        if channel.start != stop or channel.stop <= channel.start:
            return None
        stop = channel.stop
    if stop != dims or not layout.channels:
        return None
    return np.array([c.start for c in layout.channels], dtype=np.intp)
