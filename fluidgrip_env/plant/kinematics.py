"""Finger kinematics in numpy, for planning, geometry checks and drawing (not the hot loop)."""

from __future__ import annotations

import numpy as np

from fluidgrip_env.params import GripperParams


def finger_points(p: GripperParams, phi: np.ndarray) -> list[np.ndarray]:
    """Joint and tip positions per finger, each an (m+1, 2) array in m (WKS)."""
    pts = []
    q = 0
    for f in p.fingers:
        th = -f.splay
        pos = np.array(f.base, dtype=float)
        rows = [pos.copy()]
        for jp in f.joints:
            th += phi[q]
            pos = pos + jp.link_length * np.array([-f.mirror * np.sin(th), np.cos(th)])
            rows.append(pos.copy())
            q += 1
        pts.append(np.array(rows))
    return pts


def segment_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Distance from point c to the segment a-b."""
    d = b - a
    t = np.clip(np.dot(c - a, d) / np.dot(d, d), 0.0, 1.0)
    return float(np.linalg.norm(a + t * d - c))


def finger_clearance(p: GripperParams, phi: np.ndarray, center, radius: float) -> np.ndarray:
    """Per finger: smallest gap between its link capsules and the disc (negative = overlap)."""
    c = np.asarray(center, dtype=float)
    out = []
    for pts in finger_points(p, phi):
        d = min(segment_distance(pts[i], pts[i + 1], c) for i in range(len(pts) - 1))
        out.append(d - radius - p.contact.pad_radius)
    return np.array(out)
