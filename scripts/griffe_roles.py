"""A griffe extension for the docs site: Sphinx roles in forehand's docstrings as code.

The docstrings cross-reference in reStructuredText (``:func:`solve```, ``:class:`~a.b.C```),
which Markdown would show as raw text; this turns each role into inline code, its target's
last part when the target starts with ``~`` as Sphinx does. mkdocs.yml loads it for
mkdocstrings' Python handler; the sources are not changed.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:func|meth|class|attr|mod|data|obj|exc|const):`(~?)([^`]+)`")


def plain(text: str) -> str:
    """``:role:`target``` -> ```target```; ``:role:`~a.b.c``` -> ```c```."""
    return ROLE.sub(lambda m: f"`{m.group(2).rsplit('.', 1)[-1] if m.group(1) else m.group(2)}`", text)


class SphinxRolesAsCode(griffe.Extension):
    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = plain(obj.docstring.value)
