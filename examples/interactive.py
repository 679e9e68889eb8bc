"""Drive the demo character yourself: keyboard or gamepad in a pygame-ce window (pip install "statematch[interactive]").

    python examples/interactive.py [--graph G] [--frames N] [--autopilot] [--screenshot PNG]

Keyboard: W A S D / arrows move (camera-relative), Shift runs, C crouches (hold), Space or E waves,
Q / R turn the camera, Esc quits. Gamepad: left stick moves (its tilt is the speed), A waves, B
crouches (hold), X runs. The view follows the character in 3D: the skeleton (blue left, orange right),
the predicted trajectory (green), the matched frame's trajectory (magenta), and the graph state and
the last search on screen. `--frames N` runs N frames and exits (with SDL_VIDEODRIVER=dummy it needs no
display); `--autopilot` feeds a scripted stick instead of your input.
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

STEP = 1.0 / 60.0  # fixed simulation step (s)
SIZE = (960, 600)  # window size (pixels)
FOCAL = 700.0  # projection focal length (pixels)
CAMERA_DISTANCE, CAMERA_PITCH = 5.0, 0.45  # metres behind the character, radians down
BACKGROUND, GRID, TEXT = (24, 27, 33), (52, 58, 68), (220, 224, 230)
LEFT, RIGHT, CENTRE = (90, 170, 255), (255, 150, 80), (235, 235, 235)
DESIRED, MATCHED = (80, 220, 120), (230, 80, 200)


def autopilot(t: float) -> dict:
    """A scripted input: walk, wave, run a curve, crouch, stop (repeats every 16 s)."""
    t = t % 16.0
    stick, crouch = (0.0, 0.0), False
    if 1.0 <= t < 5.0:
        stick = (0.0, 0.5)
    elif 5.0 <= t < 9.0:
        stick = (math.sin(0.6 * (t - 5.0)), math.cos(0.6 * (t - 5.0)))
    elif 9.0 <= t < 13.0:
        stick, crouch = (0.0, 0.45), True
    return {"stick": stick, "crouch": crouch, "wave": abs(t - 2.0) < STEP / 2}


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


def player_input(keys, pad, camera: Camera, pressed: set[str]) -> dict:
    """The graph/character inputs from the keyboard (and a gamepad when one is plugged in)."""
    x = float(keys[pygame.K_d] or keys[pygame.K_RIGHT]) - float(keys[pygame.K_a] or keys[pygame.K_LEFT])
    y = float(keys[pygame.K_w] or keys[pygame.K_UP]) - float(keys[pygame.K_s] or keys[pygame.K_DOWN])
    crouch = bool(keys[pygame.K_c])
    speed = 1.0 if keys[pygame.K_LSHIFT] or keys[pygame.K_RSHIFT] else 0.5
    if pad is not None:
        crouch = crouch or bool(pad.get_button(1))
        gx, gy = pad.get_axis(0), -pad.get_axis(1)
        if math.hypot(gx, gy) > 0.2:
            x, y, speed = gx, gy, 1.0 if pad.get_button(2) else min(math.hypot(gx, gy), 1.0)
    n = math.hypot(x, y)
    stick = (0.0, 0.0) if n < 1e-6 else (x / n * speed, y / n * speed)
    if crouch and n > 1e-6:
        stick = (stick[0] * 0.45 / speed, stick[1] * 0.45 / speed)
    return {"stick": stick, "crouch": crouch, "wave": "wave" in pressed, "camera_yaw": camera.yaw}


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
            pygame.draw.line(screen, colour, xy[p], xy[j], 4)
    for i, text in enumerate(lines):
        screen.blit(font.render(text, True, TEXT), (12, 10 + 20 * i))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--graph", default=str(DATA_DIR / "demo" / "graph.yaml"), help="gameplay graph YAML")
    parser.add_argument("--frames", type=int, default=None, help="run this many frames, then exit")
    parser.add_argument("--autopilot", action="store_true", help="scripted input instead of keyboard/gamepad")
    parser.add_argument("--screenshot", default=None, help="save the last frame to this PNG file")
    args = parser.parse_args()
    engine = Engine.load(args.graph)
    hero = engine.spawn()
    db = engine.db
    pygame.init()
    screen = pygame.display.set_mode(SIZE)
    pygame.display.set_caption(f"statematch: {engine.graph.name}")
    font, clock = pygame.font.Font(None, 22), pygame.time.Clock()
    camera, pad = Camera(), None
    searches = jumps = frame = 0
    t, running = 0.0, True
    while running and (args.frames is None or frame < args.frames):
        pressed: set[str] = set()
        for event in pygame.event.get():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                running = False
            elif event.type == pygame.KEYDOWN and event.key in (pygame.K_SPACE, pygame.K_e):
                pressed.add("wave")
            elif event.type == pygame.JOYDEVICEADDED:
                pad = pygame.joystick.Joystick(event.device_index)
            elif event.type == pygame.JOYBUTTONDOWN and event.button == 0:
                pressed.add("wave")
        keys = pygame.key.get_pressed()
        camera.yaw += 1.5 * STEP * (float(keys[pygame.K_r]) - float(keys[pygame.K_q]))
        inputs = autopilot(t) if args.autopilot else player_input(keys, pad, camera, pressed)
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
            f"speed {math.hypot(out.desired_velocity[0], out.desired_velocity[2]):.2f} m/s asked   "
            f"{clock.get_fps():4.0f} fps",
            "WASD move, Shift run, C crouch, Space wave, Q/R camera, Esc quit",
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
