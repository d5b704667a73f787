"""The texts a rendered matplotlib figure (or one of its axes) actually draws, for the label tests."""

from matplotlib.axes import Axes
from matplotlib.text import Text


def drawn_texts(artist):
    """Every visible, non-empty text under ``artist`` (a figure or an axes), without the tick
    labels that lie beyond their axis' view (matplotlib keeps those but does not draw them)."""
    hidden = set()
    for a in artist.findobj(Axes):
        for axis in (a.xaxis, a.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                if not lo - 1e-9 * (hi - lo) <= tick.get_loc() <= hi + 1e-9 * (hi - lo):
                    hidden |= {id(tick.label1), id(tick.label2)}
    return [t for t in artist.findobj(Text) if id(t) not in hidden and t.get_visible() and t.get_text().strip()]
