"""A Griffe extension that renders the docstrings' Sphinx roles as links.

udqd's docstrings name other objects in Sphinx's roles
(``:class:`~udqd.users.Mask```, ``:func:`select_and_continue```), which read
well in ``help()`` and in editors. mkdocstrings links with autorefs instead,
so this extension rewrites each role, once the package is loaded, into an
optional autoref to the object's full path: a link where the API reference
documents the object, its name in code type where it does not (an object
outside the curated pages is no error). ``~`` shows the last name only, as
in Sphinx.
"""

from __future__ import annotations

import html
import re

import griffe

ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|data|attr|exc|obj|const):`(~?)([^`<>]+?)`")


def _target(obj, name: str) -> str:
    """The full path that ``name`` means in ``obj``'s docstring."""
    if name.startswith("."):  # relative to the package, as in an import
        pkg = obj.module
        base = pkg.path if pkg.is_package else (pkg.parent.path if pkg.parent else pkg.path)
        dots = len(name) - len(name.lstrip("."))
        parts = base.split(".")
        return ".".join(parts[: len(parts) - dots + 1] + [name.lstrip(".")])
    if name.split(".")[0] in ("udqd", "numpy", "pandas", "ribs"):
        return name
    scope = obj
    while scope is not None:  # the nearest scope that knows the first name
        try:
            first, _, rest = name.partition(".")
            found = scope.resolve(first)
            return found + ("." + rest if rest else "")
        except (griffe.NameResolutionError, AttributeError):
            scope = scope.parent
    return name


def _rewrite(obj) -> None:
    doc = obj.docstring
    if doc is None or ":" not in doc.value:
        return

    def link(m):
        short, name = m.group(1), m.group(2).strip()
        title = name.rsplit(".", 1)[-1] if short else name
        return (f'<autoref identifier="{html.escape(_target(obj, name))}" optional>'
                f"<code>{html.escape(title)}</code></autoref>")

    doc.value = ROLE.sub(link, doc.value)


class SphinxRoles(griffe.Extension):
    """Rewrites ``:class:`...``` and its kin into optional autorefs."""

    def on_package(self, *, pkg, **kwargs) -> None:
        seen = set()

        def walk(obj):
            if obj.is_alias or id(obj) in seen:
                return
            seen.add(id(obj))
            _rewrite(obj)
            for member in obj.members.values():
                walk(member)

        walk(pkg)
