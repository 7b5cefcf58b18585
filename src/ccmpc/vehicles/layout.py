"""Named layouts of flat vectors: blocks with units, offsets computed once.

A :class:`NamedLayout` is an ordered list of :class:`Block` s (a name, its
components' symbol names and a unit). It turns a block name into a slice of the
flat vector, creates the SymPy symbols of the vector from the same declaration
and packs values by name, so that no offset is written anywhere else. Vehicle
models declare their state and input vectors with it, and the formation OCP
declares its run-time parameters with it (do-mpc's and acados' named
per-stage parameters are the references).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from ccmpc.errors import ProblemDefinitionError

__all__ = ["Block", "NamedLayout"]


@dataclass(frozen=True)
class Block:
    """A named block of a flat vector.

    Attributes:
        name: the block's name (``"position"``).
        components: the symbol name of each entry (``("px", "py", "pz")``).
        unit: unit of the entries (``"m"``).
        doc: one line on what it is.
    """

    name: str
    components: tuple[str, ...]
    unit: str = ""
    doc: str = ""

    @property
    def size(self) -> int:
        return len(self.components)


@dataclass(frozen=True)
class NamedLayout:
    """An ordered set of named blocks: the single source of every offset."""

    blocks: tuple[Block, ...]
    _slices: dict[str, slice] = field(init=False, repr=False, compare=False, hash=False)
    _size: int = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        slices: dict[str, slice] = {}
        start = 0
        for block in self.blocks:
            if block.name in slices:
                raise ProblemDefinitionError(f"block {block.name!r} is declared twice")
            slices[block.name] = slice(start, start + block.size)
            start += block.size
        object.__setattr__(self, "_slices", slices)
        # once: a slotted formation layout has 40-90 blocks, and its size is asked
        # for every control step (15 us each as a sum)
        object.__setattr__(self, "_size", start)

    @classmethod
    def of(cls, *blocks: Block) -> NamedLayout:
        return cls(tuple(blocks))

    @property
    def size(self) -> int:
        return self._size

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(b.name for b in self.blocks)

    def __contains__(self, name: object) -> bool:
        return name in self._slices

    def block(self, name: str) -> Block:
        return self.blocks[self.names.index(self._check(name))]

    def slice(self, name: str) -> slice:
        """The slice of block ``name`` in the flat vector."""
        return self._slices[self._check(name)]

    def index(self, name: str, component: int = 0) -> int:
        """Flat index of entry ``component`` of block ``name``."""
        s = self.slice(name)
        if not 0 <= component < s.stop - s.start:
            raise ProblemDefinitionError(f"block {name!r} has no component {component}")
        return s.start + component

    def indices(self, name: str) -> list[int]:
        s = self.slice(name)
        return list(range(s.start, s.stop))

    def symbols(self) -> tuple[sp.Symbol, ...]:
        """The SymPy symbols of the flat vector, named by the blocks' components."""
        return tuple(sp.Symbol(c) for b in self.blocks for c in b.components)

    def split(self, vector: Sequence[sp.Expr]) -> dict[str, sp.Matrix]:
        """Block name -> column matrix of ``vector``'s entries (symbolic views)."""
        return {name: sp.Matrix(list(vector[s])) for name, s in self._slices.items()}

    def pack(self, values: Mapping[str, object], out: np.ndarray | None = None) -> np.ndarray:
        """Flat vector from block values (every block must be given)."""
        missing = [n for n in self.names if n not in values]
        if missing:
            raise ProblemDefinitionError(f"no value for block(s) {', '.join(missing)}")
        vector = np.empty(self.size) if out is None else out
        for name, s in self._slices.items():
            vector[s] = np.asarray(values[name], dtype=float).reshape(-1)
        return vector

    def _check(self, name: str) -> str:
        if name not in self._slices:
            raise ProblemDefinitionError(
                f"no block {name!r}; the layout has {', '.join(self._slices)}"
            )
        return name
