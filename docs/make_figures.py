"""Regenerate the engine-computed figures of docs/truss.md (run from the repository root).

    python docs/make_figures.py
"""

from pathlib import Path

from matplotlib.figure import Figure

from slitcont.critical import critical_curves
from slitcont.graph import bifurcation_graph
from slitcont.hysteron_plot import transitions_figure
from slitcont.pipeline import analyse
from slitcont.graph import discover, BifurcationGraph
from slitcont.plot import plot_constrained_free, plot_critical, plot_diagram, new_axes
from slitcont.scene import load_scene

OUT = Path(__file__).parent / "figures"


def scenarios():
    fig = Figure(figsize=(13, 4), layout="constrained")
    axes = fig.subplots(1, 3, sharey=True)
    for ax, (kt, title) in zip(axes, [(0.144, "smooth opening (kink)"),
                                      (0.05, r"hysteresis, $\varepsilon_b<\varepsilon_c<\varepsilon_o$"),
                                      (0.015, r"hysteresis, $\varepsilon_c<\varepsilon_b$")]):
        g = bifurcation_graph(load_scene("models/truss.toml", [f"model.kappa_theta={kt}"]), deflation=False)
        plot_diagram(g, ax=ax, show_inadmissible=False, title=rf"$\kappa_\theta$ = {kt}: {title}")
    fig.savefig(OUT / "truss_scenarios.png", dpi=130)


def main():
    OUT.mkdir(exist_ok=True)
    scenarios()
    scene = load_scene("models/truss_snapping.toml")
    ex, disc, sd = discover(scene)
    g = BifurcationGraph.from_exploration(ex, scene=sd, discovery=disc)
    plot_constrained_free(g).savefig(OUT / "truss_fig3_panels.png", dpi=130)
    res = analyse(scene, "full")
    tg = res.transitions
    transitions_figure(tg, graph=res.graph, title=f"{scene.name}: states and transitions").savefig(
        OUT / "truss_transitions.png", dpi=110)
    crit = critical_curves(load_scene("models/truss.toml"), "model.kappa_theta", (0.005, 0.2))
    fig, ax = new_axes()
    plot_critical(crit, ax=ax, title="slit truss: critical strains against kappa_theta")
    fig.savefig(OUT / "truss_critical.png", dpi=130)
    return tg


if __name__ == "__main__":
    main()
