# yaml-language-server: $schema=../../schemas/graph.schema.json
#
# graphs/locomotion.yaml's states over LaFAN1's tags (two long takes: walking, strafing, idles; no fast
# gaits, so run and sprint use the walking frames too), for the benchmarks that replay the shipped
# scenarios' search requests on another database:
#
#   python benchmarks/search_batch.py --graph benchmarks/graphs/lafan1_locomotion.yaml --database lafan1.npz
name: lafan1_locomotion
description: Idle, walk and strafe over the LaFAN1 database, with the locomotion graph's variables.
database: ../../graphs/databases/lafan1.yaml

variables:
  stick:
    type: vec2
    max_length: 1.0
    description: Left stick, x right and y forward (camera-relative), each in -1..1.
  gait:
    type: enum
    values: [walk, run, sprint]
    default: walk
    description: Requested gait.
  strafe:
    type: bool
    default: false
    description: Keep facing the camera direction while moving (sidesteps and backpedals).

initial: idle

states:
  idle:
    match: "idle & !airborne"
    description: Standing; continuing the current pose is favoured so idles do not flicker.
    search: {continuing_pose_bias: -0.02}

  moving:
    description: Any locomotion; the gait and stance pick the nested state.
    initial: walk
    search: {range_end_margin_s: 0.33}
    states:
      walk:
        match: "slow & moving_forward & !crouch"
        tags: [grounded]
      run:
        match: "slow & !crouch"
        tags: [grounded, fast]
        weights: {trajectory_position: 1.2}
      sprint:
        match: "slow | (idle & !airborne)"
        tags: [grounded, fast]
        weights: {trajectory_position: 1.5}
      strafe:
        match: "(moving_left | moving_right | moving_back) & slow"
        tags: [grounded]
        weights: {trajectory_direction: 2.0}
        interrupt: force
    transitions:
      # Strafing wins over the gait; then the gait picks walk, run or sprint (any-state edges never
      # re-enter the active state).
      - {from: [walk, run, sprint], to: strafe, when: strafe}
      - {from: "*", to: sprint, when: "gait == 'sprint' and not strafe"}
      - {from: "*", to: run, when: "gait == 'run' and not strafe"}
      - {from: "*", to: walk, when: "gait == 'walk' and not strafe"}

transitions:
  - name: start
    from: idle
    to: moving
    when: "length(stick) > 0.2"
  - name: stop
    from: moving
    to: idle
    when: "length(stick) < 0.1"
    after: 0.15
    blend: {mode: inertialize, halflife: 0.15}

layout:
  idle: [0, 0]
  moving: [200, 0]
