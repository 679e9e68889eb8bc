"""Motion-matching quality under other shapes of the jumps' blend, per joint group, without editing the runtime
(docs/quality.md, "Post-jump acceleration, ninth pass"): the `statematch eval` means of the mm and raw columns.

    python benchmarks/blend_sweep.py --database stores/bandai.npz --scenarios graphs/scenarios \
        --set '{}' --set '{"groups": ["hand", "arm"], "halflife": 0.25}' [--set '{...}' ...]

Each `--set` is one row: a JSON object with "groups" (joint groups of `engine.eval.acc_sources.joint_groups`:
foot, leg, hand, arm, core) and, for the rotation offsets of those joints, "halflife" (s, in place of
`inertialization_halflife`) and / or "accel" (rad/s²: the offset's spring rate lowered, each frame, to the largest
y with y (2 |rate| + y |offset|) <= accel, a bounded pull); "pos_only" bounds y² |offset| alone. An empty object
is the shipped blend. Position offsets and the root's offset keep the shared halflife.

How: every row runs the numpy pose kernel (`pose_kernel="numpy"`, which agrees with the compiled one to rounding:
the `{}` row reads as `statematch eval`), with `engine.runtime.inertialize.decay` replaced for the row by the
variant. A variant only changes joint rotations after jumps, never a search, so every row plays the same clips
(checked: jumps/s equal) and one run of the scenarios compares them exactly. An experiment harness: nothing here
is a runtime setting.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from jump_sweep import KEYS, means  # noqa: E402

from engine.core.spring import decay_spring_exact, spring_rate  # noqa: E402
from engine.database.store import load_database  # noqa: E402
from engine.eval.acc_sources import joint_groups  # noqa: E402
from engine.eval.scenario import scenario_paths  # noqa: E402
from engine.runtime import inertialize as inert  # noqa: E402
from engine.runtime.intent import IntentSettings  # noqa: E402
from engine.runtime.settings import CharacterSettings  # noqa: E402
from engine.search.settings import SearchSettings  # noqa: E402


def variant_decay(groups: np.ndarray, spec: dict[str, Any]) -> Callable[..., inert.Offsets]:
    """`inertialize.decay` with the rotation offsets of the joints in spec["groups"] decayed as `spec` says."""
    chosen = np.isin(groups, spec.get("groups", []))

    def decay(offsets: inert.Offsets, halflife: float, dt: float) -> inert.Offsets:
        y = np.full(len(groups), spring_rate(halflife))
        if "halflife" in spec:
            y[chosen] = spring_rate(float(spec["halflife"]))
        if "accel" in spec:
            a = float(spec["accel"])
            x = np.linalg.norm(offsets.rotation, axis=-1)
            v = np.linalg.norm(offsets.angular_velocity, axis=-1)
            bound = np.sqrt(a / np.maximum(x, 1e-12)) if spec.get("pos_only") else \
                a / np.maximum(v + np.sqrt(v * v + a * x), 1e-12)
            y = np.where(chosen, np.minimum(y, bound), y)
        rate = y[:, None]
        e = np.exp(-rate * dt)
        j1 = offsets.angular_velocity + offsets.rotation * rate
        rotation, angular_velocity = e * (offsets.rotation + j1 * dt), e * (offsets.angular_velocity - j1 * rate * dt)
        position, velocity = decay_spring_exact(offsets.position, offsets.velocity, halflife, dt)
        return inert.Offsets(rotation, angular_velocity, position, velocity)

    return decay


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--database", required=True)
    parser.add_argument("--scenarios", default="graphs/scenarios", help="a folder of scenarios or one file")
    parser.add_argument("--set", action="append", default=None, help="JSON object: groups, halflife, accel, pos_only")
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    db = load_database(args.database)
    paths = scenario_paths(args.scenarios)
    groups = np.asarray(joint_groups(db))
    settings = replace(CharacterSettings(intent=IntentSettings.from_database(db)), pose_kernel="numpy")
    shipped = inert.decay
    results = {}
    try:
        for text in args.set or ["{}"]:
            spec = json.loads(text)
            inert.decay = variant_decay(groups, spec) if spec else shipped  # type: ignore[assignment]
            row = results[text] = means(db, paths, SearchSettings(), settings=settings)
            per = " ".join(f"{name} {r['acc_p99_ratio']:.3f}" for name, r in row["scenarios"].items())
            print(f"{text}: skate ÷ raw {row['skate_ratio']:.3f}, " + ", ".join(f"{k} {row[k]:.3f}" for k in KEYS)
                  + f" | acc per scenario: {per}", flush=True)
    finally:
        inert.decay = shipped  # type: ignore[assignment]
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
