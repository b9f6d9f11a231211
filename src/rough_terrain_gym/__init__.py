"""rough-terrain-gym: Gymnasium environments and baselines for mobile robots in rough terrain,
after Rzepniewski (MIT, 2001).

The one top-level name the project installs; this file is ``src/rough_terrain_gym/__init__.py``
in the repository. Its parts live in the repository's top-level folders, mapped under it
(``rough_terrain_gym.envs``, ``.agents``, ``.planners``, ``.configs``), so that no generic name
(``envs``, ``configs``) can collide with another distribution or be shadowed by a user's own
folder. Importing it registers both ids: ``gymnasium.make("rough_terrain_gym:SRRReconfig-v0")``
needs no import first, in any process.
"""

from rough_terrain_gym.envs import ENV_IDS, PACKAGE, VARIANTS, public_id, registered_id

__all__ = ["ENV_IDS", "PACKAGE", "VARIANTS", "public_id", "registered_id"]
