"""Layer 2: manifests, features, tags and tag queries, clusters, the store and the build pipeline."""
