"""Fig. 5-style drawing of the hand and the object (matplotlib Figure, no pyplot needed)."""

from __future__ import annotations

import numpy as np
from matplotlib.patches import Circle

from fluidgrip_env.params import GripperParams, ObjectParams
from fluidgrip_env.plant.kinematics import finger_points

CM = 0.01


def draw_scene(fig, p: GripperParams, phi, obj: ObjectParams, contact=None, title: str = ""):
    """Draw fingers (capsules) and the object in cm, WKS axes, onto `fig` (cleared first)."""
    fig.clf()
    ax = fig.add_axes((0.18, 0.15, 0.78, 0.75))  # room for the labels, in a subfigure too
    rf = p.contact.pad_radius / CM
    lw = 2 * rf * 72 / 2.54 * fig.dpi / 72 * 0.35
    for i, (f, pts) in enumerate(zip(p.fingers, finger_points(p, np.asarray(phi)), strict=True)):
        c = "tab:red" if contact is not None and contact[i] else "tab:blue"
        ax.plot(pts[:, 0] / CM, pts[:, 1] / CM, "-", color=c, lw=max(lw, 3),
                solid_capstyle="round", alpha=0.8)
        ax.plot(pts[:-1, 0] / CM, pts[:-1, 1] / CM, "o", color="k", ms=3)
        ax.annotate(f.name, (pts[0, 0] / CM, pts[0, 1] / CM - 0.6), ha="center", fontsize=7)
    ax.add_patch(Circle((obj.position[0] / CM, obj.position[1] / CM), obj.radius / CM,
                        fc="tab:orange", ec="k", alpha=0.7))
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlim(-7, 7)
    ax.set_ylim(-1.5, 11)  # scenario 2 lies at y = 9 cm
    ax.set_aspect("equal")
    ax.set_xlabel("x, cm (world frame)", fontsize=8)
    ax.set_ylabel("y, cm", fontsize=8)
    ax.tick_params(labelsize=7)
    if title:
        ax.set_title(title, fontsize=9)
    return ax
