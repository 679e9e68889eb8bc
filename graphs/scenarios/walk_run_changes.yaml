# yaml-language-server: $schema=../../schemas/scenario.schema.json
name: walk_run_changes
description: Move straight ahead while the gait changes walk, run, walk, sprint, walk.
duration: 16.0
keys:
  - {t: 0.0, stick: [0, 0], gait: walk}
  - {t: 0.5, stick: [0, 0]}
  - {t: 0.7, stick: [0, 1]}
  - {t: 3.5, gait: run}
  - {t: 6.5, gait: walk}
  - {t: 9.5, gait: sprint}
  - {t: 12.5, gait: walk}
  - {t: 15.0, stick: [0, 1]}
  - {t: 15.2, stick: [0, 0]}
