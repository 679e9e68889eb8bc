"""Layer 6: scenarios, motion-quality metrics and the state-machine baseline."""
