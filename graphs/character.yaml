# yaml-language-server: $schema=../schemas/graph.schema.json
#
# A character that walks, runs and strafes (as graphs/locomotion.yaml), waves with its upper body while
# standing or walking, and cheers (both hands up, full body) when standing. Montage clips are Bandai
# Namco dataset-2 actions read from the `shared/` folder beside the repository (CC BY-NC 4.0).
#
#   statematch validate graphs/character.yaml
#   statematch graph graphs/character.yaml --format dot
name: character
description: Locomotion plus an upper-body wave and a full-body cheer played as montages.
database: databases/bandai.yaml

variables:
  stick: {type: vec2, max_length: 1.0, description: "Left stick, x right and y forward (camera-relative)."}
  gait: {type: enum, values: [walk, run], default: walk, description: Requested gait.}
  strafe: {type: bool, description: Keep facing while moving.}
  wave: {type: trigger, expires: 0.5, description: Wave the right hand (button press).}
  cheer: {type: trigger, expires: 0.5, description: Raise both hands (only when standing).}
  has_waved: {type: bool, description: Set once the character has waved (written on entering `waving`).}

montages:
  wave:
    segments:
      - clip: ../../shared/data/mocap/bandai-namco-nc/dataset-2-actions/dataset-2_wave-right-hand_normal_001.bvh
    slot: UpperBody
    blend_in: {time: 0.25, curve: hermite}
    blend_out: {time: 0.35, curve: hermite}
    notifies:
      - {name: hand_up, time: 0.6}
  cheer:
    segments:
      - clip: ../../shared/data/mocap/bandai-namco-nc/dataset-2-actions/dataset-2_raise-up-both-hands_normal_001.bvh
    slot: FullBody
    blend_in: {time: 0.2, curve: inertialize}
    blend_out: {time: 0.3, curve: inertialize}

initial: idle

states:
  idle:
    match: "idle & !airborne"
    search: {continuing_pose_bias: -0.02}

  moving:
    initial: walk
    states:
      walk: {match: "walk | walk-turn-left | walk-turn-right"}
      run: {match: run, weights: {trajectory_position: 1.2}}
      strafe:
        match: "walk-left | walk-right | walk-back | walk"
        weights: {trajectory_direction: 2.0}
        interrupt: force
    transitions:
      - {from: [walk, run], to: strafe, when: strafe}
      - {from: "*", to: run, when: "gait == 'run' and not strafe"}
      - {from: "*", to: walk, when: "gait == 'walk' and not strafe"}

  waving:
    kind: montage
    montage: wave
    description: Upper-body wave; the legs keep motion matching standing or walking below it.
    match: "idle | walk"
    set: {has_waved: true}

  cheering:
    kind: montage
    montage: cheer
    description: Full-body cheer from standing; leaves when the montage starts blending out.
    match: idle
    tags: [busy]

transitions:
  - {name: start, from: idle, to: moving, when: "length(stick) > 0.2"}
  - {name: stop, from: moving, to: idle, when: "length(stick) < 0.1", after: 0.15}
  - {name: cheer, from: idle, to: cheering, trigger: cheer}
  - {name: wave, from: [idle, moving], to: waving, trigger: wave, when: "gait == 'walk'"}
  - {name: waved, from: waving, to: idle, on_montage: blending_out}
  - {name: cheered, from: cheering, to: idle, on_montage: ended}
