"""Loss modules: CACLA, world-model losses and DYNA."""
