"""What both environments share: action checking and turning a pygame surface into a frame."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces


def checked_action(action: Any, space: spaces.Box) -> np.ndarray:
    """``action`` as float64 clipped to ``space``; ValueError for a wrong shape or a non-finite value."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != space.shape:
        raise ValueError(f"action must have shape {space.shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite, got {np.asarray(action)!r}")
    return np.clip(a, space.low, space.high)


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
