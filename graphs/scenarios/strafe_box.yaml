# yaml-language-server: $schema=../../schemas/scenario.schema.json
name: strafe_box
description: Walk a square while facing forward (strafe) - forward, right, back, left.
duration: 11.0
keys:
  - {t: 0.0, stick: [0, 0], gait: walk, strafe: true, facing_deg: 0}
  - {t: 0.5, stick: [0, 0]}
  - {t: 0.7, stick: [0, 1]}
  - {t: 2.7, stick: [0, 1]}
  - {t: 2.9, stick: [1, 0]}
  - {t: 4.9, stick: [1, 0]}
  - {t: 5.1, stick: [0, -1]}
  - {t: 7.1, stick: [0, -1]}
  - {t: 7.3, stick: [-1, 0]}
  - {t: 9.3, stick: [-1, 0]}
  - {t: 9.5, stick: [0, 0]}
