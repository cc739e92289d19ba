#!/usr/bin/env python3
"""numpy_peer.py SCENE.json OUT.png -- the scene rendered the way a Python user would.

numpy float64, vectorised over the whole image, the contract's formulas as written
(textbook b^2 - 4ac, ** for powers), np.round(v * 255) for the output (half to even
on the double product), PIL to write the PNG. 16-bit RGB(A) PNGs, which PIL cannot
write, are written with zlib by hand (filter 0, big-endian samples, as PNG requires).
Run as a whole process: its time includes starting Python and importing numpy.
"""
import struct
import sys
import zlib

import numpy as np

sys.path.insert(0, __import__("os").path.dirname(__file__))
import scenejson  # noqa: E402


def normalize(a):
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def shade(sc, P, N, V):
    m = sc["material"]
    ka, kd, ks = (np.array(m[k], dtype=np.float64) for k in ("ambient", "diffuse", "specular"))
    I = np.broadcast_to(np.array(m["emission"], dtype=np.float64), P.shape).copy()
    for l in sc["lights"]:
        if l["type"] == "ambient":
            I += ka * np.array(l["color"])
            continue
        if l["type"] == "directional":
            L = np.broadcast_to(normalize(-np.array(l["direction"], dtype=np.float64)), P.shape)
            fac = np.ones(P.shape[:-1])
        else:
            d = np.array(l["position"], dtype=np.float64) - P
            dist = np.linalg.norm(d, axis=-1)
            with np.errstate(divide="ignore", invalid="ignore"):
                L = d / dist[..., None]
            kc, kl, kq = l["attenuation"]
            fac = np.where(dist > 0, 1.0 / (kc + kl * dist + kq * dist * dist), 0.0)
            if l["type"] == "spot" and l["cutoff"] != 180:
                S = normalize(np.array(l["direction"], dtype=np.float64))
                c = -(L @ S)
                spot = np.where(c < np.cos(np.radians(l["cutoff"])), 0.0,
                                np.abs(c) ** l["exponent"])
                fac = fac * spot
            L = np.nan_to_num(L)
        ndl = np.sum(N * L, axis=-1)
        diff = np.maximum(ndl, 0.0)
        if sc["model"]["specular"] == "phong":
            R = 2.0 * ndl[..., None] * N - L
            s = np.maximum(np.sum(R * V, axis=-1), 0.0)
        else:
            H = L + V
            hl = np.linalg.norm(H, axis=-1)
            with np.errstate(divide="ignore", invalid="ignore"):
                s = np.where(hl > 0, np.sum(N * H, axis=-1) / hl, 0.0)
            s = np.maximum(s, 0.0)
        spec = np.where(ndl > 0, s ** m["shininess"], 0.0)
        I += fac[..., None] * (ka * np.array(l["ambient"]) +
                               kd * np.array(l["diffuse"]) * diff[..., None] +
                               ks * np.array(l["specular"]) * spec[..., None])
    return I


def render(sc):
    img, cam = sc["image"], sc["camera"]
    W, H, k = img["width"], img["height"], img["samples"]
    rx, ry, rw, rh = img["region"]
    w, u, v = (np.array(a) for a in scenejson.basis(cam))
    E = np.array(cam["eye"], dtype=np.float64)
    C = np.array(sc["sphere"]["center"], dtype=np.float64)
    r = float(sc["sphere"]["radius"])
    a = W / H
    persp = cam["projection"] == "perspective"
    bg = np.clip(np.array(img["background"], dtype=np.float64), 0, 1)
    ii, jj = np.meshgrid(np.arange(rx, rx + rw, dtype=np.float64),
                         np.arange(ry, ry + rh, dtype=np.float64))
    total = np.zeros((rh, rw, 3))
    hitsum = np.zeros((rh, rw, 3))
    hits = np.zeros((rh, rw))
    for q in range(k):
        for p in range(k):
            x = 2.0 * (ii + (p + 0.5) / k) / W - 1.0
            y = 1.0 - 2.0 * (jj + (q + 0.5) / k) / H
            if persp:
                t = np.tan(np.radians(cam["fov"]) / 2)
                D = normalize(w + (x * a * t)[..., None] * u + (y * t)[..., None] * v)
                O = np.broadcast_to(E, D.shape)
            else:
                h = cam["view_height"] / 2
                O = E + (x * a * h)[..., None] * u + (y * h)[..., None] * v
                D = np.broadcast_to(w, O.shape)
            oc = O - C
            b = 2.0 * np.sum(oc * D, axis=-1)
            c = np.sum(oc * oc, axis=-1) - r * r
            disc = b * b - 4.0 * c
            sq = np.sqrt(np.maximum(disc, 0.0))
            t0, t1 = (-b - sq) / 2.0, (-b + sq) / 2.0
            th = np.where(t0 > 0, t0, t1)
            hit = (disc >= 0) & (th > 0)
            P = O + th[..., None] * D
            N = normalize(P - C)
            inside = np.linalg.norm(oc, axis=-1) < r
            N = np.where(inside[..., None], -N, N)
            if persp and sc["model"]["local_viewer"]:
                V = normalize(E - P)
            else:
                V = np.broadcast_to(-w, P.shape)
            I = np.clip(shade(sc, P, N, V), 0.0, 1.0)
            I = np.where(hit[..., None], I, bg)
            total += I
            hitsum += np.where(hit[..., None], I, 0.0)
            hits += hit
    n = k * k
    if img["alpha"]:
        with np.errstate(divide="ignore", invalid="ignore"):
            col = np.where(hits[..., None] > 0, hitsum / hits[..., None], bg)
    else:
        col = total / n
    if img["encoding"] == "srgb":
        col = np.where(col <= 0.0031308, 12.92 * col, 1.055 * col ** (1 / 2.4) - 0.055)
    if img["alpha"]:
        col = np.concatenate([col, (hits / n)[..., None]], axis=-1)
    maxv = 65535 if img["bit_depth"] == 16 else 255
    return np.round(col * maxv).astype(np.uint16 if maxv > 255 else np.uint8)


def write_png16(path, px):
    h, w, ch = px.shape
    raw = b"".join(b"\0" + px[j].astype(">u2").tobytes() for j in range(h))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + \
            struct.pack(">I", zlib.crc32(tag + data) & 0xffffffff)
    ihdr = struct.pack(">IIBBBBB", w, h, 16, 6 if ch == 4 else 2, 0, 0, 0)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) +
                chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def main():
    sc = scenejson.load(sys.argv[1])
    px = render(sc)
    if px.dtype == np.uint16:
        write_png16(sys.argv[2], px)
    else:
        from PIL import Image
        Image.fromarray(px, "RGBA" if px.shape[2] == 4 else "RGB").save(sys.argv[2])


if __name__ == "__main__":
    main()
