"""Bone roles: which joint of a rig is the hips, a foot, a hand..., found from joint names and the hierarchy.

Names are split into lower-case tokens (camelCase, separators, digits, glued `l`/`r` prefixes such as
`lhand`), a left/right side is read from the tokens, and the remaining "body" tokens (minus rig prefixes
like `CC_Base`) are matched exactly against a priority list per role. Helper bones (twist, share, roll,
IK, end...) never take a role. The leg chain is then resolved structurally: the foot first, the lower
leg is the nearest matching ancestor of the foot, the upper leg the nearest matching ancestor of the
lower leg, the toe the nearest matching descendant of the foot, and the hips the best match that is an
ancestor of both legs (falling back to their common ancestor). An explicit override map always wins.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass

from engine.core.errors import SkeletonError
from engine.motion.skeleton import Skeleton

ROLE_NAMES: tuple[str, ...] = (
    "hips",
    "spine",
    "head",
    "left_foot",
    "right_foot",
    "left_toe",
    "right_toe",
    "left_hand",
    "right_hand",
    "left_upper_leg",
    "right_upper_leg",
    "left_lower_leg",
    "right_lower_leg",
)

REQUIRED_ROLES: tuple[str, ...] = ("hips", "left_foot", "right_foot")

# Words that make up joint names; used to split glued lower-case names ("lowerback", "upleg", "lhand").
_VOCABULARY = frozenset(
    "left right hip hips pelvis root spine back lower upper up low waist ab abdomen torso chest neck head "
    "shoulder collar clavicle arm fore forearm elbow wrist hand finger fingers thumb index middle mid ring "
    "pinky leg thigh calf knee shin ankle foot toe toes ball base heel femur tibia".split()
)
_SIDE_WORDS = {"left": "L", "l": "L", "lft": "L", "right": "R", "r": "R", "rt": "R", "rgt": "R"}
# Rig and exporter prefixes that carry no anatomy.
_NOISE = frozenset({"cc", "base", "bip", "biped", "mixamorig", "joint", "jnt", "bn", "def", "rl", "j", "b", "sk"})
# Bones that are helpers or leaves, never the anatomical joint itself.
_HELPER = frozenset(
    {"twist", "share", "roll", "helper", "nub", "end", "ik", "fk", "pole", "target", "dummy", "corrective",
     "aux", "adjust", "null", "site"}
)

# Body-token patterns per role, in priority order (earlier wins).
_PATTERNS: dict[str, tuple[tuple[str, ...], ...]] = {
    "hips": (("hips",), ("hip",), ("pelvis",)),
    "spine": (("spine",), ("lower", "back"), ("back",), ("waist",), ("ab",), ("abdomen",), ("torso",), ("chest",)),
    "head": (("head",),),
    "foot": (("foot",), ("ankle",)),
    "toe": (("toe", "base"), ("toe",), ("toes",), ("ball",)),
    "hand": (("wrist",), ("hand",)),
    "upper_leg": (("up", "leg"), ("upper", "leg"), ("thigh",), ("hip",), ("femur",)),
    "lower_leg": (("leg",), ("lower", "leg"), ("low", "leg"), ("calf",), ("knee",), ("shin",), ("tibia",)),
}

_CAMEL = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")


@dataclass(frozen=True)
class NameInfo:
    """A joint name read as tokens: all tokens (lower case), the side ('L', 'R' or ''), the index of the
    side token in `tokens` (-1 without one), the anatomical body tokens, and whether it is a helper bone."""

    tokens: tuple[str, ...]
    side: str
    side_index: int
    body: tuple[str, ...]
    helper: bool


def _segment(word: str) -> list[str]:
    """Split a glued lower-case word into vocabulary words when it is exactly a concatenation of them."""
    if word in _VOCABULARY or word.isdigit():
        return [word]
    n = len(word)
    # best[i]: a segmentation of word[:i] into the fewest vocabulary words (deterministic, prefers long words).
    best: list[list[str] | None] = [None] * (n + 1)
    best[0] = []
    for i in range(1, n + 1):
        for j in range(max(0, i - 10), i):
            head = best[j]
            piece = word[j:i]
            if head is not None and piece in _VOCABULARY and (best[i] is None or len(head) + 1 < len(best[i])):
                best[i] = head + [piece]
    if best[n] is not None:
        return best[n]
    # A glued side letter: "lhand", "rthigh", "lfoot".
    if len(word) > 1 and word[0] in "lr" and _segment_strict(word[1:]):
        return [word[0]] + _segment(word[1:])
    return [word]


def _segment_strict(word: str) -> bool:
    return word in _VOCABULARY or _segment(word) != [word]


def tokenize(name: str) -> tuple[str, ...]:
    """Lower-case tokens of a joint name: `"CC_Base_L_ToeBase"` -> `('cc', 'base', 'l', 'toe', 'base')`.

    A namespace before ':' or '|' (e.g. `mixamorig:`) is dropped.
    """
    name = re.split(r"[:|]", name)[-1]
    tokens: list[str] = []
    for chunk in re.split(r"[^A-Za-z0-9]+", name):
        for piece in _CAMEL.findall(chunk):
            low = piece.lower()
            tokens.extend(_segment(low) if low.isalpha() else [low])
    return tuple(tokens)


def read_name(name: str) -> NameInfo:
    """Tokens, side and body tokens of a joint name (see NameInfo)."""
    tokens = tokenize(name)
    side, side_index = "", -1
    for i, tok in enumerate(tokens):
        if tok in _SIDE_WORDS:
            side, side_index = _SIDE_WORDS[tok], i
            break
    body = tuple(
        t for i, t in enumerate(tokens) if i != side_index and t not in _NOISE and not t.isdigit()
    )
    helper = any(t in _HELPER for t in tokens)
    return NameInfo(tokens=tokens, side=side, side_index=side_index, body=body, helper=helper)


def _ancestors(skeleton: Skeleton, joint: int) -> list[int]:
    """Ancestors of `joint`, nearest first."""
    out = []
    p = int(skeleton.parents[joint])
    while p >= 0:
        out.append(p)
        p = int(skeleton.parents[p])
    return out


def _rank(info: NameInfo, kind: str) -> int | None:
    """Priority of a name for a role kind (0 best), None when it does not match."""
    if info.helper:
        return None
    for i, pattern in enumerate(_PATTERNS[kind]):
        if info.body == pattern:
            return i
    return None


def _best(candidates: list[int], infos: list[NameInfo], kind: str, side: str, order: list[int] | None = None) -> int | None:
    """The best-ranked candidate of the given side; ties go to the earlier one in `order` (or index order)."""
    scored = []
    for pos, j in enumerate(order if order is not None else candidates):
        if j not in candidates:
            continue
        r = _rank(infos[j], kind)
        if r is not None and infos[j].side == side:
            scored.append((r, pos, j))
    return min(scored)[2] if scored else None


def _nearest(chain: list[int], infos: list[NameInfo], kind: str, side: str) -> int | None:
    """The first joint along `chain` (nearest first) that matches `kind` at all, whatever its priority."""
    for j in chain:
        if infos[j].side == side and _rank(infos[j], kind) is not None:
            return j
    return None


def _detect(skeleton: Skeleton, fixed: dict[str, int]) -> dict[str, int]:
    infos = [read_name(n) for n in skeleton.names]
    every = list(range(skeleton.num_joints))
    depth = [len(_ancestors(skeleton, j)) for j in every]
    shallow_first = sorted(every, key=lambda j: (depth[j], j))
    found = dict(fixed)

    for side, prefix in (("L", "left_"), ("R", "right_")):
        foot = found.get(prefix + "foot")
        if foot is None:
            # A foot must sit below something leg-like; prefer shallow joints (the real foot, not a toe helper).
            legged = [
                j for j in every
                if any(_rank(infos[a], "lower_leg") is not None or _rank(infos[a], "upper_leg") is not None
                       for a in _ancestors(skeleton, j) if infos[a].side == side)
            ]
            foot = _best(legged, infos, "foot", side, shallow_first)
            if foot is None:
                foot = _best(every, infos, "foot", side, shallow_first)
        if foot is None:
            continue
        found[prefix + "foot"] = foot
        up_chain = _ancestors(skeleton, foot)
        lower = found.get(prefix + "lower_leg", _nearest(up_chain, infos, "lower_leg", side))
        if lower is not None:
            found[prefix + "lower_leg"] = lower
            upper = found.get(prefix + "upper_leg", _nearest(_ancestors(skeleton, lower), infos, "upper_leg", side))
            if upper is not None:
                found[prefix + "upper_leg"] = upper
        if prefix + "toe" not in found:
            below = skeleton.descendants(foot)[1:]
            below_order = sorted(below, key=lambda j: (depth[j], j))
            toe = _nearest(below_order, infos, "toe", side)
            if toe is not None:
                found[prefix + "toe"] = toe

    if "hips" not in found:
        anchors = [found[r] for r in ("left_upper_leg", "right_upper_leg", "left_foot", "right_foot") if r in found]
        if anchors:
            common = set(_ancestors(skeleton, anchors[0]))
            for a in anchors[1:]:
                common &= set(_ancestors(skeleton, a))
            hips = _best(sorted(common), infos, "hips", "", shallow_first)
            if hips is None and common:
                # No hips-like name: the deepest common ancestor of the legs is the pelvis.
                hips = max(common, key=lambda j: depth[j])
        else:
            hips = _best(every, infos, "hips", "", shallow_first)
        if hips is not None:
            found["hips"] = hips

    hips = found.get("hips")
    legs = {found[r] for r in found if r.endswith(("_leg", "_foot", "_toe"))}
    leg_joints: set[int] = set()
    for j in legs:
        leg_joints.update(skeleton.descendants(j))
    above_legs = [j for j in every if j not in leg_joints and (hips is None or hips in _ancestors(skeleton, j))]

    if "head" not in found:
        head = _best(above_legs, infos, "head", "", shallow_first)
        if head is not None:
            found["head"] = head
    if "spine" not in found and hips is not None:
        head = found.get("head")
        if head is not None:
            # The spine is the lowest spine-like joint between the hips and the head.
            chain = list(reversed(_ancestors(skeleton, head)))
            chain = chain[chain.index(hips) + 1:] if hips in chain else []
            spine = _nearest(chain, infos, "spine", "")
            if spine is None and chain and chain[0] != head:
                spine = chain[0]
        else:
            spine = _best(above_legs, infos, "spine", "", shallow_first)
        if spine is not None:
            found["spine"] = spine
    for side, prefix in (("L", "left_"), ("R", "right_")):
        if prefix + "hand" not in found:
            hand = _best(above_legs, infos, "hand", side, shallow_first)
            if hand is not None:
                found[prefix + "hand"] = hand
    return found


def _check_overrides(skeleton: Skeleton, overrides: dict[str, str]) -> dict[str, int]:
    fixed: dict[str, int] = {}
    for role, joint in overrides.items():
        if role not in ROLE_NAMES:
            close = difflib.get_close_matches(str(role), ROLE_NAMES, n=1)
            raise SkeletonError(
                f"unknown bone role {role!r} in the role overrides",
                hint=(f"did you mean {close[0]!r}? " if close else "") + f"roles are: {', '.join(ROLE_NAMES)}",
            )
        if joint not in skeleton.names:
            close = difflib.get_close_matches(str(joint), skeleton.names, n=1)
            raise SkeletonError(
                f"role override {role!r} names joint {joint!r}, which is not in the skeleton",
                hint=f"did you mean {close[0]!r}?" if close else "use one of the skeleton's joint names",
            )
        fixed[role] = skeleton.names.index(joint)
    return fixed


def bone_roles(
    skeleton: Skeleton,
    overrides: dict[str, str] | None = None,
    *,
    required: tuple[str, ...] = REQUIRED_ROLES,
) -> dict[str, str]:
    """Role -> joint name for the roles in ROLE_NAMES, auto-detected from names and hierarchy.

    overrides: role -> joint name, taken as given and used as anchors for the remaining detection.
    required: roles that must be found; a missing one raises SkeletonError naming it. Roles that are
    not required and cannot be found are left out of the result. The result is in ROLE_NAMES order.
    """
    fixed = _check_overrides(skeleton, dict(overrides or {}))
    found = _detect(skeleton, fixed)
    for role in required:
        if role not in found:
            raise SkeletonError(
                f"could not find the {role!r} bone in a skeleton with joints "
                f"{', '.join(skeleton.names[:12])}{', ...' if skeleton.num_joints > 12 else ''}",
                hint=f"name it explicitly with a role override, e.g. {{{role!r}: '<joint name>'}}",
            )
    return {role: skeleton.names[found[role]] for role in ROLE_NAMES if role in found}


def role_indices(skeleton: Skeleton, roles: dict[str, str]) -> dict[str, int]:
    """Role -> joint index for a role map (as returned by `bone_roles`)."""
    return {role: skeleton.index(name) for role, name in roles.items()}
