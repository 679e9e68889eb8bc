# yaml-language-server: $schema=../../schemas/scenario.schema.json
# A scenario for graphs/character.yaml: walk ahead, press `wave` at 2.5 s (the upper body waves while the
# legs keep walking; the Bandai wave montage lasts about 6 s), keep walking after the wave, then stop.
#
#   statematch run --graph graphs/character.yaml --scenario graphs/scenarios/walk_wave_stop.yaml --out runs/wave
name: walk_wave_stop
description: Walk forward, wave on a trigger while walking, keep walking, stop and stand.
duration: 12.0
keys:
  - {t: 0.0, stick: [0, 0], gait: walk}
  - {t: 0.5, stick: [0, 0]}
  - {t: 0.8, stick: [0, 1]}
  - {t: 2.5, triggers: [wave]}
  - {t: 10.0, stick: [0, 1]}
  - {t: 10.3, stick: [0, 0]}
