"""Pygame side view of the planar vehicle: terrain, body, wheels, springs, velocity, contact and flight.

pygame is imported lazily (``pip install rough-terrain-gym[render]``); no gymnasium here.
"""

from __future__ import annotations

import math

import numpy as np

from rough_terrain_gym.envs.common import present_frame
from rough_terrain_gym.envs.traverse.terrain import TerrainProfile
from rough_terrain_gym.envs.traverse.vehicle import D_CONTACT, VehicleParams, VehicleSim

WIDTH, HEIGHT = 900, 400


class TraverseRenderer:
    """Draws the vehicle in a window that follows it, 2 vehicle lengths either way."""

    def __init__(self, params: VehicleParams, human: bool = False, fps: int = 20) -> None:
        try:
            import pygame
        except ImportError as err:
            raise ImportError("rendering needs pygame: pip install 'rough-terrain-gym[render]'") from err
        self._pg = pygame
        self.params = params
        if human:  # an off-screen frame needs no display (SDL would complain of XDG_RUNTIME_DIR)
            pygame.display.init()  # not pygame.init(): that would also open the sound card
        pygame.font.init()
        self.font = pygame.font.Font(None, 22)
        self.surface = pygame.Surface((WIDTH, HEIGHT))
        self.window = pygame.display.set_mode((WIDTH, HEIGHT)) if human else None
        self.clock = pygame.time.Clock() if human else None
        self.fps = fps
        self.scale = WIDTH / (5.0 * max(params.body_length, params.wheelbase + 2 * params.wheel_radius))

    def close(self) -> None:
        if self.window is not None:
            self._pg.display.quit()
            self.window = None

    def draw(self, terrain: TerrainProfile, sim: VehicleSim, failure: str | None) -> np.ndarray:
        pg = self._pg
        surf = self.surface
        surf.fill((235, 240, 250))
        s = np.nan_to_num(sim.get_state())
        cx, cy = s[0], s[1]

        def px(x, y):
            return (int(WIDTH / 2 + (x - cx) * self.scale), int(HEIGHT * 0.55 - (y - cy) * self.scale))

        half = WIDTH / (2 * self.scale)
        xs = np.linspace(cx - half, cx + half, 200)
        ground = [px(x, y) for x, y in zip(xs, terrain.height(xs))]
        pg.draw.polygon(surf, (170, 150, 120), ground + [(WIDTH, HEIGHT), (0, HEIGHT)])
        pg.draw.lines(surf, (90, 70, 50), False, ground, 3)
        goal = terrain.goal_x
        if abs(goal - cx) < half:
            pg.draw.line(surf, (0, 140, 0), px(goal, terrain.height(goal)), px(goal, terrain.height(goal) + 3.0), 3)
        p = self.params
        c, sn = math.cos(s[2]), math.sin(s[2])
        hl, hh = 0.5 * p.body_length, 0.5 * p.body_height
        corners = [(cx + c * x - sn * y, cy + sn * x + c * y) for x, y in ((-hl, -hh), (hl, -hh), (hl, hh), (-hl, hh))]
        colour = (200, 40, 40) if failure else (60, 90, 160)
        from pygame import gfxdraw

        outline = [px(*q) for q in corners]
        gfxdraw.filled_polygon(surf, outline, colour)
        gfxdraw.aapolygon(surf, outline, colour)  # a tilted box's edges, without the jaggies
        r_px = max(int(p.wheel_radius * self.scale), 3)
        for i, lx in enumerate((0.5 * p.wheelbase, -0.5 * p.wheelbase)):
            o = 6 + 6 * i
            wx, wy, theta = s[o], s[o + 1], s[o + 2]
            mount = (cx + c * lx - sn * p.mount_height, cy + sn * lx + c * p.mount_height)
            self._spring(surf, px(*mount), px(wx, wy))
            pg.draw.circle(surf, (30, 30, 30), px(wx, wy), r_px, 4)
            spoke = (wx + p.wheel_radius * math.cos(theta), wy + p.wheel_radius * math.sin(theta))
            pg.draw.line(surf, (30, 30, 30), px(wx, wy), px(*spoke), 2)
            in_contact = sim.diag[i, D_CONTACT] > 0
            marker = (wx, wy - p.wheel_radius)
            pg.draw.circle(surf, (0, 170, 0) if in_contact else (220, 120, 0), px(*marker), 6)
        tip = (cx + 0.3 * s[3], cy + 0.3 * s[4])
        pg.draw.line(surf, (230, 200, 0), px(cx, cy), px(*tip), 4)
        airborne = [sim.diag[i, D_CONTACT] == 0 for i in range(2)]
        # Signed: a car rolling back reads negative, as its failure ("rearward") says.
        text = f"x {cx:6.1f} m   vx {s[3]:+5.1f} m/s   pitch {math.degrees(s[2]):+5.1f} deg"
        if all(airborne):
            text += "   IN FLIGHT"
        elif any(airborne):
            text += "   one wheel off"
        if failure:
            text += f"   FAILED: {failure}"
        surf.blit(self.font.render(text, True, (20, 20, 20)), (10, 10))
        return present_frame(pg, surf, self.window, self.clock, self.fps)

    def _spring(self, surf, a, b) -> None:
        """A zigzag from mount ``a`` to wheel centre ``b`` (pixels)."""
        ax, ay = a
        bx, by = b
        n = 8
        length = math.hypot(bx - ax, by - ay) or 1.0
        ux, uy = (bx - ax) / length, (by - ay) / length
        pts = [a]
        for k in range(1, n):
            off = 6 if k % 2 else -6
            pts.append((ax + ux * length * k / n - uy * off, ay + uy * length * k / n + ux * off))
        pts.append(b)
        self._pg.draw.lines(surf, (80, 80, 80), False, pts, 2)
