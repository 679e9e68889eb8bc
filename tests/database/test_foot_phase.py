"""The foot_contact / foot_phase feature channels (engine.database.phase) and their manifest fields."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.core.errors import StatematchError
from engine.database.build import build_database
from engine.database.manifest import manifest_from_text
from engine.database.phase import foot_phase_columns, foot_phases

FEATURES = """
features:
  - {kind: bone_position, bone: left_foot}
  - {kind: trajectory_position, times: [0.333, 0.667]}
  - {kind: foot_contact, weight: 0.5}
  - {kind: foot_phase, weight: 0.7}
"""


def test_phase_runs_through_contact_then_flight():
    # one foot: 4 frames down, 4 up, 4 down, at 10 fps (0.4 s segments: steps)
    c = np.array([1, 1, 1, 1, 0, 0, 0, 0, 1, 1, 1, 1], dtype=bool)
    contacts = np.stack([c, ~c], axis=1)
    phase = foot_phases(contacts, np.array([[0, 12]]), fps=10.0)
    left = phase[:, 0]
    assert np.all((left[:4] > 0) & (left[:4] < math.pi))
    assert np.all((left[4:8] > math.pi) & (left[4:8] < 2 * math.pi))
    assert np.all(np.diff(left[:4]) > 0) and np.all(np.diff(left[4:8]) > 0)
    # the right foot is the left's opposite: half a cycle apart
    assert np.allclose(np.cos(phase[:4, 1] - phase[:4, 0]), -1.0)
    cols = foot_phase_columns(contacts, np.array([[0, 12]]), fps=10.0)
    assert cols.shape == (12, 4)
    assert np.allclose(cols[:, 0] ** 2 + cols[:, 1] ** 2, 1.0)


def test_a_long_stand_holds_its_phase_and_ranges_are_separate():
    c = np.ones((42, 2), dtype=bool)
    c[30:, 1] = False
    c[38:, 0] = False
    phase = foot_phases(c, np.array([[0, 30], [30, 42]]), fps=10.0, max_segment_s=1.0)
    assert np.allclose(phase[:30, 0], 0.5 * math.pi)  # 3 s stand: held at the contact's middle
    assert np.allclose(phase[30:, 1], 1.5 * math.pi)  # the second range's 1.2 s flight is no step either
    # a new range starts a new segment: its 0.8 s contact is a step, from 0 toward pi
    assert np.all(np.diff(phase[30:38, 0]) > 0) and phase[30, 0] < 0.2 * math.pi


def test_channels_build_from_the_contact_labels():
    db = build_database(manifest_from_text("clips:\n  - generated: walk_forward\n  - generated: idle\n" + FEATURES,
                                           "phase.yaml"))
    layout = db.feature_layout
    contact, phase = layout.channel("foot_contact"), layout.channel("foot_phase")
    assert (contact.size, phase.size) == (2, 4)
    raw = db.denormalize(db.features)
    assert np.allclose(raw[:, contact.columns], db.contacts.astype(np.float64), atol=1e-5)
    cols = raw[:, phase.columns]
    assert np.allclose(cols[:, 0] ** 2 + cols[:, 1] ** 2, 1.0, atol=1e-4)
    # in contact the phase's sine is positive, in flight negative
    planted = db.contacts[:, 0]
    assert np.all(cols[planted, 1] > 0) and np.all(cols[~planted, 1] < 0)
    assert planted.any() and (~planted).any()


@pytest.mark.parametrize("extra", ["bone: left_foot", "times: [0.5]"])
def test_foot_kinds_take_no_bone_or_times(extra):
    text = "clips:\n  - generated: idle\nfeatures:\n  - {kind: foot_phase, %s}\n" % extra
    with pytest.raises(StatematchError, match="takes no `bone:` or `times:`"):
        manifest_from_text(text, "bad.yaml")
