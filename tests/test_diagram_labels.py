"""The bifurcation diagram as drawn (diagram.png): rendered with Agg, every text's window extent
measured. The beam (s = 0.6, a cheap 30-segment grid) has its whole snapping in eps 0.051-0.055:
the events there get a zoomed inset, their labels never overlap, an inadmissible fold gets its
own marker, and the antisymmetric branches (x_m = 0 throughout, on top of the straight state)
stay visible. The truss scene checks the plain case: no inset, an inadmissible fold as a cross."""

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Annotation

from drawn_texts import drawn_texts
from slitcont.pipeline import analyse
from slitcont.plot import MARKERS, new_axes, plot_diagram
from slitcont.scene import load_scene

REAL_MARKERS = {s["marker"] for s in MARKERS.values()}


def graph_of(path, *overrides, deflation="auto"):
    return analyse(load_scene(path, list(overrides)), "full", deflation=deflation).graph


def render(graph, dpi=150, **kw):
    """As the pipeline draws diagram.png (at its 150 dpi); returns the figure, the axes and the renderer."""
    fig, ax = new_axes()
    plot_diagram(graph, ax=ax, title="diagram", **kw)
    FigureCanvasAgg(fig)
    fig.set_dpi(dpi)
    fig.canvas.draw()
    return fig, ax, fig.canvas.get_renderer()


def texts(fig):
    """Every text the figure draws (tick labels beyond an axis' view are not drawn)."""
    return drawn_texts(fig)


def point_labels(fig):
    """The labels of marked points: the annotations (anchored at their point, ``t.xy``)."""
    return [t for t in texts(fig) if isinstance(t, Annotation)]


def labelled(fig, p):
    return [t for t in point_labels(fig) if abs(t.xy[0] - p.eps) < 1e-12 and abs(t.xy[1] - p.x_m) < 1e-12]


def overlapping(fig, renderer, tol=0.5):
    """Pairs of texts whose window extents share more than ``tol`` pixels in both directions."""
    ts = texts(fig)
    boxes = [t.get_window_extent(renderer) for t in ts]
    out = []
    for i in range(len(ts)):
        for j in range(i + 1, len(ts)):
            a, b = boxes[i], boxes[j]
            if min(a.x1, b.x1) - max(a.x0, b.x0) > tol and min(a.y1, b.y1) - max(a.y0, b.y0) > tol:
                out.append((ts[i].get_text(), ts[j].get_text()))
    return out


def outside(fig, renderer, tol=0.5):
    """Texts reaching beyond the figure."""
    W, H = renderer.get_canvas_width_height()
    return [t.get_text() for t in texts(fig) for b in [t.get_window_extent(renderer)]
            if b.x0 < -tol or b.y0 < -tol or b.x1 > W + tol or b.y1 > H + tol]


def drawn_at(fig, eps, x_m, markers):
    """Marker lines (of the given marker kinds) with a vertex at (eps, x_m), in any axes."""
    return [ln for ln in fig.findobj(Line2D) if ln.get_marker() in markers
            and any(abs(x - eps) < 1e-12 and abs(y - x_m) < 1e-12 for x, y in ln.get_xydata())]


@pytest.fixture(scope="module")
def beam():
    return graph_of("models/beam_s06.toml", "model.segments=30")


@pytest.fixture(scope="module")
def beam_figure(beam):
    return render(beam)


@pytest.fixture(scope="module")
def truss():
    return graph_of("models/truss.toml", deflation=False)  # the branches from the rest state suffice


def test_the_checks_catch_overlaps_and_texts_outside():
    """The helpers below are the assertions' teeth: two labels on one point, one off the figure."""
    fig = Figure(figsize=(4, 3))
    ax = fig.add_subplot()
    ax.annotate("0.0546", (0.5, 0.5))
    ax.annotate("0.0546", (0.5, 0.5), xytext=(3, 2), textcoords="offset points")
    ax.annotate("far", (0.5, 0.5), xytext=(400, 0), textcoords="offset points", annotation_clip=False)
    FigureCanvasAgg(fig)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    assert ("0.0546", "0.0546") in overlapping(fig, r)
    assert outside(fig, r) == ["far"]


@pytest.mark.parametrize("dpi", [150, 100])
def test_no_two_texts_overlap(beam, beam_figure, dpi):
    fig, _, r = beam_figure if dpi == 150 else render(beam, dpi=dpi)
    assert overlapping(fig, r) == []
    assert len(point_labels(fig)) >= 7  # two branch points, two folds, two snaps, a closing


def test_every_text_inside_the_figure_and_labels_inside_their_axes(beam_figure):
    fig, ax, r = beam_figure
    assert outside(fig, r) == []
    frames = [a.get_window_extent(r) for a in [ax] + ax.child_axes]
    for t in point_labels(fig):
        b = t.get_window_extent(r)
        assert any(f.x0 <= b.x0 and b.x1 <= f.x1 and f.y0 <= b.y0 and b.y1 <= f.y1 for f in frames), t.get_text()


