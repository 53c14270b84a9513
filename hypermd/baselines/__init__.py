"""Classical mesh denoisers behind one registry: ``create_baseline(name, **params)(vertices, faces)``.

Each method is one module that registers itself with ``@register_baseline``
(its paper and parameters are in that module's docstring); importing this
package imports them all. ``list_baselines()`` names what is registered, and
``python -m hypermd.denoise --list`` prints it; the ``meshlab_*`` filters
register only when pymeshlab is installed (the ``[baselines]`` extra).
"""

from . import bilateral_mesh, bilateral_normal, guided_normal, l0, smoothers  # noqa: F401  (registration)
from .registry import MAX_GRID, Baseline, core_baselines, create_baseline, list_baselines, register_baseline

__all__ = ["MAX_GRID", "Baseline", "core_baselines", "create_baseline", "list_baselines", "register_baseline"]
