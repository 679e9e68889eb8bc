"""Layer 5: trajectory prediction, the motion-matching player, inertialization and the character loop."""