def test_labels_distinct_and_every_real_point_labelled(beam, beam_figure):
    """A fold and a snap 1e-5 apart print differently (the old labels were '0.0544' twice); a
    point without room for its value is numbered, and the number is in the legend."""
    fig, ax, _ = beam_figure
    labels = [t.get_text() for t in point_labels(fig)]
    assert len(labels) == len(set(labels)), labels
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    for n in [lab for lab in labels if lab.startswith("(")]:
        assert any(row.startswith(n) for row in legend), (n, legend)
    marked = [p for p in beam.points if p.admissible and p.kind in ("fold", "branch_point")
              or p.continuation == "snap"]
    assert len(marked) >= 6 and all(len(labelled(fig, p)) == 1 for p in marked)


def test_inset_zooms_into_the_snapping(beam, beam_figure):
    fig, ax, _ = beam_figure
    (ins,) = [a for a in ax.child_axes if a.get_gid() == "zoom-inset"]
    snapping = [p for p in beam.points if p.admissible and (p.kind == "fold" or p.continuation == "snap")]
    assert len(snapping) >= 4 and all(0.050 < p.eps < 0.056 for p in snapping)
    (e0, e1), (y0, y1) = ins.get_xlim(), ins.get_ylim()
    for p in snapping:
        assert e0 < p.eps < e1 and y0 < p.x_m < y1, p
    (m0, m1), (n0, n1) = ax.get_xlim(), ax.get_ylim()
    assert (e1 - e0) < 0.1 * (m1 - m0) and (y1 - y0) < 0.25 * (n1 - n0)  # really zoomed
    # the snapping points are labelled in the inset, not (crowded) in the main axes
    in_inset = [t for t in point_labels(fig) if t.axes is ins]
    assert len(in_inset) == len(snapping) + 1  # and the slit closing between them
    assert not [t for t in point_labels(fig) if t.axes is ax and e0 < t.xy[0] < e1 and y0 < t.xy[1] < y1]


def test_inadmissible_fold_never_drawn_as_a_real_one(beam, beam_figure, truss):
    for graph, (fig, _, _) in ((beam, beam_figure), (truss, render(truss))):
        bad = [p for p in graph.points if not p.admissible and p.kind == "fold"]
        assert bad, "the scene has an inadmissible fold"
        for p in bad:
            assert drawn_at(fig, p.eps, p.x_m, REAL_MARKERS) == []
            assert drawn_at(fig, p.eps, p.x_m, {"x"}), "drawn, as a cross"
            assert labelled(fig, p) == []
    fig, _, _ = render(truss, show_inadmissible=False)
    assert drawn_at(fig, bad[0].eps, bad[0].x_m, REAL_MARKERS | {"x"}) == []


def test_zero_branches_visible(beam, beam_figure):
    """The antisymmetric branches from the second branch point have x_m = 0, as the straight state:
    each is drawn apart from the others and inside the axes, off the spines."""
    _, ax, r = beam_figure
    bp2 = max(p.eps for p in beam.points if p.kind == "branch_point")
    eps = 0.5 * (bp2 + max(max(b.eps) for b in beam.branches))
    flat = [b for b in beam.branches if np.all(np.abs(b.x_m) <= 1e-9) and min(b.eps) < eps < max(b.eps)]
    assert len(flat) == 3  # the straight state and the two antisymmetric branches
    ys = []
    for ln in ax.get_lines():
        xy = ln.get_xydata()
        if len(xy) > 1 and np.all(np.abs(xy[:, 1]) <= 1e-9) and xy[:, 0].min() < eps < xy[:, 0].max():
            ys.append(ln.get_transform().transform([(eps, 0.0)])[0, 1])
    ys = sorted(ys)
    assert len(ys) == 3 and min(np.diff(ys)) >= 3.0, ys  # three lines, >= 3 pixels apart
    frame = ax.get_window_extent(r)
    assert frame.y0 + 5 < ys[0] and ys[-1] < frame.y1 - 5


def test_truss_plain_diagram(truss):
    """Two events far apart: no inset, both labelled, nothing overlapping."""
    fig, ax, r = render(truss)
    assert ax.child_axes == []
    assert sorted(t.get_text() for t in point_labels(fig)) == ["0.0506", "0.0585"]
    assert overlapping(fig, r) == [] and outside(fig, r) == []


def test_deterministic(beam, beam_figure):
    fig, _, r = beam_figure
    again, _, r2 = render(beam)
    key = lambda f, rr: [(t.get_text(), tuple(np.round(t.get_window_extent(rr).extents, 3)))  # noqa: E731
                         for t in texts(f)]
    assert key(fig, r) == key(again, r2)
