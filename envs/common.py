"""What both environments share: action checking and turning a pygame surface into a frame."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from numba import njit


@njit(cache=True)
def clip_finite_into(a, low, high, out):
    """``out = clip(a, low, high)`` (float64) unless some ``a`` is not finite; whether all were."""
    for k in range(a.size):
        v = np.float64(a[k])
        if not math.isfinite(v):
            return False
        out[k] = min(max(v, np.float64(low[k])), np.float64(high[k]))
    return True


def checked_action(action: Any, space: spaces.Box) -> np.ndarray:
    """``action`` as float64 clipped to ``space``; ValueError for a wrong shape or a non-finite value."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != space.shape:
        raise ValueError(f"action must have shape {space.shape}, got {a.shape}")
    # One compiled pass instead of isfinite, all and clip: a quarter of a step's Python time.
    out = np.empty(a.shape)
    if not clip_finite_into(a.reshape(-1), space.low.reshape(-1), space.high.reshape(-1), out.reshape(-1)):
        raise ValueError(f"action must be finite, got {np.asarray(action)!r}")
    return out


def present_frame(pygame: Any, surface: Any, window: Any, clock: Any, fps: int) -> np.ndarray:
    """Show ``surface`` in ``window`` (if any) at ``fps``; return it as a uint8 (H, W, 3) frame."""
    if window is not None:
        window.blit(surface, (0, 0))
        pygame.event.pump()
        pygame.display.flip()
        clock.tick(fps)
    return np.transpose(np.array(pygame.surfarray.pixels3d(surface), dtype=np.uint8), (1, 0, 2)).copy()


class OwnsRenderer:
    """Closing and pickling for an env whose ``_renderer`` holds a pygame window."""

    _renderer: Any = None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # a window does not pickle; a copy opens its own
        return state


def ended_episode_error(how: str) -> RuntimeError:
    """The error for ``step()`` after an episode ended: stepping on would pay a success again or
    carry a tipped rover on as if nothing happened."""
    return RuntimeError(f"the episode has ended ({how}); call reset() before step()")
