"""``python -m hypermd.noise``: add synthetic Gaussian or impulsive noise to a clean mesh.

Usage::

    python -m hypermd.noise CLEAN -o NOISY (--gaussian LEVEL | --impulsive FRACTION [--sigma LEVEL])
                            [--direction normal|random] [--seed S]

LEVEL is in mean edge lengths of the input, in [0, 10]; FRACTION in [0, 1];
SEED in [0, 2**32 - 1]. Impulsive noise displaces
``FRACTION`` of the vertices with sigma = LEVEL mean edge lengths (default:
LEVEL = FRACTION, GCN-Denoiser's convention). Vertex and face order are kept,
so the output corresponds to the input index for index.
"""

from __future__ import annotations

from ._cli import Parser, check_output, fail, guarded, number_in_range, read_mesh
from .geometry import add_gaussian_noise, add_impulsive_noise, fit_normalization, save_mesh

#: Largest noise level (sigma in mean edge lengths) the CLI takes; the paper's levels are 0.1 to 0.3.
MAX_LEVEL = 10.0
#: Seeds are those of ``numpy.random.default_rng`` that fit 32 bits.
MAX_SEED = 2**32 - 1


def build_parser() -> Parser:
    parser = Parser(prog="python -m hypermd.noise", description="Add seeded synthetic noise to a mesh (order preserved).")
    parser.add_argument("clean", help="input mesh (obj, off, ply, stl)")
    parser.add_argument("-o", "--output", required=True, help="output mesh; never the input")
    kind = parser.add_mutually_exclusive_group(required=True)
    kind.add_argument("--gaussian", type=float, metavar="LEVEL", help="Gaussian sigma in mean edge lengths (paper: 0.1, 0.2, 0.3)")
    kind.add_argument("--impulsive", type=float, metavar="FRACTION", help="share of vertices displaced (paper: 0.1, 0.2, 0.3)")
    parser.add_argument("--sigma", type=float, metavar="LEVEL", help="impulsive sigma in mean edge lengths (default: FRACTION)")
    parser.add_argument("--direction", choices=("normal", "random"), default="normal", help="displacement direction (default: normal)")
    parser.add_argument("--seed", type=int, default=0, help=f"random seed in [0, {MAX_SEED}] (default: 0)")
    return parser


@guarded
def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    number_in_range("--gaussian", args.gaussian, 0, MAX_LEVEL)
    number_in_range("--impulsive", args.impulsive, 0, 1)
    if args.sigma is not None and args.impulsive is None:
        fail("--sigma needs --impulsive")
    number_in_range("--sigma", args.sigma, 0, MAX_LEVEL)
    number_in_range("--seed", args.seed, 0, MAX_SEED)
    check_output(args.clean, args.output)
    vertices, faces = read_mesh(args.clean)
    fit_normalization(vertices, source=args.clean)  # all vertices coincide: no edge length to scale the noise by
    if args.gaussian is not None:
        noisy = add_gaussian_noise(vertices, faces, args.gaussian, args.direction, args.seed)
        what = f"Gaussian sigma={args.gaussian} mean edge lengths"
    else:
        noisy = add_impulsive_noise(vertices, faces, args.impulsive, args.sigma, args.direction, args.seed)
        what = f"impulsive on {args.impulsive:.0%} of vertices, sigma={args.impulsive if args.sigma is None else args.sigma}"
    save_mesh(args.output, noisy, faces)
    print(f"{args.output}: {len(vertices)} vertices, {len(faces)} faces, {what}, direction={args.direction}, seed={args.seed}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
