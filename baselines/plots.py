"""Fig. 3-style traces and Fig. 5-style scenario drawings, for a paper: PNG at 150 dpi and a
vector PDF beside it (matplotlib Agg, headless)."""

from __future__ import annotations

import os
import re

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from fluidgrip_env.params import GripperParams, ObjectParams
from fluidgrip_env.scenarios import SCENARIOS
from fluidgrip_env.viz.scene import draw_scene

DPI = 150
PHASE_COLORS = ("#f2f2f2", "#fde0c5", "#c7e9c0", "#c6dbef", "#e0d7ef")
PHASE_NAMES = ("1 preshape", "2 wait for contact", "3 grasp", "4 wait for release",
               "5 removal")
EVENTS = {"k_pc": ("K_PC", "planned contact"), "k_pde": ("K_PDE", "planned opening"),
          "k_sp3": ("K_SP3", "all fingers in phase 3"), "k_sp5": ("K_SP5", "all in phase 5")}


def save(fig, path_png: str) -> list[str]:
    """The figure as PNG (DPI) and as vector PDF beside it; returns both paths."""
    from fluidgrip_env.baselines.results_store import save_figure

    FigureCanvasAgg(fig)
    save_figure(fig, path_png, dpi=DPI)
    pdf = path_png[:-4] + ".pdf"
    save_figure(fig, pdf)
    return [path_png, pdf]


def _events(axes, t_of, kt):
    """Dashed lines through every panel at the key samples, labelled above the top panel;
    labels closer than 0.15 s alternate between two heights so that none overlaps."""
    top = axes[0]
    last, level = -1e9, 0
    for key in ("k_pc", "k_sp3", "k_pde", "k_sp5"):
        k = kt.get(key)
        if k is None:
            continue
        t = t_of(k)
        for ax in axes:
            ax.axvline(t, color="0.45", lw=0.7, ls="--", zorder=0)
        level = 1 - level if t - last < 0.15 else 0
        last = t
        top.text(t, 1.02 + 0.09 * level, EVENTS[key][0], transform=top.get_xaxis_transform(),
                 fontsize=7, ha="center", va="bottom")


