"""Synthetic RGB-D frames with exact ground truth: gloves are spheres rendered analytically (ray-sphere
intersection per pixel), optionally behind an occluding plane."""
from __future__ import annotations

import numpy as np

K = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])
GREEN = (25, 190, 50)  # the fake BOW's left glove (0.1, 0.75, 0.2)
PURPLE = (180, 25, 205)  # right glove (0.7, 0.1, 0.8)


def frame(spheres, size=(480, 640), K=K, background=3.0, occluder=None):
    """rgb (H, W, 3) uint8 and depth (H, W) float32 [m].

    ``spheres``: list of (centre (3,) in the optical frame [m], radius [m], rgb colour).
    ``occluder``: (v_from, depth [m], rgb): rows from ``v_from`` down are covered by a plane at that depth
    (a sheet in front of the lower part of a glove).
    """
    H, W = size
    v, u = np.mgrid[0:H, 0:W].astype(float)
    d = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)  # z = 1 rays
    depth = np.full((H, W), background)
    rgb = np.full((H, W, 3), 128, np.uint8)
    for centre, radius, colour in spheres:
        c = np.asarray(centre, float)
        a = np.sum(d * d, axis=-1)
        b = -2.0 * d @ c
        disc = b * b - 4 * a * (c @ c - radius ** 2)
        hit = disc >= 0
        t = np.where(hit, (-b - np.sqrt(np.where(hit, disc, 0))) / (2 * a), np.inf)
        closer = hit & (t < depth)
        depth[closer] = t[closer]
        # Lambert shading from the camera direction keeps the hue, varies the value
        n = d[closer] * t[closer, None] - c
        shade = np.clip(-np.sum(n * d[closer], axis=1) / (radius * np.linalg.norm(d[closer], axis=1)), 0.4, 1.0)
        rgb[closer] = (np.array(colour)[None, :] * shade[:, None]).astype(np.uint8)
    if occluder is not None:
        v_from, z, colour = occluder
        cover = (v >= v_from) & (z < depth)
        depth[cover] = z
        rgb[cover] = colour
    return rgb, depth.astype(np.float32)
