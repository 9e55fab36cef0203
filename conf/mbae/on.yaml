# Model-Based Action Exploration (DESIGN.md §4); the same as mbae.enabled=true. Its keys (p, the
# step-size schedule, ...) are in the schema's mbae section, shared with mbae=off.
enabled: true
