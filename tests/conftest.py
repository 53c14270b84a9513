"""Small meshes shared by the tests, and the location of the real meshes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
import trimesh

CONF = Path(__file__).resolve().parents[1] / "conf"
SHARED_MESHES = Path(os.environ.get("HYPERMD_MESHES", Path(__file__).resolve().parents[1] / ".." / "shared" / "meshes")).resolve()


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random proper rotation (3, 3)."""
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


@pytest.fixture
def sphere() -> tuple[np.ndarray, np.ndarray]:
    """Closed icosphere, 320 faces, slightly jittered so no two faces are congruent."""
    m = trimesh.creation.icosphere(subdivisions=2)
    rng = np.random.default_rng(3)
    return np.asarray(m.vertices) + 0.01 * rng.standard_normal(m.vertices.shape), np.asarray(m.faces, dtype=np.int64)


@pytest.fixture
def box() -> tuple[np.ndarray, np.ndarray]:
    """Closed unit box of 768 faces with sharp edges."""
    m = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    for _ in range(3):
        v, f = trimesh.remesh.subdivide(v, f)
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)


@pytest.fixture(scope="module")
def noisy_box() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 1 x 0.8 x 0.6 box of 768 faces with Gaussian noise 0.3 of its mean edge length: noisy, clean vertices, faces."""
    m = trimesh.creation.box(extents=(1.0, 0.8, 0.6))
    v, f = m.vertices, m.faces
    for _ in range(3):
        v, f = trimesh.remesh.subdivide(v, f)
    v, f = np.asarray(v, float), np.asarray(f)
    from hypermd.geometry import add_gaussian_noise

    return add_gaussian_noise(v, f, 0.3, seed=3), v, f


@pytest.fixture
def odd_mesh() -> tuple[np.ndarray, np.ndarray]:
    """An open grid (boundary), a non-manifold fin on one of its edges, a separate triangle, an isolated vertex."""
    n = 5
    xs, ys = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float))
    grid = np.stack([xs.ravel(), ys.ravel(), 0.1 * np.sin(xs.ravel() + ys.ravel())], axis=1)
    faces = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1
            faces += [[a, b, d], [a, d, c]]
    v = list(grid)
    fin = len(v)
    v.append([0.5, 0.5, 1.0])  # fin on edge (0, 6): third face on that edge
    faces.append([0, n + 1, fin])
    t0 = len(v)
    v += [[10.0, 0.0, 0.0], [11.0, 0.0, 0.0], [10.0, 1.0, 0.5]]  # separate component
    faces.append([t0, t0 + 1, t0 + 2])
    v.append([20.0, 20.0, 20.0])  # isolated vertex
    return np.asarray(v, dtype=np.float64), np.asarray(faces, dtype=np.int64)


def plain_network_normals(network, vertices, batch=256):
    """The per-batch loop NetworkNormals ran before the chunk-level head (the plain reference; one view).

    ``network`` is a :class:`hypermd.inference.network.NetworkNormals`: its net, facet pipeline and angle need.
    """
    from hypermd.data.facets import alpha_tensor
    from hypermd.geometry import face_normals
    from hypermd.inference.network import MIN_PATCH_NODES
    from hypermd.models import decode_normal

    current = face_normals(vertices, network.context.faces)
    alpha = category = None
    if network.needs_angles:
        angles = network.context.angles(vertices)
        alpha, category = alpha_tensor(angles), torch.from_numpy(angles.category)
    out = current.copy()
    with torch.inference_mode():
        for chunk in network.context.patches(vertices):
            for lo in range(0, len(chunk.facets), batch):
                part = slice(lo, lo + batch)
                facets = chunk.facets[part]
                h = network.net.extract(chunk.features[part], chunk.neighbors[part], chunk.mask[part])
                raw = network.net.head_forward(
                    h, None if alpha is None else alpha[facets], None if category is None else category[facets]
                )
                world = chunk.to_world(decode_normal(raw.float()).double(), part).numpy()
                valid = chunk.mask[part].sum(dim=1).numpy() >= MIN_PATCH_NODES
                out[facets.numpy()[valid]] = world[valid]
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    return np.where(norm > 0, out / np.where(norm > 0, norm, 1.0), current)


def load_benchmark(name: str):
    """The script ``benchmarks/NAME.py`` as a module (benchmarks are scripts, not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def shared_mesh(*parts: str) -> Path:
    """Path of a real mesh under ../shared/meshes, skipping the test when it is absent."""
    path = SHARED_MESHES.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} not available")
    return path


