# yaml-language-server: $schema=../../schemas/scenario.schema.json
name: strafe_circle_slow
description: Strafe a slow circle (half stick, walk) while facing a fixed direction, a full turn every 12 s.
duration: 14.5
keys:
  - {t: 0.0, stick: [0, 0], gait: walk, strafe: true, facing_deg: 0}
  - {t: 0.5, stick: [0, 0]}
  - {t: 1.00, stick: [0.0000, 0.5000]}
  - {t: 1.75, stick: [0.1913, 0.4619]}
  - {t: 2.50, stick: [0.3536, 0.3536]}
  - {t: 3.25, stick: [0.4619, 0.1913]}
  - {t: 4.00, stick: [0.5000, 0.0000]}
  - {t: 4.75, stick: [0.4619, -0.1913]}
  - {t: 5.50, stick: [0.3536, -0.3536]}
  - {t: 6.25, stick: [0.1913, -0.4619]}
  - {t: 7.00, stick: [0.0000, -0.5000]}
  - {t: 7.75, stick: [-0.1913, -0.4619]}
  - {t: 8.50, stick: [-0.3536, -0.3536]}
  - {t: 9.25, stick: [-0.4619, -0.1913]}
  - {t: 10.00, stick: [-0.5000, -0.0000]}
  - {t: 10.75, stick: [-0.4619, 0.1913]}
  - {t: 11.50, stick: [-0.3536, 0.3536]}
  - {t: 12.25, stick: [-0.1913, 0.4619]}
  - {t: 13.00, stick: [-0.0000, 0.5000]}
  - {t: 13.25, stick: [0, 0]}
