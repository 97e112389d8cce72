"""Matplotlib's JavaScript animations made to play from the built book with no network.

``FuncAnimation.to_jshtml`` embeds the frames as images and writes the player (a slider and
buttons) in HTML and JavaScript, but it takes the buttons' icons from a font on a public CDN, and
it names the player with a random id. :func:`offline_jshtml` drops the CDN stylesheet, writes the
icons as plain characters, and derives the id from the animation's frames, so that the page needs
nothing from outside the build and the same frames give the same HTML.
"""
from __future__ import annotations

import hashlib
import re

__all__ = ["offline_jshtml", "ICONS"]

#: The characters that stand in for the player's Font Awesome icons.
ICONS = {
    "fa fa-minus": "−", "fa fa-plus": "+", "fa fa-fast-backward": "⏮", "fa fa-fast-forward": "⏭",
    "fa fa-step-backward": "◀|", "fa fa-step-forward": "|▶", "fa fa-play fa-flip-horizontal": "◀",
    "fa fa-pause": "⏸", "fa fa-play": "▶", "fa fa-repeat": "⟳", "fa fa-sign-in": "⇥", "fa fa-stop": "■",
}


def offline_jshtml(html: str) -> str:
    """``html`` of ``to_jshtml()`` with no network resource, plain-character icons and a stable id.

    Examples
    --------
    >>> page = ('<link rel="stylesheet"\\nhref="https://maxcdn.bootstrapcdn.com/x.css">'
    ...         '<button onclick="anim0123abcd.play_animation()"><i class="fa fa-play"></i></button>')
    >>> offline_jshtml(page).startswith('<button onclick="anim')
    True
    >>> "https://" in offline_jshtml(page), "▶" in offline_jshtml(page)
    (False, True)
    """
    html = re.sub(r'<link rel="stylesheet"\s+href="https?://[^"]*"\s*/?>', "", html)

    def icon(match):
        glyph = ICONS.get(match.group(1))
        if glyph is None:
            raise ValueError(f"no plain character for the player icon {match.group(1)!r}; add it to ICONS.")
        return f'<span aria-hidden="true">{glyph}</span>'

    html = re.sub(r'<i class="([^"]+)"></i>', icon, html)
    if re.search(r"https?://", html):
        raise ValueError("the animation's HTML still refers to a network resource.")
    for token in set(re.findall(r"\banim([0-9a-f]{8,})", html)):
        stable = hashlib.sha256(html.replace(token, "").encode()).hexdigest()[:len(token)]
        html = html.replace(token, stable)
    return html
