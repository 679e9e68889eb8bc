"""Drive any graph's character yourself: keyboard or gamepad in a pygame-ce window (pip install "statematch[interactive]").

    python examples/interactive.py [--graph G] [--database DB] [--frames N] [--autopilot] [--screenshot PNG]

The controls come from the graph's variables, as in `statematch play` (engine.serve.bindings, docs/play.md):
W A S D / arrows move (camera-relative; Shift: full speed) and the gamepad's left stick; each other input
gets a key (listed on screen) and a gamepad button: triggers fire on a press (the first on Space / A),
bools are held, enums step to their next value. Q / R turn the camera, Esc quits. The view follows the
character in 3D: the skeleton (blue left, orange right), the predicted trajectory (green), the matched
frame's trajectory (magenta), the graph state and the last search with its top channels on screen.
`--frames N` runs N frames and exits (with SDL_VIDEODRIVER=dummy it needs no display); `--autopilot`
feeds a scripted stick (and presses the graph's first trigger, holds its first bool) instead of your input.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

try:
    import pygame
except ImportError:  # the optional extra
    sys.exit('examples/interactive.py needs pygame-ce: pip install "pygame-ce>=2.4" (or statematch[interactive])')

from engine import Engine
from engine.data import DATA_DIR
from engine.graph.validate import validate_graph
from engine.serve.bindings import Bindings, derive_bindings, inputs_from_controls

STEP = 1.0 / 60.0  # fixed simulation step (s)
SIZE = (1280, 760)  # window size (pixels)
FOCAL = 900.0  # projection focal length (pixels)
FONT_SIZE, LINE_HEIGHT = 26, 26  # HUD text (pixels)
CAMERA_DISTANCE, CAMERA_PITCH = 5.0, 0.45  # metres behind the character, radians down
BACKGROUND, GRID, TEXT = (24, 27, 33), (52, 58, 68), (220, 224, 230)
LEFT, RIGHT, CENTRE = (90, 170, 255), (255, 150, 80), (235, 235, 235)
DESIRED, MATCHED = (80, 220, 120), (230, 80, 200)


def autopilot(t: float, bindings: Bindings, state: dict) -> dict:
    """A scripted input: walk, press the first trigger, run a curve, hold the first bool (and slow
    down), stop (repeats every 16 s)."""
    t = t % 16.0
    stick, hold = (0.0, 0.0), False
    if 1.0 <= t < 5.0:
        stick = (0.0, 0.5)
    elif 5.0 <= t < 9.0:
        stick = (math.sin(0.6 * (t - 5.0)), math.cos(0.6 * (t - 5.0)))
    elif 9.0 <= t < 13.0:
        stick, hold = (0.0, 0.45), True
    first = {kind: next((b for b in bindings.items if b.kind == kind and b.values in ((), (False, True))), None)
             for kind in ("press", "hold")}
    held = set(first["hold"].keys) if hold and first["hold"] is not None else set()
    pressed = set(first["press"].keys) if abs(t - 2.0) < STEP / 2 and first["press"] is not None else set()
    return inputs_from_controls(bindings, held, pressed, stick, state)


class Camera:
    """A perspective camera looking at a target from behind at `yaw` (0 looks along +Z)."""

    def __init__(self) -> None:
        self.yaw, self.target = 0.0, np.zeros(3)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Screen (P, 2) positions of world points (P, 3) and which are in front of the camera."""
        c, s, cp, sp = math.cos(self.yaw), math.sin(self.yaw), math.cos(CAMERA_PITCH), math.sin(CAMERA_PITCH)
        forward = np.array([s * cp, -sp, c * cp])
        right = np.array([-c, 0.0, s])  # camera right: -X when looking along +Z (right-handed, Y up)
        up = np.cross(right, forward)
        rel = points - (self.target + np.array([0.0, 0.9, 0.0]) - forward * CAMERA_DISTANCE)
        z = rel @ forward
        safe = np.maximum(z, 1e-3)
        xy = np.stack([SIZE[0] / 2 + FOCAL * (rel @ right) / safe, SIZE[1] / 2 - FOCAL * (rel @ up) / safe], axis=1)
        return xy, z > 0.1


def key_name(key: int) -> str:
    """A pygame key as the bindings name it (browser `KeyboardEvent.key` names, lower case)."""
    name = pygame.key.name(key).lower()
    return {"up": "arrowup", "down": "arrowdown", "left": "arrowleft", "right": "arrowright",
            "left shift": "shift", "right shift": "shift"}.get(name, name)


def player_input(bindings: Bindings, held: set[str], pressed: set[str], pad, state: dict) -> dict:
    """The graph/character inputs from the controls down (keys and gamepad buttons) and the sticks."""
    x = float("d" in held or "arrowright" in held) - float("a" in held or "arrowleft" in held)
    y = float("w" in held or "arrowup" in held) - float("s" in held or "arrowdown" in held)
    speed = 1.0 if "shift" in held else 0.5
    held = set(held)
    if pad is not None:
        held |= {f"button{i}" for i in range(pad.get_numbuttons()) if pad.get_button(i)}
        gx, gy = pad.get_axis(0), -pad.get_axis(1)
        if math.hypot(gx, gy) > 0.2:
            x, y, speed = gx, gy, min(math.hypot(gx, gy), 1.0)
    n = math.hypot(x, y)
    stick = (0.0, 0.0) if n < 1e-6 else (x / n * speed, y / n * speed)
    return inputs_from_controls(bindings, held, pressed, stick, state)


