# The demo gameplay graph: stand, walk, run and crouch over the procedural demo database, with an
# upper-body wave played as a montage on a button press. `statematch demo` runs it through
# scenario.yaml beside it.
#
# The stick's length is the requested speed (the character's default gait scales with it): up to
# 0.8 walks, beyond runs (back to walking below 0.6, so a turn through the diagonal keeps running).
# The crouch button switches the stance; the wave button plays the wave montage from standing or
# walking while the legs keep motion matching below it.
#
#   statematch validate engine/data/demo/graph.yaml --database engine/data/demo/manifest.yaml
#   statematch graph engine/data/demo/graph.yaml --format mermaid
name: demo
description: Idle, walk, run and crouch over the procedural demo data, with an upper-body wave montage.
database: manifest.yaml

variables:
  stick:
    type: vec2
    max_length: 1.0
    description: "Left stick, x right and y forward (camera-relative); its length is the requested speed."
  crouch:
    type: bool
    description: Crouch button held.
  wave:
    type: trigger
    expires: 0.5
    description: Wave button pressed (plays the wave montage from standing or walking).
  hand_up:
    type: bool
    description: True from the wave montage's `hand_up` notify until the wave ends.

montages:
  wave:
    segments: [{clip: wave}]  # the database range of the generated wave clip
    slot: UpperBody
    blend_in: {time: 0.25, curve: hermite}
    blend_out: {time: 0.35, curve: hermite}
    notifies: [{name: hand_up, time: 1.0}]

initial: idle

states:
  idle:
    match: "idle & !crouch & !wave & !start"
    description: Standing; continuing the current pose is favoured so idles do not flicker.
    search: {continuing_pose_bias: -0.02}

  walk:
    match: "walk & !crouch & !start & !stop"
    tags: [grounded]

  run:
    match: "run & !start & !stop"
    tags: [grounded, fast]
    weights: {trajectory_position: 1.2}

  crouch:
    match: "crouch"
    description: Crouched standing or walking; the trajectory picks which.
    tags: [grounded, low]
    interrupt: force

  waving:
    kind: montage
    montage: wave
    description: The upper body waves; the legs keep standing or walking by motion matching below it.
    match: "(idle | walk) & !crouch & !wave & !start & !stop"
    set_on_exit: {hand_up: false}
    on_notify:
      hand_up: {set: {hand_up: true}}

transitions:
  - {name: crouch, from: [idle, walk, run], to: crouch, when: crouch}
  - {name: stand, from: crouch, to: idle, when: "not crouch"}
  - {name: stop, from: [walk, run], to: idle, when: "length(stick) < 0.1", after: 0.15, blend: {halflife: 0.15}}
  - {name: wave, from: [idle, walk], to: waving, trigger: wave}
  - {name: run, from: [idle, walk], to: run, when: "length(stick) > 0.8"}
  - {name: start, from: idle, to: walk, when: "length(stick) > 0.2"}
  - {name: slow_down, from: run, to: walk, when: "length(stick) > 0.2 and length(stick) < 0.6"}
  - {name: wave_walk_on, from: waving, to: walk, on_montage: blending_out, when: "length(stick) > 0.2"}
  - {name: waved, from: waving, to: idle, on_montage: blending_out}
