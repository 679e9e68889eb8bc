"""Layer 4: gameplay graphs in YAML: model, diagnostics, guards, validation and the state machine."""
