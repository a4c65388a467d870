# algo=td3_amp: TD3 with AMP (docs/examples/td3_amp/td3_amp.py). Starts from the schema that the
# module registers, so an unknown key or a wrong type fails at composition, like the built-in algos.
defaults:
  - td3_amp_schema
  - _self_

name: td3_amp
batch_size: 256
warmup_steps: 100
amp:
  enabled: true
