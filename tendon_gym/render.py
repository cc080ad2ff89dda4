"""Drawing of the test bed: two motor pulleys, the joint pulley, the link and both
tendons coloured by tension on the colour scale drawn beside them (dark = slack, dotted;
bright yellow = at the safe limit), the time and the readings. Matplotlib's Agg canvas,
so no window is needed for ``rgb_array``; ``human`` opens a window if possible.

The static parts (pulleys, colour bar) are drawn once; each frame restores them and draws
only the moving artists over them (blitting): the same picture as a full redraw, pixel
for pixel (tested). The readings are drawn by the font rasteriser straight into the frame
(matplotlib's Text artists lay out every new string anew). About 4 ms a frame, video
speed, instead of ≈ 190 ms."""

from __future__ import annotations

import math

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from tendon_gym.core.config import EnvConfig
from tendon_gym.core.layout import A_FE, A_FF, A_REF, A_STEP, S_TJ, S_TME, S_TMF

SIZE_PX = 400


class Renderer:
    """Keeps one figure and redraws its artists per frame."""

    def __init__(self, cfg: EnvConfig, human: bool = False) -> None:
        self.cfg = cfg
        self.human = human
        self.fig = Figure(figsize=(4, 4), dpi=SIZE_PX / 4)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.fig.add_axes((0, 0, 0.8, 1))
        ax.set_xlim(-0.12, 0.32)
        ax.set_ylim(-0.22, 0.22)
        ax.set_aspect("equal")
        ax.axis("off")
        self.ax = ax
        self.rj = 0.04  # drawing radii (m), larger than life for visibility
        self.ra = 0.03
        self.motor_x = -0.08
        self.motor_y = (0.06, -0.06)
        ax.add_patch(Circle((0, 0), self.rj, fill=False, lw=2, color="0.3"))
        for y in self.motor_y:
            ax.add_patch(Circle((self.motor_x, y), self.ra, fill=False, lw=2, color="0.3"))
        (self.link,) = ax.plot([], [], lw=6, color="0.2", solid_capstyle="round")
        (self.ref,) = ax.plot([], [], lw=1, ls="--", color="tab:green")
        (self.flex,) = ax.plot([], [], lw=2.5)
        (self.ext,) = ax.plot([], [], lw=2.5)
        self.marks = [ax.plot([], [], "k-", lw=1)[0] for _ in range(2)]
        # the readings: drawn into the frame by the font rasteriser itself (matplotlib's
        # Text artists lay out every new string anew, ~4 ms a line)
        self._font = _Font(8, SIZE_PX / 4)
        self._clock_font = _Font(9, SIZE_PX / 4)
        self._text_at = self._pixel(-0.11, -0.20)
        self._clock_at = self._pixel(-0.11, 0.19)
        self.cmap = matplotlib.colormaps["plasma"]
        cax = self.fig.add_axes((0.8, 0.15, 0.04, 0.7))
        sm = matplotlib.cm.ScalarMappable(
            norm=matplotlib.colors.Normalize(0.0, cfg.tendon.safe_tension), cmap=self.cmap)
        cb = self.fig.colorbar(sm, cax=cax)
        cb.set_label("tendon tension (N)", fontsize=7)
        cb.ax.tick_params(labelsize=6)
        self._window = None
        #: the artists that change per frame, in the order a full redraw draws them
        self.moving = [self.link, self.ref, self.flex, self.ext, *self.marks]
        for a in self.moving:
            a.set_animated(True)
        self._background = None

    def _blit(self) -> None:
        """The static background drawn once (the moving artists are animated, so a full
        draw leaves them out), then the moving artists over a copy of it."""
        if self._background is None:
            self.canvas.draw()
            self._background = self.canvas.copy_from_bbox(self.fig.bbox)
        self.canvas.restore_region(self._background)
        for a in self.moving:
            self.ax.draw_artist(a)

    def draw(self, st: np.ndarray, aux: np.ndarray, full: bool = False) -> np.ndarray:
        """Return an (H, W, 3) uint8 frame of state row ``st`` (``full``: by a full redraw
        instead of blitting)."""
        th = float(st[S_TJ]) if math.isfinite(st[S_TJ]) else 0.0
        ln = 0.25
        self.link.set_data([0, ln * math.cos(th)], [0, ln * math.sin(th)])
        r = float(aux[A_REF])
        self.ref.set_data([0, ln * math.cos(r)], [0, ln * math.sin(r)])
        fsafe = self.cfg.tendon.safe_tension
        cmap = self.cmap
        for line, y, f in ((self.flex, self.rj, aux[A_FF]), (self.ext, -self.rj, aux[A_FE])):
            ym = self.motor_y[0] if y > 0 else self.motor_y[1]
            line.set_data([self.motor_x, 0.0], [ym + (self.ra if y > 0 else -self.ra), y])
            line.set_color(cmap(min(max(float(f) / fsafe, 0.0), 1.0)))
            line.set_linestyle("-" if f > 0 else ":")
        for mark, y, ang in ((self.marks[0], self.motor_y[0], st[S_TMF]),
                             (self.marks[1], self.motor_y[1], -st[S_TME])):
            a = float(ang) if math.isfinite(ang) else 0.0
            mark.set_data([self.motor_x, self.motor_x + self.ra * math.cos(a)],
                          [y, y + self.ra * math.sin(a)])
        clock = f"t = {float(aux[A_STEP]) * self.cfg.sim.dt:6.3f} s"
        lines = (f"θ={math.degrees(th):6.1f}°  ref={math.degrees(r):6.1f}°",
                 f"F_f={aux[A_FF]:6.1f} N  F_e={aux[A_FE]:6.1f} N")
        if full:  # every artist redrawn (the reference the blitted frame equals)
            for m in self.moving:
                m.set_animated(False)
            self.canvas.draw()
            for m in self.moving:
                m.set_animated(True)
        else:
            self._blit()
        frame = np.asarray(self.canvas.buffer_rgba())[..., :3].copy()
        self._clock_font.draw(frame, clock, *self._clock_at)
        x, y = self._text_at
        for k, line in enumerate(lines):  # the first line above the second, as Text does
            self._font.draw(frame, line, x, y - (len(lines) - 1 - k) * self._font.line_px)
        if self.human:
            self._show(frame)
        return frame

    def _pixel(self, x: float, y: float) -> tuple[int, int]:
        """The frame's (column, row) of data point (x, y) of the axes."""
        px, py = self.ax.transData.transform((x, y))
        return int(round(px)), int(round(self.fig.bbox.height - py))

    def _show(self, frame: np.ndarray) -> None:
        """Show the frame in a pyplot window (the default, interactive backend when a
        display exists; without one this silently does nothing)."""
        import matplotlib.pyplot as plt

        try:
            if self._window is None:
                self._window = plt.figure("TendonArm")
                self._img = self._window.gca().imshow(frame)
                self._window.gca().axis("off")
            else:
                self._img.set_data(frame)
            plt.pause(0.001)
        except Exception:  # pragma: no cover - no display available
            self.human = False

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window)
            self._window = None


