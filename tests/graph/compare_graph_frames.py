"""Before/after check for speed-only changes of the graph layer: every frame of graph characters
(`graphs/character.yaml`, `graphs/locomotion.yaml`) through every shipped scenario it accepts, montage
ones included: the pose, root, simulation, events, curves and the searched / jumped flags.

    cd OLD_TREE && PYTHONPATH=. python /path/to/tests/graph/compare_graph_frames.py record REF.npz
    cd NEW_TREE && python tests/graph/compare_graph_frames.py compare REF.npz   # exit 1 unless bit-identical

Not collected by pytest (it needs a store, `STORE=...`, default /work/stores/bandai.npz). The frames are
the ones `benchmarks/graph_character.py` times. Both trees must share their defaults: a changed default
(e.g. `selection_threshold`) changes the frames by design, so compare a speed-only change against its parent."""
import json
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path.cwd()
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from graph_character import _accepts, _scenario_inputs  # noqa: E402  (the benchmark's own frames)

from engine.eval.scenario import ScriptedInput, load_scenario  # noqa: E402
from engine.runtime.engine import Engine  # noqa: E402

ARRAYS = ("local_rotations", "local_positions", "global_positions", "root_position", "root_rotation",
          "sim_position", "desired_velocity", "trajectory", "trajectory_directions", "matched_trajectory")
SCALARS = ("sim_yaw", "desired_yaw", "range_index", "time", "db_frame", "searched", "jumped", "warp_angle")


def _plain(x):
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def runs():
    store = os.environ.get("STORE", "/work/stores/bandai.npz")
    frames_cap = int(os.environ.get("FRAMES", "100000"))
    for graph in ("character.yaml", "locomotion.yaml"):
        engine = Engine.load(REPO / "graphs" / graph, database=store)
        for path in sorted((REPO / "graphs" / "scenarios").glob("*.yaml")):
            script = ScriptedInput(load_scenario(path))
            if not _accepts(script, engine.graph):
                continue
            hero = engine.spawn()
            arrays = {k: [] for k in ARRAYS}
            scalars, meta = [], []
            for dt, inputs in _scenario_inputs(script, engine.graph.variables, 60.0)[:frames_cap]:
                out = hero.update(dt, inputs)
                for k in ARRAYS:
                    arrays[k].append(np.array(getattr(out, k), dtype=np.float64))
                scalars.append([float(getattr(out, k)) for k in SCALARS])
                meta.append(json.dumps({"events": _plain(out.events), "curves": _plain(out.curves),
                                        "state": hero.state}, sort_keys=True))
            name = f"{Path(graph).stem}:{path.stem}"
            yield name, {**{k: np.array(v) for k, v in arrays.items()}, "scalars": np.array(scalars),
                         "meta": np.array(meta)}


if __name__ == "__main__":
    mode, path = sys.argv[1], sys.argv[2]
    if mode == "record":
        data = {}
        for name, got in runs():
            for k, v in got.items():
                data[f"{name}:{k}"] = v
            print(name, len(got["scalars"]))
        np.savez(path, **data)
    else:
        ref = np.load(path)
        bad = 0
        for name, got in runs():
            diffs = [k for k, v in got.items() if not np.array_equal(ref[f"{name}:{k}"], v)]
            bad += bool(diffs)
            print(name, "identical" if not diffs else f"DIFFERENT in {diffs}")
        print("ALL IDENTICAL" if not bad else f"{bad} DIFFER")
        sys.exit(1 if bad else 0)
