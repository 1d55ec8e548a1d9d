"""What each way of acting on a selection does (paper Table 1's variants).

One definition per variant: does it add the drift penalty to the objective,
does it seed the archive with the selection? The session, the CLI and the
experiments read these; a new variant is one :func:`register` call (see
docs/design.md, "Where to extend").
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Variant", "get", "names", "penalising", "register"]


@dataclass(frozen=True)
class Variant:
    """A selection variant.

    Attributes:
        name: its name (``--variant NAME``).
        penalizes: the drift penalty f·(1 ± w_p·drift) steers the search.
        seeds: the archive is replaced by the selected elites.
        description: one line for the help texts.
    """

    name: str
    penalizes: bool
    seeds: bool
    description: str


_VARIANTS: dict[str, Variant] = {}


def register(variant: Variant, *, replace: bool = False) -> Variant:
    """Add a variant (``replace=True`` to redefine one)."""
    if not isinstance(variant, Variant):
        raise TypeError(f"expected a Variant, got {type(variant).__name__}")
    if variant.name in _VARIANTS and not replace:
        raise ValueError(f"variant {variant.name!r} exists already (pass replace=True)")
    _VARIANTS[variant.name] = variant
    return variant


def get(name: str) -> Variant:
    """The variant called ``name``; ValueError names the known ones."""
    try:
        return _VARIANTS[name]
    except (KeyError, TypeError):
        raise ValueError(f"variant must be one of {names()}, got {name!r}") from None


def names() -> tuple[str, ...]:
    """The variants' names, in registration order."""
    return tuple(_VARIANTS)


def penalising() -> tuple[str, ...]:
    """Names of the variants that add the drift penalty."""
    return tuple(v.name for v in _VARIANTS.values() if v.penalizes)


register(Variant("none", penalizes=False, seeds=False, description="record the selection only (baseline)"))
register(Variant("udhm", penalizes=True, seeds=False, description="drift penalty from the selection model"))
register(Variant("seeding", penalizes=False, seeds=True, description="continue from the selected elites only"))
register(Variant("combined", penalizes=True, seeds=True, description="drift penalty and seeding"))
