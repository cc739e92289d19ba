"""scenejson.py -- a scene JSON (shared/scene-v1.1.md) with every default filled in.

Shared by the peer translators (pov.py, gl.py) and the numpy peer, so that the
three read a scene exactly the same way. No validation beyond what the bench
scenes need: the bench only feeds it scenes that phongd accepts.
"""
import json
import math

MATERIAL = {"ambient": [0.2] * 3, "diffuse": [0.8] * 3, "specular": [0.0] * 3,
            "shininess": 0.0, "emission": [0.0] * 3}
LIGHT = {
    "ambient": {"color": [0.2] * 3},
    "directional": {"direction": [-1.0, -1.0, -1.0]},
    "point": {"position": [5.0, 5.0, 5.0], "attenuation": [1.0, 0.0, 0.0]},
    "spot": {"position": [0.0, 5.0, 5.0], "direction": [0.0, -1.0, -1.0], "cutoff": 30.0,
             "exponent": 0.0, "attenuation": [1.0, 0.0, 0.0]},
}
LIGHT_COLORS = {"ambient": [0.0] * 3, "diffuse": [1.0] * 3, "specular": [1.0] * 3}


def _fill(given, defaults):
    out = {k: (list(v) if isinstance(v, list) else v) for k, v in defaults.items()}
    for k, v in (given or {}).items():
        out[k] = v
    return out


def load(path):
    with open(path, "rb") as f:
        return complete(json.load(f))


def complete(doc):
    """Returns a new dict with every member of the contract present."""
    sph = _fill(doc.get("sphere"), {"center": [0.0, 0.0, 0.0], "radius": 1.0})
    c, r = sph["center"], float(sph["radius"])
    mat = _fill(doc.get("material"), MATERIAL)
    cam = _fill(doc.get("camera"), {"projection": "perspective",
                                    "eye": [c[0], c[1], c[2] + 4.0 * r], "look_at": list(c),
                                    "up": [0.0, 1.0, 0.0], "fov": 45.0, "view_height": 2.5})
    model = _fill(doc.get("model"), {"specular": "phong", "local_viewer": True})
    img = _fill(doc.get("image"), {"width": 512, "height": 512, "background": [0.0] * 3,
                                   "samples": 1, "bit_depth": 8, "encoding": "linear",
                                   "alpha": False})
    if "region" not in img:
        img["region"] = [0, 0, img["width"], img["height"]]
    if "lights" in doc:
        lights = []
        for l in doc["lights"]:
            t = l["type"]
            base = dict(LIGHT[t])
            if t != "ambient":
                base.update(LIGHT_COLORS)
            full = _fill(l, base)
            lights.append(full)
    else:
        d = [cam["look_at"][i] - cam["eye"][i] for i in range(3)]
        lights = [{"type": "ambient", "color": [0.2] * 3},
                  dict(_fill({"type": "directional", "direction": d}, LIGHT_COLORS))]
    return {"sphere": sph, "material": mat, "lights": lights, "camera": cam, "model": model,
            "image": img}


def sub(a, b):
    return [a[i] - b[i] for i in range(3)]


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def norm(a):
    n = math.sqrt(dot(a, a))
    return [a[0] / n, a[1] / n, a[2] / n]


def basis(cam):
    """The contract's camera frame (w forward, u right, v up)."""
    w = norm(sub(cam["look_at"], cam["eye"]))
    u = norm(cross(w, cam["up"]))
    v = cross(u, w)
    return w, u, v
