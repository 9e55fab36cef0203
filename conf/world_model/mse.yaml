# Deterministic MBAE: s' = s + f(s, a), trained by MSE (docs/design.md, "Learning"); the same as
# world_model.type=mse (the gan-only keys stay, and are ignored)
type: mse
