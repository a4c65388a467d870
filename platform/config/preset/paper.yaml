# @package _global_
# Every setting as the paper states it (Lessa et al.; for AMP+PPO, Escontrela et al.'s setup, which
# the paper adopts). Where the paper is silent ampbench's choice stays, named in the table of
# docs/reproducing.md. Learner-specific settings: preset_overrides/paper_<algo>.yaml. Sizes come
# from the scale group; command-line overrides win over both.
preset: paper
