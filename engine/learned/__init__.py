"""Learned motion matching: a decompressor, stepper and projector in place of the pose database.

Inference is numpy (`load_model`, `engine.learned.inference`); training needs torch (the `learn` extra,
`engine.learned.train`). This package sits beside search: it uses the database layer, never the runtime.
"""

from engine.learned.model import DecompressorOnly, LearnedModel, ModelError, load_model, save_model

__all__ = ["DecompressorOnly", "LearnedModel", "ModelError", "load_model", "save_model"]
