"""Pictures of a sweep: per policy a phase/success map and heat maps, and LC minus no-LC."""

from __future__ import annotations

import os
import re

import numpy as np

from fluidgrip_env.baselines.plots import save
from fluidgrip_env.baselines.specs import SCRIPTED

# Phase sets in the order they are drawn; anything else is "other".
PHASE_SETS = ("1 3 5", "1 2 3 5", "1 3 4 5", "1 2 3 4 5", "1 3", "1 2 3", "1 2", "1")
PHASE_COLORS = ("#2ca02c", "#17becf", "#98df8a", "#1f77b4", "#ff7f0e", "#bcbd22", "#9467bd",
                "#d62728", "#7f7f7f")
OVERLAP_COLOR = "#dddddd"
FAILED_COLOR = "#000000"


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.-]+", "_", text).strip("_") or "policy"


def _policy_slug(policy: str) -> str:
    # a model path: runs/ppo_s0/model.zip -> ppo_s0 (a `fluidgrip train` run), dir/ppo.zip -> ppo
    if policy.endswith(".zip"):
        path = os.path.abspath(policy)
        stem = os.path.basename(path)[:-4]
        policy = os.path.basename(os.path.dirname(path)) if stem == "model" else stem
    return _slug(policy)


def _mesh(ax, m, values, **kw):
    return ax.pcolormesh(m["x_cm"], m["radius_cm"], values, shading="nearest", **kw)


def _frame(ax, m, title):
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("object x, cm")
    ax.set_ylabel("object radius, cm")
    for key, color in (("overlap", OVERLAP_COLOR), ("failed", FAILED_COLOR)):
        cells = np.where(m.get(key, np.zeros_like(m["overlap"])) == 1.0, 1.0, np.nan)
        if np.isfinite(cells).any():
            from matplotlib.colors import ListedColormap

            _mesh(ax, m, cells, cmap=ListedColormap([color]), vmin=0, vmax=1)


def _phase_panel(ax, m):
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    code = np.full(m["is_success"].shape, np.nan)
    seen = set()
    for (i, j), ph in m["phases"].items():
        c = PHASE_SETS.index(ph) if ph in PHASE_SETS else len(PHASE_SETS)
        code[i, j] = c
        seen.add(c)
    _mesh(ax, m, code, cmap=ListedColormap(PHASE_COLORS), vmin=-0.5,
          vmax=len(PHASE_COLORS) - 0.5)
    _frame(ax, m, "phases reached")
    labels = [*PHASE_SETS, "other"]
    handles = [Patch(color=PHASE_COLORS[c], label=f"[{labels[c]}]") for c in sorted(seen)]
    if np.any(m["overlap"] == 1.0):
        handles.append(Patch(color=OVERLAP_COLOR, label="touches a finger at rest"))
    if np.any(m.get("failed", m["overlap"] * 0) == 1.0):
        handles.append(Patch(color=FAILED_COLOR, label="failed: left the physical bounds"))
    ax.legend(handles=handles, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16),
              ncol=2, frameon=False, title="phases (1 3 5: every phase of a grasp)",
              title_fontsize=8)


def _heat(fig, ax, m, values, title, cmap="viridis", symmetric=False):
    kw = {"cmap": cmap}
    if symmetric:
        lim = float(np.nanmax(np.abs(values))) if np.isfinite(values).any() else 1.0
        kw.update(vmin=-lim or -1.0, vmax=lim or 1.0)
    mesh = _mesh(ax, m, values, **kw)
    _frame(ax, m, title)
    fig.colorbar(mesh, ax=ax, shrink=0.85)


def _figure(ncols):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.2 * ncols, 4.8))
    FigureCanvasAgg(fig)
    return fig, fig.subplots(1, ncols)


def write_maps(maps: dict, out: str, reference=SCRIPTED) -> list[str]:
    """PNG (150 dpi) and PDF per (policy, y, k) slice, and a difference map per slice where both
    references ran; returns every path written."""
    paths = []
    slices = sorted({(y, k) for _, y, k in maps})
    multi = len(slices) > 1
    names: dict[str, str] = {}  # policy -> file name part, distinct even for a/ppo.zip, b/ppo.zip
    for pol in dict.fromkeys(p for p, _, _ in maps):
        base = _policy_slug(pol)
        name, i = base, 2
        while name in names.values():
            name, i = f"{base}_{i}", i + 1
        names[pol] = name
    for (pol, y, k), m in maps.items():
        suffix = f"_y{y:g}_k{k:g}" if multi else ""
        fig, axes = _figure(4)
        _phase_panel(axes[0], m)
        _heat(fig, axes[1], m, m["q_e"], "Q_e, control deviation (eq. 18; lower is better)",
              cmap="magma")
        _heat(fig, axes[2], m, m["n_uv"], "n_uV, valve-open samples", cmap="cividis")
        _heat(fig, axes[3], m, m["movement_cm"], "object movement |dx| + |dy|, cm")
        fig.suptitle(f"{pol}: y = {y:g} cm, k_r = {k:g} N/m", fontsize=10)
        fig.tight_layout()
        paths += save(fig, os.path.join(out, f"map_{names[pol]}{suffix}.png"))
    lc, nc = reference
    for y, k in slices:
        if (lc, y, k) not in maps or (nc, y, k) not in maps:
            continue
        a, b = maps[(lc, y, k)], maps[(nc, y, k)]
        if a["is_success"].shape != b["is_success"].shape:
            continue
        suffix = f"_y{y:g}_k{k:g}" if multi else ""
        fig, axes = _figure(3)
        _heat(fig, axes[0], a, a["is_success"] - b["is_success"],
              "success: LC minus plan (+1: only LC succeeds)", cmap="RdBu", symmetric=True)
        _heat(fig, axes[1], a, a["q_e"] - b["q_e"], "Q_e: LC minus plan (< 0: LC better)",
              cmap="RdBu_r", symmetric=True)
        _heat(fig, axes[2], a, a["movement_cm"] - b["movement_cm"],
              "object movement: LC minus plan, cm", cmap="RdBu_r", symmetric=True)
        fig.suptitle(f"where coordination matters: LC = {lc} (low-level coordination), plan = "
                     f"{nc}; y = {y:g} cm, k_r = {k:g} N/m", fontsize=10)
        fig.tight_layout()
        paths += save(fig, os.path.join(out, f"diff_{_slug(lc)}_minus_{_slug(nc)}{suffix}.png"))
    return paths
