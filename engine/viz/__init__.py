"""Layer 6: exporters (BVH, glTF) and the browser viewer."""
