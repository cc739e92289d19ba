#!/usr/bin/env python3
"""pov.py SCENE.json OUT_BASE -- translates a scene into POV-Ray 3.7 SDL.

Writes OUT_BASE.pov and OUT_BASE.ini; `povray OUT_BASE.ini` then renders
OUT_BASE.png. Prints one line of JSON: {"exact": bool, "notes": [...]} -- exact
is true when every term of the scene maps onto POV-Ray exactly (up to POV-Ray's
own arithmetic), the notes say what was approximated.

The mapping (POV-Ray 3.7 source, backend/render/trace.cpp, checked against the
reference by the benchmark itself):
- coordinates: POV-Ray is left-handed; every z is negated, which mirrors the
  scene and the handedness together and so leaves the picture unchanged.
- camera: `location`, `look_at`, `sky` = up, `up y`, `right x * width/height`,
  horizontal `angle` = 2 atan(tan(fov/2) * width/height) (POV-Ray's angle is
  horizontal, ours vertical); orthographic: `up y * view_height`, `right x *
  view_height * aspect`.
- material: pigment = kd, `diffuse 1`, `brilliance 1`; Lambert's |N.L| * kd * Ld
  is POV-Ray's diffuse exactly. `ambient` = (ke + ka * sum of ambient colours +
  ka * La of lights whose att * spot is 1) / kd per channel with `ambient_light
  1` (POV-Ray multiplies ambient by the pigment): exact where kd > 0.
- specular: "phong" -> `phong ks phong_size n` (POV-Ray reflects the eye ray and
  dots it with L: the same R.V); "blinn-phong" -> `specular ks roughness 1/n`
  (POV-Ray normalises (V + L) / 2: the same N.H). Both multiply the light colour,
  not the pigment, so ks must be grey and each light's specular colour equal to
  its diffuse colour for an exact match; otherwise the mean of ks is used and
  the light gets its diffuse colour. POV-Ray drops phong highlights below
  cos 0.0008 when phong_size >= 60 (invisible at 8 bit). shininess 0 cannot
  be expressed for blinn-phong (roughness 1/0).
- lights: directional -> `parallel` light with `point_at`, point -> point light,
  spot -> `spotlight radius = falloff = cutoff, tightness = exponent` (POV-Ray's
  pow(c, tightness) with a hard edge where radius = falloff: exact), cutoff 180
  -> a point light. Not `shadowless`: POV-Ray's shadowless lights are fill
  lights without highlights; one sphere casts no shadow on its own lit side. Attenuation 1/(kc + kl d + kq d^2) -> `fade_distance`/`fade_power`
  (2 / (1 + (d/fd)^fp)) with the colour scaled: exact when only one of kl, kq
  is non-zero; otherwise approximated by the constant value at the distance of
  the light to the sphere's centre. A light's own ambient term scaled by a
  distance-dependent att or spot is folded in at the sphere's centre (approximate).
- image: `+FN` PNG, Bits_Per_Color 8 or 16, File_Gamma 1 (linear) or sRGB,
  Antialias off (samples > 1 are rendered with one sample per pixel: POV-Ray's
  adaptive antialiasing has no exact k x k grid), alpha via Output_Alpha (POV-Ray
  leaves transparent pixels black; the comparison ignores the colour of pixels
  that are fully transparent in both images). region -> whole image (the bench
  renders whole images).
"""
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
import scenejson  # noqa: E402


def z(v):
    return [float(v[0]), float(v[1]), -float(v[2])]


def vec(v):
    return "<%.17g, %.17g, %.17g>" % tuple(v)


