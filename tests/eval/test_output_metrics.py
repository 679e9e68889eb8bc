"""Output-only metrics on synthetic motion whose answers are known (docs/quality.md)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.eval import output_metrics as om

FPS = 30.0


def planted_foot(speed: float, height: float = 0.0, frames: int = 31) -> np.ndarray:
    """(frames, 2, 3): joint 0 (ankle, 8 cm up) and joint 1 (toe) sliding along +X at `speed` m/s."""
    t = np.arange(frames) / FPS
    pos = np.zeros((frames, 2, 3))
    pos[:, :, 0] = speed * t[:, None]
    pos[:, 0, 1] = 0.08 + height
    pos[:, 1, 1] = 0.02 + height
    pos[0, :, 1] -= height  # one frame on the ground sets each joint's ground height
    return pos


def test_a_planted_foot_that_slides_gives_its_speed():
    pos = planted_foot(0.3)
    assert om.foot_skate(pos, FPS, [(0, 1)]) == pytest.approx(30.0)
    assert om.foot_skate(planted_foot(0.0), FPS, [(0, 1)]) == pytest.approx(0.0)


def test_height_weighting_follows_the_published_curve():
    # Planted for 100 frames, then sliding at 0.3 m/s one centimetre up: weight 2 - 2 ** (1 / 2.5).
    pos = planted_foot(0.0, frames=200)
    pos[100:, :, 1] += 0.01
    pos[100:, :, 0] = 0.3 * np.arange(100)[:, None] / FPS
    total, count = om.skate_sums(pos, FPS, [(0,), (1,)])
    assert count == 2 * 199
    assert total == pytest.approx(2 * 99 * 0.3 * (2 - 2 ** 0.4))
    pos[100:, :, 1] += 0.02  # 3 cm up: above H, not counted
    assert om.skate_sums(pos, FPS, [(0,), (1,)]) == (pytest.approx(0.0), 2 * 99)  # the step up: one end above H


def test_a_foot_in_the_air_gives_no_skate():
    # Planted (still) for a second, then swinging at 3 m/s ten centimetres up: no skate at all.
    pos = planted_foot(0.0, frames=60)
    pos[30:, :, 1] += 0.10
    pos[30:, :, 0] = 3.0 * np.arange(1, 31)[:, None] / FPS
    assert om.foot_skate(pos, FPS, [(0, 1)]) == 0.0
    # The same swing grazing the ground (1 cm up) does count, weighted by its height.
    pos[30:, :, 1] -= 0.09
    assert om.foot_skate(pos, FPS, [(0, 1)]) > 100.0


def touchdown(horizontal_speed: float, slide: int = 0, frames: int = 60, land: int = 20) -> np.ndarray:
    """A toe and ankle that come down at frame `land` moving 3 m/s forward, then slide at
    `horizontal_speed` for `slide` frames and stop."""
    pos = np.zeros((frames, 2, 3))
    x = 0.0
    for i in range(frames):
        pos[i, :, 0] = x
        x += (3.0 if i < land else horizontal_speed if i < land + slide else 0.0) / FPS
        up = max(land - i, 0) * 0.05  # 5 cm a frame down to the ground
        pos[i, 0, 1] = 0.08 + up
        pos[i, 1, 1] = 0.02 + up
    return pos


def test_a_clean_touchdown_gives_no_skid_and_a_skid_its_speed():
    skids = om.touchdown_skids(touchdown(0.0), FPS, [(0, 1)])
    assert len(skids) == 1 and skids[0] == pytest.approx(0.0, abs=1e-9)
    skid = om.touchdown_skids(touchdown(1.5, slide=4), FPS, [(0, 1)])
    assert len(skid) == 1 and skid[0] == pytest.approx(1.5, rel=1e-6)
    # A foot already down at the first frame has no onset; a brief graze that never slows is no contact.
    assert len(om.touchdown_skids(planted_foot(0.0), FPS, [(0, 1)])) == 0
    graze = planted_foot(3.0, height=0.3, frames=60)
    graze[30, :, 1] = [0.08, 0.02]
    assert len(om.touchdown_skids(graze, FPS, [(0, 1)])) == 0
    # A foot that lands and slides on without ever slowing is no contact either (it skates: foot_skate).
    assert len(om.touchdown_skids(touchdown(3.0, slide=40), FPS, [(0, 1)])) == 0


def test_joint_acceleration_of_a_parabola():
    t = np.arange(10) / FPS
    pos = np.zeros((10, 1, 3))
    pos[:, 0, 0] = 0.5 * 3.0 * t ** 2
    assert om.joint_accelerations(pos, FPS) == pytest.approx(np.full((8, 1), 3.0))


def test_weighted_quantile():
    assert om.weighted_quantile(np.arange(1, 101), np.ones(100), 0.95) == 95.0
    assert om.weighted_quantile([1.0, 2.0], [3.0, 1.0], 0.5) == 1.0
    assert om.weighted_quantile([1.0, 2.0], [0.0, 0.0], 0.5) is None


def test_pooling_weights_clips_by_play_time():
    slow, fast = om.output_samples(planted_foot(0.1), FPS, [(0, 1)]), om.output_samples(planted_foot(0.5), FPS, [(0, 1)])
    assert om.summarise([slow, fast], [1.0, 0.0])["foot_skate_cm_s"] == pytest.approx(10.0)
    assert om.summarise([slow, fast], [1.0, 1.0])["foot_skate_cm_s"] == pytest.approx(30.0)


def test_resampling_at_the_clip_rate_keeps_the_measure():
    pos = planted_foot(0.3, frames=61)
    t = np.arange(61) / FPS
    fine_t = np.arange(121) / 60.0
    fine = om.resample_positions(t, pos, 60.0)
    back = om.resample_positions(fine_t, fine, FPS)
    assert back == pytest.approx(pos)


@settings(max_examples=25, deadline=None)
@given(st.floats(0.0, 3.0), st.floats(0.0, 2 * np.pi))
def test_skate_is_the_sliding_speed_in_any_direction(speed, angle):
    pos = planted_foot(speed)
    x = pos[..., 0].copy()
    pos[..., 0], pos[..., 2] = x * np.cos(angle), x * np.sin(angle)
    assert om.foot_skate(pos, FPS, [(0, 1)]) == pytest.approx(100.0 * speed, rel=1e-6, abs=1e-6)


def test_the_ankle_counts_only_while_the_foot_is_flat():
    # Heel strike: the ankle, 1 cm above its planted height, rolls forward at 3 m/s over the heel while the
    # toe is still 5 cm up; then the foot is flat and still. No skate: nothing slides on the ground.
    pos = planted_foot(0.0, frames=40)
    pos[:10, 0, 1] += 0.01
    pos[:10, 1, 1] += 0.05
    pos[:10, 0, 0] = 3.0 * (np.arange(10) - 10) / FPS
    assert om.foot_skate(pos, FPS, [(0, 1)]) == 0.0
    # The same ankle motion with a toe that is down too (a flat foot sliding) counts.
    pos[:10, 1, 1] -= 0.05
    assert om.foot_skate(pos, FPS, [(0, 1)]) > 0.0
