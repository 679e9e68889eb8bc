# yaml-language-server: $schema=../../schemas/scenario.schema.json
name: stop_go_135
description: Stop and go - move 2 s, stop 1 s, restart at 135 degrees to the last heading, walk and run alternating.
duration: 19.0
keys:
  - {t: 0.0, stick: [0, 0], gait: walk}
  - {t: 0.5, stick: [0, 0]}
  - {t: 0.6, stick: [0, 0], gait: walk}
  - {t: 0.7, stick: [0.0000, 1.0000]}
  - {t: 2.7, stick: [0.0000, 1.0000]}
  - {t: 2.8, stick: [0, 0]}
  - {t: 3.6, stick: [0, 0], gait: run}
  - {t: 3.7, stick: [0.7071, -0.7071]}
  - {t: 5.7, stick: [0.7071, -0.7071]}
  - {t: 5.8, stick: [0, 0]}
  - {t: 6.6, stick: [0, 0], gait: walk}
  - {t: 6.7, stick: [-1.0000, -0.0000]}
  - {t: 8.7, stick: [-1.0000, -0.0000]}
  - {t: 8.8, stick: [0, 0]}
  - {t: 9.6, stick: [0, 0], gait: run}
  - {t: 9.7, stick: [0.7071, 0.7071]}
  - {t: 11.7, stick: [0.7071, 0.7071]}
  - {t: 11.8, stick: [0, 0]}
  - {t: 12.6, stick: [0, 0], gait: walk}
  - {t: 12.7, stick: [0.0000, -1.0000]}
  - {t: 14.7, stick: [0.0000, -1.0000]}
  - {t: 14.8, stick: [0, 0]}
  - {t: 15.6, stick: [0, 0], gait: run}
  - {t: 15.7, stick: [-0.7071, 0.7071]}
  - {t: 17.7, stick: [-0.7071, 0.7071]}
  - {t: 17.8, stick: [0, 0]}
