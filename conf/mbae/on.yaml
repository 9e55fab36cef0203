# Model-Based Action Exploration (docs/design.md, "MBAE, precisely"); the same as mbae.enabled=true. Its keys (p, the
# step-size schedule, ...) are in the schema's mbae section, shared with mbae=off.
enabled: true
