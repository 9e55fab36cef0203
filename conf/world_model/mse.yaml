# Deterministic MBAE: s' = s + f(s, a), trained by MSE (DESIGN.md §5)
type: mse
hidden: [128, 128, 128]
dropout: 0.1
lr: 1.0e-3
every: 1
pretrain_frames: 0
reward_hidden: [128, 128]
reward_lr: 1.0e-3
