# yaml-language-server: $schema=../../schemas/scenario.schema.json
name: figure_eight
description: Walk a figure eight - the stick turns a full turn clockwise, then a full turn counter-clockwise, 8 s each.
duration: 18.5
keys:
  - {t: 0.0, stick: [0, 0], gait: walk}
  - {t: 0.5, stick: [0, 0]}
  - {t: 1.0, stick: [0.0000, 1.0000]}
  - {t: 1.5, stick: [0.3827, 0.9239]}
  - {t: 2.0, stick: [0.7071, 0.7071]}
  - {t: 2.5, stick: [0.9239, 0.3827]}
  - {t: 3.0, stick: [1.0000, 0.0000]}
  - {t: 3.5, stick: [0.9239, -0.3827]}
  - {t: 4.0, stick: [0.7071, -0.7071]}
  - {t: 4.5, stick: [0.3827, -0.9239]}
  - {t: 5.0, stick: [0.0000, -1.0000]}
  - {t: 5.5, stick: [-0.3827, -0.9239]}
  - {t: 6.0, stick: [-0.7071, -0.7071]}
  - {t: 6.5, stick: [-0.9239, -0.3827]}
  - {t: 7.0, stick: [-1.0000, -0.0000]}
  - {t: 7.5, stick: [-0.9239, 0.3827]}
  - {t: 8.0, stick: [-0.7071, 0.7071]}
  - {t: 8.5, stick: [-0.3827, 0.9239]}
  - {t: 9.0, stick: [-0.0000, 1.0000]}
  - {t: 9.5, stick: [-0.3827, 0.9239]}
  - {t: 10.0, stick: [-0.7071, 0.7071]}
  - {t: 10.5, stick: [-0.9239, 0.3827]}
  - {t: 11.0, stick: [-1.0000, -0.0000]}
  - {t: 11.5, stick: [-0.9239, -0.3827]}
  - {t: 12.0, stick: [-0.7071, -0.7071]}
  - {t: 12.5, stick: [-0.3827, -0.9239]}
  - {t: 13.0, stick: [0.0000, -1.0000]}
  - {t: 13.5, stick: [0.3827, -0.9239]}
  - {t: 14.0, stick: [0.7071, -0.7071]}
  - {t: 14.5, stick: [0.9239, -0.3827]}
  - {t: 15.0, stick: [1.0000, 0.0000]}
  - {t: 15.5, stick: [0.9239, 0.3827]}
  - {t: 16.0, stick: [0.7071, 0.7071]}
  - {t: 16.5, stick: [0.3827, 0.9239]}
  - {t: 17.0, stick: [0.0000, 1.0000]}
  - {t: 17.2, stick: [0, 0]}