def trace_figure(rec) -> Figure:
    """phi_s, phi_r and the measured angle; M_s, M_r and the true torque; per finger the
    detected and true contact over its phases, with the key times of Fig. 3."""
    h, plan, kt = rec["_history"], rec["_plan"], rec["_key_times"]
    joints = rec.get("_joints") or [f"joint {q + 1}" for q in range(plan.phi.shape[1])]
    fingers = rec.get("_fingers") or [f"finger {i + 1}" for i in range(h["contact"].shape[1])]
    part = rec.get("_participating") or fingers
    dt = plan.t[1] - plan.t[0]
    t = plan.t + dt  # the history holds the state after each step
    fig = Figure(figsize=(8.5, 7.5))
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True,
                                 gridspec_kw={"height_ratios": [3, 3, 1.6]})
    fig.subplots_adjust(left=0.1, right=0.72, top=0.88, bottom=0.08, hspace=0.12)
    for q in range(plan.phi.shape[1]):
        c = f"C{q}"
        ax1.plot(plan.t, np.degrees(plan.phi[:, q]), "-.", color=c, lw=0.9)
        ax1.step(plan.t, np.degrees(h["phi_s"][:, q]), where="post", color=c, lw=1.2)
        ax1.plot(t, np.degrees(h["phi"][:, q]), ":", color=c, lw=1.0)
        ax2.plot(plan.t, plan.torque[:, q] * 1e3, "-.", color=c, lw=0.9)
        ax2.step(plan.t, h["m_s"][:, q] * 1e3, where="post", color=c, lw=1.2)
        ax2.plot(t, h["m"][:, q] * 1e3, ":", color=c, lw=1.0)
    # contact panel: one row per finger, shaded by the phase it is in
    nf = h["contact"].shape[1]
    for i in range(nf):
        base = 2 * (nf - 1 - i)
        if fingers[i] in part:
            ph = h["phase"][:, part.index(fingers[i])]
            for k in range(len(ph)):
                ax3.fill_between([t[k] - dt, t[k]], base - 0.3, base + 1.1,
                                 color=PHASE_COLORS[int(ph[k]) - 1], lw=0, zorder=0)
        # the colour of the finger's first joint
        first = next((q for q, name in enumerate(joints) if name == f"{fingers[i]} j1"), i)
        ax3.step(t, h["contact"][:, i] * 0.8 + base, where="post", color=f"C{first}", lw=1.2)
        ax3.step(t, h["true_contact"][:, i] * 0.8 + base + 0.05, where="post", color="k",
                 lw=0.8, ls=":")
    ax3.set_yticks([2 * (nf - 1 - i) + 0.4 for i in range(nf)], fingers, fontsize=8)
    ax3.set_ylim(-0.5, 2 * nf - 0.7)
    _events((ax1, ax2, ax3), lambda k: plan.t[min(k, len(plan.t) - 1)], kt)
    ax1.set_ylabel("joint angle, deg")
    ax2.set_ylabel("joint torque, mN m")
    ax3.set_ylabel("contact")
    ax3.set_xlabel("time, s")
    ax3.set_xlim(plan.t[0], t[-1])
    joint_handles = [Line2D([], [], color=f"C{q}", lw=1.5, label=joints[q])
                     for q in range(plan.phi.shape[1])]
    style = [Line2D([], [], color="k", lw=1.2, label="modified reference (phi_s, M_s)"),
             Line2D([], [], color="k", lw=0.9, ls="-.", label="plan (phi_r, M_r)"),
             Line2D([], [], color="k", lw=1.0, ls=":", label="plant (phi, true M)")]
    contact = [Line2D([], [], color="0.3", lw=1.2, label="contact detected (C)"),
               Line2D([], [], color="k", lw=0.8, ls=":", label="true contact")]
    phases = [Patch(color=c, label=n) for c, n in zip(PHASE_COLORS, PHASE_NAMES, strict=True)]
    kw = {"fontsize": 7, "frameon": False, "loc": "upper left", "bbox_to_anchor": (1.01, 1.0)}
    ax1.legend(handles=joint_handles, title="joint", title_fontsize=7, **kw)
    ax2.legend(handles=style, title="line style", title_fontsize=7, **kw)
    ax3.legend(handles=contact + phases, title="contact, phase", title_fontsize=7,
               **{**kw, "bbox_to_anchor": (1.01, 1.35)})
    events = "; ".join(f"{EVENTS[k][0]} {EVENTS[k][1]}" for k in ("k_pc", "k_sp3", "k_pde",
                                                                   "k_sp5"))
    fig.text(0.1, 0.01, events, fontsize=6.5, color="0.3")
    fig.suptitle(f"{rec['policy']}, scenario {rec['scenario']}: phases reached "
                 f"{' '.join(map(str, rec['phases']))}", fontsize=10, y=0.97)
    return fig


def scenario_figure(params: GripperParams, objects: dict) -> Figure:
    """The open hand and each object, one panel per object."""
    n = len(objects)
    cols = min(3, n)
    rows = int(np.ceil(n / cols))
    fig = Figure(figsize=(3.3 * cols, 3.2 * rows))
    grid = fig.add_gridspec(rows, cols)
    for i, (name, obj) in enumerate(objects.items()):
        sub = fig.add_subfigure(grid[i // cols, i % cols])
        phi0 = np.full(params.n_joints, 0.0)
        draw_scene(sub, params, phi0, obj, title=f"Scenario {name}")
    return fig


def existing_plots(out_dir: str) -> list[str]:
    """The figures `write_plots` may replace in `out_dir` (Fig. 3 and Fig. 5, PNG and PDF)."""
    if not os.path.isdir(out_dir):
        return []
    return sorted(n for n in os.listdir(out_dir)
                  if re.fullmatch(r"(fig3_.*|fig5_scenarios)\.(png|pdf)", n))


def write_plots(records, out_dir: str) -> list[str]:
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for rec in records:
        if "_history" not in rec:
            continue
        path = os.path.join(out_dir, f"fig3_{rec['policy'].replace('/', '_')}_"
                                     f"s{rec['scenario']}.png")
        paths += save(trace_figure(rec), path)
    objs: dict = {}
    for rec in records:
        s = rec["scenario"]
        if isinstance(s, int):
            objs[s] = SCENARIOS[s]
        else:
            o = rec["object"]
            objs[s] = ObjectParams(radius=o["radius"], position=tuple(o["position"]))
    paths += save(scenario_figure(GripperParams(), objs), os.path.join(out_dir,
                                                                        "fig5_scenarios.png"))
    return paths