class _Font:
    """A monospace font at ``points`` and ``dpi`` that draws a line of text into an RGB
    frame (black, anti-aliased), its baseline at a pixel row."""

    def __init__(self, points: float, dpi: float) -> None:
        from matplotlib.font_manager import FontProperties, findfont, get_font

        self.font = get_font(findfont(FontProperties(family="monospace")))
        self.points, self.dpi = points, dpi
        self.line_px = int(round(1.2 * points * dpi / 72))  # matplotlib's line spacing

    def draw(self, frame: np.ndarray, text: str, x: int, baseline: int) -> None:
        f = self.font
        f.set_size(self.points, self.dpi)
        f.set_text(text, 0.0)
        f.draw_glyphs_to_bitmap(antialiased=True)
        cover = np.asarray(f.get_image(), dtype=np.float32) / 255.0
        h, w = cover.shape
        top = baseline - h + int(round(f.get_descent() / 64))
        y0, x0 = max(top, 0), max(x, 0)
        y1, x1 = min(top + h, frame.shape[0]), min(x + w, frame.shape[1])
        if y1 <= y0 or x1 <= x0:
            return
        a = cover[y0 - top:y1 - top, x0 - x:x1 - x, None]
        region = frame[y0:y1, x0:x1]
        region[...] = (region * (1.0 - a) + 0.5).astype(np.uint8)  # black ink
