"""Layer 1: skeletons, clips, BVH, kinematics, roles, mirroring, resampling, root and contacts."""
