# yaml-language-server: $schema=../../schemas/scenario.schema.json
name: reversals_180
description: Run forward and back, reversing the stick every 3 s.
duration: 14.0
keys:
  - {t: 0.0, stick: [0, 0], gait: run}
  - {t: 0.5, stick: [0, 0]}
  - {t: 0.7, stick: [0, 1]}
  - {t: 3.5, stick: [0, 1]}
  - {t: 3.6, stick: [0, -1]}
  - {t: 6.5, stick: [0, -1]}
  - {t: 6.6, stick: [0, 1]}
  - {t: 9.5, stick: [0, 1]}
  - {t: 9.6, stick: [0, -1]}
  - {t: 12.5, stick: [0, -1]}
  - {t: 12.7, stick: [0, 0]}
