"""The transitions panel of transitions.png as drawn: rendered with Agg at the pipeline's 150 dpi,
every text's window extent measured. The beam (s = 0.6, a cheap 30-segment grid) has seven
transitions, five of them in eps 0.045-0.055, with a one-strain-wide artefact state among
them: no text of the panel may overlap another or a state's box, all stay inside the axes,
and every transition carries its strain next to its arrow or a number with a legend row
"(n) from -> to, drive, eps". The snapping truss checks the protocol-choice star."""

import re

import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import same_color
from matplotlib.text import Annotation

from drawn_texts import drawn_texts
from slitcont.hysteron_plot import DRIVE_STYLES, _levels, transitions_figure
from slitcont.pipeline import analyse
from slitcont.scene import load_scene


def result_of(path, *overrides):
    return analyse(load_scene(path, list(overrides)), "full")


def render(tg, graph=None, dpi=150):
    """As the pipeline draws transitions.png; returns the figure, the panel's axes, the renderer."""
    fig = transitions_figure(tg, graph=graph, title="states and transitions")
    FigureCanvasAgg(fig)
    fig.set_dpi(dpi)
    fig.canvas.draw()
    panel = [a for a in fig.axes if a.get_ylabel() == "stable state"]
    assert len(panel) == 1
    return fig, panel[0], fig.canvas.get_renderer()


def panel_texts(ax):
    """Every text the panel draws (its legend's too; tick labels beyond the view are not drawn)."""
    return drawn_texts(ax)


def state_boxes(ax):
    """The states' names: the annotations drawn with a box."""
    return [t for t in panel_texts(ax) if isinstance(t, Annotation) and t.get_bbox_patch() is not None]


def transition_labels(ax):
    return [t for t in panel_texts(ax) if isinstance(t, Annotation) and t.get_bbox_patch() is None]


def box_extent(t, renderer):
    """The box drawn around a state's name (updated when the figure was drawn)."""
    return t.get_bbox_patch().get_window_extent(renderer)


def cross(a, b, tol=0.5):
    return min(a.x1, b.x1) - max(a.x0, b.x0) > tol and min(a.y1, b.y1) - max(a.y0, b.y0) > tol


def overlapping(ax, renderer):
    ts = panel_texts(ax)
    boxes = [t.get_window_extent(renderer) for t in ts]
    return [(ts[i].get_text(), ts[j].get_text()) for i in range(len(ts)) for j in range(i + 1, len(ts))
            if cross(boxes[i], boxes[j])]


def on_state_boxes(ax, renderer):
    """(text, state name) for each text that overlaps another state's box."""
    out = []
    for b in state_boxes(ax):
        e = box_extent(b, renderer)
        out += [(t.get_text(), b.get_text()) for t in panel_texts(ax)
                if t is not b and cross(t.get_window_extent(renderer), e)]
    return out


def on_arrows(ax, renderer):
    """Texts of the panel drawn across an arrow (its shaft and head)."""
    arrows = [a.arrow_patch.get_window_extent(renderer) for a in ax.texts
              if isinstance(a, Annotation) and not a.get_text() and a.arrow_patch is not None]
    assert arrows
    return [t.get_text() for t in transition_labels(ax) + state_boxes(ax) for e in arrows
            if cross(t.get_window_extent(renderer), e)]


def outside_axes(ax, renderer, tol=0.5):
    f = ax.get_window_extent(renderer)
    out = [(t.get_text(), t.get_window_extent(renderer)) for t in transition_labels(ax)]
    out += [(t.get_text(), box_extent(t, renderer)) for t in state_boxes(ax)]
    return [s for s, b in out if b.x0 < f.x0 - tol or b.y0 < f.y0 - tol or b.x1 > f.x1 + tol or b.y1 > f.y1 + tol]


