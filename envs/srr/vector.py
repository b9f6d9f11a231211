"""The native vector ``SRRReconfig-v0``: N rovers on one :class:`~envs.srr.sim.RoverSim`.

``gymnasium.make_vec("rough_terrain_gym:SRRReconfig-v0", num_envs=N)`` builds it (it is the id's
``vector_entry_point``): every step moves, drives and settles all N rovers in one compiled
loop, and builds the observations, rewards and infos for the whole batch at once. Each
sub-environment is the single env exactly: for the same seeds and actions the observations,
rewards, terminations, truncations and infos equal those of N ``gymnasium.make`` envs bit for
bit, resets included (``tests/envs/srr/test_vector.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import Enum
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space

from rough_terrain_gym.envs.common import clip_finite_into
from rough_terrain_gym.envs.srr.env import (
    OBS_SIZE,
    REWARD_TERMS,
    SRRReconfigEnv,
    _is_random,
    observation_kernel,
    reward_terms_kernel,
)
from rough_terrain_gym.envs.srr.sim import FAILURE_NAMES, MAX_ROVERS, RoverSim
from rough_terrain_gym.envs.srr.terrain import Heightmap, make_terrain

try:
    from gymnasium.vector import AutoresetMode
except ImportError:  # gymnasium 1.0, whose vector envs all reset on the next step: the modes came in 1.1

    class AutoresetMode(Enum):  # type: ignore[no-redef]
        """Gymnasium 1.1's autoreset modes, by the same names and values."""

        NEXT_STEP = "NextStep"
        SAME_STEP = "SameStep"
        DISABLED = "Disabled"


_FAILURES = np.array(FAILURE_NAMES, dtype=object)
_LIFTED = np.array([None, 0, 1, 2, 3], dtype=object)  # indexed by lifted_wheel + 1


def _is_spec_list(terrain: Any) -> bool:
    return isinstance(terrain, (list, tuple))


