# yaml-language-server: $schema=../../schemas/scenario.schema.json
name: random_60s
description: 60 s of a seeded random stick (walk and run, some strafing, some standing).
duration: 60.0
random:
  seed: 7
  hold: [0.8, 3.0]
  ramp: 0.2
  idle_probability: 0.15
  gaits: [walk, run]
  strafe_probability: 0.1
