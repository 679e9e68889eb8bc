"""Before/after check for speed-only changes of the runtime: every frame's pose of a few scripted
Character runs (demo and Bandai stores, default / toe catching / warping / labels-only foot lock).

    cd OLD_TREE && PYTHONPATH=. python /path/to/tests/runtime/compare_frames.py record REF.npz
    cd NEW_TREE && python tests/runtime/compare_frames.py compare REF.npz   # exit 1 unless bit-identical

Not collected by pytest (it needs the stores under /work/stores, or STORES=dir)."""
import os
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path.cwd()
sys.path.insert(0, str(REPO))
from engine.cli.cmd_run import character_settings, load_database
from engine.eval.scenario import ScriptedInput, load_scenario
from engine.runtime.character import Character

def runs():
    scen = sorted((REPO / "graphs" / "scenarios").glob("*.yaml"))
    pick = [p for p in scen if p.stem in ("random_60s", "zigzag", "slalom", "circle", "figure_eight", "stop_and_go")][:4] or scen[:4]
    stores = os.environ.get("STORES", "/work/stores")
    for store in (f"{stores}/demo.npz", f"{stores}/bandai.npz"):
        db = load_database(store)
        base = character_settings(db)
        variants = {"default": base,
                    "toe_kin": replace(base, foot_lock=replace(base.foot_lock, kinematic_toe=True, engage_halflife=0.0)),
                    "warp": replace(base, warp=replace(base.warp, orientation=True, stride=True)),
                    "nolabel": replace(base, foot_lock=replace(base.foot_lock, kinematic_contact=False, toe_pivot=False, hold_heading=False))}
        for sp in pick:
            script = ScriptedInput(load_scenario(sp))
            for vname, s in variants.items():
                if vname != "default" and sp != pick[0]:
                    continue
                c = Character(db, settings=s)
                frames = min(int(script.duration * 60), 1200)
                rot, pos = [], []
                for i in range(frames):
                    out = c.update(1 / 60, script.at((i + 0.5) / 60).inputs)
                    rot.append(out.local_rotations.copy()); pos.append(out.global_positions.copy())
                yield f"{Path(store).stem}:{sp.stem}:{vname}", np.array(rot), np.array(pos)

if __name__ == "__main__":
    mode, path = sys.argv[1], sys.argv[2]
    if mode == "record":
        data = {}
        for name, r, p in runs():
            data[name + ":rot"], data[name + ":pos"] = r, p
            print(name, r.shape)
        np.savez(path, **data)
    else:
        ref = np.load(path)
        bad = 0
        for name, r, p in runs():
            ok = np.array_equal(ref[name + ":rot"], r) and np.array_equal(ref[name + ":pos"], p)
            bad += not ok
            print(name, "identical" if ok else f"DIFFERENT max {np.abs(ref[name + ':pos'] - p).max():.3g}")
        print("ALL IDENTICAL" if not bad else f"{bad} DIFFER")
        sys.exit(1 if bad else 0)
