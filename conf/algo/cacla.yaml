# CACLA (van Hasselt & Wiering): the schema's algo defaults are the paper's reference code's (DESIGN.md §5)
name: cacla
