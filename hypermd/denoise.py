"""Denoise a mesh with a learned model (or a classical baseline): ``denoise(mesh, model)``.

Command line::

    python -m hypermd.denoise INPUT -o OUTPUT [--model NAME|FILE] [--iterations N] [--refine-iterations K] [--cascade] [--device D]

``--model`` takes a zoo name (``python -m hypermd.denoise --list``), an exported
model file (``model.pt`` of a ``fit`` run), a stage checkpoint (``.ckpt``) or a
classical baseline (``python -m hypermd.denoise --list`` names them all); the
default is the zoo's best model. What a learned model does (network
iterations, then guided refinement) is described in :mod:`hypermd.inference`;
its schedule is stored with it and every part can be overridden here.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import torch
import trimesh

from .geometry import check_mesh
from .inference import DenoiseReport, NoiseRoute, Schedule
from .inference.route import DEFAULT_BELOW, check_below
from .inference.schedule import MAX_VIEWS

__all__ = ["DenoiseReport", "denoise", "main"]


def _split_mesh(mesh: Any) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(mesh, trimesh.Trimesh):
        return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    if isinstance(mesh, (tuple, list)) and len(mesh) == 2:
        return np.asarray(mesh[0], dtype=np.float64), np.asarray(mesh[1], dtype=np.int64)
    raise TypeError(f"mesh must be a trimesh.Trimesh or a (vertices, faces) pair, got {type(mesh).__name__}")


def denoise(
    mesh: Any,
    model: Any = None,
    iterations: int | None = None,
    vertex_iterations: int | None = None,
    device: str | torch.device | None = None,
    batch_size: int | None = None,
    callback: Callable[[int, np.ndarray], None] | None = None,
    return_report: bool = False,
    threads: int | None = None,
    **schedule: Any,
) -> Any:
    """Denoise a triangle mesh.

    Parameters
    ----------
    mesh
        ``trimesh.Trimesh`` or ``(vertices (V, 3) float, faces (F, 3) int)``.
    model
        Anything :func:`hypermd.zoo.resolve` takes: a zoo name, a model file, a
        checkpoint, a baseline name (``"bnf"``, ``"gnf"``, ...), a net from
        :func:`hypermd.zoo.load` or a baseline object; default: the zoo's default model.
    iterations, vertex_iterations
        Network outer iterations and eq. 5 steps per iteration; default: the
        values the model was validated with (stored with it).
    device
        ``"cpu"``, ``"cuda"``, ...; default CUDA when available.
    batch_size
        Patches per forward pass; default 256 on a CPU, 8192 on a GPU
        (:func:`hypermd.inference.default_batch_size`).
    callback
        Called as ``callback(i, vertices)`` after outer step i (1-based: network
        iterations, then refinement steps), e.g. for a progress bar.
    return_report
        Also return a :class:`~hypermd.inference.DenoiseReport`.
    threads
        Torch threads of a learned model (default: the cores other processes
        leave free, :func:`hypermd.inference.network.choose_threads`).
    **schedule
        Other :class:`~hypermd.inference.Schedule` fields of a learned model:
        ``views`` (patch views averaged per facet), ``refine_iterations``, ``refine_sigma_r``, ``refine_radius``,
        ``refine_vertex_iterations``, ``refine_flat_angle``,
        ``refine_light_ratio``, ``refine_light_iterations``, ``refine_trend_sigma``,
        ``network_light_ratio``, ``network_light_iterations``, ``network_facet_angle``, ``cascade`` (the
        second network of a model trained with ``fit stage=cascade``).

    Returns
    -------
    The denoised mesh, of the input's kind (a new ``Trimesh`` or a ``(vertices, faces)`` pair),
    plus the report when ``return_report``.
    """
    from . import zoo

    vertices, faces = _split_mesh(mesh)
    check_mesh(vertices, faces)
    runner = zoo.resolve(model)
    out, report = runner.run(
        vertices, faces, device=device, batch_size=batch_size, callback=callback, threads=threads,
        iterations=iterations, vertex_iterations=vertex_iterations, **schedule,
    )
    result = trimesh.Trimesh(out, faces, process=False) if isinstance(mesh, trimesh.Trimesh) else (out, faces)
    return (result, report) if return_report else result


def main(argv: list[str] | None = None) -> int:
    from ._cli import guarded

    return guarded(_main)(argv)


def _main(argv: list[str]) -> int:
    from tqdm.auto import tqdm

    from . import zoo
    from ._cli import Parser, check_device, check_output, fail, number_in_range, read_mesh
    from .baselines import list_baselines
    from .geometry import MeshError, fit_normalization, save_mesh

    parser = Parser(prog="python -m hypermd.denoise", description="Denoise a triangle mesh (vertex and face order kept).")
    parser.add_argument("input", nargs="?", help="noisy mesh (obj, off, ply, stl), or a folder / quoted pattern of them with --output-dir")
    parser.add_argument("-o", "--output", help="denoised mesh; never the input")
    parser.add_argument("--output-dir", help="folder mode: write each mesh of INPUT here (same name and format) and summary.csv")
    parser.add_argument("--clean-dir", help="folder mode: ground-truth meshes matched by file stem; adds E_a to summary.csv")
    parser.add_argument("--model", help="zoo name, model file (.pt), checkpoint (.ckpt) or baseline name (default: the zoo's best)")
    parser.add_argument("--iterations", type=int, help="network iterations, 0..1000 (default: the model's validated value)")
    parser.add_argument("--vertex-iterations", type=int, help="vertex updates per iteration, 0..1000 (default: the model's)")
    parser.add_argument(
        "--views", type=int,
        help=f"patch views per facet, 1..{MAX_VIEWS}: the net also sees each patch turned about its normal and the predictions are averaged "
        "(costs that many times the network's time; default: the model's)",
    )
    parser.add_argument("--refine-iterations", type=int, help="guided refinement steps after the network (0: none; default: the model's)")
    parser.add_argument("--refine-sigma-r", type=float, help="range sigma of the refinement, in (0, 2] (default: the model's)")
    parser.add_argument("--refine-radius", type=float, help="refinement neighbourhood in mean adjacent-centroid distances (default: the model's)")
    parser.add_argument("--refine-vertex-iterations", type=int, help="vertex updates per refinement step (default: the model's)")
    parser.add_argument(
        "--refine-flat-angle", type=float,
        help="degrees in [0, 40): refine each facet by its 1-ring's share within this angle or across a sharp edge (0: every facet fully; default: the model's)",
    )
    parser.add_argument(
        "--refine-light-ratio", type=float,
        help="in [0, 100]: an input whose noise ratio (the network's normal change over its prediction's 1-ring bend) "
        "is below this gets only --refine-light-iterations steps (0: off; default: the model's)",
    )
    parser.add_argument("--refine-light-iterations", type=int, help="refinement steps below --refine-light-ratio (default: the model's)")
    parser.add_argument(
        "--refine-trend-sigma", type=float,
        help="in [0, 2]: compare guidance normals with their local linear trend, fitted at this range width, so curved "
        "regions are refined as flat ones (0: the plain range kernel; default: the model's)",
    )
    parser.add_argument(
        "--network-light-ratio", type=float,
        help="in [0, 100]: stop the network after --network-light-iterations on an input whose noise ratio, measured there, "
        "is below this (0: off; default: the model's)",
    )
    parser.add_argument("--network-light-iterations", type=int, help="network iterations below --network-light-ratio, >= 1 (default: the model's)")
    parser.add_argument(
        "--network-facet-angle", type=float,
        help="degrees in [0, 180): from the second network iteration on, run the network only on facets whose last "
        "prediction lies more than this from a vertex neighbour's; the others keep it (0: every facet; default: the model's)",
    )
    parser.add_argument(
        "--cascade", action=argparse.BooleanOptionalAction, default=None,
        help="run the model's second network from iteration 2 on (a model trained with fit stage=cascade; default: the model's)",
    )
    parser.add_argument(
        "--low-noise-model", metavar="NAME|FILE",
        help="route by noise: inputs whose estimated noise is below --low-noise-below go to this model, the others to "
        "--model (docs/noise_range.md)",
    )
    parser.add_argument(
        "--low-noise-below", type=float, default=None,
        help="the route's threshold in mean edge lengths, in (0, 5) (default 0.26, chosen on held-out training meshes)",
    )
    parser.add_argument("--device", help="cpu, cuda, cuda:1, ... (default: cuda when available)")
    parser.add_argument("--threads", type=int, help="torch threads, 1..64 (default: the cores other processes leave free)")
    parser.add_argument("--list", action="store_true", help="list zoo models and baselines, then exit")
    args = parser.parse_args(argv)
    if args.list:
        for name in zoo.list():
            print(name + ("  (default)" if zoo.entries()[name].default else ""))
        for name in list_baselines():
            print(f"{name}  (baseline)")
        return 0
    from ._folder import denoise_many, is_many

    many = args.output_dir is not None
    if args.input is None or (args.output is None and not many):
        fail("give INPUT and -o OUTPUT, or a folder INPUT and --output-dir OUT (or --list)")
    if many and args.output is not None:
        fail("give either -o OUTPUT (one mesh) or --output-dir OUT (a folder), not both")
    if not many and is_many(args.input):
        fail(f"{args.input}: is a folder or a pattern; give --output-dir OUT to denoise many meshes")
    if args.clean_dir is not None and not many:
        fail("--clean-dir needs --output-dir (folder mode); for one mesh use python -m hypermd.score")
    for option in ("iterations", "vertex_iterations", "refine_iterations", "refine_vertex_iterations", "refine_light_iterations"):
        number_in_range("--" + option.replace("_", "-"), getattr(args, option), 0, MAX_CLI_ITERATIONS)
    number_in_range("--network-light-iterations", args.network_light_iterations, 1, MAX_CLI_ITERATIONS)
    if args.cascade and args.iterations is not None and args.iterations < 2:
        fail(f"--cascade needs --iterations >= 2 (iteration 1 runs the first network, the later ones the second), got {args.iterations}")
    overrides = {name: getattr(args, name) for name in Schedule.fields()}
    try:
        Schedule.from_mapping({}, **overrides)  # every range checked before any work
    except ValueError as exc:
        fail(f"--{str(exc).replace('_', '-')}")
    number_in_range("--threads", args.threads, 1, 64)
    if args.low_noise_below is not None and args.low_noise_model is None:
        fail("--low-noise-below needs --low-noise-model")
    if args.low_noise_below is not None:
        try:
            check_below(args.low_noise_below, "--low-noise-below")
        except ValueError as exc:
            fail(str(exc))
    check_device(args.device)
    if many:
        try:
            model = routed(zoo.resolve(args.model), args)  # loaded once for every file
            model.planned_steps(**overrides)  # a schedule the model cannot run fails here, not once per file
        except (zoo.ZooError, KeyError, ValueError) as exc:
            fail(str(exc).strip("'\""))
        return denoise_many(args, model, args.model or model.label, overrides)
    check_output(args.input, args.output)
    vertices, faces = read_mesh(args.input)
    fit_normalization(vertices, source=args.input)  # all vertices coincide: nothing to denoise, for a net or a baseline
    try:
        model = routed(zoo.resolve(args.model), args)
        steps = model.planned_steps(**overrides)
    except (zoo.ZooError, KeyError, ValueError) as exc:
        fail(str(exc).strip("'\""))
    label = args.model or model.label
    levels = input_levels(vertices, faces)
    noise = None if levels is None else levels["robust"]  # the Gaussian level: what the message and the warning say
    runs, power = pick_side(model, levels)  # a route runs its pick, not a second estimate
    by = ""  # which estimate a route went by, where it is not the Gaussian level printed
    if isinstance(model, NoiseRoute) and model.spread != "robust":
        by = f" by its {model.spread} estimate" + ("" if power is None else f" ({power:.2f})")
    if runs is not model:
        label = runs.label
    trained = trained_gaussian_range(runs)
    if noise is not None and trained is not None and noise > OUT_OF_RANGE * trained[1]:
        print(
            f"warning: {args.input}: its estimated noise ({noise:.2f} mean edge lengths) is above the Gaussian "
            f"{trained[0]:g}-{trained[1]:g} that {label} was trained on; expect a weaker result",
            file=sys.stderr,
        )
    bar = tqdm(total=steps, desc=f"denoising with {label}", unit="it")

    def advance(i: int, _: np.ndarray) -> None:
        bar.update(1)

    try:
        # a route runs the side picked above (``runs``): the same output, without estimating again
        (out, _), report = denoise((vertices, faces), runs, device=args.device, callback=advance, return_report=True, threads=args.threads, **overrides)
    except MeshError as exc:  # the arrays have no file name; the input has
        raise MeshError(args.input, exc.problem) from None
    finally:
        bar.close()  # (a light refinement ends the bar below its planned total: it shows the steps that ran)
    save_mesh(args.output, out, faces)
    refine = report.schedule.get("refine_iterations", 0)
    refined = f" + {refine} refinement steps" if refine else ""
    if report.noise_ratio is not None:
        refined += f" (noise ratio {report.noise_ratio:.2f})"
    cascade = " (cascade: the second network from iteration 2)" if report.schedule.get("cascade") and report.iterations >= 2 else ""
    later = report.network_facets[1 : report.iterations]
    gated = f" (later iterations on {', '.join(f'{n / max(report.faces, 1):.0%}' for n in later)} of the facets)" if later and min(later) < report.faces else ""
    print(
        f"{args.output}: {report.faces} faces, model {label}{cascade}, {report.iterations} iterations{gated} x "
        f"{report.vertex_iterations} vertex updates{refined}, {report.seconds:.2f} s on {report.device}"
        + (f"; input noise about {noise:.2f} mean edge lengths (estimated)" if noise is not None else "")
        + (f", routed below {model.below:g}{by} to the low-noise model" if isinstance(model, NoiseRoute) and runs is model.low else "")
        + (f", above {model.below:g}{by}: the high-noise model" if by and runs is model.high else "")
    )
    return 0


def routed(model: Any, args: argparse.Namespace) -> Any:
    """``model``, or a :class:`~hypermd.inference.NoiseRoute` to ``--low-noise-model`` below ``--low-noise-below``."""
    from . import zoo

    if args.low_noise_model is None:
        return model
    if isinstance(model, NoiseRoute):
        raise ValueError(
            f"{model.label} is already a route by noise level ({model!r}); --low-noise-model adds one to a single model "
            f"(e.g. --model {model.high.label}, its high side)"
        )
    below = DEFAULT_BELOW if args.low_noise_below is None else args.low_noise_below
    return NoiseRoute(zoo.resolve(args.low_noise_model), model, below)


#: ``denoise`` warns when the input's estimated noise is above this multiple of the largest Gaussian level the model
#: was trained on (the estimate reads up to 15 % low at 0.7 and 10 % high at 0.3-0.5: :func:`~hypermd.geometry.estimate_noise`).
OUT_OF_RANGE = 1.15


def input_levels(vertices: np.ndarray, faces: np.ndarray) -> dict[str, float] | None:
    """:func:`~hypermd.geometry.noise_levels` of a mesh (every spread, one pass), or None where it has too few vertices to tell."""
    from .geometry import MeshError, noise_levels

    try:
        return noise_levels(vertices, faces)
    except MeshError:
        return None


def pick_side(model: Any, levels: Mapping[str, float] | None) -> tuple[Any, float | None]:
    """What denoises an input of noise ``levels`` (:func:`input_levels`): a route's side, picked by the route's own
    spread as :meth:`NoiseRoute.run <hypermd.inference.NoiseRoute.run>` would, and that estimate; any other model
    itself and None. The CLI and its folder mode both pick with it, so an input is measured once."""
    if not isinstance(model, NoiseRoute):
        return model, None
    noise = None if levels is None else float(levels[model.spread])
    return model.route_for(noise), noise


def trained_gaussian_range(model: Any) -> tuple[float, float] | None:
    """The smallest and largest Gaussian noise level (mean edge lengths) a learned denoiser was trained on.

    Read from the training data settings stored with a zoo or exported model (``meta["data"]["noise"]``);
    None for a baseline, a checkpoint without them, or a protocol without Gaussian levels.
    """
    meta = getattr(getattr(model, "net", None), "meta", None)
    if not isinstance(meta, dict):
        return None
    noise = (meta.get("data") or {}).get("noise") or {}
    levels = noise.get("gaussian_levels") if isinstance(noise, dict) else None
    if not levels:
        return None
    return float(min(levels)), float(max(levels))


#: Largest ``--iterations`` / ``--vertex-iterations`` the CLI takes (the paper uses about 20 and 10).
MAX_CLI_ITERATIONS = 1000


if __name__ == "__main__":
    raise SystemExit(main())