def translate(sc, base):
    notes = []
    img, cam, mat = sc["image"], sc["camera"], sc["material"]
    W, H = img["width"], img["height"]
    aspect = W / H
    C = sc["sphere"]["center"]
    kd, ka, ks, ke = mat["diffuse"], mat["ambient"], mat["specular"], mat["emission"]
    model = sc["model"]["specular"]
    n = float(mat["shininess"])
    amb = list(ke)
    lights = []
    for l in sc["lights"]:
        t = l["type"]
        if t == "ambient":
            amb = [amb[i] + ka[i] * l["color"][i] for i in range(3)]
            continue
        col = list(l["diffuse"])
        if any(abs(l["specular"][i] - col[i]) > 0 for i in range(3)) and any(ks):
            notes.append("light specular colour %s != diffuse %s: diffuse used" %
                         (l["specular"], col))
        scale = 1.0
        fade = ""
        if t == "directional":
            d = z(l["direction"])
            p = [C[0] - 1e3 * d[0], C[1] - 1e3 * d[1], -C[2] - 1e3 * d[2]]
            body = "%s color rgb %%s parallel point_at %s" % (vec(p), vec(z(C)))
        else:
            pos = z(l["position"])
            kc, kl, kq = (float(a) for a in l["attenuation"])
            dist = math.sqrt(sum((l["position"][i] - C[i]) ** 2 for i in range(3)))
            if kl == 0 and kq == 0:
                scale = 1.0 / kc
            elif kc > 0 and (kl == 0 or kq == 0):
                power = 1 if kq == 0 else 2
                fd = kc / kl if power == 1 else math.sqrt(kc / kq)
                scale = 1.0 / (2.0 * kc)
                fade = " fade_distance %.17g fade_power %d" % (fd, power)
            else:
                scale = 1.0 / (kc + kl * dist + kq * dist * dist)
                notes.append("attenuation %s: constant %.4g (its value at the sphere centre)" %
                             (l["attenuation"], scale))
            if t == "spot" and l["cutoff"] != 180:
                tgt = [pos[i] + z(l["direction"])[i] for i in range(3)]
                body = ("%s color rgb %%s spotlight point_at %s radius %.17g falloff %.17g "
                        "tightness %.17g" % (vec(pos), vec(tgt), l["cutoff"], l["cutoff"],
                                             l["exponent"]))
            else:
                body = "%s color rgb %%s" % vec(pos)
            if any(l["ambient"]) and (scale != 1.0 or fade or t == "spot"):
                notes.append("a light's ambient term under attenuation/spot: folded in at the centre")
        if any(l["ambient"]):
            amb = [amb[i] + ka[i] * l["ambient"][i] * scale for i in range(3)]
        lights.append("light_source { " + body % vec([c * scale for c in col]) + fade + " }")
    amb_f = []
    for i in range(3):
        if kd[i] > 0:
            amb_f.append(amb[i] / kd[i])
        else:
            amb_f.append(0.0)
            if amb[i] > 0:
                notes.append("ambient/emission on a channel with kd = 0 cannot be expressed")
    spec = ""
    if any(ks):
        kss = sum(ks) / 3.0
        if max(ks) != min(ks):
            notes.append("non-grey specular %s: mean %.4g used" % (ks, kss))
        if model == "phong":
            spec = "phong %.17g phong_size %.17g" % (kss, n)
        elif n > 0:
            spec = "specular %.17g roughness %.17g" % (kss, 1.0 / n)
        else:
            notes.append("blinn-phong with shininess 0 cannot be expressed: specular dropped")
    if not sc["model"]["local_viewer"] and cam["projection"] == "perspective" and any(ks):
        notes.append("local_viewer false: POV-Ray always uses the local viewer")
    if img["samples"] > 1:
        notes.append("samples %d rendered with 1 (no antialiasing)" % img["samples"])
    w, u, v = scenejson.basis(cam)
    if cam["projection"] == "perspective":
        hang = 2.0 * math.degrees(math.atan(math.tan(math.radians(cam["fov"]) / 2.0) * aspect))
        camtxt = ("camera { perspective location %s look_at %s sky %s up y right x*%.17g "
                  "angle %.17g }" % (vec(z(cam["eye"])), vec(z(cam["look_at"])),
                                     vec(z(cam["up"])), aspect, hang))
    else:
        vh = cam["view_height"]
        camtxt = ("camera { orthographic location %s look_at %s sky %s up y*%.17g right x*%.17g }"
                  % (vec(z(cam["eye"])), vec(z(cam["look_at"])), vec(z(cam["up"])), vh,
                     vh * aspect))
    bg = [min(1.0, max(0.0, b)) for b in img["background"]]
    pov = "\n".join([
        "#version 3.7;",
        "global_settings { assumed_gamma 1.0 ambient_light rgb 1 max_trace_level 1 }",
        camtxt,
        ("background { rgbt <%.17g, %.17g, %.17g, 1> }" % tuple(bg)) if img["alpha"]
        else "background { rgb %s }" % vec(bg),
        *lights,
        "sphere { %s, %.17g" % (vec(z(C)), sc["sphere"]["radius"]),
        "  texture { pigment { rgb %s }" % vec(kd),
        "            finish { ambient rgb %s emission 0 diffuse 1 brilliance 1 %s } } }" %
        (vec(amb_f), spec),
        ""])
    with open(base + ".pov", "w") as f:
        f.write(pov)
    ini = "\n".join([
        "Input_File_Name=%s.pov" % os.path.basename(base),
        "Output_File_Name=%s.png" % os.path.basename(base),
        "Output_File_Type=N",
        "Bits_Per_Color=%d" % img["bit_depth"],
        "File_Gamma=%s" % ("sRGB" if img["encoding"] == "srgb" else "1.0"),
        "Width=%d" % W, "Height=%d" % H,
        "Antialias=off", "Output_Alpha=%s" % ("on" if img["alpha"] else "off"),
        "Display=off", "Verbose=off", "Pause_When_Done=off",
        ""])
    with open(base + ".ini", "w") as f:
        f.write(ini)
    return {"exact": not notes, "notes": notes}


def main():
    sc = scenejson.load(sys.argv[1])
    print(json.dumps(translate(sc, sys.argv[2])))


if __name__ == "__main__":
    main()
