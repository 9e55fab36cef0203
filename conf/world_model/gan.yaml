# SMBAE: a conditional GAN G(s, a, η) with a least-squares discriminator D(s, a, s') (DESIGN.md §5)
type: gan
# DenseNet-style MLP: every layer sees the inputs and all earlier layers' outputs
hidden: [128, 128, 128]
dropout: 0.1
noise_dim: 8
discriminator_hidden: [128, 128]
lr: 1.0e-3
discriminator_lr: 1.0e-3
# generator loss = mse_coeff·MSE + adversarial_coeff·(D(ŝ') - 1)²  (reference code: λ ≈ 0.1)
mse_coeff: 1.0
adversarial_coeff: 0.1
# a world-model step every `every` agent updates
every: 1
# agent updates start only after this many frames; the world model trains from the start
pretrain_frames: 0
# reward model R(s, a), used with mbae.use_reward_model
reward_hidden: [128, 128]
reward_lr: 1.0e-3
