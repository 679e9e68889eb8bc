"""Layer 4: montages: sections, slots with bone masks, notifies and their player."""
