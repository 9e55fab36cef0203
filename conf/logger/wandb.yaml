# Weights & Biases (needs `pip install torchrl-mbae[wandb]`); logger.mode=offline by default, `wandb sync` later
backend: wandb
