# yaml-language-server: $schema=../../schemas/database.schema.json
#
# CMU subject 131 in the 31-joint cgspeed skeleton (120 fps, CMU units; resampled to 30 fps):
# two start-walk-stop takes and one start-hop-stop take. Data: CMU terms (permissive).
#
#   statematch build graphs/databases/cmu-bvh11.yaml -o cmu-bvh11.npz
name: cmu-bvh11
fps: 30
clips:
  - file: ../../../shared/data/mocap/cmu-bvh11/131_0[12].bvh
    mirror: both
    tags: {walk: all}
  - file: ../../../shared/data/mocap/cmu-bvh11/131_03.bvh
    mirror: both
    tags: {hop: all}
