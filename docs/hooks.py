"""mkdocs hook: the docstrings in src/ use reST cross-reference roles
(:class:`Scenario`, :func:`~ccmpc.sim.run.measure`), which Markdown renders as the
role's name followed by code. This shows them as the code alone, shortened to the last
dotted component where the role writes ``~`` (as Sphinx would)."""

from __future__ import annotations

import re

_ROLE = re.compile(r":(?:class|func|meth|attr|mod|data|exc|obj):<code>(~?)([^<]*)</code>")


def _code(match: re.Match) -> str:
    tilde, target = match.groups()
    return f"<code>{target.rsplit('.', 1)[-1] if tilde else target}</code>"


def on_page_content(html: str, **kwargs) -> str:
    """The page's HTML with the roles' names dropped."""
    return _ROLE.sub(_code, html)
