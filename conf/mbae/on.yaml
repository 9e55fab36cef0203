# Model-Based Action Exploration (DESIGN.md §4): with probability p, the policy's action is moved
# along the gradient of V(world_model(s, a)) with respect to a.
enabled: true
p: 0.25
# step size, annealed over `annealing_num_steps` frames (null: the whole run)
action_lr_init: 1.0
action_lr_end: 0.1
annealing_num_steps: null
# linear | temperature (the reference code's τ = clamp((1 - log(1 + k/K))^c, τ_min, 1))
schedule: linear
temperature_exponent: 3.0
temperature_min: 0.35
# std | l2 | none: how the action gradient is normalised
normalize: std
# multiply the step by |N(0, 1)|, one per sample ("positive Gaussian noise on the length")
random_length: true
# world-model draws the gradient is averaged over
num_samples: 1
# sample | mean: the delta is computed at the policy's sample or at its mean
start_from: sample
# policy_std | range: the step is in units of the policy's std (the reference code) or of the
# action half-range (MBAEExploration's own default)
step_scale: policy_std
# g = (1 - γ)·∂R/∂a + γ·∂V(s')/∂a with a learned reward model R(s, a)
use_reward_model: false
# differentiate the target value network instead of the online one (a reference-code option)
value_use_target: false
