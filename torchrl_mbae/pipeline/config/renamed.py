"""Spellings of the configuration that changed, and what replaced each: a one-line error, not a key that
vanishes or a traceback."""
from __future__ import annotations

__all__ = ["RENAMED_KEYS", "renamed_override"]

#: config keys that were renamed or removed, and what to write instead
RENAMED_KEYS = {
    "algo.exploratory_only": "algo.actor_exploratory_only",
    "mbae.exploring_only": "mbae.gated",
    "mbae.temperature_exponent": "exploration.temperature_exponent (mbae.schedule=temperature follows the "
                                 "exploration section's τ)",
    "mbae.temperature_min": "exploration.temperature_min (mbae.schedule=temperature follows the exploration "
                            "section's τ)",
}


def renamed_override(override: str, *, presets: set[str]) -> str | None:
    """What replaced ``override``, if it is a spelling of an older configuration, or ``None``.

    Examples:
        >>> renamed_override("~env_algo", presets={"none"})
        "~env_algo is gone: an env's own learner settings are its preset, preset=<env>_default; preset=none drops them"
        >>> renamed_override("+experiment=membrane_target_reference", presets={"membrane_target_reference"})
        '+experiment=membrane_target_reference is now preset=membrane_target_reference'
        >>> renamed_override("mbae.exploring_only=true", presets={"none"})
        'mbae.exploring_only is now mbae.gated'
        >>> renamed_override("+experiment=smoke", presets={"none"}) is None
        True
    """
    key, _, value = override.partition("=")
    name = key.lstrip("+~")
    if name == "env_algo":
        return f"{override} is gone: an env's own learner settings are its preset, preset=<env>_default; preset=none drops them"
    if name == "experiment" and value in presets:
        return f"{override} is now preset={value}"
    if name in RENAMED_KEYS:
        return f"{name} is now {RENAMED_KEYS[name]}"
    return None
