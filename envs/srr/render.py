"""Pygame drawing of the SRR: side view, rear view and the support polygon seen from above.

pygame is imported lazily (``pip install rough-terrain-gym[render]``); this module never
imports gymnasium.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rough_terrain_gym.envs.common import present_frame
from rough_terrain_gym.envs.srr.rover import RoverParams, link_points
from rough_terrain_gym.envs.srr.terrain import Heightmap

WIDTH, HEIGHT = 960, 420
PANEL = 320
"""Each of the three views is PANEL x PANEL pixels under a title strip."""
SCALE = 300.0
"""Pixels per metre in the side and rear views (1.07 m across)."""
TOP_SCALE = 420.0
"""Pixels per metre in the top view of the support polygon."""
MARGIN_COLOURS = ((10.0, (200, 30, 30)), (20.0, (230, 170, 0)), (1e9, (30, 160, 60)))
"""Edge colour by stability angle: red below 10 deg, amber below 20 deg, green above."""


def margin_colour(angle_deg: float) -> tuple[int, int, int]:
    for limit, colour in MARGIN_COLOURS:
        if angle_deg < limit:
            return colour
    return MARGIN_COLOURS[-1][1]


class SRRRenderer:
    """Draws frames of the rover on its terrain; owns the pygame surface (and window if human)."""

    def __init__(self, params: RoverParams, human: bool = False, fps: int = 10) -> None:
        try:
            import pygame
        except ImportError as err:  # only a missing pygame, never a broken one, lands here
            raise ImportError("rendering needs pygame: pip install 'rough-terrain-gym[render]'") from err
        self._pg = pygame
        self.params = params
        self.human = human
        self.fps = fps
        # Only what drawing needs: pygame.init() would also open the sound card, and an
        # off-screen frame needs no display (SDL would complain of XDG_RUNTIME_DIR).
        if human:
            pygame.display.init()
        pygame.font.init()
        self.font = pygame.font.Font(None, 22)
        self.surface = pygame.Surface((WIDTH, HEIGHT))
        self.window = pygame.display.set_mode((WIDTH, HEIGHT)) if human else None
        self.clock = pygame.time.Clock() if human else None

    def close(self) -> None:
        if self.window is not None:
            self._pg.display.quit()
            self.window = None
        self._pg.quit()

    # ------------------------------------------------------------------ drawing
    def draw(self, terrain: Heightmap, pose: dict[str, Any], force: np.ndarray) -> np.ndarray:
        pg = self._pg
        surf = self.surface
        surf.fill((245, 245, 240))
        rot = pose["rotation"]
        origin = pose["position"]
        links = link_points(self.params, pose["joints"], pose["delta"])
        hl, hw, zb = self.params.body_half_length, self.params.body_half_width, self.params.body_bottom
        links["body"] = np.array([[hl, 0.0, zb], [hl, 0.0, zb + 0.12], [-hl, 0.0, zb + 0.12], [-hl, 0.0, zb]])
        links["body_rear"] = np.array([[0.0, hw, zb], [0.0, hw, zb + 0.12], [0.0, -hw, zb + 0.12], [0.0, -hw, zb]])
        world = {k: v @ rot.T + origin for k, v in links.items()}
        gamma_deg = np.degrees(pose["stability_angles"])
        centre = origin + rot @ np.array([0.0, 0.0, -0.15])
        self._side_view(surf, terrain, pose, world, centre)
        self._rear_view(surf, terrain, pose, world, centre)
        self._top_view(surf, pose, gamma_deg, force)
        titles = ("side view (x, z)", "rear view (y, z)", "support polygon from above")
        for k, title in enumerate(titles):
            surf.blit(self.font.render(title, True, (40, 40, 40)), (k * PANEL + 8, 6))
        worst = float(gamma_deg.min())
        status = f"x = {origin[0]:5.2f} m   min stability {worst:5.1f} deg"
        if pose["lifted_wheel"] is not None:
            status += f"   wheel {pose['lifted_wheel']} lifted"
        surf.blit(self.font.render(status, True, margin_colour(worst)), (8, HEIGHT - 26))
        for k in (1, 2):
            pg.draw.line(surf, (180, 180, 180), (k * PANEL, 0), (k * PANEL, HEIGHT - 32), 1)
        return present_frame(pg, surf, self.window, self.clock, self.fps)

    def _to_px(self, panel: int, u: float, v: float, cu: float, cv: float, scale: float = SCALE) -> tuple[int, int]:
        return (int(panel * PANEL + PANEL / 2 + (u - cu) * scale), int(30 + PANEL / 2 - (v - cv) * scale))

    def _rover_lines(self, surf, world, panel: int, axis: int, cu: float, cv: float, far: tuple[int, ...]) -> None:
        pg = self._pg
        px = lambda p: self._to_px(panel, p[axis], p[2], cu, cv)  # noqa: E731
        r_px = max(int(self.params.wheel_radius * SCALE), 2)
        body = world["body"]
        pg.draw.polygon(surf, (200, 200, 215), [px(p) for p in body], 0)
        for i in sorted(range(4), key=lambda k: k not in far):  # far side first, near side on top
            link, wheel = ((175, 175, 190), (160, 160, 160)) if i in far else ((60, 60, 85), (30, 30, 30))
            pivot = world["pivots"][0 if i in (0, 3) else 1]
            pg.draw.line(surf, link, px(pivot), px(world["knees"][i]), 4)
            pg.draw.line(surf, link, px(world["knees"][i]), px(world["wheel_centres"][i]), 3)
            pg.draw.circle(surf, wheel, px(world["wheel_centres"][i]), r_px, 2)
        arm = world["arm"]
        pg.draw.line(surf, (150, 80, 20), px(arm[0]), px(arm[1]), 4)
        pg.draw.line(surf, (150, 80, 20), px(arm[1]), px(arm[2]), 3)

    def _side_view(self, surf, terrain, pose, world, centre) -> None:
        pg = self._pg
        xs = np.linspace(centre[0] - 0.55, centre[0] + 0.55, 120)
        for y, colour in ((self.params.half_width, (150, 120, 90)), (-self.params.half_width, (120, 95, 70))):
            zs = terrain.height(xs, np.full_like(xs, y))
            pts = [self._to_px(0, x, z, centre[0], centre[2]) for x, z in zip(xs, zs)]
            pg.draw.lines(surf, colour, False, pts, 2)
        # Seen from the right: the left wheels (0, 3) are the far side.
        self._rover_lines(surf, world, 0, 0, centre[0], centre[2], far=(0, 3))
        self._com(surf, pose["com"], 0, 0, centre[0], centre[2])

    def _rear_view(self, surf, terrain, pose, world, centre) -> None:
        pg = self._pg
        ys = np.linspace(centre[1] - 0.55, centre[1] + 0.55, 120)
        for x, colour in ((centre[0] + 0.26, (150, 120, 90)), (centre[0] - 0.26, (120, 95, 70))):
            zs = terrain.height(np.full_like(ys, x), ys)
            # Seen from behind, +y (left) is on the left of the picture.
            pts = [self._to_px(1, -y, z, -centre[1], centre[2]) for y, z in zip(ys, zs)]
            pg.draw.lines(surf, colour, False, pts, 2)
        mirrored = {k: v * np.array([1.0, -1.0, 1.0]) for k, v in world.items()}
        mirrored["body"] = mirrored["body_rear"]
        # Seen from behind: the front wheels (0, 1) are the far side.
        self._rover_lines(surf, mirrored, 1, 1, -centre[1], centre[2], far=(0, 1))
        com = pose["com"] * np.array([1.0, -1.0, 1.0])
        self._com(surf, com, 1, 1, -centre[1], centre[2])

    def _com(self, surf, com, panel, axis, cu, cv) -> None:
        pg = self._pg
        start = self._to_px(panel, com[axis], com[2], cu, cv)
        end = self._to_px(panel, com[axis], com[2] - 0.4, cu, cv)
        pg.draw.line(surf, (0, 90, 200), start, end, 1)
        pg.draw.circle(surf, (0, 90, 200), start, 6)

    def _top_view(self, surf, pose, gamma_deg, force) -> None:
        pg = self._pg
        contacts = pose["contacts"]
        com = pose["com"]
        # Where the net force's line through the CoM meets the contacts' mean height.
        f = force / np.linalg.norm(force)
        drop = (com[2] - contacts[:, 2].mean()) / max(-f[2], 1e-6)
        pierce = com + drop * f
        cu, cv = contacts[:, 0].mean(), contacts[:, 1].mean()

        def px(p):  # x forward is up the panel, y left is left
            return (int(2 * PANEL + PANEL / 2 - (p[1] - cv) * TOP_SCALE), int(30 + PANEL / 2 - (p[0] - cu) * TOP_SCALE))

        for i in range(4):
            a, b = contacts[i], contacts[(i + 1) % 4]
            pg.draw.line(surf, margin_colour(gamma_deg[i]), px(a), px(b), 5)
            mid = px(0.5 * (a + b))
            label = self.font.render(f"{gamma_deg[i]:.0f}", True, margin_colour(gamma_deg[i]))
            surf.blit(label, (mid[0] + (8 if i == 1 else -30 if i == 3 else -8), mid[1] + (-20 if i == 0 else 4)))
        for c in contacts:
            pg.draw.circle(surf, (40, 40, 40), px(c), 5)
        pg.draw.circle(surf, (0, 90, 200), px(pierce), 7)
        pg.draw.line(surf, (0, 90, 200), px(com), px(pierce), 2)


__all__ = ["SRRRenderer", "margin_colour"]
