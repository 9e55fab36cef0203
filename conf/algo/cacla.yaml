# CACLA (van Hasselt & Wiering); values from the paper's reference code (DESIGN.md §5)
name: cacla
gamma: 0.99
# fixed exploration std, as a fraction of the action half-range
std: 0.2
learn_std: false
# none | td | var  (classic CACLA, δ-weighted, CACLA+Var)
weighting: none
var_beta: 0.001
loss_function: l2
# hard: copy every `target_update_interval` updates (reference: 200-500); soft: Polyak with tau
target_update: hard
target_update_interval: 250
tau: 0.005
