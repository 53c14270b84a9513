"""The inference engine: learned models and classical baselines behind one denoiser protocol.

A :class:`Denoiser` turns noisy vertices into denoised ones for fixed faces.
:func:`hypermd.zoo.resolve` builds one from anything a user may name (a zoo
name, a model file, a checkpoint, a baseline name, a loaded net), and
:func:`hypermd.denoise.denoise` is the API over it.

A learned model (:class:`LearnedDenoiser`) runs its :class:`Schedule`:

1. ``iterations`` network iterations (paper section 3.4; GCN-Denoiser and
   Hyper-MD alike). Each: for Hyper-MD variants the filtered agent of the
   *current* mesh gives every facet its alpha^n, alpha^g and Table 1 category;
   every facet's patch is extracted by the one pipeline training used
   (:class:`hypermd.data.facets.FacetContext`), in chunks of bounded memory;
   the net predicts every normal in its patch frame, which is rotated back to
   the mesh frame (:meth:`~hypermd.data.patches.PatchBatch.to_world`); the
   vertices follow the predicted normals by ``vertex_iterations`` steps of eq. 5.
   With ``views`` > 1 each facet's prediction is the normalized mean over its
   patch seen in frames turned about the frame's normal axis
   (:func:`~hypermd.data.patches.spin_features`; off by default).
2. ``refine_iterations`` steps of guided refinement (GCN-Denoiser's recipe,
   ``shared/REFERENCE.md`` "Denoising"): a joint bilateral filter of the
   current face normals whose range weight compares the *network's last
   predicted normals* (a fixed guidance), over the faces within
   ``refine_radius`` mean adjacent-centroid distances, range sigma
   ``refine_sigma_r``, each step ending in ``refine_vertex_iterations`` eq. 5
   updates. It is the one :class:`~hypermd.baselines.guided_normal.GuidedFiltering`
   loop that GNF runs with its own guidance. The network removes the noise;
   the filter removes the low residual mottle it leaves on flat regions
   without crossing the edges the network has recovered. With
   ``refine_flat_angle`` > 0 each facet is filtered only by its
   piecewise-flat share (:func:`flat_share`): flat regions and sharp edges
   fully, smoothly curved surfaces less (off by default). With
   ``refine_light_ratio`` > 0 an input whose :func:`noise_ratio` (the
   network's normal change over its prediction's bend between neighbours)
   lies below it gets only ``refine_light_iterations`` steps: on detailed
   organic surfaces at low noise the long filter flattens detail (off by
   default). With ``refine_trend_sigma`` > 0 the range weight compares the
   guidance with its local linear trend (curved regions filtered as flat
   ones; off by default and in every zoo entry: it flattens organic detail,
   ``docs/error_classes.md``). :func:`guided_refinement` is this stage as a denoise runs it,
   for scripts that run the network iterations themselves
   (:meth:`LearnedDenoiser.network_steps`); :func:`refine` is its steps alone.

Every connectivity-only structure (rings, patch topology, edge adjacency,
vertex updater, refinement neighbourhood) is built once per mesh. The mesh is
normalized (bounding-box diagonal 1, centred) while it is worked on and mapped
back at the end, so the output keeps the input's scale and position; vertex and
face order are untouched. A facet whose patch has fewer than
:data:`MIN_PATCH_NODES` real facets (an isolated triangle, a sliver strip)
keeps its current normal, as GCN-Denoiser does for invalid patches.
"""

from __future__ import annotations

from .denoisers import BaselineDenoiser, Callback, Denoiser, LearnedDenoiser, flat_share, guided_refinement, noise_ratio, refine
from .network import MIN_PATCH_NODES, NetworkNormals, NetworkSteps
from .route import NoiseRoute
from .schedule import BATCH_SIZES, DenoiseReport, Schedule, default_batch_size, pick_device

__all__ = [
    "BATCH_SIZES",
    "MIN_PATCH_NODES",
    "BaselineDenoiser",
    "Callback",
    "DenoiseReport",
    "Denoiser",
    "LearnedDenoiser",
    "NetworkNormals",
    "NetworkSteps",
    "NoiseRoute",
    "Schedule",
    "default_batch_size",
    "flat_share",
    "guided_refinement",
    "noise_ratio",
    "pick_device",
    "refine",
]
