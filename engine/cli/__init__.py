"""Layer 6: the `statematch` command line."""
