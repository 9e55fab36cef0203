# TensorBoard event files under <run dir>/logs (needs `pip install torchrl-mbae[tensorboard]`)
backend: tensorboard
