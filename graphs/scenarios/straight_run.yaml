# yaml-language-server: $schema=../../schemas/scenario.schema.json
name: straight_run
description: Stand, run straight ahead for 8 s, stop.
duration: 11.0
keys:
  - {t: 0.0, stick: [0, 0], gait: run}
  - {t: 1.0, stick: [0, 0]}
  - {t: 1.2, stick: [0, 1]}
  - {t: 9.0, stick: [0, 1]}
  - {t: 9.2, stick: [0, 0]}
