# yaml-language-server: $schema=../../schemas/scenario.schema.json
name: zigzag
description: Run zig-zagging 45 degrees either side of straight ahead every 1.5 s.
duration: 15.0
keys:
  - {t: 0.0, stick: [0, 0], gait: run}
  - {t: 0.5, stick: [0, 0]}
  - {t: 0.7, stick: [0, 1]}
  - {t: 2.0, stick: [0, 1]}
  - {t: 2.1, stick: [0.7071, 0.7071]}
  - {t: 3.5, stick: [0.7071, 0.7071]}
  - {t: 3.6, stick: [-0.7071, 0.7071]}
  - {t: 5.0, stick: [-0.7071, 0.7071]}
  - {t: 5.1, stick: [0.7071, 0.7071]}
  - {t: 6.5, stick: [0.7071, 0.7071]}
  - {t: 6.6, stick: [-0.7071, 0.7071]}
  - {t: 8.0, stick: [-0.7071, 0.7071]}
  - {t: 8.1, stick: [0.7071, 0.7071]}
  - {t: 9.5, stick: [0.7071, 0.7071]}
  - {t: 9.6, stick: [-0.7071, 0.7071]}
  - {t: 11.0, stick: [-0.7071, 0.7071]}
  - {t: 11.1, stick: [0.7071, 0.7071]}
  - {t: 12.5, stick: [0.7071, 0.7071]}
  - {t: 12.6, stick: [-0.7071, 0.7071]}
  - {t: 14.0, stick: [-0.7071, 0.7071]}
  - {t: 14.2, stick: [0, 0]}
