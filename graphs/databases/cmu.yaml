# yaml-language-server: $schema=../../schemas/database.schema.json
#
# CMU walks converted to the Character Creator rig (cmu-iclone, 60 fps, resampled to 30): subjects 5 and 7
# at speeds from slow to brisk, plus subject 3 on uneven terrain. Only the 100-joint `CC_Base_Hip` files
# are used: a database has one skeleton, and 002_01/002_02/007_01 use a 101-joint variant of the rig
# (see cmu-bvh11.yaml for the 31-joint cgspeed skeleton). In 007_03 ... 007_12 frame 0 is a T-pose the
# converter prepended, so those ranges start at frame 1. Data: CMU terms (permissive).
#
#   statematch build graphs/databases/cmu.yaml -o cmu.npz
name: cmu
fps: 30
clips:
  - file: ../../../shared/data/mocap/cmu-iclone/005_01.bvh
    tags: {walk: all}
  - file: ../../../shared/data/mocap/cmu-iclone/007_02.bvh
    tags: {walk: all}
  - file: ../../../shared/data/mocap/cmu-iclone/007_0[3-9].bvh
    range: [1, 100000]  # [start, stop) source frames; stop past the end means "to the end"
    tags: {walk: all}
  - file: ../../../shared/data/mocap/cmu-iclone/007_1[0-2].bvh
    range: [1, 100000]
    tags: {walk: all}
  - file: ../../../shared/data/mocap/cmu-iclone/003_0[12].bvh
    tags: {walk: all, uneven: all}
