# yaml-language-server: $schema=../../../schemas/database.schema.json
#
# The demo database: every procedural clip of engine.motion.synth (generated in code, no files),
# tagged by gait (idle, walk, run, crouch), direction (forward, backward, strafe_left, strafe_right),
# turns (turn_left, turn_right), transitions (start, stop) and the wave. Starts and stops carry idle
# on their standing part. Auto-tags add speed bands (idle/slow/fast), moving_* and turning_* from the
# kinematics and airborne; the hip-height rule is off because the curated crouch tag says it exactly.
#
#   statematch build engine/data/demo/manifest.yaml -o demo.npz
name: demo
fps: 30
trajectory_past_end: extrapolate  # the clips end mid-stride: their last second does not stop
auto_tags:
  hip_height: null
clips:
  - generated: idle
    tags: {idle: all}
  - generated: walk_forward_slow
    tags: {walk: all, forward: all}
  - generated: walk_forward
    tags: {walk: all, forward: all}
  - generated: walk_forward_fast
    tags: {walk: all, forward: all}
  - generated: run_forward_slow
    tags: {run: all, forward: all}
  - generated: run_forward
    tags: {run: all, forward: all}
  - generated: walk_backward
    tags: {walk: all, backward: all}
  - generated: run_backward
    tags: {run: all, backward: all}
  - generated: walk_strafe_left
    tags: {walk: all, strafe_left: all}
  - generated: walk_strafe_right
    tags: {walk: all, strafe_right: all}
  - generated: run_strafe_left
    tags: {run: all, strafe_left: all}
  - generated: run_strafe_right
    tags: {run: all, strafe_right: all}
  - generated: walk_turn_left_tight
    tags: {walk: all, turn_left: all}
  - generated: walk_turn_right_tight
    tags: {walk: all, turn_right: all}
  - generated: walk_turn_left_wide
    tags: {walk: all, turn_left: all}
  - generated: walk_turn_right_wide
    tags: {walk: all, turn_right: all}
  - generated: run_turn_left_tight
    tags: {run: all, turn_left: all}
  - generated: run_turn_right_tight
    tags: {run: all, turn_right: all}
  - generated: run_turn_left_wide
    tags: {run: all, turn_left: all}
  - generated: run_turn_right_wide
    tags: {run: all, turn_right: all}
  - generated: walk_start
    tags: {start: all, idle: "..0.6s", walk: "0.6s.."}
  - generated: walk_stop
    tags: {stop: all, walk: "..3.2s", idle: "3.2s.."}
  - generated: run_start
    tags: {start: all, idle: "..0.6s", run: "0.6s.."}
  - generated: run_stop
    tags: {stop: all, run: "..3.2s", idle: "3.2s.."}
  - generated: crouch_idle
    tags: {crouch: all, idle: all}
  - generated: crouch_walk
    tags: {crouch: all, walk: all, forward: all}
  - generated: wave
    tags: {wave: all, idle: all}
