"""The core every folder may import: errors, the plugin registry, run folders (runstore, runlock,
runlog), provenance, progress, stop requests, the CUDA-graph capture helper and where the
packaged config tree is (paths). Imports nothing of ampbench outside itself
(docs/architecture.md, "Layers")."""
