"""The network phase of a learned model: predicted normals of every facet, iteration by iteration."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import torch

from ..data.facets import FacetContext, PatchSettings, alpha_tensor
from ..geometry import face_normals
from ..models import HyperMD, decode_normal
from .schedule import DenoiseReport, Schedule, default_batch_size

#: A patch with fewer real facets than this keeps the facet's current normal.
MIN_PATCH_NODES = 3


class NetworkNormals:
    """A net bound to one mesh connectivity: predicted normals of any geometry on it.

    Parameters
    ----------
    net
        A registered model (:class:`hypermd.models.HyperMD`), in eval mode.
    context
        The facet pipeline of the mesh, built with the net's patch settings.
    device
        Where the net runs.
    batch_size
        Patches per forward pass (default: :func:`default_batch_size` of ``device``).
    """

    def __init__(self, net: HyperMD, context: FacetContext, device: torch.device, batch_size: int | None = None) -> None:
        self.net = net.to(device).eval()
        self.context = context
        self.device = device
        self.batch_size = int(batch_size) if batch_size is not None else default_batch_size(device)
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.needs_angles = net.uses_candidates or net.uses_offsets

    @torch.inference_mode()
    def __call__(self, vertices: np.ndarray, report: DenoiseReport | None = None) -> np.ndarray:
        """Predicted unit normals of every facet of the mesh ``vertices``: (F, 3) float64."""
        start = time.perf_counter()
        current = face_normals(vertices, self.context.faces)
        alpha = category = None
        if self.needs_angles:
            angles = self.context.angles(vertices)
            alpha, category = alpha_tensor(angles), torch.from_numpy(angles.category)
        if report is not None:
            report.add("angles", time.perf_counter() - start)
        out = current.copy()
        extract = infer = 0.0
        t0 = time.perf_counter()
        for chunk in self.context.patches(vertices):
            t1 = time.perf_counter()
            extract += t1 - t0
            for lo in range(0, len(chunk.facets), self.batch_size):
                part = slice(lo, lo + self.batch_size)
                facets = chunk.facets[part]
                h = self.net.extract(
                    chunk.features[part].to(self.device), chunk.neighbors[part].to(self.device), chunk.mask[part].to(self.device)
                )
                raw = self.net.head_forward(
                    h,
                    None if alpha is None else alpha[facets].to(self.device),
                    None if category is None else category[facets].to(self.device),
                )
                local = decode_normal(raw.float()).cpu().double()
                world = chunk.to_world(local, part).numpy()
                valid = chunk.mask[part].sum(dim=1).numpy() >= MIN_PATCH_NODES
                out[facets.numpy()[valid]] = world[valid]
            t0 = time.perf_counter()
            infer += t0 - t1
        if report is not None:
            report.add("patches", extract)
            report.add("network", infer)
        norm = np.linalg.norm(out, axis=1, keepdims=True)
        return np.where(norm > 0, out / np.where(norm > 0, norm, 1.0), current)


class NetworkSteps:
    """Iterator over the network iterations of one mesh (see :meth:`LearnedDenoiser.network_steps`).

    Attributes
    ----------
    network : NetworkNormals
        The net bound to this mesh (its predictions of any geometry).
    report : DenoiseReport
        Filled in as the iterations run.
    """

    def __init__(
        self,
        net: HyperMD,
        vertices: np.ndarray,
        faces: np.ndarray,
        schedule: Schedule,
        patch: PatchSettings,
        device: torch.device,
        batch_size: int | None,
    ) -> None:
        self.schedule = schedule
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.report = DenoiseReport(len(faces), schedule.iterations, schedule.vertex_iterations, str(device), schedule=schedule.asdict())
        t0 = time.perf_counter()
        self.context = FacetContext(faces, len(self.vertices), patch)
        self.network = NetworkNormals(net, self.context, device, batch_size)
        self.report.add("setup", time.perf_counter() - t0)

    def __iter__(self) -> Iterator[tuple[np.ndarray, np.ndarray, DenoiseReport]]:
        work = self.vertices
        for _ in range(self.schedule.iterations):
            predicted = self.network(work, self.report)
            t0 = time.perf_counter()
            work = self.context.updater(work, predicted, self.schedule.vertex_iterations)
            self.report.add("vertex update", time.perf_counter() - t0)
            yield work, predicted, self.report
