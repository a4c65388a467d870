# Same as terrain=wave (whose curriculum is already on); kept as an explicit name for the curriculum run.
defaults:
  - wave
  - _self_

curriculum: true
