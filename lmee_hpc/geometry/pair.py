"""Calibration scenes of the network model's link laws: one neck, one electrode contact.

Lengths in R. Neither scene joins the end faces through a droplet path: the current enters and
leaves through *terminals* inside the droplets (:attr:`Scene.terminals`), so the measured
resistance is that of one link (or one contact) and nothing else.

* **pair** (k, θ, ratio): droplet 0 (radius 1) and droplet 1 (radius q = ``ratio``) with centre
  distance d = k·r̄, r̄ = (1 + q)/2, along e = (cos θ, sin θ, 0). The pair is centred in a box
  x ∈ [0, L] that leaves ``gap`` of elastomer between the liquid metal and each grip,
  L = d cos θ + 1 + q + 2·gap, and ``margin`` laterally.
  Terminals: the half of droplet 0 behind the plane through its centre normal to e (φ = 0),
  and the half of droplet 1 beyond the plane through its centre (φ = 1). Those planes are
  the droplets' mid-planes: in a straight periodic chain they are equipotential by symmetry, so
  the pair's resistance between them is exactly one link of the chain (neck plus one droplet of
  bulk, the per-link share of the network model); at an angle they are the natural extension.
* **contact** (h): one unit droplet whose centre lies at x = h inside the box, cut by the face
  x = 0 in a disc of radius √(1 − h²); L = h + 1 + gap. Terminals: the face x = 0 (φ = 0, as in
  every scene) and the half of the droplet beyond the plane x = h (φ = 1): one contact of the
  network model, from the electrode to the droplet's node.

Each terminal is (centre, radius, normal): the liquid metal within the droplet whose offset from
the centre has a positive component along the normal.
"""

from __future__ import annotations

import math

import numpy as np

from .build import mirror_planes, scene_box
from .graph import overlap_links
from .scene import Scene

__all__ = ["build_terminal_scene"]


def build_terminal_scene(g) -> Scene:
    """Scene of a ``pair`` or ``contact`` geometry spec (module docstring)."""
    if g.family == "pair":
        q = float(g.ratio)
        d = g.k * 0.5 * (1.0 + q)
        t = math.radians(g.theta)
        e = np.array([math.cos(t), math.sin(t), 0.0])
        length = d * e[0] + 1.0 + q + 2.0 * g.gap
        c0 = np.array([g.gap + 1.0, 0.0, 0.0])
        c = np.vstack([c0, c0 + d * e])
        c[:, 1] -= 0.5 * ((c[:, 1] - [1.0, q]).min() + (c[:, 1] + [1.0, q]).max())
        c[np.abs(c) < 1e-13] = 0.0
        r = np.array([1.0, q])
        terminals = ((tuple(c[0]), 1.0, tuple(-e)), (tuple(c[1]), q, tuple(e)))
    else:
        length = g.h + 1.0 + g.gap
        c = np.array([[g.h, 0.0, 0.0]])
        r = np.array([1.0])
        terminals = ("face",
                     (tuple(c[0]), 1.0, (1.0, 0.0, 0.0)))
    box_lo, box_hi = scene_box(c, r, length, g.margin)
    # a mirror plane is used only if it maps each terminal onto itself (a pair across the
    # stretch, θ = 90°, is mirrored in y onto the other terminal: antisymmetric potential)
    mirror = tuple(m for m in mirror_planes(c, r)
                   if m == "z" or g.family == "contact" or g.theta == 0.0)
    return Scene(family=g.family, centres=c, radii=r, box_lo=box_lo, box_hi=box_hi,
                 links=overlap_links(c, r), family_gamma=math.nan, path=None,
                 mirror=mirror, terminals=terminals)