@pytest.fixture
def cli(capsys, monkeypatch):
    """``cli(main, args, cwd=None) -> (exit code, stdout, stderr)``: a CLI's ``main(args)`` in this process.

    The same argument parsing and error boundary as ``python -m`` without a fresh
    interpreter (and torch import) per call: for a CLI's refusals; one real
    subprocess per entry point covers the module itself.
    """

    def call(main, args, cwd: Path | None = None) -> tuple[int, str, str]:
        if cwd is not None:
            monkeypatch.chdir(cwd)
        capsys.readouterr()
        try:
            code = main(list(args))
        except SystemExit as exc:
            code = exc.code
        out = capsys.readouterr()
        return code, out.out, out.err

    return call


@pytest.fixture(scope="module")
def one_thread():
    """Tiny tensors: one intra-op thread avoids waiting on a busy second core."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


#: Small network widths for unit tests of the models (any registered factory takes them).
SMALL = dict(static_widths=(8, 8, 12), dynamic_widths=(12, 12, 16), fusion_width=16, head_widths=(16, 12, 8))


def make_batch(real_counts, n=16, c=16, seed=0, dtype=torch.float32):
    """Contract patches: ``real_counts[b]`` real nodes, random edge-adjacency among them."""
    g = torch.Generator().manual_seed(seed)
    b = len(real_counts)
    real = torch.tensor(real_counts).view(b, 1)
    mask = torch.arange(n).unsqueeze(0) < real
    neighbors = (torch.rand(b, n, 3, generator=g) * real.unsqueeze(-1)).long()
    itself = torch.arange(n).view(1, n, 1).expand(b, n, 3)
    drop = torch.rand(b, n, 3, generator=g) < 0.2  # missing neighbours point at the node itself
    neighbors = torch.where(mask.unsqueeze(-1) & ~drop, neighbors, itself)
    features = torch.randn(b, n, c, generator=g, dtype=dtype) * mask.unsqueeze(-1)
    return {
        "features": features,
        "neighbors": neighbors,
        "mask": mask,
        "target": F.normalize(torch.randn(b, 3, generator=g, dtype=dtype), dim=-1),
        "alpha": torch.rand(b, 2, generator=g, dtype=dtype) * torch.tensor([50.0, 120.0], dtype=dtype),
        "category": torch.randint(1, 13, (b,), generator=g),
    }


def compose_fit(cache: Path, store: Path, run: Path, *overrides: str):
    """``fit``'s config for a seconds-long test run: the smoke trainer, one cache-build worker, no progress
    bars, a 1/3 validation split, and the patch cache, stage-1 store and run folder where the test says."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(
            "fit",
            overrides=[
                "trainer=smoke",
                "data.val_fraction=0.34",
                "data.progress=false",
                "data.build_workers=1",
                f"data.cache_dir={cache}",
                f"stage1_store={store}",
                f"run_dir={run}",
                *overrides,
            ],
        )


@pytest.fixture(scope="module")
def meshes(tmp_path_factory) -> Path:
    """A folder of four small clean meshes (sphere, box, cylinder, cone; 300-800 faces) for data-module tests."""
    from hypermd.geometry import save_mesh

    folder = tmp_path_factory.mktemp("meshes")
    shapes = {
        "sphere": trimesh.creation.icosphere(2),
        "box": trimesh.creation.box().subdivide().subdivide(),
        "cylinder": trimesh.creation.cylinder(1.0, 2.0, sections=24).subdivide(),
        "cone": trimesh.creation.cone(1.0, 2.0, sections=24).subdivide(),
    }
    for name, m in shapes.items():
        save_mesh(folder / f"{name}.obj", m.vertices, m.faces)
    return folder
