"""The colours of every picture of the finger, Exudyn's renderer and matplotlib alike (RGBA, 0 to 1)."""

BONE_RGBA = [0.93, 0.89, 0.78, 1.0]
JOINT_RGBA = [0.35, 0.35, 0.35, 1.0]
TENDON_RGBA = {"FDS": (0.12, 0.47, 0.71, 1.0), "FDP": (0.84, 0.15, 0.16, 1.0), "EDC": (0.17, 0.63, 0.17, 1.0)}
"""By tendon: matplotlib's tab:blue, tab:red and tab:green; any other tendon gets one of :data:`MORE_RGBA`."""
MORE_RGBA = ((0.58, 0.40, 0.74, 1.0), (0.55, 0.34, 0.29, 1.0), (0.89, 0.47, 0.76, 1.0), (0.74, 0.74, 0.13, 1.0))
"""tab:purple, tab:brown, tab:pink, tab:olive."""


def tendon_rgba(name: str, tendons: tuple[str, ...]) -> tuple[float, float, float, float]:
    """The colour of the tendon ``name`` among ``tendons`` (the model's, in order)."""
    if name in TENDON_RGBA:
        return TENDON_RGBA[name]
    others = [t for t in tendons if t not in TENDON_RGBA]
    return MORE_RGBA[others.index(name) % len(MORE_RGBA)] if name in others else MORE_RGBA[0]
