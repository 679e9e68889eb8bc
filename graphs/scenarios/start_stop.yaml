# yaml-language-server: $schema=../../schemas/scenario.schema.json
name: start_stop
description: Alternate standing and moving (run, walk, run) to test starts and stops.
duration: 15.0
keys:
  - {t: 0.0, stick: [0, 0], gait: run}
  - {t: 1.0, stick: [0, 0]}
  - {t: 1.1, stick: [0, 1]}
  - {t: 3.5, stick: [0, 1]}
  - {t: 3.6, stick: [0, 0]}
  - {t: 5.5, stick: [0, 0], gait: walk}
  - {t: 5.6, stick: [0, 1]}
  - {t: 8.5, stick: [0, 1]}
  - {t: 8.6, stick: [0, 0]}
  - {t: 10.5, stick: [0, 0], gait: run}
  - {t: 10.6, stick: [0, 1]}
  - {t: 12.5, stick: [0, 1]}
  - {t: 12.6, stick: [0, 0]}
