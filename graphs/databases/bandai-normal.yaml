# yaml-language-server: $schema=../../schemas/database.schema.json
#
# A TUNING corpus of one style: the Bandai Namco dataset-1 "normal" style alone (its files are also in
# bandai.yaml). It stands in for what a single-style database looks like (few turns, a narrow spread of
# facings) so that a rule can be checked on one style without looking at the held-out "proud" style.
# Built exactly like bandai-heldout.yaml: walk (2 takes), walk-back, walk-left/right, run and dash,
# 7 files at 30 fps, every clip also mirrored, the same feature schema.
# Data: CC BY-NC 4.0 (non-commercial), read from the `shared/` folder beside the repository.
#
#   statematch build graphs/databases/bandai-normal.yaml -o bandai-normal.npz
name: bandai-normal
fps: 30
clips:
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-1/dataset-1_walk_normal_*.bvh
    mirror: both
    tags: {walk: all}
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-1/dataset-1_walk-back_normal_*.bvh
    mirror: both
    tags: {walk-back: all}
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-1/dataset-1_walk-left_normal_*.bvh
    mirror: both
    tags: {walk-left: all}
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-1/dataset-1_walk-right_normal_*.bvh
    mirror: both
    tags: {walk-right: all}
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-1/dataset-1_run_normal_*.bvh
    mirror: both
    tags: {run: all}
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-1/dataset-1_dash_normal_*.bvh
    mirror: both
    tags: {dash: all}
# The same feature schema as bandai.yaml and bandai-heldout.yaml: the default 27-D schema plus
# the feet's contact labels and step phases (docs/database-manifests.md).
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
  - {kind: foot_phase, weight: 1.0}
