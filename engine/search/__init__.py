"""Layer 3: exact, explainable, tag-restricted and batched motion-matching search."""
