# @package _global_
# No preset: the schema's defaults (torchrl_mbae/pipeline/config/), then the learner's (conf/algo/) and the
# env's (conf/env/), and nothing else: `python train.py preset=none`, with any env and any learner.