class SRRReconfigVectorEnv(VectorEnv):
    """``num_envs`` SRRReconfig-v0 rovers stepped together; see :class:`SRRReconfigEnv` for the MDP.

    ## Arguments

    Every argument of :class:`SRRReconfigEnv`, and:

    | Parameter | Type | Default | Description |
    |-----------|------|---------|-------------|
    | ``num_envs`` | int | (required) | number of rovers, 1 to 65,536 |
    | ``terrain`` | spec or list of specs | ``"random"`` | one spec for every rover, or one per rover |
    | ``max_episode_steps`` | int | 100 | the time limit (``make_vec`` passes the registry's) |
    | ``autoreset_mode`` | AutoresetMode or str | ``NEXT_STEP`` | ``NEXT_STEP``, ``SAME_STEP`` or ``DISABLED`` |
    | ``render_envs`` | list of int or None | None | the rovers ``render()`` draws (None: all) |

    ## Autoreset

    As Gymnasium's ``SyncVectorEnv``: with ``NEXT_STEP`` a rover that ended is reset by the next
    ``step()``, whose action for it is ignored and which returns its first observation with
    reward 0; with ``SAME_STEP`` it is reset in the step that ended it, and ``info["final_obs"]``
    and ``info["final_info"]`` hold what the ending step returned; with ``DISABLED``,
    ``reset(options={"reset_mask": mask})`` resets the rovers in ``mask``.

    ## Seeding

    ``reset(seed=s)`` seeds rover ``i`` with ``s + i``; a list seeds each rover; ``None``
    draws fresh entropy for rovers never seeded. Each rover has its own generator, drawn from
    exactly as the single env draws from its ``np_random``.

    ## Info

    Every key of the single env's ``info``, batched as ``VectorEnv`` does (an array over
    the rovers and its ``_key`` mask); ``failure``, ``lifted_wheel`` and ``terrain`` are object
    arrays holding the single env's values (None, names and wheel indices).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        terrain: Any = "random",
        max_episode_steps: int = 100,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_envs: Sequence[int] | None = None,
        **env_kwargs: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or not 1 <= num_envs <= MAX_ROVERS:
            raise ValueError(f"num_envs must be an int in [1, {MAX_ROVERS}], got {num_envs!r}")
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer)):
            raise ValueError(f"max_episode_steps must be a positive int, got {max_episode_steps!r}")
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be a positive int, got {max_episode_steps!r}")
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            modes = [m.value for m in AutoresetMode]
            raise ValueError(f"autoreset_mode must be one of {modes}, got {autoreset_mode!r}") from None
        n = int(num_envs)
        if _is_spec_list(terrain):
            if len(terrain) != n:
                raise ValueError(f"terrain lists one spec per env: {len(terrain)} specs for num_envs={n}")
            specs = list(terrain)
        else:
            specs = [terrain] * n
        # One single env holds the MDP's settings and checks every argument as gym.make would.
        self._mdp = SRRReconfigEnv(terrain=specs[0], **env_kwargs)
        for spec in specs[1:]:
            if not _is_random(spec) and not isinstance(spec, Heightmap):
                make_terrain(spec, self._mdp.difficulty)  # fail now, not at the first reset
        self._specs = specs
        self.num_envs = n
        self.max_episode_steps = int(max_episode_steps)
        self.render_mode = self._mdp.render_mode
        if render_envs is not None:
            render_envs = [int(i) for i in render_envs]
            if any(not 0 <= i < n for i in render_envs):
                raise ValueError(f"render_envs must be indices in [0, {n}), got {render_envs!r}")
        self.render_envs = render_envs
        self.metadata = dict(self.metadata, autoreset_mode=self.autoreset_mode)

        self.single_observation_space = self._mdp.observation_space
        self.single_action_space = self._mdp.action_space
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        # The batch's bounds, flat, for the compiled clip of every step's actions.
        self._action_low = np.tile(self.single_action_space.low, n).astype(np.float64)
        self._action_high = np.tile(self.single_action_space.high, n).astype(np.float64)

        m = self._mdp
        self.sim = RoverSim(m.params, n, max_step=m.max_step, step_length=m.STEP_LENGTH, force=m.force, moment=m.moment)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._steps = np.zeros(n, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._placed = False
        self._all = np.arange(n, dtype=np.int64)
        self._obs = np.zeros((n, OBS_SIZE), dtype=np.float32)
        self._terms = np.zeros((n, len(REWARD_TERMS) + 1))
        self._terrain_names = np.full(n, None, dtype=object)

    # ------------------------------------------------------------------ seeding and starts
    def _seed(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"a seed list needs one seed per env: {len(seeds)} seeds for num_envs={self.num_envs}")
        return seeds

    def _start(self, idx: np.ndarray, seeds: Sequence[int | None], options: dict | None) -> None:
        """Draw and place the listed rovers' episodes, each from its own generator."""
        terrains, joints = [], np.empty((idx.size, 5))
        for k, i in enumerate(idx):
            if seeds[k] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[k])
            opts = dict(options) if options else {}
            opts.setdefault("terrain", self._specs[i])
            terrain, joints[k] = self._mdp.draw_start(self._rngs[i], opts)
            terrains.append(terrain)
            self._terrain_names[i] = terrain.name
        self.sim.place(idx, terrains, joints)
        self._steps[idx] = 0
        self._autoreset[idx] = False

    # ------------------------------------------------------------------ VectorEnv API
    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(
                seed if isinstance(seed, (int, np.integer)) else None
            )
        seeds = self._seed(seed)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            idx = self._all
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},) with a True")
            if not self._placed:
                raise RuntimeError("reset() every env before resetting some with reset_mask")
            idx = np.flatnonzero(mask)
        self._start(idx, [seeds[i] for i in idx], options)
        self._placed = True
        self._refresh(self._all)
        self._terms[idx] = 0.0
        return self._obs.copy(), self._infos(idx)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._placed:
            raise RuntimeError("call reset() before step()")
        m = self._mdp
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"actions must have shape {self.action_space.shape}, got {a.shape}")
        clipped = np.empty(a.shape)
        if not clip_finite_into(a.reshape(-1), self._action_low, self._action_high, clipped.reshape(-1)):
            raise ValueError("actions must be finite")
        a = clipped
        if self.autoreset_mode == AutoresetMode.DISABLED and self._autoreset.any():
            raise RuntimeError(
                f"envs {np.flatnonzero(self._autoreset).tolist()} have ended: reset them with "
                "reset(options={'reset_mask': mask}) before stepping (autoreset_mode=DISABLED)"
            )
        restart = np.flatnonzero(self._autoreset) if self.autoreset_mode == AutoresetMode.NEXT_STEP else self._all[:0]
        moving = np.flatnonzero(~self._autoreset) if restart.size else self._all

        targets = self.sim.joints[moving]
        targets[:, m.active] = m._centre[m.active] + a[moving] * m._half[m.active]
        self.sim.step(targets, m._commanded, moving)
        self._steps[moving] += 1
        if restart.size:
            self._start(restart, [None] * restart.size, None)
        self._refresh(self._all)
        self._terms[restart] = 0.0

        terminated = self.sim.failure != 0
        terminated[restart] = False
        truncated = self._steps >= self.max_episode_steps
        truncated[restart] = False
        rewards = self._terms[:, -1].copy()
        infos = self._infos(self._all)
        obs = self._obs.copy()
        ended = terminated | truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP and ended.any():
            done = np.flatnonzero(ended)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in done:
                final_obs[i] = obs[i].copy()
            final_info = self._subset(infos, done)
            self._start(done, [None] * done.size, None)
            self._refresh(done)
            self._terms[done] = 0.0
            obs[done] = self._obs[done]
            reset_info = self._infos(done)
            for key, value in reset_info.items():
                if not key.startswith("_"):
                    infos[key][done] = value[done]
            infos["final_obs"], infos["_final_obs"] = final_obs, ended.copy()
            infos["final_info"], infos["_final_info"] = final_info, ended.copy()
        else:
            self._autoreset = ended
        return obs, rewards, terminated, truncated, infos

    # ------------------------------------------------------------------ batch MDP
    def _refresh(self, idx: np.ndarray) -> None:
        m, s = self._mdp, self.sim
        observation_kernel(
            idx, s.pose, s.joints, s.contact_angles, s.stability_angles, s.lookahead, m._obs_low, m._obs_high, self._obs
        )
        reward_terms_kernel(
            idx,
            s.failure,
            s.stability_angles,
            m._gamma_nom,
            m._k_stab,
            m.STABILITY_TERM_CAP,
            s.joints,
            m._theta_nom,
            m._k_clear,
            s.move,
            m.max_step,
            m.active,
            m._weights,
            self._terms,
        )

    def _infos(self, idx: np.ndarray) -> dict[str, Any]:
        """The batched info of the listed rovers, as ``VectorEnv._add_info`` would build it."""
        s, n = self.sim, self.num_envs
        infos: dict[str, Any] = {
            "x": s.x.copy(),
            "roll": s.pose[:, 1].copy(),
            "pitch": s.pose[:, 2].copy(),
            "delta": s.pose[:, 3].copy(),
            "joints": s.joints.copy(),
            "stability_angles": s.stability_angles.copy(),
            "min_stability_deg": np.degrees(s.stability_angles.min(axis=1)),
            "lifted_wheel": _LIFTED[s.lifted_wheel + 1],
            "failure": _FAILURES[s.failure],
            "terrain": self._terrain_names.copy(),
        }
        for k, name in enumerate(REWARD_TERMS):
            infos[f"reward_{name}"] = self._terms[:, k].copy()
        if idx.size < n:
            return self._subset(infos, idx)
        every = np.ones(n, dtype=np.bool_)
        for key in list(infos):
            infos[f"_{key}"] = every.copy()  # a mask of its own each, as _add_info gives
        return infos

    def _subset(self, infos: dict[str, Any], idx: np.ndarray) -> dict[str, Any]:
        """``infos`` holding only the listed rovers' values (the others zeroed, or None), with masks."""
        mask = np.zeros(self.num_envs, dtype=np.bool_)
        mask[idx] = True
        out: dict[str, Any] = {}
        for key, value in infos.items():
            if key.startswith("_"):
                continue
            part = np.full_like(value, None) if value.dtype == object else np.zeros_like(value)
            part[idx] = value[idx]
            out[key], out[f"_{key}"] = part, mask.copy()
        return out

    def render(self) -> tuple[np.ndarray, ...] | None:
        """Frames of the ``render_envs`` rovers (all by default), as ``SyncVectorEnv`` returns them."""
        if self.render_mode is None:
            raise ValueError("render() needs a render_mode: pass render_mode='rgb_array' or 'human'")
        if not self._placed:
            raise RuntimeError("call reset() before render()")
        from rough_terrain_gym.envs.srr.render import SRRRenderer

        m = self._mdp
        if m._renderer is None:
            m._renderer = SRRRenderer(m.params, human=self.render_mode == "human", fps=self.metadata["render_fps"])
        which = range(self.num_envs) if self.render_envs is None else self.render_envs
        frames = tuple(m._renderer.draw(self.sim.terrain(i), self.sim.rover_pose(i), m.force) for i in which)
        return frames if self.render_mode == "rgb_array" else None

    def close_extras(self, **kwargs: Any) -> None:
        # gymnasium 1.0 closes from __del__ too, also after an __init__ that refused its arguments.
        mdp = getattr(self, "_mdp", None)
        if mdp is not None:
            mdp.close()


__all__ = ["SRRReconfigVectorEnv"]
