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
    """

    def __init__(self, n_shapes: int = 16, seed: int = 0, min_faces: int = 5000, max_faces: int = 30000) -> None:
        if n_shapes < 1:
            raise ValueError(f"n_shapes must be >= 1, got {n_shapes}")
        self.n_shapes = int(n_shapes)
        self.seed = int(seed)
        self.min_faces = int(min_faces)
        self.max_faces = int(max_faces)

    def __repr__(self) -> str:
        return (
            f"SyntheticSource(n_shapes={self.n_shapes}, seed={self.seed}, "
            f"min_faces={self.min_faces}, max_faces={self.max_faces})"
        )

    def fingerprint(self) -> dict:
        from .. import synthetic

        return {
            "kind": "synthetic",
            "generator": synthetic.GENERATOR_VERSION,
            "n_shapes": self.n_shapes,
            "seed": self.seed,
            "faces": [self.min_faces, self.max_faces],
        }

    def __len__(self) -> int:
        return self.n_shapes

    def describe(self, index: int) -> str:
        return f"synthetic shape {index} (seed {self.seed})"

    def load(self, index: int) -> MeshSample:
        from .. import synthetic

        name, vertices, faces = synthetic.generate_shape(index, self.seed, self.min_faces, self.max_faces)
        return MeshSample(name, np.asarray(vertices, np.float64), np.asarray(faces, np.int64))
