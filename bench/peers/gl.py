#!/usr/bin/env python3
"""gl.py SCENE.json OUT.gl -- translates a scene for gl_sphere (fixed-function OpenGL).

Prints one line of JSON: {"exact": bool, "notes": [...]}: "exact" means every term
maps onto GL's lighting equation; the tessellation and GL's float arithmetic are
approximations at any level, which is what the benchmark measures.

The mapping (OpenGL 1.x fixed-function lighting, glLight/glMaterial/glLightModel):
- material ambient/diffuse/specular/emission/shininess -> glMaterial (shininess
  is limited to [0, 128] in GL: larger values are clamped);
- ambient lights -> their sum as GL_LIGHT_MODEL_AMBIENT (GL multiplies it by the
  material ambient: the same ka * color);
- directional -> w = 0 position -direction; point -> w = 1; spot -> GL_SPOT_DIRECTION,
  GL_SPOT_CUTOFF (0..90 or 180, as ours), GL_SPOT_EXPONENT (limited to 128);
  attenuation kc, kl, kq -> GL's three attenuation factors (the same formula);
  GL has 8 lights: more non-ambient lights are dropped;
- "local_viewer" -> GL_LIGHT_MODEL_LOCAL_VIEWER; perspective fov -> gluPerspective
  (vertical, as ours), orthographic -> glOrtho with the view height;
- GL's specular is Blinn-Phong (N.H); a "phong" scene is rendered with N.H and the same
  exponent, which is a different highlight (noted);
- samples > 1 are rendered with one sample (no multisampling); GL is one-sided here
  (the eye is outside the sphere in every bench scene).
"""
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
import scenejson  # noqa: E402


def f3(v):
    return "%.9g %.9g %.9g" % tuple(v)


def translate(sc, out):
    notes = []
    img, cam, mat = sc["image"], sc["camera"], sc["material"]
    C, r = sc["sphere"]["center"], float(sc["sphere"]["radius"])
    lines = ["size %d %d" % (img["width"], img["height"]), "bits %d" % img["bit_depth"],
             "srgb %d" % (img["encoding"] == "srgb"), "alpha %d" % bool(img["alpha"]),
             "ortho %d %.17g %.17g" % (cam["projection"] == "orthographic", cam["fov"],
                                       cam["view_height"]),
             "local_viewer %d" % bool(sc["model"]["local_viewer"]),
             "eye " + f3(cam["eye"]), "look " + f3(cam["look_at"]), "up " + f3(cam["up"]),
             "sphere %s %.17g" % (f3(C), r), "bg " + f3([min(1, max(0, b)) for b in img["background"]])]
    d = math.sqrt(sum((cam["eye"][i] - C[i]) ** 2 for i in range(3)))
    lines.append("clip %.17g %.17g" % (max(d - 1.5 * r, 1e-3 * r), d + 1.5 * r))
    for k in ("ambient", "diffuse", "specular", "emission"):
        lines.append("%s %s" % (k, f3(mat[k])))
    n = float(mat["shininess"])
    if n > 128:
        notes.append("shininess %g clamped to GL's 128" % n)
        n = 128.0
    lines.append("shininess %.9g" % n)
    if sc["model"]["specular"] == "phong" and any(mat["specular"]):
        notes.append("phong specular rendered as GL's blinn-phong")
    gamb = [0.0, 0.0, 0.0]
    nl = 0
    for l in sc["lights"]:
        if l["type"] == "ambient":
            gamb = [gamb[i] + l["color"][i] for i in range(3)]
            continue
        if nl == 8:
            notes.append("more than 8 lights: dropped")
            continue
        nl += 1
        if l["type"] == "directional":
            dd = l["direction"]
            pos = "%s 0" % f3([-dd[0], -dd[1], -dd[2]])
            sdir, att, cut, ex = [0, 0, -1], [1, 0, 0], 180.0, 0.0
        else:
            pos = "%s 1" % f3(l["position"])
            att = l["attenuation"]
            if l["type"] == "spot":
                sdir, cut, ex = l["direction"], float(l["cutoff"]), float(l["exponent"])
                if ex > 128:
                    notes.append("spot exponent %g clamped to 128" % ex)
                    ex = 128.0
            else:
                sdir, cut, ex = [0, 0, -1], 180.0, 0.0
        lines.append("light %s %s %s %s %s %s %.9g %.9g" % (pos, f3(l["ambient"]), f3(l["diffuse"]),
                                                       f3(l["specular"]), f3(sdir), f3(att), cut, ex))
    lines.append("global_ambient " + f3(gamb))
    if img["samples"] > 1:
        notes.append("samples %d rendered with 1 (no multisampling)" % img["samples"])
    with open(out, "w") as f:
        f.write("\n".join(lines) + "\n")
    return {"exact": not notes, "notes": notes}


def main():
    print(json.dumps(translate(scenejson.load(sys.argv[1]), sys.argv[2])))


if __name__ == "__main__":
    main()
