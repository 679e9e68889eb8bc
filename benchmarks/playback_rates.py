"""How fast the time warp plays the clips: the share of output frames at each playback rate, per store, on one
scenario (fixed steps, shipped settings). The rate is the player's advance over the frame's step within one
clip (frames that change clip or wrap a loop are left out). A clip played at rate r reads r² × its own
acceleration, so frames at the warp's cap (1 + `CharacterSettings.time_warp`) lift the joint-acceleration p99:

    python benchmarks/playback_rates.py graphs/scenarios/run_slalom.yaml stores/bandai.npz \
        stores/bandai-heldout.npz
"""

from __future__ import annotations

import argparse

import numpy as np

from engine.database.store import load_database
from engine.eval.runner import run_scenario, steps
from engine.eval.scenario import ScriptedInput, load_scenario
from engine.runtime.character import Character
from engine.runtime.intent import IntentSettings
from engine.runtime.settings import CharacterSettings


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("stores", nargs="+")
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    for store in args.stores:
        db = load_database(store)
        settings = CharacterSettings(intent=IntentSettings.from_database(db))
        record = run_scenario(Character(db, settings=settings), ScriptedInput(scenario),
                              steps(scenario.duration, scenario.fps), db)
        rate = np.abs(np.diff(np.asarray(record.time))) / np.diff(np.asarray(record.t))
        rate = rate[(np.diff(np.asarray(record.range_index)) == 0) & (rate < 1.5)]
        cap = 1.0 + settings.time_warp
        print(f"{store}: {len(rate)} frames, mean rate {rate.mean():.3f}; over 1.1 {np.mean(rate > 1.1):.0%}, over 1.2 "
              f"{np.mean(rate > 1.2):.0%}, at the cap {np.mean(rate >= cap - 0.01):.0%}, under 0.9 {np.mean(rate < 0.9):.0%};"
              f" intent run speed {settings.intent.gaits['run'].forward:.2f} m/s")


if __name__ == "__main__":
    main()
