"""``python -m hypermd.sample``: write a procedural test mesh with synthetic noise (and its clean twin).

Usage::

    python -m hypermd.sample NAME -o NOISY [--clean CLEAN] [--gaussian LEVEL | --impulsive FRACTION]
                             [--direction normal|random] [--seed S] [--min-faces N] [--max-faces N]
    python -m hypermd.sample --list

NAME is one of the shape families of :mod:`hypermd.data.synthetic` (``box``,
``gear``, ``torus``, ...; ``--list`` names them): CAD-like ones with sharp
features and organic ones. The same ``(NAME, --seed, face range)`` always gives
the same clean mesh, and the noise is seeded too, so every example of the
README has an input on a fresh machine without downloads. The noisy and the
clean mesh share vertex and face order, as ``python -m hypermd.score`` needs.
"""

from __future__ import annotations

from pathlib import Path

from ._cli import Parser, check_output, fail, guarded, number_in_range
from .noise import MAX_LEVEL, MAX_SEED

#: Face range of the samples: small enough to denoise in seconds on a CPU.
DEFAULT_MIN_FACES = 4000
DEFAULT_MAX_FACES = 8000
#: Largest face count the CLI generates (the generator grows quadratically in 1/h).
MAX_FACES = 400_000
#: Noise when neither ``--gaussian`` nor ``--impulsive`` is given (mean edge lengths; the paper's strongest level).
DEFAULT_GAUSSIAN = 0.3


def shapes() -> dict[str, int]:
    """Family name -> the ``generate_shape`` index of its first shape (CAD even, organic odd)."""
    from .data.synthetic import CAD_FAMILIES, ORGANIC_FAMILIES

    names = {name: 2 * k for k, name in enumerate(CAD_FAMILIES)}
    names.update({name: 2 * k + 1 for k, name in enumerate(ORGANIC_FAMILIES)})
    return names


def build_parser() -> Parser:
    parser = Parser(
        prog="python -m hypermd.sample",
        description="Write a procedural mesh (CAD-like or organic) with seeded synthetic noise, and optionally its clean twin.",
    )
    parser.add_argument("name", nargs="?", help="shape family (see --list), e.g. box, gear, torus")
    parser.add_argument("-o", "--output", help="noisy mesh to write (obj, off, ply, stl)")
    parser.add_argument("--clean", help="also write the clean mesh here (same vertex and face order)")
    kind = parser.add_mutually_exclusive_group()
    kind.add_argument("--gaussian", type=float, metavar="LEVEL", help=f"Gaussian sigma in mean edge lengths, 0..{MAX_LEVEL:g} (default {DEFAULT_GAUSSIAN})")
    kind.add_argument("--impulsive", type=float, metavar="FRACTION", help="share of vertices displaced, 0..1 (sigma = FRACTION mean edge lengths)")
    parser.add_argument("--direction", choices=("normal", "random"), default="normal", help="displacement direction (default: normal)")
    parser.add_argument("--seed", type=int, default=0, help=f"seed of the shape and the noise, 0..{MAX_SEED} (default: 0)")
    parser.add_argument("--min-faces", type=int, default=DEFAULT_MIN_FACES, help=f"fewest faces, >= 2000 (default {DEFAULT_MIN_FACES})")
    parser.add_argument("--max-faces", type=int, default=DEFAULT_MAX_FACES, help=f"most faces, >= 1.25 x --min-faces, <= {MAX_FACES} (default {DEFAULT_MAX_FACES})")
    parser.add_argument("--list", action="store_true", help="list the shape names, then exit")
    return parser


@guarded
def main(argv: list[str] | None = None) -> int:
    from .data.synthetic import generate_shape
    from .geometry import add_gaussian_noise, add_impulsive_noise, save_mesh

    args = build_parser().parse_args(argv)
    known = shapes()
    if args.list:
        for name, index in known.items():
            print(f"{name}  ({'CAD-like' if index % 2 == 0 else 'organic'})")
        return 0
    if args.name is None or args.output is None:
        fail("give NAME and -o OUTPUT (or --list)")
    if args.name not in known:
        fail(f"unknown shape {args.name!r}; known: {', '.join(known)}")
    number_in_range("--gaussian", args.gaussian, 0, MAX_LEVEL)
    number_in_range("--impulsive", args.impulsive, 0, 1)
    number_in_range("--seed", args.seed, 0, MAX_SEED)
    number_in_range("--min-faces", args.min_faces, 2000, MAX_FACES)
    number_in_range("--max-faces", args.max_faces, 1.25 * args.min_faces, MAX_FACES)
    check_output(None, args.output)
    if args.clean is not None:
        if Path(args.clean).resolve() == Path(args.output).resolve():
            fail(f"{args.clean}: --clean equals -o; give two file names")
        check_output(args.output, args.clean)  # also through another path or a hard link
    _, vertices, faces = generate_shape(known[args.name], args.seed, args.min_faces, args.max_faces)
    if args.impulsive is not None:
        noisy = add_impulsive_noise(vertices, faces, args.impulsive, None, args.direction, args.seed)
        what = f"impulsive on {args.impulsive:.0%} of vertices"
    else:
        level = DEFAULT_GAUSSIAN if args.gaussian is None else args.gaussian
        noisy = add_gaussian_noise(vertices, faces, level, args.direction, args.seed)
        what = f"Gaussian sigma={level} mean edge lengths"
    save_mesh(args.output, noisy, faces)
    if args.clean is not None:
        save_mesh(args.clean, vertices, faces)
    twin = f", clean twin {args.clean}" if args.clean else ""
    print(f"{args.output}: {args.name} (seed {args.seed}), {len(vertices)} vertices, {len(faces)} faces, {what}{twin}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
