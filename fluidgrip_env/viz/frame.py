"""Video frames of the env (`render_mode="rgb_array"`): a self-explaining picture, cheap to draw
(its cost: benchmarks/render.md).

Everything that does not move -- axes in cm, the table, the legend, the labels of the phase,
contact, pressure and pump panels -- is drawn once with matplotlib into a background image. A
frame copies it and paints the moving parts with numpy into small boxes: the fingers (capsules
of the pad radius, one colour per finger), the object, the detected and true contacts, the phase
of each finger, the chamber and line pressures, the pump command and the time.
"""

from __future__ import annotations

import numpy as np

from fluidgrip_env.params import GripperParams
from fluidgrip_env.plant.kinematics import finger_points

CM = 0.01
FINGER_COLORS = ("#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf")
OBJECT_COLOR = "#ff7f0e"
CONTACT_COLOR = "#d62728"
PHASE_NAMES = ("1 preshape", "2 wait contact", "3 grasp", "4 wait release", "5 removal")
P_RANGE = (-1.0e5, 5.0e5)  # Pa, the pressure bars' span
X_LIM, Y_LIM = (-7.0, 7.0), (-1.0, 9.0)  # cm, the scene


def _rgb(color: str) -> np.ndarray:
    from matplotlib.colors import to_rgb

    return (np.array(to_rgb(color)) * 255).astype(np.uint8)


