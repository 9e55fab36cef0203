# Deterministic MBAE: s' = s + f(s, a), trained by MSE (DESIGN.md §5); the same as
# world_model.type=mse (the gan-only keys stay, and are ignored)
type: mse
