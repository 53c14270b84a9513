"""Procedural clean training meshes, CAD-like and organic, deterministic by ``(index, seed)`` (and face range).

Even indices give CAD-like shapes, odd indices organic ones; within a kind
the families take turns (``index // 2`` cycles through :data:`CAD_FAMILIES`
or :data:`ORGANIC_FAMILIES`), and every size, proportion and feature is drawn
from ``np.random.default_rng([seed, index])``.

Meshing: the shapes are not built coarse and then remeshed (refining a
boolean result by edge splitting, as manifold3d's ``refine_to_length`` does,
keeps its slivers, and a feature-preserving isotropic remesher is a project of
its own); each surface is sampled directly at one target edge length ``h``,
so features stay exact and triangles are near-uniform by construction.

Modules:

* :mod:`.planar`: 2-D outlines and the triangulation of the regions they bound;
* :mod:`.surfaces`: extrusions (walls and caps), revolutions and tubes at spacing ``h``;
* :mod:`.cad`, :mod:`.organic`: the families, each a recipe drawn from a random generator;
* :mod:`.creased`: curved-and-creased families for held-out checks only (never training shapes);
* :mod:`.checks`: the validity check every mesh passes;
* :mod:`.generate`: sizing to the face range, placement, and the entry points.
"""

from .cad import CAD_FAMILIES
from .creased import CREASED_FAMILIES
from .generate import GENERATOR_VERSION, generate_creased_shape, generate_shape, generate_shapes
from .organic import ORGANIC_FAMILIES, ORGANIC_MAX_DIHEDRAL

__all__ = [
    "CAD_FAMILIES",
    "CREASED_FAMILIES",
    "GENERATOR_VERSION",
    "ORGANIC_FAMILIES",
    "ORGANIC_MAX_DIHEDRAL",
    "generate_creased_shape",
    "generate_shape",
    "generate_shapes",
]
