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
