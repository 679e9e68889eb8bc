# yaml-language-server: $schema=../../schemas/scenario.schema.json
name: run_slalom
description: Run a slalom - the stick flicks between 40 degrees left and right of straight ahead every 0.7 s.
duration: 12.0
keys:
  - {t: 0.0, stick: [0, 0], gait: run}
  - {t: 0.5, stick: [0, 0]}
  - {t: 0.7, stick: [0, 1]}
  - {t: 2.0, stick: [0, 1]}
  - {t: 2.1, stick: [0.6428, 0.7660]}
  - {t: 2.7, stick: [0.6428, 0.7660]}
  - {t: 2.8, stick: [-0.6428, 0.7660]}
  - {t: 3.4, stick: [-0.6428, 0.7660]}
  - {t: 3.5, stick: [0.6428, 0.7660]}
  - {t: 4.1, stick: [0.6428, 0.7660]}
  - {t: 4.2, stick: [-0.6428, 0.7660]}
  - {t: 4.8, stick: [-0.6428, 0.7660]}
  - {t: 4.9, stick: [0.6428, 0.7660]}
  - {t: 5.5, stick: [0.6428, 0.7660]}
  - {t: 5.6, stick: [-0.6428, 0.7660]}
  - {t: 6.2, stick: [-0.6428, 0.7660]}
  - {t: 6.3, stick: [0.6428, 0.7660]}
  - {t: 6.9, stick: [0.6428, 0.7660]}
  - {t: 7.0, stick: [-0.6428, 0.7660]}
  - {t: 7.6, stick: [-0.6428, 0.7660]}
  - {t: 7.7, stick: [0.6428, 0.7660]}
  - {t: 8.3, stick: [0.6428, 0.7660]}
  - {t: 8.4, stick: [-0.6428, 0.7660]}
  - {t: 9.0, stick: [-0.6428, 0.7660]}
  - {t: 9.1, stick: [0.6428, 0.7660]}
  - {t: 9.7, stick: [0.6428, 0.7660]}
  - {t: 9.8, stick: [-0.6428, 0.7660]}
  - {t: 10.4, stick: [-0.6428, 0.7660]}
  - {t: 10.5, stick: [0.6428, 0.7660]}
  - {t: 11.1, stick: [0.6428, 0.7660]}
  - {t: 11.3, stick: [0, 0]}
