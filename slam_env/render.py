"""Drawing the world (pygame) and the estimate overlay (plain arrays).

pygame is imported lazily, only when a frame is drawn. The overlay takes
plain arrays so that an estimator's state can be drawn without ``slam_env``
knowing about any estimator.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import numpy as np

from slam_env.config import SensorConfig
from slam_env.scenario import Scenario

__all__ = ["Overlay", "Renderer", "ellipse_points"]

_WHITE = (255, 255, 255)
_LANDMARK = (30, 70, 200)
_PATH = (40, 40, 40)
_CAR = (200, 40, 40)
_FOV = (235, 235, 200)
_RAY = (230, 60, 60)
_WALL = (0, 0, 0)
_PARTICLE = (20, 160, 20)
_ESTIMATE = (230, 130, 0)
_ELLIPSE = (160, 0, 160)


@dataclasses.dataclass(frozen=True)
class Overlay:
    """An estimator's state to draw over the world, as plain arrays [m].

    Attributes
    ----------
    particle_poses : ndarray, shape (N, 3), optional
    path : ndarray, shape (T, 2) or (T, 3), optional
        Estimated path.
    landmark_means : ndarray, shape (K, 2), optional
    landmark_covs : ndarray, shape (K, 2, 2), optional
        Drawn as 2-sigma ellipses around ``landmark_means``.
    """

    particle_poses: np.ndarray | None = None
    path: np.ndarray | None = None
    landmark_means: np.ndarray | None = None
    landmark_covs: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name, tail in (
            ("particle_poses", (3,)),
            ("path", None),
            ("landmark_means", (2,)),
            ("landmark_covs", (2, 2)),
        ):
            value = getattr(self, name)
            if value is None:
                continue
            arr = np.asarray(value, dtype=np.float64)
            good = arr.ndim == 2 and arr.shape[1] in (2, 3) if tail is None else arr.shape[1:] == tail
            if not good or arr.ndim != 1 + (len(tail) if tail else 1):
                raise ValueError(f"Overlay.{name} has shape {arr.shape}, expected (n, {tail or '2 or 3'})")
            object.__setattr__(self, name, arr)
        if (self.landmark_covs is not None) and (
            self.landmark_means is None or len(self.landmark_means) != len(self.landmark_covs)
        ):
            raise ValueError("Overlay.landmark_covs needs landmark_means of the same length")


def ellipse_points(mean: np.ndarray, cov: np.ndarray, n_sigma: float = 2.0, n: int = 24) -> np.ndarray:
    """Outline points of the n-sigma ellipses of 2-D Gaussians.

    Parameters
    ----------
    mean : ndarray, shape (K, 2)
    cov : ndarray, shape (K, 2, 2)
    n_sigma : float
    n : int
        Points per ellipse.

    Returns
    -------
    ndarray, shape (K, n, 2)
    """
    vals, vecs = np.linalg.eigh(0.5 * (cov + np.swapaxes(cov, -1, -2)))
    axes = vecs * np.sqrt(np.clip(vals, 0.0, None))[..., None, :] * n_sigma
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    circle = np.stack([np.cos(t), np.sin(t)])  # (2, n)
    return mean[:, None, :] + np.einsum("kij,jn->kni", axes, circle)


class Renderer:
    """Draws frames of a scenario at a fixed world-to-pixel scale."""

    def __init__(self, scenario: Scenario, size: int = 600, *, human: bool = False) -> None:
        if human and "DISPLAY" not in os.environ and "WAYLAND_DISPLAY" not in os.environ:
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        import pygame

        self._pg = pygame
        self.size = int(size)
        pts = [scenario.landmarks, scenario.waypoints, scenario.start_pose[None, :2]]
        if len(scenario.walls):
            pts.append(scenario.walls.reshape(-1, 2))
        allpts = np.vstack(pts)
        lo, hi = allpts.min(axis=0), allpts.max(axis=0)
        span = float(np.max(hi - lo)) * 1.1 + 10.0
        self._centre = 0.5 * (lo + hi)
        self._scale = self.size / span  # pixels per metre
        self._landmarks = self._to_px(scenario.landmarks)
        self._walls = [self._to_px(w) for w in scenario.walls]
        self.human = human
        self._window: Any = None
        self._font: Any = None  # made on the first frame (pygame.font)
        self.surface = pygame.Surface((self.size, self.size))

    def _to_px(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64)
        px = (xy - self._centre) * self._scale + 0.5 * self.size
        px[..., 1] = self.size - px[..., 1]  # screen y grows downward
        return px

    def draw(
        self,
        *,
        car_outline: np.ndarray,
        pose: np.ndarray,
        path: np.ndarray,
        scan: tuple[np.ndarray, np.ndarray, np.ndarray],
        sensor: SensorConfig,
        overlay: Overlay | None,
        time_s: float | None = None,
    ) -> np.ndarray:
        """Draw one frame and return it as (H, W, 3) uint8, with a legend and (given ``time_s`` [s]) the time."""
        pg, surf = self._pg, self.surface
        surf.fill(_WHITE)
        # field of view: a fan polygon out to the sensor range
        half = 0.5 * sensor.field_of_view
        angles = pose[2] + np.linspace(-half, half, 25)
        fan = np.vstack([pose[:2], pose[:2] + sensor.max_range * np.c_[np.cos(angles), np.sin(angles)]])
        pg.draw.polygon(surf, _FOV, self._to_px(fan).tolist())
        for wall in self._walls:
            pg.draw.line(surf, _WALL, wall[0], wall[1], 3)
        for x, y in self._landmarks:
            pg.draw.rect(surf, _LANDMARK, (x - 3, y - 3, 6, 6))
        if len(path) > 1:
            pg.draw.lines(surf, _PATH, False, self._to_px(path[:, :2]).tolist(), 1)
        ids, ranges, bearings = scan
        if len(ids):
            ends = pose[:2] + ranges[:, None] * np.c_[np.cos(pose[2] + bearings), np.sin(pose[2] + bearings)]
            start = self._to_px(pose[:2])
            for end in self._to_px(ends):
                pg.draw.line(surf, _RAY, start, end, 1)
        if overlay is not None:
            self._draw_overlay(overlay)
        pg.draw.polygon(surf, _CAR, self._to_px(car_outline).tolist(), 2)
        self._draw_legend(overlay is not None, time_s)
        return np.transpose(pg.surfarray.array3d(surf), (1, 0, 2)).copy()

    def _draw_legend(self, with_overlay: bool, time_s: float | None) -> None:
        """The colour key in the top-left corner (the estimate's entries only with an overlay) and the time."""
        pg, surf = self._pg, self.surface
        if not pg.font.get_init():
            pg.font.init()
        if self._font is None:
            self._font = pg.font.Font(None, max(14, self.size // 40))
        entries = [(_PATH, "true path"), (_LANDMARK, "true landmarks"), (_RAY, "measurements"), (_CAR, "car")]
        if with_overlay:
            entries += [(_ESTIMATE, "estimated path"), (_ELLIPSE, "landmark estimates"), (_PARTICLE, "particles")]
        lines = ([(None, f"t = {time_s:.1f} s")] if time_s is not None else []) + entries
        height = self._font.get_linesize()
        for row, (colour, text) in enumerate(lines):
            y = 6 + row * height
            x = 6
            if colour is not None:
                pg.draw.rect(surf, colour, (x, y + height // 4, 10, height // 2))
                x += 14
            surf.blit(self._font.render(text, True, _PATH), (x, y))

    def _draw_overlay(self, overlay: Overlay) -> None:
        pg, surf = self._pg, self.surface
        if overlay.path is not None and len(overlay.path) > 1:
            pg.draw.lines(surf, _ESTIMATE, False, self._to_px(overlay.path[:, :2]).tolist(), 2)
        if overlay.landmark_means is not None:
            for x, y in self._to_px(overlay.landmark_means):
                pg.draw.circle(surf, _ELLIPSE, (x, y), 2)
            if overlay.landmark_covs is not None and len(overlay.landmark_covs):
                for ring in self._to_px(ellipse_points(overlay.landmark_means, overlay.landmark_covs)):
                    pg.draw.polygon(surf, _ELLIPSE, ring.tolist(), 1)
        if overlay.particle_poses is not None:
            for x, y in self._to_px(overlay.particle_poses[:, :2]):
                surf.set_at((int(x), int(y)), _PARTICLE)

    def show(self, fps: int) -> None:
        """Blit the last frame to a window (``human`` mode)."""
        pg = self._pg
        if self._window is None:
            pg.display.init()
            self._window = pg.display.set_mode((self.size, self.size))
            self._clock = pg.time.Clock()
        pg.event.pump()
        self._window.blit(self.surface, (0, 0))
        pg.display.flip()
        self._clock.tick(fps)

    def close(self) -> None:
        """Close the window, if one was opened."""
        if self._window is not None:
            self._pg.display.quit()
            self._window = None
