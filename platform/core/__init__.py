"""The core every folder may import: errors, the plugin registry, run folders (runstore, runlock,
runlog), provenance, progress, stop requests and the CUDA-graph capture helper. Imports nothing
of ampbench outside itself (docs/architecture.md, "Layers")."""
