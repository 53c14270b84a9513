"""Curved-and-creased families: smooth, moderately curved surfaces of revolution crossed by sharp creases.

The CAD families are mostly flat between their creases and the organic ones
have no creases; a ball with grooves, a lens or a dimpled ball is curved
everywhere *and* creased, the case where a schedule chosen on the other two
kinds can go wrong (a strong refinement flattens the curve, a weak one keeps
the noise along the creases). These families are **not** in the training
generator (:func:`hypermd.data.synthetic.generate_shape`, whose index ->
family mapping they would change); they are held-out shapes for choosing and
checking schedules (:func:`hypermd.data.synthetic.generate_creased_shape`).

* ``grooved``: a ball with one to three V- or flat-bottomed latitude grooves and maybe a flat cut at either pole;
* ``lens``: two spherical caps of different heights meeting at a sharp rim, maybe with a cylindrical band between
  them (two rims) and a groove in the band;
* ``dimpled``: a ball with a concave spherical dent at one pole (a concave crease around it), maybe a flat cut at the
  other pole and a groove.

Every profile is a closed counter-clockwise (r, z) loop from the bottom of the
axis to its top; arcs are polylines of 1-2 k points (chord error under 1e-5 of
the unit size) whose interior points are not corners, so
:func:`.surfaces.revolve` samples them uniformly and puts a ring of vertices
exactly on every crease.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .planar import Loop
from .surfaces import Recipe, revolve

#: Points per radian along a profile arc (a 0.5-radius arc: chord sagitta about 1e-6).
_ARC_DENSITY = 400


class _Profile:
    """A profile built point by point: ``corner`` points are creases (or the ends of the axis), ``arc`` points not."""

    def __init__(self) -> None:
        self.points: list[tuple[float, float]] = []
        self.corners: list[bool] = []

    def corner(self, r: float, z: float) -> None:
        self.points.append((max(r, 0.0), z))
        self.corners.append(True)

    def arc(self, zc: float, radius: float, phi0: float, phi1: float) -> None:
        """Open arc of the circle of ``radius`` about (0, ``zc``) from polar angle ``phi0`` to ``phi1`` (measured from
        the circle's bottom point; ends left out: they are the neighbouring corners)."""
        n = max(8, int(abs(phi1 - phi0) * _ARC_DENSITY))
        phi = np.linspace(phi0, phi1, n + 1)[1:-1]
        for p in phi:
            self.points.append((radius * math.sin(p), zc - radius * math.cos(p)))
            self.corners.append(False)

    def loop(self) -> Loop:
        return np.array(self.points, dtype=np.float64), np.array(self.corners, dtype=bool)


def _sphere_z(radius: float, z: float) -> float:
    """The ring radius of a sphere of ``radius`` about the origin at height ``z``."""
    return math.sqrt(max(radius * radius - z * z, 0.0))


def _grooves(rng: np.random.Generator, lo: float, hi: float, count: int) -> list[tuple[float, float, float, bool]]:
    """Up to ``count`` grooves (centre z, width, depth, flat-bottomed) inside (lo, hi), 0.08 apart."""
    out: list[tuple[float, float, float, bool]] = []
    for _ in range(30 * count):
        if len(out) == count:
            break
        width = float(rng.uniform(0.05, 0.11))
        z = float(rng.uniform(lo + width, hi - width))
        if all(abs(z - z2) > (width + w2) / 2 + 0.08 for z2, w2, _, _ in out):
            out.append((z, width, float(rng.uniform(0.025, 0.06)), bool(rng.random() < 0.5)))
    return sorted(out)


def _ball_side(p: _Profile, radius: float, z0: float, z1: float, grooves: list) -> None:
    """The ball's side from height ``z0`` to ``z1`` (both ends already corners or poles), with ``grooves`` cut in."""
    def phi(z: float) -> float:
        return math.acos(max(-1.0, min(1.0, -z / radius)))

    start = z0
    for zc, width, depth, flat in grooves:
        a, b = zc - width / 2, zc + width / 2
        p.arc(0.0, radius, phi(start), phi(a))
        p.corner(_sphere_z(radius, a), a)
        bottom = _sphere_z(radius, zc) - depth
        if flat:
            p.corner(bottom, a + width / 4)
            p.corner(bottom, b - width / 4)
        else:
            p.corner(bottom, zc)
        p.corner(_sphere_z(radius, b), b)
        start = b
    p.arc(0.0, radius, phi(start), phi(z1))


def _grooved(rng: np.random.Generator) -> Recipe:
    radius = 0.5
    cut_lo = float(rng.uniform(0.3, 0.42)) if rng.random() < 0.5 else None
    cut_hi = float(rng.uniform(0.3, 0.42)) if rng.random() < 0.5 else None
    z0, z1 = -(cut_lo or radius), cut_hi or radius
    p = _Profile()
    p.corner(0.0, z0)
    if cut_lo is not None:
        p.corner(_sphere_z(radius, z0), z0)
    # grooves within |z| < 0.32, where the side is steep enough for a latitude groove to cut into it
    _ball_side(p, radius, z0, z1, _grooves(rng, max(z0 + 0.05, -0.32), min(z1 - 0.05, 0.32), int(rng.integers(1, 4))))
    if cut_hi is not None:
        p.corner(_sphere_z(radius, z1), z1)
    p.corner(0.0, z1)
    profile = p.loop()
    return Recipe(lambda h: revolve(profile, h))


def _cap(height: float, rim: float) -> tuple[float, float]:
    """(sphere radius, distance from the rim plane to the sphere's centre on the side away from the bulge) of the
    spherical cap of ``height`` over a rim of radius ``rim`` (the distance is >= 0 while ``height <= rim``)."""
    radius = (rim * rim + height * height) / (2 * height)
    return radius, radius - height


def _lens(rng: np.random.Generator) -> Recipe:
    rim = 0.5
    h_lo, h_hi = (float(x) for x in rng.uniform(0.22, 0.5, 2))
    band = float(rng.uniform(0.15, 0.4)) if rng.random() < 0.6 else 0.0
    p = _Profile()
    # lower cap: sphere about (0, zc) below, from its bottom pole up to the rim at z = 0
    r_lo, off_lo = _cap(h_lo, rim)
    zc_lo = off_lo  # centre above the rim plane z = 0 by the offset (the cap bulges down)
    p.corner(0.0, -h_lo)
    p.arc(zc_lo, r_lo, 0.0, math.asin(rim / r_lo) if off_lo >= 0 else math.pi - math.asin(rim / r_lo))
    p.corner(rim, 0.0)
    if band > 0.0:
        width, depth = float(rng.uniform(0.05, 0.09)), float(rng.uniform(0.025, 0.05))
        if rng.random() < 0.5 and band > 2 * width + 0.14:  # a groove 0.06 clear of both rims
            zg = float(rng.uniform(width + 0.06, band - width - 0.06))
            p.corner(rim, zg - width / 2)
            p.corner(rim - depth, zg)
            p.corner(rim, zg + width / 2)
        p.corner(rim, band)
    r_hi, off_hi = _cap(h_hi, rim)
    zc_hi = band - off_hi  # the upper cap's centre below its rim plane (the cap bulges up)
    a = math.asin(rim / r_hi) if off_hi >= 0 else math.pi - math.asin(rim / r_hi)
    p.arc(zc_hi, r_hi, math.pi - a, math.pi)
    p.corner(0.0, band + h_hi)
    profile = p.loop()
    return Recipe(lambda h: revolve(profile, h))


def _dimpled(rng: np.random.Generator) -> Recipe:
    radius = 0.5
    cut_lo = float(rng.uniform(0.3, 0.42)) if rng.random() < 0.5 else None
    z0 = -(cut_lo or radius)
    rim_z = float(rng.uniform(0.25, 0.4))  # the dent's rim on the ball
    rim = _sphere_z(radius, rim_z)
    depth = float(rng.uniform(0.12, 0.22))
    dent, off = _cap(depth, rim)  # the dent: a cap of that depth hanging down from the rim plane
    p = _Profile()
    p.corner(0.0, z0)
    if cut_lo is not None:
        p.corner(_sphere_z(radius, z0), z0)
    _ball_side(p, radius, z0, rim_z, _grooves(rng, max(z0 + 0.05, -0.32), rim_z - 0.1, int(rng.integers(0, 2))))
    p.corner(rim, rim_z)
    # the dent's surface from its rim inward and down to the axis: the lower part of a sphere about (0, rim_z + off)
    # (off >= 0: the dent is at most as deep as its rim is wide)
    a = math.asin(rim / dent)
    p.arc(rim_z + off, dent, a, 0.0)
    p.corner(0.0, rim_z - depth)
    profile = p.loop()
    return Recipe(lambda h: revolve(profile, h))


CREASED_FAMILIES: dict[str, Callable[[np.random.Generator], Recipe]] = {
    "grooved": _grooved, "lens": _lens, "dimpled": _dimpled,
}
