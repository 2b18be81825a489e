"""Frames of ``HandReach-v0``: the arm over the visual field beside the 5 x 5 sensor image.

Drawn like the animation of ``handreach figures`` (arm in grey, hand square blue,
target square red, the sensor grid; the sensor image in grey levels, 0 white and
1 black), but with Pillow straight into an RGB array: about a millisecond a frame,
where matplotlib's Agg canvas takes tens.

``render_mode="human"`` shows the same frames in a matplotlib window; it needs an
interactive matplotlib backend (a display), and says so in one warning line
otherwise, when the first frame is to be shown.
"""
from __future__ import annotations

import numpy as np

from ..core import sensor as sensor_core
from ..model.arm import arm_pose

HEIGHT = 320                    # px, the frame is HEIGHT x WIDTH x 3, uint8
ARM_VIEW = (-0.30, 0.50, -0.15, 0.65)   # m: x_low, x_high, y_low, y_high of the left panel (square)
EYE_SIZE = 200                  # px, side of the sensor image
EYE_MARGIN = 40                 # px around the sensor image
WIDTH = HEIGHT + EYE_SIZE + 2 * EYE_MARGIN
SENSOR_SIZE = sensor_core.N_CELLS * sensor_core.CELL_SIZE   # m, the visual field is [0, SENSOR_SIZE]^2

ARM_COLOR, JOINT_COLOR, GRID_COLOR = (77, 77, 77), (30, 30, 30), (200, 200, 200)
HAND_COLOR, TARGET_COLOR = (31, 119, 180), (214, 39, 40)     # matplotlib's C0 and C3


def _to_pixels(x, y):
    """Metres in the sensor frame to pixel (column, row) of the arm panel (row 0 at the top)."""
    x_low, x_high, y_low, y_high = ARM_VIEW
    scale = HEIGHT / (x_high - x_low)
    return (x - x_low) * scale, (y_high - y) * scale


def _square(draw, centre, side, fill):
    x0, y0 = _to_pixels(centre[0] - side / 2, centre[1] + side / 2)
    x1, y1 = _to_pixels(centre[0] + side / 2, centre[1] - side / 2)
    draw.rectangle((x0, y0, x1, y1), fill=fill)


def draw_frame(state, target, p, t=None) -> np.ndarray:
    """(HEIGHT, WIDTH, 3) uint8 picture of the arm at ``state`` (theta1, theta2 [rad], ...)
    reaching ``target`` (x, y) [m], with arm parameters ``p``; ``t`` [s] is written on it."""
    from PIL import Image, ImageDraw

    image = Image.new("RGB", (WIDTH, HEIGHT), (255, 255, 255))
    draw = ImageDraw.Draw(image)
    # The visual field and its cells.
    for k in range(sensor_core.N_CELLS + 1):
        c = k * sensor_core.CELL_SIZE
        draw.line(_to_pixels(c, 0.0) + _to_pixels(c, SENSOR_SIZE), fill=GRID_COLOR)
        draw.line(_to_pixels(0.0, c) + _to_pixels(SENSOR_SIZE, c), fill=GRID_COLOR)
    base, elbow, hand = arm_pose(state, p)   # the animation's own arm geometry
    _square(draw, target, sensor_core.OBJECT_SIZE, TARGET_COLOR)
    _square(draw, hand, sensor_core.OBJECT_SIZE, HAND_COLOR)
    points = [_to_pixels(*base), _to_pixels(*elbow), _to_pixels(*hand)]
    draw.line(points, fill=ARM_COLOR, width=6, joint="curve")
    for x, y in points:
        draw.ellipse((x - 5, y - 5, x + 5, y + 5), fill=JOINT_COLOR)
    if t is not None:
        draw.text((6, 6), f"t = {t:.2f} s", fill=(0, 0, 0))
    # The 5 x 5 sensor image: cell [ix, iy] with iy = 0 at the bottom, as on the arm panel.
    cells = np.empty(sensor_core.N_VISUAL)
    sensor_core.visual_cells(hand[0], hand[1], float(target[0]), float(target[1]), cells, 0)
    side = EYE_SIZE // sensor_core.N_CELLS
    left, bottom = HEIGHT + EYE_MARGIN, (HEIGHT + EYE_SIZE) // 2
    for ix in range(sensor_core.N_CELLS):
        for iy in range(sensor_core.N_CELLS):
            grey = int(round(255 * (1.0 - cells[ix * sensor_core.N_CELLS + iy])))
            x0, y1 = left + ix * side, bottom - iy * side
            draw.rectangle((x0, y1 - side, x0 + side, y1), fill=(grey, grey, grey), outline=GRID_COLOR)
    draw.text((left, bottom - EYE_SIZE - 16), "5 x 5 visual sensor", fill=(0, 0, 0))
    return np.asarray(image)


class HumanWindow:
    """A matplotlib window showing frames at ``fps`` frames per second.

    Made without a display too (as Gymnasium's checker makes every declared render
    mode): the first frame that needs the window then warns, in one line, that no
    display is there, and frames are dropped, as matplotlib itself does on Agg."""

    def __init__(self, fps: float):
        self.fps = fps
        self._figure = self._image = None
        self._headless = False

    def __getstate__(self):
        """A pickled or copied env gets its own window, opened at its first frame."""
        return {"fps": self.fps, "_figure": None, "_image": None, "_headless": False}

    def show(self, frame: np.ndarray):
        if self._headless:
            return
        import matplotlib.pyplot as plt
        if self._figure is None or not plt.fignum_exists(self._figure.number):   # first frame, or window closed
            if not self._display():
                return
            plt.ion()
            self._figure, ax = plt.subplots(figsize=(WIDTH / 100, HEIGHT / 100), dpi=100)
            ax.set_axis_off()
            self._figure.subplots_adjust(0, 0, 1, 1)
            self._image = ax.imshow(frame)
        else:
            self._image.set_data(frame)
        self._figure.canvas.draw_idle()
        plt.pause(1.0 / self.fps)

    def _display(self) -> bool:
        """Whether matplotlib can open a window; warns once (one line) where it cannot."""
        import matplotlib
        from matplotlib.backends import BackendFilter, backend_registry
        backend = matplotlib.get_backend().lower()
        if backend in backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE):
            import gymnasium
            self._headless = True
            gymnasium.logger.warn(f"render_mode = 'human' needs a display: matplotlib's backend is {backend!r} "
                                  f"(non-interactive), so frames are not shown; set MPLBACKEND (e.g. TkAgg or "
                                  f"QtAgg) where a display exists, or use render_mode = 'rgb_array'")
            return False
        return True

    def close(self):
        if self._figure is not None:
            import matplotlib.pyplot as plt
            plt.close(self._figure)
            self._figure = self._image = None
