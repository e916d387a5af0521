"""Fig. 3-style traces and Fig. 5-style scenario drawings (PNG, matplotlib Agg, headless)."""

from __future__ import annotations

import os

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fluidgrip_env.params import GripperParams, ObjectParams
from fluidgrip_env.scenarios import SCENARIOS
from fluidgrip_env.viz.scene import draw_scene


def _save(fig, path):
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=fig.dpi)


def trace_figure(rec) -> Figure:
    """phi_s vs phi_r, M_s vs M_r over time with the key times, and the contact signals."""
    h, plan, kt = rec["_history"], rec["_plan"], rec["_key_times"]
    t = plan.t + (plan.t[1] - plan.t[0])  # the history holds the state after each step
    fig = Figure(figsize=(7, 7), dpi=90)
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    names = ["thumb j1", "thumb j2", "fore j1", "fore j2"]
    for q in range(plan.phi.shape[1]):
        c = f"C{q}"
        ax1.plot(plan.t, np.degrees(plan.phi[:, q]), "-.", color=c, lw=0.9)
        ax1.step(plan.t, np.degrees(h["phi_s"][:, q]), where="post", color=c,
                 label=f"phi_s {names[q] if q < 4 else q}")
        ax1.plot(t, np.degrees(h["phi"][:, q]), ":", color=c, lw=0.8)
        ax2.plot(plan.t, plan.torque[:, q] * 1e3, "-.", color=c, lw=0.9)
        ax2.step(plan.t, h["m_s"][:, q] * 1e3, where="post", color=c)
    for name in ("k_pc", "k_pde", "k_sp3", "k_sp5"):
        k = kt.get(name)
        if k is not None:
            for ax in (ax1, ax2, ax3):
                ax.axvline(plan.t[min(k, len(plan.t) - 1)], color="0.6", lw=0.7, ls="--")
            ax1.annotate(name.replace("k_", "k_").upper(), (plan.t[min(k, len(plan.t) - 1)],
                         ax1.get_ylim()[1] if ax1.get_ylim()[1] > 1 else 40),
                         fontsize=6, rotation=90, va="top")
    nf = h["contact"].shape[1]
    for i in range(nf):
        ax3.step(t, h["contact"][:, i] * 0.8 + 2 * i, where="post", color=f"C{i}",
                 label=f"C finger {i + 1} (detected)")
        ax3.step(t, h["true_contact"][:, i] * 0.8 + 2 * i + 0.05, where="post", color="k",
                 lw=0.6, ls=":")
    ax1.set_ylabel("angle [deg]\n(solid phi_s, dash-dot phi_r)")
    ax2.set_ylabel("torque [mN m]\n(solid M_s, dash-dot M_r)")
    ax3.set_ylabel("contact")
    ax3.set_yticks([])
    ax3.set_xlabel("time [s]")
    ax1.legend(fontsize=6, ncol=2, loc="upper right")
    ax3.legend(fontsize=6, loc="upper right")
    fig.suptitle(f"{rec['policy']}, scenario {rec['scenario']}: phases {rec['phases']}",
                 fontsize=9)
    fig.tight_layout()
    return fig


def scenario_figure(params: GripperParams, objects: dict) -> Figure:
    fig = Figure(figsize=(9, 6), dpi=80)
    n = len(objects)
    cols = 3
    rows = int(np.ceil(n / cols))
    for i, (name, obj) in enumerate(objects.items()):
        sub = fig.add_subfigure(fig.add_gridspec(rows, cols)[i // cols, i % cols])
        phi0 = np.full(params.n_joints, 0.0)
        draw_scene(sub, params, phi0, obj, title=f"Scenario {name}")
    return fig


def write_plots(records, out_dir: str) -> list[str]:
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for rec in records:
        if "_history" not in rec:
            continue
        path = os.path.join(out_dir, f"fig3_{rec['policy'].replace('/', '_')}_"
                                     f"s{rec['scenario']}.png")
        _save(trace_figure(rec), path)
        paths.append(path)
    objs: dict = {}
    for rec in records:
        s = rec["scenario"]
        if isinstance(s, int):
            objs[s] = SCENARIOS[s]
        else:
            o = rec["object"]
            objs[s] = ObjectParams(radius=o["radius"], position=tuple(o["position"]))
    path = os.path.join(out_dir, "fig5_scenarios.png")
    _save(scenario_figure(GripperParams(), objs), path)
    paths.append(path)
    return paths
