# yaml-language-server: $schema=../../schemas/database.schema.json
#
# Bandai Namco Research Motiondataset, locomotion of dataset-1 (14 of its 15 styles) and dataset-2 ("normal"
# style): walk, run, dash, walk-back, walk-left/right, walk turns. 243 files, 38,236 frames at 30 fps; every
# clip is also mirrored, so the database holds ~76,500 frames. The dataset-1 "proud" style (the only style
# starting with "p", hence the `[!p]*` globs) is HELD OUT of this tuning database: it is the set-aside corpus
# of bandai-heldout.yaml, never tuned on. Tags come from the file names
# (dataset-N_{content}_{style}_{take}.bvh) plus the default auto-tags (speed, direction, turning, crouch,
# airborne). Mirrored copies swap left/right in tag names (walk-left <-> walk-right).
# Data: CC BY-NC 4.0 (non-commercial), read from the `shared/` folder beside the repository.
#
#   statematch build graphs/databases/bandai.yaml -o bandai.npz
name: bandai
fps: 30
clips:
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-1/dataset-1_walk_[!p]*.bvh
    mirror: both
    tags: {walk: all}
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-1/dataset-1_walk-back_[!p]*.bvh
    mirror: both
    tags: {walk-back: all}
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-1/dataset-1_walk-left_[!p]*.bvh
    mirror: both
    tags: {walk-left: all}
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-1/dataset-1_walk-right_[!p]*.bvh
    mirror: both
    tags: {walk-right: all}
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-1/dataset-1_run_[!p]*.bvh
    mirror: both
    tags: {run: all}
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-1/dataset-1_dash_[!p]*.bvh
    mirror: both
    tags: {dash: all}
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-2/dataset-2_walk_*.bvh
    mirror: both
    tags: {walk: all}
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-2/dataset-2_walk-turn-left_*.bvh
    mirror: both
    tags: {walk-turn-left: all}
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-2/dataset-2_walk-turn-right_*.bvh
    mirror: both
    tags: {walk-turn-right: all}
  - file: ../../../shared/data/mocap/bandai-namco-nc/dataset-2/dataset-2_run_*.bvh
    mirror: both
    tags: {run: all}
# The default 27-D schema plus the feet's contact labels and step phases (docs/database-manifests.md):
# over the 14 scenarios x 4 jittered frame-rate seeds they cut the output-only skate from 1.36x to 1.09x
# the raw clips and the touchdown skid p95 from 3.38 to 3.06 m/s (docs/quality.md).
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
