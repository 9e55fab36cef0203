# CACLA (van Hasselt & Wiering): the schema's algo defaults are the paper's reference code's (docs/design.md, "Learning")
name: cacla
