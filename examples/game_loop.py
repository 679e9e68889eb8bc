"""A fixed-step game loop around the engine: load the packaged demo graph, spawn a character, feed it
scripted input at 60 Hz and print the gameplay events (states, montage notifies) as they happen.

    python examples/game_loop.py [--seconds 12]
"""

import argparse

from engine import Engine
from engine.data import DATA_DIR

STEP = 1.0 / 60.0  # fixed simulation step (s)
SCRIPT = [  # (from second, inputs held until the next entry)
    (0.0, {"stick": (0.0, 0.0)}),
    (1.0, {"stick": (0.0, 0.5)}),  # walk forward
    (3.5, {"stick": (0.5, 0.0)}),  # turn right
    (6.0, {"stick": (0.0, 1.0)}),  # full stick: run
    (8.0, {"stick": (0.0, 0.4), "crouch": True}),  # crouch walk
    (10.0, {"stick": (0.0, 0.0), "crouch": False}),  # stand still
]
PRESSES = [(3.0, "wave")]  # buttons pressed once: wave while walking (a trigger variable)
PRINTED = {"state_entered", "state_exited", "notify", "montage_blending_out", "montage_ended"}


def inputs_at(t: float) -> dict:
    """The scripted input held at time t (the last entry that has started)."""
    current = SCRIPT[0][1]
    for start, inputs in SCRIPT:
        if t + 1e-9 >= start:
            current = inputs
    return current


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=12.0, help="how long to run (s)")
    args = parser.parse_args()
    engine = Engine.load(DATA_DIR / "demo" / "graph.yaml")  # builds (and caches) the demo database
    hero = engine.spawn()
    t = 0.0
    for frame in range(int(round(args.seconds / STEP))):
        inputs = dict(inputs_at(t))
        inputs.update({name: True for at, name in PRESSES if t <= at < t + STEP})
        out = hero.update(STEP, inputs)
        t += STEP
        for event in out.events:
            if event["type"] in PRINTED:
                detail = event.get("state") or event.get("name")
                print(f"{t:6.2f}s frame {frame:4d}  {event['type']:<20} {detail}")
    x, _, z = out.root_position
    print(f"{t:6.2f}s end in state {hero.state!r} at ({x:.2f}, {z:.2f}) m")


if __name__ == "__main__":
    main()
