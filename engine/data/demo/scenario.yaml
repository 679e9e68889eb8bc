# yaml-language-server: $schema=../../../schemas/scenario.schema.json
# The demo's input: stand, walk off, turn, wave while walking, run through two turns, slow down,
# crouch-walk round a corner, stand up and walk, stop, and wave standing. Drives graph.yaml beside it
# (its `stick`, `crouch` and `wave` variables); the stick also drives the character's speed.
#
#   statematch demo --scenario engine/data/demo/scenario.yaml
name: demo
description: Idle, walk, turns, a wave while walking, run, crouch walk, stop and a standing wave.
duration: 28.5
fps: 60
keys:
  - {t: 0.0, stick: [0, 0], variables: {crouch: false}}
  - {t: 1.5, stick: [0, 0]}
  - {t: 2.0, stick: [0, 0.5]}
  - {t: 4.0, stick: [0, 0.5]}
  - {t: 5.0, stick: [0.5, 0]}
  - {t: 6.0, triggers: [wave]}
  - {t: 8.5, stick: [0.5, 0]}
  - {t: 9.0, stick: [1, 0]}
  - {t: 10.5, stick: [1, 0]}
  - {t: 11.5, stick: [0, -1]}
  - {t: 13.0, stick: [0, -1]}
  - {t: 14.0, stick: [-1, 0]}
  - {t: 15.0, stick: [-1, 0]}
  - {t: 15.5, stick: [-0.4, 0]}
  - {t: 16.0, variables: {crouch: true}}
  - {t: 17.5, stick: [-0.4, 0]}
  - {t: 18.5, stick: [0, -0.4]}
  - {t: 20.0, stick: [0, -0.4], variables: {crouch: false}}
  - {t: 20.5, stick: [0, -0.5]}
  - {t: 22.0, stick: [0, -0.5]}
  - {t: 22.3, stick: [0, 0]}
  - {t: 23.5, triggers: [wave]}
