"""Where a run's large joint accelerations come from: the output's joint-frames above the raw clips' p99,
sorted by joint group and by whether the frame straddles a jump (docs/quality.md, "acceleration sources").

The figures are those of `acc_p99_ratio` (engine.eval.quality): the output's world joint positions at the
database's rate, second differences, and the raw played clips' p99 as the threshold. Each class reports
its share of the joint-frames above the threshold, its share of all joint-frames (`base`), the share
of its own joint-frames above (`rate`; the raw clips have 1 % above by definition) and their count, so a class that is
large only because it is common is told from one that is enriched.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from engine.database.model import MotionDatabase
from engine.eval import output_metrics as om
from engine.eval import quality as q

GROUPS = ("foot", "leg", "hand", "arm", "core")


def joint_groups(db: MotionDatabase) -> tuple[str, ...]:
    """Each joint's group from the rig's bone roles: "foot" (a foot and the joints below it), "leg" (upper
    and lower legs), "hand" (a hand and below), "arm" (the joints between the body and a hand), "core"
    (hips, spine, neck, head and anything not placed)."""
    from engine.motion.roles import bone_roles

    parents = np.asarray(db.skeleton.parents)
    names = list(db.skeleton.names)
    try:
        roles = bone_roles(db.skeleton)
    except Exception:  # noqa: BLE001 - a rig without roles: every joint counts as core
        roles = {}
    group = ["core"] * len(names)

    def mark_below(joint: int, name: str) -> None:
        for j in range(len(names)):  # parents come before children in a skeleton's order
            if j == joint or (parents[j] >= 0 and group[parents[j]] == name and j > joint):
                group[j] = name

    for side in ("left", "right"):
        for role in (f"{side}_upper_leg", f"{side}_lower_leg"):
            if roles.get(role) in names:
                group[names.index(roles[role])] = "leg"
        if roles.get(f"{side}_foot") in names:
            mark_below(names.index(roles[f"{side}_foot"]), "foot")
        hand = roles.get(f"{side}_hand")
        if hand in names:
            h = names.index(hand)
            mark_below(h, "hand")
            # the arm: up from the hand until a joint that also carries the head or the other side
            body = _ancestors(parents, names.index(roles["head"])) if roles.get("head") in names else set()
            j = int(parents[h])
            while j >= 0 and j not in body and group[j] == "core":
                group[j] = "arm"
                j = int(parents[j])
    return tuple(group)


def _ancestors(parents: npt.NDArray[np.int64], joint: int) -> set[int]:
    out = set()
    while joint >= 0:
        out.add(int(joint))
        joint = int(parents[joint])
    return out


def acceleration_sources(record: Any, db: MotionDatabase) -> dict[str, Any]:
    """The output's joint-frames above the raw played clips' acceleration p99 of one RunRecord, by joint
    group and by jump: a metric frame whose second difference spans a jump (a jump within one metric
    frame of it) counts as "jump", every other as "between"."""
    t = np.asarray(record.t, dtype=np.float64)
    fps = float(db.fps)
    positions = q.pose_positions(record.local_rotations, record.local_positions, db.skeleton.parents)
    acc = om.joint_accelerations(om.resample_positions(t, positions, fps), fps)  # (M, J)
    dt = np.diff(np.concatenate([[0.0], t]))
    threshold = q.played_clip_figures(db, record.range_index, dt)["acc_p99_m_s2"]
    centre = t[0] + (np.arange(acc.shape[0]) + 1.0) / fps
    jumps = t[np.asarray(record.jumped, dtype=bool)]
    if len(jumps):
        i = np.searchsorted(jumps, centre)
        nearest = np.minimum(np.abs(jumps[np.maximum(i - 1, 0)] - centre),
                             np.abs(jumps[np.minimum(i, len(jumps) - 1)] - centre))
        at_jump = nearest <= 1.0 / fps + 1e-9
    else:
        at_jump = np.zeros(len(centre), dtype=bool)
    above = acc > threshold
    group = np.asarray(joint_groups(db))
    total = max(int(above.sum()), 1)

    def figures(mask: npt.NDArray[np.bool_]) -> dict[str, float]:
        n = int(mask.sum())
        a = int((above & mask).sum())
        return {"above": a, "share_of_above": a / total, "base": n / mask.size, "rate": a / n if n else 0.0}

    by_group = {g: figures(np.broadcast_to(group == g, acc.shape)) for g in GROUPS if (group == g).any()}
    frames = np.broadcast_to(at_jump[:, None], acc.shape)
    return {"threshold_m_s2": threshold, "above": int(above.sum()), "joint_frames": int(above.size), "by_group": by_group,
            "by_jump": {"jump": figures(frames), "between": figures(~frames)}}
