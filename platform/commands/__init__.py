"""The command line: the `ampbench` parser (cli), one module per sub-command (cmd_*), the Hydra
job entry (hydra_job), studies (study, study_exec, study_job, study_submit) and the config
reference. May import every layer below: composition, core and the learner, env, sweep and
analysis folders (docs/architecture.md, "Layers")."""
