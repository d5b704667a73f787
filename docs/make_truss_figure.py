"""Draw the slit-truss geometry: at rest, in an open buckled state, and a zoom of the slit.

Run from the repository root::

    python docs/make_truss_figure.py

writes ``docs/figures/truss_geometry.png``. The open state is an equilibrium
of the paper's truss (ks = 1, lH = 0.125, kappa_alpha = 0.048) with a soft
centre hinge, kappa_theta = 0.03, at the opening angle theta = 0.5 on the
stable open branch; it is found here with scipy from a nearby guess.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # a script: select the file backend here, never in the library

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import sympy as sp  # noqa: E402
from matplotlib.patches import Arc, Circle, FancyArrowPatch, Rectangle  # noqa: E402
from scipy.optimize import fsolve  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from slitcont.truss import LH, truss_joints, truss_model  # noqa: E402

OUT = ROOT / "docs" / "figures" / "truss_geometry.png"
KAPPA_THETA_DRAWN = 0.03
THETA_DRAWN = 0.5
GUESS = (0.585, 0.19)            # (x, eps) near the open branch at theta = 0.5

SPRING_COLOR = "#1f5fa8"
BAR_COLOR = "0.15"
HINGE_FACE = "white"
ACCENT = "#c0392b"


def open_equilibrium(theta: float, kappa_theta: float, guess=GUESS) -> tuple[float, float]:
    """``(x, eps)`` with ``dE/dx = dE/dtheta = 0`` at the given opening angle."""
    m = truss_model(kappa_theta=kappa_theta)
    x, th = m.coords
    E = m.energy.subs(m.params)
    grad = sp.lambdify((x, th, m.param), [sp.diff(E, x), sp.diff(E, th)], "numpy")
    z = fsolve(lambda z: grad(z[0], theta, z[1]), guess, xtol=1e-13)
    if np.max(np.abs(grad(z[0], theta, z[1]))) > 1e-10:
        raise RuntimeError("no equilibrium found near the guess")
    return float(z[0]), float(z[1])


def zigzag(p1, p2, n=7, amplitude=0.045, lead=0.18):
    """Points of a zigzag spring from ``p1`` to ``p2`` (straight leads at both ends)."""
    p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
    d = p2 - p1
    length = np.linalg.norm(d)
    t, nrm = d / length, np.array([-d[1], d[0]]) / length
    s = np.linspace(lead, 1 - lead, 2 * n + 1)
    offsets = amplitude * np.array([0] + [(-1) ** k for k in range(1, 2 * n)] + [0])
    pts = [p1] + [p1 + si * d + oi * nrm for si, oi in zip(s, offsets)] + [p2]
    return np.array(pts)


def draw_pin(ax, p, below: bool, size=0.06):
    """A pinned support (triangle with hatched ground) at ``p``, below or above it."""
    p = np.asarray(p)
    sgn = -1 if below else 1
    tri = np.array([p, p + [-size, sgn * 1.4 * size], p + [size, sgn * 1.4 * size], p])
    ax.fill(tri[:, 0], tri[:, 1], color="0.85", ec="0.3", lw=1.0, zorder=1)
    y0 = p[1] + sgn * 1.4 * size
    ax.add_patch(Rectangle((p[0] - 1.8 * size, min(y0, y0 + sgn * 0.5 * size)), 3.6 * size,
                           0.5 * size, hatch="////", fc="white", ec="0.3", lw=0.8, zorder=1))


def draw_truss(ax, j, hinge_radius=0.018, lw_bar=4.5):
    """Springs as zigzags, bars thick, hinges as circles."""
    for a, b in (("B", "R1"), ("R2", "T")):
        z = zigzag(j[a], j[b])
        ax.plot(z[:, 0], z[:, 1], color=SPRING_COLOR, lw=1.6, zorder=2)
    for a, b in (("R1", "H"), ("H", "R2")):
        ax.plot([j[a][0], j[b][0]], [j[a][1], j[b][1]], color=BAR_COLOR, lw=lw_bar,
                solid_capstyle="round", zorder=3)
    for name in ("B", "T", "R1", "R2", "H"):
        ax.add_patch(Circle(j[name], hinge_radius, fc=HINGE_FACE, ec="black", lw=1.3, zorder=4))


def label(ax, p, text, offset, **kw):
    ax.annotate(text, xy=p, xytext=offset, textcoords="offset points", ha="center",
                va="center", fontsize=kw.pop("fontsize", 13), **kw)


def setup_axes(ax, title):
    ax.set_aspect("equal")
    ax.set_xlim(-0.55, 0.95)
    ax.set_ylim(-0.22, 2.22)
    ax.axis("off")
    ax.set_title(title, fontsize=12)


def panel_rest(ax):
    j = truss_joints(0.0, 0.0, 0.0)
    setup_axes(ax, "(a) at rest\n$x = 0$, $\\theta = 0$, $\\varepsilon = 0$")
    ax.axvline(0, color="0.75", lw=0.8, ls=":", zorder=0)
    draw_pin(ax, j["B"], below=True)
    draw_pin(ax, j["T"], below=False)
    draw_truss(ax, j)
    label(ax, j["B"], "B", (16, 4))
    label(ax, j["T"], "T", (16, -4))
    label(ax, j["R1"], "$R_1 = R_2$", (36, 0))
    label(ax, j["H"], "H", (-16, 0))
    ax.annotate("", xy=(j["H"][0], 1.09), xytext=(0.0, 1.09),
                arrowprops=dict(arrowstyle="<->", lw=1.0, color="0.3"))
    label(ax, ((j["H"][0]) / 2, 1.09), "$l_H$", (0, 11), fontsize=12)
    ax.annotate("", xy=(-0.32, 0.0), xytext=(-0.32, 1.0),
                arrowprops=dict(arrowstyle="<->", lw=1.0, color="0.3"))
    label(ax, (-0.32, 0.5), "$l_0 = 1$", (-4, 0), rotation=90, fontsize=12)
    ax.text(0.25, 0.25, "slit cut from the right;\nligament (pivot H)\non the left",
            ha="left", fontsize=9.5, color="0.3")


def panel_open(ax, x, eps):
    j = truss_joints(x, THETA_DRAWN, eps)
    setup_axes(ax, f"(b) open, buckled right\n$x = {x:.3f}$, $\\theta = {THETA_DRAWN}$, "
                   f"$\\varepsilon = {eps:.3f}$")
    ax.axvline(0, color="0.75", lw=0.8, ls=":", zorder=0)
    ax.axhline(1 - eps, color="0.75", lw=0.8, ls=":", zorder=0)
    draw_pin(ax, j["B"], below=True)
    draw_pin(ax, j["T"], below=False)
    draw_truss(ax, j)
    label(ax, j["B"], "B", (16, 4))
    label(ax, j["T"], "T", (16, -4))
    label(ax, j["R1"], "$R_1$", (20, -10))
    label(ax, j["R2"], "$R_2$", (20, 10))
    label(ax, j["H"], "H", (-14, 0))
    y_arrow = j["T"][1] + 0.14
    ax.add_patch(FancyArrowPatch((0.0, y_arrow), (x, y_arrow), arrowstyle="-|>",
                                 mutation_scale=12, lw=1.2, color=ACCENT))
    label(ax, (x / 2, y_arrow), "$x$", (0, 10), color=ACCENT)
    ax.plot([x, x], [y_arrow + 0.03, j["R2"][1] + 0.04], color=ACCENT, lw=0.8, ls="--")
    ax.text(0.38, 0.04, f"$k_s = 1$, $l_H = {LH}$\n$\\kappa_\\alpha = 0.048$, "
                        f"$\\kappa_\\theta = {KAPPA_THETA_DRAWN}$\n(an equilibrium)",
            fontsize=9.5, color="0.3", va="bottom")
    # zoom box
    c = (j["R1"] + j["R2"]) / 2 + [-0.07, 0]
    ax.add_patch(Rectangle(c - [0.13, 0.12], 0.26, 0.24, fill=False, ec="0.5", lw=0.8,
                           ls="--"))
    return j


def panel_zoom(ax, j):
    c = (j["R1"] + j["R2"]) / 2 + [-0.07, 0]
    ax.set_aspect("equal")
    ax.set_xlim(c[0] - 0.13, c[0] + 0.13)
    ax.set_ylim(c[1] - 0.12, c[1] + 0.12)
    ax.set_xticks([])
    ax.set_yticks([])
    for s in ax.spines.values():
        s.set_edgecolor("0.5")
        s.set_linestyle("--")
    ax.set_title("(c) zoom of the slit triplet in (b)", fontsize=12)
    for a, b in (("B", "R1"), ("R2", "T")):
        z = zigzag(j[a], j[b], n=7)
        ax.plot(z[:, 0], z[:, 1], color=SPRING_COLOR, lw=1.6, zorder=2)
    draw_truss(ax, j, hinge_radius=0.006, lw_bar=6)
    H, R1, R2, B, T = (j[k] for k in ("H", "R1", "R2", "B", "T"))
    # theta arc at H between the bars
    ang1 = np.degrees(np.arctan2(*(R1 - H)[::-1]))
    ang2 = np.degrees(np.arctan2(*(R2 - H)[::-1]))
    ax.add_patch(Arc(H, 0.09, 0.09, theta1=ang1, theta2=ang2, color=ACCENT, lw=1.6))
    mid = np.radians((ang1 + ang2) / 2)
    ax.text(*(H + 0.062 * np.array([np.cos(mid), np.sin(mid)])), r"$\theta$", color=ACCENT,
            fontsize=15, ha="center", va="center")
    # alpha arcs at R1 (bar -> spring) and R2 (spring -> bar)
    for R, other, name, ccw in ((R1, B, r"$\alpha_1$", True), (R2, T, r"$\alpha_2$", False)):
        a_bar = np.degrees(np.arctan2(*(H - R)[::-1]))
        a_spr = np.degrees(np.arctan2(*(other - R)[::-1]))
        t1, t2 = (a_bar, a_spr) if ccw else (a_spr, a_bar)
        if t2 < t1:
            t2 += 360
        ax.add_patch(Arc(R, 0.06, 0.06, theta1=t1, theta2=t2, color="#2e7d32", lw=1.4))
        m = np.radians((t1 + t2) / 2)
        ax.text(*(R + 0.05 * np.array([np.cos(m), np.sin(m)])), name, color="#2e7d32",
                fontsize=13, ha="center", va="center")
    label(ax, H, "H", (-16, 0))
    label(ax, R1, "$R_1$", (18, -4))
    label(ax, R2, "$R_2$", (18, 4))
    label(ax, (H + R2) / 2, "$l_H$", (-6, 12), fontsize=12)


def main() -> Path:
    """Draw the figure and return its path."""
    x, eps = open_equilibrium(THETA_DRAWN, KAPPA_THETA_DRAWN)
    fig = plt.figure(figsize=(13.5, 6.4))
    gs = fig.add_gridspec(1, 3, width_ratios=[1, 1, 1.05], wspace=0.08)
    panel_rest(fig.add_subplot(gs[0]))
    j = panel_open(fig.add_subplot(gs[1]), x, eps)
    panel_zoom(fig.add_subplot(gs[2]), j)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.text(0.5, 0.06, "springs (blue zigzags), rigid bars (black), hinges (circles); "
             "B and T pinned; the open state is an equilibrium of the truss model",
             ha="center", fontsize=10, color="0.3")
    fig.savefig(OUT, dpi=150, bbox_inches="tight")
    plt.close(fig)
    return OUT


if __name__ == "__main__":
    print(main())
