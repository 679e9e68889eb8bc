# yaml-language-server: $schema=../../schemas/scenario.schema.json
name: turns_90
description: Run, then turn 90 degrees every 3 s (right, right, left, left), then stop.
duration: 16.0
keys:
  - {t: 0.0, stick: [0, 0], gait: run}
  - {t: 0.5, stick: [0, 0]}
  - {t: 0.7, stick: [0, 1]}
  - {t: 3.0, stick: [0, 1]}
  - {t: 3.1, stick: [1, 0]}
  - {t: 6.0, stick: [1, 0]}
  - {t: 6.1, stick: [0, -1]}
  - {t: 9.0, stick: [0, -1]}
  - {t: 9.1, stick: [1, 0]}
  - {t: 12.0, stick: [1, 0]}
  - {t: 12.1, stick: [0, 1]}
  - {t: 14.5, stick: [0, 1]}
  - {t: 14.7, stick: [0, 0]}
