"""Procedural clean meshes (:mod:`hypermd.data.synthetic`): training data without downloads."""

from __future__ import annotations

import numpy as np

from . import MeshSample


class SyntheticSource:
    """Procedural clean meshes from :func:`hypermd.data.synthetic.generate_shape`.

    Parameters
    ----------
    n_shapes
        Number of meshes (shape indices 0 .. n_shapes - 1).
    seed, min_faces, max_faces
        Passed to the generator.
    irregular
        0 (the generator's near-uniform meshes) or the ``share`` in (0, 1] of
        :func:`hypermd.data.synthetic.irregular.flip_edges`: every shape's
        nearly flat edges flipped at random (rng ``[seed, index, 2]``), its name
        ending in ``_irregular``.
    grading
        0 (sizes as generated) or the ``finest`` in (0, 1] of
        :func:`hypermd.data.synthetic.irregular.grade`: every shape refined
        towards three random centres (rng ``[seed, index, 4]``) before any
        flips, its name ending in ``_graded``; the face count grows (about 2x
        at 0.35), so the face range is the shape's before grading.
    train_only
        Never hold these meshes out for validation (:func:`holdable`): extra
        training data that leaves a mixed source's validation split as it was.
    """

    def __init__(
        self,
        n_shapes: int = 16,
        seed: int = 0,
        min_faces: int = 5000,
        max_faces: int = 30000,
        irregular: float = 0.0,
        grading: float = 0.0,
        train_only: bool = False,
    ) -> None:
        if n_shapes < 1:
            raise ValueError(f"n_shapes must be >= 1, got {n_shapes}")
        if not 0.0 <= irregular <= 1.0:
            raise ValueError(f"irregular must lie in [0, 1] (0: no flips), got {irregular}")
        self.n_shapes = int(n_shapes)
        self.seed = int(seed)
        self.min_faces = int(min_faces)
        self.max_faces = int(max_faces)
        if not 0.0 <= grading <= 1.0:
            raise ValueError(f"grading must lie in [0, 1] (0: sizes as generated), got {grading}")
        self.irregular = float(irregular)
        self.grading = float(grading)
        self.train_only = bool(train_only)

    def __repr__(self) -> str:
        extra = f", irregular={self.irregular}" if self.irregular else ""
        extra += f", grading={self.grading}" if self.grading else ""
        extra += ", train_only=True" if self.train_only else ""
        return (
            f"SyntheticSource(n_shapes={self.n_shapes}, seed={self.seed}, "
            f"min_faces={self.min_faces}, max_faces={self.max_faces}{extra})"
        )

    def fingerprint(self) -> dict:
        from .. import synthetic
        from ..synthetic.irregular import IRREGULAR_VERSION

        key = {
            "kind": "synthetic",
            "generator": synthetic.GENERATOR_VERSION,
            "n_shapes": self.n_shapes,
            "seed": self.seed,
            "faces": [self.min_faces, self.max_faces],
        }
        if self.irregular:  # absent at 0: the caches of regular sources keep their keys
            key["irregular"] = {"share": self.irregular, "version": IRREGULAR_VERSION}
        if self.grading:
            key["grading"] = {"finest": self.grading, "version": IRREGULAR_VERSION}
        return key  # train_only is not in it: it changes the split, not the meshes

    def __len__(self) -> int:
        return self.n_shapes

    def describe(self, index: int) -> str:
        extra = f", graded to {self.grading} of its edge length" if self.grading else ""
        extra += f", edges flipped at share {self.irregular}" if self.irregular else ""
        return f"synthetic shape {index} (seed {self.seed}{extra})"

    def holdable(self, index: int) -> bool:
        """Whether mesh ``index`` may be drawn for validation (not when ``train_only``)."""
        return not self.train_only

    def load(self, index: int) -> MeshSample:
        from .. import synthetic
        from ..synthetic.irregular import flip_edges, grade

        name, vertices, faces = synthetic.generate_shape(index, self.seed, self.min_faces, self.max_faces)
        if self.grading:
            vertices, faces = grade(vertices, faces, np.random.default_rng([self.seed, index, 4]), finest=self.grading)
            name += "_graded"
        if self.irregular:
            faces = flip_edges(vertices, faces, np.random.default_rng([self.seed, index, 2]), share=self.irregular)
            name += "_irregular"
        return MeshSample(name, np.asarray(vertices, np.float64), np.asarray(faces, np.int64))