class FrameRenderer:
    """Frames of `width` x `height` pixels for a gripper (`params`); `frame(...)` draws one."""

    def __init__(self, params: GripperParams, width: int, height: int):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import Patch

        self.params = params
        self.W, self.H = width, height
        names = [f.name for f in params.fingers]
        n, N = len(names), params.n_joints
        dpi = 100
        fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        FigureCanvasAgg(fig)
        fs = max(5.0, 7.0 * min(width, height) / 480)
        ax = fig.add_axes((0.09, 0.41, 0.62, 0.57))
        ax.set_xlim(*X_LIM)
        ax.set_ylim(*Y_LIM)
        ax.set_xlabel("x, cm (world frame)", fontsize=fs)
        ax.set_ylabel("y, cm", fontsize=fs)
        ax.tick_params(labelsize=fs)
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_aspect("equal", adjustable="box")
        handles = [Patch(color=FINGER_COLORS[i % len(FINGER_COLORS)], label=name)
                   for i, name in enumerate(names)]
        handles += [Patch(color=OBJECT_COLOR, label="object"),
                    Patch(color=CONTACT_COLOR, label="contact detected")]
        fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.72, 0.97), fontsize=fs,
                   frameon=False)
        # phase panel: a row of boxes per finger
        self._phase_boxes = []
        top = 0.28
        fig.text(0.02, top + 0.025, "phase", fontsize=fs, weight="bold")
        for k, name in enumerate(PHASE_NAMES):
            fig.text(0.17 + 0.165 * k, top + 0.025, name, fontsize=fs * 0.8, ha="center")
        for i, name in enumerate(names):
            y = top - 0.035 * (i + 1)
            fig.text(0.02, y, name, fontsize=fs * 0.85, va="bottom")
            self._phase_boxes.append([(0.105 + 0.165 * k, y, 0.13, 0.028) for k in range(5)])
            for box in self._phase_boxes[-1]:
                fig.patches.append(_frame_patch(fig, box))
        # bars: chamber pressure per joint, line pressure, pump command, time
        self._bars = {}
        labels = [f"p_A {names[f]} {j + 1}" for f, fp in enumerate(params.fingers)
                  for j in range(len(fp.joints))] + ["p_L line", "u_P pump", "time"]
        y0 = top - 0.035 * (n + 1) - 0.01
        step = min(0.032, (y0 - 0.01) / len(labels))
        for i, label in enumerate(labels):
            y = y0 - step * (i + 1)
            fig.text(0.02, y, label, fontsize=fs * 0.8, va="bottom")
            box = (0.2, y, 0.5, step * 0.75)
            fig.patches.append(_frame_patch(fig, box))
            self._bars[label] = box
        fig.text(0.72, y0 - step * 0.9, "-1 .. 5 bar,\npump -1 .. 1,\nt 0 .. plan end",
                 fontsize=fs * 0.75, va="top")
        fig.canvas.draw()
        self.background = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        # cm -> pixel (row 0 at the top) from the axes' own transform
        (x0, y0p), (x1, y1p) = ax.transData.transform([(X_LIM[0], Y_LIM[0]),
                                                      (X_LIM[1], Y_LIM[1])])
        self._sx = (x1 - x0) / (X_LIM[1] - X_LIM[0])
        self._sy = (y1p - y0p) / (Y_LIM[1] - Y_LIM[0])
        self._ox, self._oy = x0 - self._sx * X_LIM[0], y0p - self._sy * Y_LIM[0]
        self._box_px = {k: self._px_box(b) for k, b in self._bars.items()}
        self._phase_px = [[self._px_box(b) for b in row] for row in self._phase_boxes]
        self._colors = [_rgb(FINGER_COLORS[i % len(FINGER_COLORS)]) for i in range(n)]
        self._object = _rgb(OBJECT_COLOR)
        self._contact = _rgb(CONTACT_COLOR)
        self._joint_labels = labels[:N]
        self._rf = params.contact.pad_radius / CM * self._sx
        self._N = N

    def _px_box(self, box):
        """A figure-fraction box -> (row0, row1, col0, col1) inside its frame line."""
        x, y, w, h = box
        c0, c1 = int(round(x * self.W)) + 1, int(round((x + w) * self.W)) - 1
        r0, r1 = int(round((1 - y - h) * self.H)) + 1, int(round((1 - y) * self.H)) - 1
        return r0, max(r1, r0 + 1), c0, max(c1, c0 + 1)

    def _px(self, pts_m: np.ndarray) -> np.ndarray:
        """(k, 2) points in m -> (k, 2) pixel (col, row)."""
        c = self._ox + self._sx * pts_m[:, 0] / CM
        r = self.H - (self._oy + self._sy * pts_m[:, 1] / CM)
        return np.stack([c, r], axis=1)

    def _capsule(self, img, a, b, radius, color):
        lo = np.floor(np.minimum(a, b) - radius - 1).astype(int)
        hi = np.ceil(np.maximum(a, b) + radius + 1).astype(int)
        c0, r0 = max(lo[0], 0), max(lo[1], 0)
        c1, r1 = min(hi[0], self.W), min(hi[1], self.H)
        if c0 >= c1 or r0 >= r1:
            return
        cols = np.arange(c0, c1) + 0.5
        rows = np.arange(r0, r1)[:, None] + 0.5
        d = b - a
        dd = max(float(d @ d), 1e-12)
        t = np.clip(((cols - a[0]) * d[0] + (rows - a[1]) * d[1]) / dd, 0.0, 1.0)
        dist2 = (cols - a[0] - t * d[0]) ** 2 + (rows - a[1] - t * d[1]) ** 2
        img[r0:r1, c0:c1][dist2 <= radius * radius] = color

    def _fill(self, img, key_box, frac, color, center=False):
        r0, r1, c0, c1 = key_box
        w = c1 - c0
        frac = float(np.clip(frac, -1.0 if center else 0.0, 1.0))
        if center:
            mid = c0 + w // 2
            a, b = (mid, mid + int(frac * w / 2)) if frac >= 0 else (mid + int(frac * w / 2),
                                                                     mid)
        else:
            a, b = c0, c0 + int(frac * w)
        if b > a:
            img[r0:r1, a:b] = color

    def frame(self, phi, obj_xy, radius, detected, phases, p_chamber, p_line, u_pump,
              time_frac) -> np.ndarray:
        """One frame (H, W, 3) uint8 of the state given in SI units."""
        img = self.background.copy()
        c = self._px(np.array([obj_xy]))[0]
        self._capsule(img, c, c, radius / CM * self._sx, self._object)
        for i, pts in enumerate(finger_points(self.params, np.asarray(phi))):
            px = self._px(pts)
            color = self._colors[i]
            for a, b in zip(px[:-1], px[1:], strict=True):
                if detected[i]:
                    self._capsule(img, a, b, self._rf + 2.0, self._contact)
                self._capsule(img, a, b, self._rf, color)
            for p in px[:-1]:
                self._capsule(img, p, p, max(self._rf * 0.35, 1.5), np.zeros(3, np.uint8))
        for i, row in enumerate(self._phase_px):
            ph = int(phases[i])
            if 1 <= ph <= 5:
                r0, r1, c0, c1 = row[ph - 1]
                img[r0:r1, c0:c1] = self._colors[i]
        span = P_RANGE[1] - P_RANGE[0]
        zero = -P_RANGE[0] / span
        for q, label in enumerate(self._joint_labels):
            self._pressure(img, self._box_px[label], p_chamber[q], zero, span)
        self._pressure(img, self._box_px["p_L line"], p_line, zero, span)
        self._fill(img, self._box_px["u_P pump"], u_pump, np.array([60, 60, 60], np.uint8),
                   center=True)
        self._fill(img, self._box_px["time"], time_frac, np.array([120, 120, 120], np.uint8))
        return img

    def _pressure(self, img, box, p, zero, span):
        r0, r1, c0, c1 = box
        w = c1 - c0
        z = c0 + int(zero * w)
        e = c0 + int(np.clip((p - P_RANGE[0]) / span, 0.0, 1.0) * w)
        a, b = min(z, e), max(z, e)
        if b > a:
            img[r0:r1, a:b] = (31, 119, 180) if p >= 0 else (214, 39, 40)
        img[r0:r1, z] = 0


def _frame_patch(fig, box):
    from matplotlib.patches import Rectangle

    x, y, w, h = box
    return Rectangle((x, y), w, h, transform=fig.transFigure, fill=False, lw=0.6, ec="0.4")