def labels_of(tg, ax):
    """Each transition's label: the one annotation anchored at its arrow (the middle between the
    two levels, at its strain up to the arrow's shift, in its drive's colour) whose text is its
    strain or a number."""
    lv, span = _levels(tg), tg.eps_range[1] - tg.eps_range[0]
    labels = transition_labels(ax)
    out = {}
    for i, t in enumerate(tg.transitions):
        mid = 0.5 * (lv[t.source] + lv[t.target])
        star = "\\*" if t.protocol_choice else ""
        strain = [f"{t.eps:.{d}f}" for d in range(4, 8)]
        out[i] = [a for a in labels if abs(a.xy[1] - mid) < 1e-12 and abs(a.xy[0] - t.eps) < 0.02 * span
                  and same_color(a.get_color(), DRIVE_STYLES[t.drive]["color"])
                  and (re.fullmatch(r"\(\d+\)", a.get_text()) or
                       any(re.fullmatch(re.escape(s) + star, a.get_text()) for s in strain))]
    return out


@pytest.fixture(scope="module")
def beam():
    res = result_of("models/beam_s06.toml", "model.segments=30")
    return res.transitions, res.graph


@pytest.fixture(scope="module")
def beam_figure(beam):
    return render(*beam)


@pytest.fixture(scope="module")
def truss():
    return result_of("models/truss_snapping.toml").transitions


@pytest.fixture(scope="module")
def truss_figure(truss):
    return render(truss)


def test_the_scene_is_crowded(beam):
    """The case the panel has to solve: many transitions close together, an artefact sliver."""
    tg, _ = beam
    crowded = [t for t in tg.transitions if 0.045 < t.eps < 0.056]
    assert len(crowded) >= 5 and any(s.artefact for s in tg.states)


@pytest.mark.parametrize("which", ["beam", "truss"])
def test_no_text_overlaps_a_text_or_a_state_box(which, beam_figure, truss_figure):
    _, ax, r = beam_figure if which == "beam" else truss_figure
    assert len(transition_labels(ax)) >= 4 and len(state_boxes(ax)) >= 4
    assert overlapping(ax, r) == []
    assert on_state_boxes(ax, r) == []


@pytest.mark.parametrize("which", ["beam", "truss"])
def test_no_label_on_an_arrow(which, beam_figure, truss_figure):
    _, ax, r = beam_figure if which == "beam" else truss_figure
    assert on_arrows(ax, r) == []


@pytest.mark.parametrize("which", ["beam", "truss"])
def test_labels_and_boxes_inside_the_axes(which, beam_figure, truss_figure):
    _, ax, r = beam_figure if which == "beam" else truss_figure
    assert outside_axes(ax, r) == []


@pytest.mark.parametrize("which", ["beam", "truss"])
def test_every_transition_labelled(which, beam, beam_figure, truss, truss_figure):
    tg = beam[0] if which == "beam" else truss
    _, ax, _ = beam_figure if which == "beam" else truss_figure
    found = labels_of(tg, ax)
    assert all(len(v) == 1 for v in found.values()), {i: [a.get_text() for a in v] for i, v in found.items()}
    assert len({id(v[0]) for v in found.values()}) == len(tg.transitions) == len(transition_labels(ax))
    names = {s.id: s.label for s in tg.states}
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    for i, (a,) in found.items():
        if a.get_text().startswith("("):  # a number: its row names the transition and its strain
            t = tg.transitions[i]
            row = [s for s in legend if s.startswith(a.get_text() + " ")]
            assert len(row) == 1, (a.get_text(), legend)
            assert f"{names[t.source]} \u2192 {names[t.target]}, {t.drive}," in row[0]
            assert f"{t.eps:.4f}"[:6] in row[0]
    if which == "truss":
        assert any(a.get_text().endswith("*") for v in found.values() for a in v)


def test_placement_deterministic(beam, beam_figure):
    fig, ax, r = beam_figure
    _, ax2, r2 = render(*beam)

    def same(a, ra, b, rb):  # the same texts at the same places (to 0.01 pixel)
        ta, tb = panel_texts(a), panel_texts(b)
        assert [t.get_text() for t in ta] == [t.get_text() for t in tb]
        for t, u in zip(ta, tb):
            ea, eb = t.get_window_extent(ra).extents, u.get_window_extent(rb).extents
            assert max(abs(x - y) for x, y in zip(ea, eb)) < 0.01, (t.get_text(), ea, eb)

    same(ax, r, ax2, r2)
    fig.canvas.draw()  # and drawn once more (savefig draws again): nothing moves
    same(ax, fig.canvas.get_renderer(), ax2, r2)
