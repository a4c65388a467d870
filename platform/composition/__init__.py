"""The composition root: the only place that turns Hydra config into objects (compose, schema,
builders, validate), trains and evaluates them (train, evaluate, warmstart) and launches jobs
(launchers). May import core, algorithms and envs (docs/architecture.md, "Layers")."""
