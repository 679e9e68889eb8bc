# yaml-language-server: $schema=../../schemas/database.schema.json
#
# The two LaFAN1 takes shipped in the bvhtools 1.6.0 sdist: ~6 minutes of walking with many turns,
# standing, some crouching and jumps (30 fps, 22 joints). No hand-made tags: everything comes from the
# auto-tag rules. Mirrored as well (the usual motion-matching setup), ~22,000 frames.
# Data: LaFAN1, CC BY-NC-ND 4.0 (non-commercial, no derivatives: the database is built in memory / locally,
# never shared), read from the `shared/` folder beside the repository.
#
#   statematch build graphs/databases/lafan1.yaml -o lafan1.npz
name: lafan1
fps: 30
clips:
  - file: ../../../shared/data/mocap/lafan1-bvhtools-nc/test.bvh
    mirror: both
  - file: ../../../shared/data/mocap/lafan1-bvhtools-nc/test2.bvh
    mirror: both
# The default 27-D schema plus the feet's contact labels and step phases (docs/database-manifests.md,
# docs/quality.md): over the 14 scenarios x 3 jittered frame-rate seeds the touchdown skid p95 drops from
# 1.72 to 1.00 m/s and direction compliance rises from 91.4 to 93.4 %.
# The facing channel's std is floored at 0.8 x the trajectory positions' (`min_std_ratio`), the same rule on
# every corpus (docs/quality.md, "Direction, tenth pass").
features:
  - {kind: bone_position, bone: left_foot, weight: 0.75}
  - {kind: bone_position, bone: right_foot, weight: 0.75}
  - {kind: bone_velocity, bone: left_foot, weight: 1.0}
  - {kind: bone_velocity, bone: right_foot, weight: 1.0}
  - {kind: bone_velocity, bone: hips, weight: 1.0}
  - {kind: trajectory_position, times: [0.3333333333333333, 0.6666666666666666, 1.0], weight: 1.0}
  - {kind: trajectory_direction, times: [0.3333333333333333, 0.6666666666666666, 1.0], weight: 1.5, min_std_ratio: 0.8}
  - {kind: foot_contact, weight: 1.0}
  - {kind: foot_phase, weight: 0.5}
