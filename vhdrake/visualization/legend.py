"""The colour legend in the Meshcat viewer: one line per role an app draws, in the control
panel ("Open Controls"), e.g. ``■ blue boxes — contacts with normals (touches)`` with the
square in the colour drawn.

Drake's Meshcat has no text geometry, so each line is a control-panel button (clicking it does
nothing). The square is an HTML ``<span>`` coloured by CSS: Meshcat's control panel (dat.gui)
shows a control's name as HTML. Colours, names and meanings come from
:data:`vhdrake.visualization.colors.LEGEND`, the colours the drawing functions use. Buttons
are not part of a ``--record`` HTML file (Meshcat's ``StaticHtml`` has no controls).
"""

from __future__ import annotations

import html
from collections.abc import Iterable

from pydrake.geometry import Meshcat

from vhdrake.visualization.colors import LEGEND, LegendEntry, hex_color

__all__ = ["LEGEND_CLASS", "draw_legend", "legend_label", "legend_labels", "legend_text"]

LEGEND_CLASS = "vhdrake-legend"  # the CSS class of a legend line's swatches


def _entry(role: str) -> LegendEntry:
    if role not in LEGEND:
        raise ValueError(f"roles: unknown role {role!r}; expected some of {sorted(LEGEND)}")
    return LEGEND[role]


def legend_text(role: str) -> str:
    """The line of ``role`` as plain text: ``blue boxes — contacts with normals (touches)``."""
    entry = _entry(role)
    return f"{entry.name} — {entry.meaning}"


def legend_label(role: str) -> str:
    """The control-panel label of ``role``: a coloured square per swatch (an HTML span), then
    :func:`legend_text`."""
    entry = _entry(role)
    squares = "".join(
        f'<span class="{LEGEND_CLASS}" style="color:{hex_color(c)}">■</span>' for c in entry.colors
    )
    return f"{squares} {html.escape(legend_text(role), quote=False)}"


def legend_labels(roles: Iterable[str]) -> list[str]:
    """The labels of ``roles`` (keys of :data:`~vhdrake.visualization.colors.LEGEND`), in the
    given order, each once."""
    if isinstance(roles, str):
        raise ValueError(f"roles: expected a list of role names, got the string {roles!r}")
    return [legend_label(r) for r in dict.fromkeys(roles)]


def draw_legend(meshcat: Meshcat, roles: Iterable[str]) -> list[str]:
    """Show the legend of ``roles`` (what the app draws) in ``meshcat``'s control panel, one
    button per role, and return their labels (:func:`legend_labels`). Call it once per app;
    calling it again keeps one line per role.

    Raises:
        ValueError: a role is not in :data:`~vhdrake.visualization.colors.LEGEND`.
    """
    labels = legend_labels(roles)
    for label in labels:
        meshcat.AddButton(label)
    return labels
