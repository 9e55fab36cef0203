# Weights & Biases (needs `pip install torchrl-mbae[wandb]`); offline by default, `wandb sync` later
backend: wandb
exp_name: logs
project: torchrl-mbae
mode: offline
