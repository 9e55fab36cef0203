"""Environments of the MBAE paper: the N-D particle world, the Membrane robot and the 2D biped.

Importing this package registers the gymnasium ids. Registration is lazy: an environment's
module is only imported when ``gymnasium.make`` builds it.
"""
from gymnasium.envs.registration import register, registry

# id: (entry point, episode length, whether seeded resets can differ: a real robot's do)
_GYM_ENVS = {
    "MembraneTarget-v0": ("torchrl_mbae_envs.membrane.target:MembraneTargetEnv", 256, False),
    "MembraneStack-v1": ("torchrl_mbae_envs.membrane.stack:MembraneStackEnv", 256, False),
    "MembraneHardware-v0": ("torchrl_mbae_envs.membrane.hardware:MembraneHardwareEnv", 256, True),
    "Biped2DImitation-v0": ("torchrl_mbae_envs.biped2d:Biped2DImitationEnv", 1000, False),
}

for _env_id, (_entry_point, _max_steps, _nondeterministic) in _GYM_ENVS.items():
    if _env_id not in registry:
        register(
            id=_env_id,
            entry_point=_entry_point,
            max_episode_steps=_max_steps,
            nondeterministic=_nondeterministic,
        )
