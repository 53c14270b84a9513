"""Several mesh sources trained on as one (e.g. the shared real meshes plus the procedural ones)."""

from __future__ import annotations

from collections.abc import Sequence

from . import MeshSample, MeshSource


class MixedSource:
    """The meshes of ``sources``, in order: first all of ``sources[0]``, then ``sources[1]``, ...

    Parameters
    ----------
    sources
        Two or more sources. Mesh names must be unique across them: the name
        seeds each mesh's synthetic noise and names it in the cache report.

    Raises
    ------
    ValueError
        Fewer than two sources.
    """

    def __init__(self, sources: Sequence[MeshSource]) -> None:
        self.sources = list(sources)
        if len(self.sources) < 2:
            raise ValueError(f"a MixedSource needs at least two sources, got {len(self.sources)}")

    def __repr__(self) -> str:
        return f"MixedSource({self.sources!r})"

    def fingerprint(self) -> dict:
        return {"kind": "mixed", "parts": [s.fingerprint() for s in self.sources]}

    def __len__(self) -> int:
        return sum(len(s) for s in self.sources)

    def _locate(self, index: int) -> tuple[MeshSource, int]:
        if not 0 <= index < len(self):
            raise IndexError(f"mesh index {index} outside [0, {len(self)})")
        for source in self.sources:
            if index < len(source):
                return source, index
            index -= len(source)
        raise AssertionError("unreachable")

    def describe(self, index: int) -> str:
        source, local = self._locate(index)
        return source.describe(local)

    def holdable(self, index: int) -> bool:
        """Whether mesh ``index`` may be drawn for validation: its part's :func:`~hypermd.data.sources.holdable`."""
        from . import holdable

        source, local = self._locate(index)
        return holdable(source, local)

    def load(self, index: int) -> MeshSample:
        source, local = self._locate(index)
        return source.load(local)