def top_channels(search, n: int = 3) -> str:
    """The search's `n` most expensive feature channels, e.g. `trajectory_position 0.41, ...`."""
    if search is None or not search.channel_costs:
        return "no search yet"
    ranked = sorted(search.channel_costs.items(), key=lambda kv: -kv[1])[:n]
    return "top channels: " + ", ".join(f"{name} {cost:.3f}" for name, cost in ranked)


def draw(screen, font, camera: Camera, out, hero, lines: list[str]) -> None:
    """The ground grid, the trajectories, the skeleton and the info text."""
    screen.fill(BACKGROUND)
    cx, cz = round(camera.target[0]), round(camera.target[2])
    for k in range(-8, 9):
        for a, b in (((cx + k, 0, cz - 8), (cx + k, 0, cz + 8)), ((cx - 8, 0, cz + k), (cx + 8, 0, cz + k))):
            line = np.linspace(a, b, 17)  # split so segments behind the camera can be dropped
            xy, ok = camera.project(line)
            for i in range(16):
                if ok[i] and ok[i + 1]:
                    pygame.draw.line(screen, GRID, xy[i], xy[i + 1])
    for points, colour in ((out.trajectory, DESIRED), (out.matched_trajectory, MATCHED)):
        xy, ok = camera.project(np.vstack([out.root_position[None], points]))
        if ok.all():
            pygame.draw.lines(screen, colour, False, xy.tolist(), 2)
            for p in xy[1:]:
                pygame.draw.circle(screen, colour, p, 4)
    xy, ok = camera.project(out.global_positions)
    names, parents = hero.engine.db.skeleton.names, hero.engine.db.skeleton.parents
    for j, p in enumerate(parents):
        if p >= 0 and ok[j] and ok[p]:
            side = names[j].lower()
            colour = LEFT if side.startswith("left") else RIGHT if side.startswith("right") else CENTRE
            pygame.draw.line(screen, colour, xy[p], xy[j], 5)
    for i, text in enumerate(lines):
        screen.blit(font.render(text, True, TEXT), (14, 12 + LINE_HEIGHT * i))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--graph", default=str(DATA_DIR / "demo" / "graph.yaml"), help="gameplay graph YAML")
    parser.add_argument("--database", default=None, help="database manifest or store (default: the graph's)")
    parser.add_argument("--frames", type=int, default=None, help="run this many frames, then exit")
    parser.add_argument("--autopilot", action="store_true", help="scripted input instead of keyboard/gamepad")
    parser.add_argument("--screenshot", default=None, help="save the last frame to this PNG file")
    args = parser.parse_args()
    engine = Engine.load(args.graph, database=args.database)
    hero = engine.spawn()
    db = engine.db
    bindings = derive_bindings(validate_graph(args.graph).graph)
    controls = "  ".join(bindings.lines()[1:]) or "no other inputs"
    pygame.init()
    screen = pygame.display.set_mode(SIZE)
    pygame.display.set_caption(f"statematch: {engine.graph.name}")
    font, clock = pygame.font.Font(None, FONT_SIZE), pygame.time.Clock()
    camera, pad = Camera(), None
    searches = jumps = frame = 0
    t, running = 0.0, True
    held: set[str] = set()
    state: dict = {}
    while running and (args.frames is None or frame < args.frames):
        pressed: set[str] = set()
        for event in pygame.event.get():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                running = False
            elif event.type == pygame.KEYDOWN:
                held.add(key_name(event.key))
                pressed.add(key_name(event.key))
            elif event.type == pygame.KEYUP:
                held.discard(key_name(event.key))
            elif event.type == pygame.JOYDEVICEADDED:
                pad = pygame.joystick.Joystick(event.device_index)
            elif event.type == pygame.JOYBUTTONDOWN:
                pressed.add(f"button{event.button}")
        camera.yaw += 1.5 * STEP * (float("r" in held) - float("q" in held))
        inputs = autopilot(t, bindings, state) if args.autopilot else player_input(bindings, held, pressed, pad, state)
        inputs["camera_yaw"] = camera.yaw
        out = hero.update(STEP, inputs)
        t, frame = t + STEP, frame + 1
        searches += out.searched
        jumps += out.jumped
        camera.target = out.root_position.copy()
        s = out.search
        lines = [
            f"state: {hero.state}   match: {hero.character.policy.tags}",
            f"clip: {db.range_names[out.range_index]}  {out.time:5.2f} s  (db frame {out.db_frame})",
            f"searches {searches}  jumps {jumps}" + (
                f"   last: cost {s.cost:.3f}, {s.evaluated} of {s.considered} evaluated"
                + (", kept current" if s.kept_current else "") if s is not None else ""),
            top_channels(s),
            f"speed {math.hypot(out.desired_velocity[0], out.desired_velocity[2]):.2f} m/s asked   "
            f"{clock.get_fps():4.0f} fps",
            "WASD move, Shift full speed, Q/R camera, Esc quit",
            controls,
        ]
        draw(screen, font, camera, out, hero, lines)
        pygame.display.flip()
        clock.tick(60)
    if args.screenshot:
        pygame.image.save(screen, args.screenshot)
    pygame.quit()
    print(f"ran {frame} frames ({t:.2f} s): state {hero.state}, {searches} searches, {jumps} jumps")


if __name__ == "__main__":
    main()
