"""Layer 0: quaternions, transforms, springs and errors. Imports nothing from statematch."""
