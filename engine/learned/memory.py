"""Runtime memory of the three modes, like the seed talk's table (bytes, as float32/stored dtypes).

- pose lookup: the whole store (poses, root path, contacts, features, tags and rule masks);
- decompressor only: the features and the rule data search needs, the latents, the decompressor;
- learned MM: the decompressor, stepper and projector weights with their normalisation vectors,
  the subset codebook (a few hundred frames' states per subset, see engine.learned.train) and the
  membership set (engine.learned.membership).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from engine.learned.model import CODEBOOK_ARRAYS, LearnedModel

_POSE = ("local_rotations", "local_positions", "root_positions", "root_rotations", "root_velocities",
         "root_angular_velocities", "contacts")
_SEARCH = ("features", "feature_mean", "feature_scale", "ranges", "tag_bits", "excluded", "block_transition_in",
           "cost_bias")
_NORMALISATION = ("y_mean", "y_std", "x_scale", "z_mean", "z_scale", "start", "state_lo", "state_hi")


def memory_table(db: Any, model: LearnedModel, latents: np.ndarray | None = None) -> dict[str, dict[str, int]]:
    """Bytes per component of each mode: {"lookup": {...}, "decompressor": {...}, "learned": {...}},
    each with a "total"."""
    pose = sum(int(getattr(db, n).nbytes) for n in _POSE)
    search = sum(int(getattr(db, n).nbytes) for n in _SEARCH)
    frames = int(db.num_frames)
    latent_bytes = int(latents.nbytes) if latents is not None else frames * model.latent_size * 4
    norm = sum(int(model.arrays[n].nbytes) for n in _NORMALISATION if n in model.arrays)
    table = {
        "lookup": {"animation": pose, "features": search},
        "decompressor": {"features": search, "latents": latent_bytes,
                         "decompressor_weights": model.nbytes("decompressor") + norm},
        "learned": {"decompressor_weights": model.nbytes("decompressor") + norm,
                    "stepper_weights": model.nbytes("stepper"), "projector_weights": model.nbytes("projector"),
                    "subset_codebook": sum(int(model.arrays[n].nbytes) for n in CODEBOOK_ARRAYS if n in model.arrays),
                    "membership_set": sum(int(v.nbytes) for n, v in model.arrays.items() if n.startswith("membership_"))},
    }
    for parts in table.values():
        parts["total"] = sum(parts.values())
    return table
