// app.js -- the phongd playground (issue 15), served by the daemon at GET /.
//
// Plain JavaScript, nothing from another host. The scene lives in two forms
// kept in sync: `scene` (an object the controls edit) and the text of
// textarea#scene, which is exactly the body sent to POST /v1/render. Every
// change bumps `version`; one request at a time goes out (pump()), always
// for the newest version, so changes made while a request is in flight are
// folded into the next one and an answer older than the one shown is dropped.
// The camera formulas of the scene contract (api/scene-v1.1.md) place the
// light handles on the image and turn a click into the surface point that
// POST /v1/intensities is asked about.
"use strict";

(function () {
  const $ = (id) => document.getElementById(id);

  // ------------------------------------------------------------ the scene

  const INITIAL = {
    sphere: { center: [0, 0, 0], radius: 1 },
    material: {
      ambient: [0.2, 0.1, 0.06], diffuse: [0.8, 0.42, 0.26],
      specular: [0.9, 0.9, 0.9], shininess: 40, emission: [0, 0, 0],
    },
    lights: [
      { type: "ambient", color: [0.2, 0.2, 0.2] },
      { type: "point", position: [0.7, 0.8, 1.5], attenuation: [1, 0, 0],
        ambient: [0, 0, 0], diffuse: [1, 1, 1], specular: [1, 1, 1] },
      { type: "directional", direction: [1, 0.3, -0.3],
        ambient: [0, 0, 0], diffuse: [0.25, 0.4, 0.9], specular: [0, 0, 0] },
    ],
    camera: { projection: "perspective", eye: [0, 0, 4], look_at: [0, 0, 0], up: [0, 1, 0], fov: 45 },
    model: { specular: "phong", local_viewer: true },
    image: { width: 512, height: 512, background: [0.004, 0.005, 0.008], samples: 2,
             bit_depth: 8, encoding: "srgb" },
  };

  // The contract's defaults, for controls whose member the scene leaves out.
  const DEFAULTS = {
    sphere: { center: [0, 0, 0], radius: 1 },
    material: { ambient: [0.2, 0.2, 0.2], diffuse: [0.8, 0.8, 0.8], specular: [0, 0, 0],
                shininess: 0, emission: [0, 0, 0] },
    camera: { projection: "perspective", up: [0, 1, 0], fov: 45, view_height: 2.5 },
    model: { specular: "phong", local_viewer: true },
    image: { width: 512, height: 512, background: [0, 0, 0], samples: 1, bit_depth: 8,
             encoding: "linear", alpha: false },
  };
  const LIGHT_DEFAULTS = {
    ambient: { color: [0.2, 0.2, 0.2] },
    directional: { direction: [-1, -1, -1], ambient: [0, 0, 0], diffuse: [1, 1, 1], specular: [1, 1, 1] },
    point: { position: [5, 5, 5], attenuation: [1, 0, 0],
             ambient: [0, 0, 0], diffuse: [1, 1, 1], specular: [1, 1, 1] },
    spot: { position: [0, 5, 5], direction: [0, -1, -1], cutoff: 30, exponent: 0,
            attenuation: [1, 0, 0], ambient: [0, 0, 0], diffuse: [1, 1, 1], specular: [1, 1, 1] },
  };
  const LIGHT_KEYS = {
    ambient: ["color"],
    directional: ["direction", "ambient", "diffuse", "specular"],
    point: ["position", "attenuation", "ambient", "diffuse", "specular"],
    spot: ["position", "direction", "cutoff", "exponent", "attenuation", "ambient", "diffuse", "specular"],
  };

  const clone = (x) => JSON.parse(JSON.stringify(x));
  let scene = clone(INITIAL);

  const tokens = (ptr) => (ptr === "" ? [] : ptr.slice(1).split("/")
    .map((t) => t.replace(/~1/g, "/").replace(/~0/g, "~")));
  const isObj = (x) => x !== null && typeof x === "object" && !Array.isArray(x);

  function getAt(obj, ptr) {
    let o = obj;
    for (const t of tokens(ptr)) {
      if (o === null || typeof o !== "object" || !(t in o)) return undefined;
      o = o[t];
    }
    return o;
  }

  function setAt(obj, ptr, value) {
    const ts = tokens(ptr);
    let o = obj;
    for (let k = 0; k < ts.length - 1; k++) {
      if (!isObj(o[ts[k]]) && !Array.isArray(o[ts[k]])) o[ts[k]] = {};
      o = o[ts[k]];
    }
    o[ts[ts.length - 1]] = value;
  }

  // What the daemon uses for a member the scene leaves out.
  function defaultAt(sc, ptr) {
    const ts = tokens(ptr);
    if (ts[0] === "lights") {
      const l = Array.isArray(sc.lights) ? sc.lights[+ts[1]] : undefined;
      const d = l && LIGHT_DEFAULTS[l.type];
      return d ? d[ts[2]] : undefined;
    }
    if (ts[0] === "camera" && (ts[1] === "eye" || ts[1] === "look_at")) {
      const c = vecOr(getAt(sc, "/sphere/center"), [0, 0, 0]);
      const r = numOr(getAt(sc, "/sphere/radius"), 1);
      return ts[1] === "eye" ? [c[0], c[1], c[2] + 4 * r] : c;
    }
    const d = DEFAULTS[ts[0]];
    return d ? d[ts[1]] : undefined;
  }

  // The text of the scene: objects one member a line, arrays of numbers on one.
  function pretty(v, ind) {
    ind = ind || "";
    const inner = ind + "  ";
    if (Array.isArray(v)) {
      if (v.length === 0) return "[]";
      if (v.every((x) => x === null || typeof x !== "object")) return "[" + v.map((x) => JSON.stringify(x)).join(", ") + "]";
      return "[\n" + v.map((x) => inner + pretty(x, inner)).join(",\n") + "\n" + ind + "]";
    }
    if (isObj(v)) {
      const keys = Object.keys(v);
      if (keys.length === 0) return "{}";
      return "{\n" + keys.map((k) => inner + JSON.stringify(k) + ": " + pretty(v[k], inner)).join(",\n") + "\n" + ind + "}";
    }
    return JSON.stringify(v);
  }

  // ------------------------------------------------------------ vectors and the camera

  const numOr = (x, d) => (typeof x === "number" && isFinite(x) ? x : d);
  const isVec = (x) => Array.isArray(x) && x.length === 3 && x.every((c) => typeof c === "number" && isFinite(c));
  const vecOr = (x, d) => (isVec(x) ? x : d);
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
  const mul = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const norm = (a) => mul(a, 1 / Math.sqrt(dot(a, a)));

  // The contract's camera for a scene (defaults filled in), or null when the
  // scene does not give one the formulas can use.
  function cameraOf(sc) {
    if (!isObj(sc)) return null;
    const C = vecOr(getAt(sc, "/sphere/center"), [0, 0, 0]);
    const r = numOr(getAt(sc, "/sphere/radius"), 1);
    const cam = isObj(sc.camera) ? sc.camera : {};
    const E = vecOr(cam.eye, [C[0], C[1], C[2] + 4 * r]);
    const target = vecOr(cam.look_at, C);
    const up = vecOr(cam.up, [0, 1, 0]);
    const img = isObj(sc.image) ? sc.image : {};
    const W = numOr(img.width, 512), H = numOr(img.height, 512);
    const reg = Array.isArray(img.region) && img.region.length === 4 ? img.region : [0, 0, W, H];
    const fwd = sub(target, E);
    if (dot(fwd, fwd) === 0 || !(W >= 1) || !(H >= 1) || !(r > 0)) return null;
    const w = norm(fwd);
    const uu = cross(w, up);
    if (dot(uu, uu) === 0) return null;
    const u = norm(uu), v = cross(u, w);
    return {
      C, r, E, w, u, v, W, H, region: reg, a: W / H,
      ortho: cam.projection === "orthographic",
      t: Math.tan((numOr(cam.fov, 45) * Math.PI) / 360),
      h: numOr(cam.view_height, 2.5) / 2,
    };
  }

  // Image coordinates (pixels from the top left of the full image, fractional)
  // of a world point, or null when it is behind the eye.
  function project(cam, P) {
    const d = sub(P, cam.E);
    const z = dot(d, cam.w);
    let x, y;
    if (cam.ortho) {
      x = dot(d, cam.u) / (cam.a * cam.h);
      y = dot(d, cam.v) / cam.h;
    } else {
      if (z <= 1e-9) return null;
      x = dot(d, cam.u) / (z * cam.a * cam.t);
      y = dot(d, cam.v) / (z * cam.t);
    }
    return { px: ((x + 1) / 2) * cam.W, py: ((1 - y) / 2) * cam.H, z };
  }

  // The world point at image coordinates (px, py) and depth z along w.
  function unproject(cam, px, py, z) {
    const x = (2 * px) / cam.W - 1, y = 1 - (2 * py) / cam.H;
    if (cam.ortho) return add(add(add(cam.E, mul(cam.u, x * cam.a * cam.h)), mul(cam.v, y * cam.h)), mul(cam.w, z));
    return add(cam.E, mul(add(add(cam.w, mul(cam.u, x * cam.a * cam.t)), mul(cam.v, y * cam.t)), z));
  }

  // The contract's ray for image coordinates (px, py) = (i + sx, j + sy), and
  // its first hit with the sphere (smallest t > 0), or null for a miss.
  function hit(cam, px, py) {
    const x = (2 * px) / cam.W - 1, y = 1 - (2 * py) / cam.H;
    let O, D;
    if (cam.ortho) {
      O = add(add(cam.E, mul(cam.u, x * cam.a * cam.h)), mul(cam.v, y * cam.h));
      D = cam.w;
    } else {
      O = cam.E;
      D = norm(add(add(cam.w, mul(cam.u, x * cam.a * cam.t)), mul(cam.v, y * cam.t)));
    }
    const oc = sub(O, cam.C);
    const b = dot(oc, D), c = dot(oc, oc) - cam.r * cam.r;
    const disc = b * b - c;
    if (disc < 0) return null;
    const sq = Math.sqrt(disc);
    // the stable pair of roots: q = -(b + sign(b) sq), t = q and c / q
    const q = -(b + (b >= 0 ? sq : -sq));
    const roots = [q, q !== 0 ? c / q : 0].sort((m, n) => m - n);
    const t = roots[0] > 0 ? roots[0] : roots[1] > 0 ? roots[1] : null;
    return t === null ? null : add(O, mul(D, t));
  }

  // ------------------------------------------------------------ controls

  const controls = [];      // {ptr, show(value)} for every input bound to the scene
  let lightControls = [];   // the part of controls the lights section owns
  let lightShape = null;    // the light types the lights section was built for

  function el(tag, attrs, kids) {
    const e = document.createElement(tag);
    for (const k in attrs || {}) {
      if (k === "class") e.className = attrs[k];
      else if (k === "text") e.textContent = attrs[k];
      else if (k in e && typeof attrs[k] !== "string") e[k] = attrs[k];
      else e.setAttribute(k, attrs[k]);
    }
    for (const c of kids || []) if (c) e.append(c);
    return e;
  }

  function changed(ptr, value) {
    setAt(scene, ptr, value);
    fromScene();
  }

  const round = (x, digits) => Number(x.toFixed(digits));
  const fmt = (x) => (typeof x === "number" ? String(x) : "");

  function bind(list, ptr, show) {
    list.push({ ptr, show });
  }

  function row(label, ptr, input) {
    return el("div", { class: "row", "data-ptr": ptr }, [el("label", { text: label }), input]);
  }

  function numberInput(ptr, opts, list, index) {
    const p = index === undefined ? ptr : ptr + "/" + index;
    const inp = el("input", { type: "number", step: String(opts.step || 0.1), "data-ptr": p,
                              "aria-label": opts.aria || p });
    if (opts.min !== undefined) inp.min = String(opts.min);
    if (opts.max !== undefined) inp.max = String(opts.max);
    if (opts.id) inp.id = opts.id;
    inp.addEventListener("input", () => {
      const x = inp.valueAsNumber;
      if (!isFinite(x)) return; // half-typed: wait for a number
      if (index === undefined) changed(ptr, x);
      else {
        const cur = getAt(scene, ptr);
        const vec = isVec(cur) ? cur.slice() : (defaultAt(scene, ptr) || [0, 0, 0]).slice();
        vec[index] = x;
        changed(ptr, vec);
      }
      opts.after && opts.after(x);
    });
    return inp;
  }

  function numberField(list, label, ptr, opts) {
    const inp = numberInput(ptr, opts || {}, list);
    bind(list, ptr, (v) => { if (document.activeElement !== inp) inp.value = fmt(v); });
    return row(label, ptr, inp);
  }

  const toHex = (c) => "#" + c.map((x) => Math.round(Math.min(1, Math.max(0, numOr(x, 0))) * 255)
    .toString(16).padStart(2, "0")).join("");

  function vecField(list, label, ptr, colour) {
    const box = el("div", { class: colour ? "vec colour" : "vec" });
    const names = colour ? ["r", "g", "b"] : ["x", "y", "z"];
    const inps = [0, 1, 2].map((i) => numberInput(ptr, { step: colour ? 0.05 : 0.1, min: colour ? 0 : undefined,
                                                        aria: label + " " + names[i] }, list, i));
    let swatch = null;
    if (colour) {
      swatch = el("input", { type: "color", "aria-label": label + " colour", "data-ptr": ptr });
      swatch.addEventListener("input", () => {
        const h = swatch.value;
        const c = [1, 3, 5].map((k) => round(parseInt(h.slice(k, k + 2), 16) / 255, 3));
        changed(ptr, c);
        inps.forEach((inp, i) => { inp.value = fmt(c[i]); });
      });
      box.append(swatch);
    }
    inps.forEach((i) => box.append(i));
    bind(list, ptr, (v) => {
      inps.forEach((inp, i) => {
        if (document.activeElement !== inp) inp.value = Array.isArray(v) ? fmt(v[i]) : "";
      });
      if (swatch && isVec(v)) swatch.value = toHex(v);
    });
    return row(label, ptr, box);
  }

  function selectField(list, label, ptr, options) {
    const sel = el("select", { "data-ptr": ptr, "aria-label": label });
    for (const [value, text] of options) sel.append(el("option", { value: String(value), text }));
    sel.addEventListener("change", () => {
      const o = options.find(([value]) => String(value) === sel.value);
      changed(ptr, o[0]);
    });
    bind(list, ptr, (v) => { sel.value = String(v); });
    return row(label, ptr, sel);
  }

  function checkField(list, label, ptr) {
    const box = el("input", { type: "checkbox", "data-ptr": ptr, "aria-label": label });
    box.addEventListener("change", () => changed(ptr, box.checked));
    bind(list, ptr, (v) => { box.checked = v === true; });
    return row(label, ptr, box);
  }

  // A slider and a number for one member; slider positions map to values
  // through toValue / toSlider (linear, or the shininess' log scale).
  function sliderField(list, label, ptr, o) {
    const slider = el("input", { type: "range", min: String(o.smin), max: String(o.smax),
                                 step: String(o.sstep || 1), "data-ptr": ptr, "aria-label": label });
    if (o.id) slider.id = o.id;
    const num = numberInput(ptr, { step: o.step, min: o.min, max: o.max, id: o.id ? o.id + "-value" : undefined,
                                   aria: label + " value", after: (x) => { slider.value = String(o.toSlider(x)); } }, list);
    slider.addEventListener("input", () => {
      const x = o.toValue(+slider.value);
      num.value = fmt(x);
      changed(ptr, x);
    });
    bind(list, ptr, (v) => {
      if (document.activeElement !== num) num.value = fmt(v);
      if (typeof v === "number" && document.activeElement !== slider) slider.value = String(o.toSlider(v));
    });
    return row(label, ptr, el("div", { class: "slider" }, [slider, num]));
  }

  // shininess: slider 0 is 0, then 10^-1 ... 10^4 on a log scale (3 digits)
  const SHINE_STEPS = 1000;
  const shineValue = (s) => (s <= 0 ? 0 : Number(Math.pow(10, (5 * s) / SHINE_STEPS - 1).toPrecision(3)));
  const shineSlider = (x) => (x <= 0 ? 0 : Math.min(SHINE_STEPS, Math.max(1, Math.round(((Math.log10(x) + 1) * SHINE_STEPS) / 5))));
  const linear = (x) => x;

  function section(title, ptr, open, kids) {
    const d = el("details", { class: "section", "data-ptr": ptr }, [el("summary", { text: title })].concat(kids));
    d.open = open;
    return d;
  }

  function buildControls() {
    const c = controls;
    const root = $("controls");
    root.append(
      section("Material", "/material", true, [
        vecField(c, "ambient", "/material/ambient", true),
        vecField(c, "diffuse", "/material/diffuse", true),
        vecField(c, "specular", "/material/specular", true),
        sliderField(c, "shininess", "/material/shininess", { id: "shininess", smin: 0, smax: SHINE_STEPS,
          toValue: shineValue, toSlider: shineSlider, step: 1, min: 0 }),
        vecField(c, "emission", "/material/emission", true),
      ]),
      section("Lights", "/lights", true, [el("div", { id: "lights" }), el("div", { class: "add" }, [
        el("span", { class: "muted", text: "add" }),
        ...["ambient", "directional", "point", "spot"].map((t) => {
          const b = el("button", { type: "button", id: "add-" + t, text: t });
          b.addEventListener("click", () => addLight(t));
          return b;
        }),
      ])]),
      section("Camera", "/camera", true, [
        selectField(c, "projection", "/camera/projection", [["perspective", "perspective"], ["orthographic", "orthographic"]]),
        vecField(c, "eye", "/camera/eye", false),
        vecField(c, "look at", "/camera/look_at", false),
        vecField(c, "up", "/camera/up", false),
        sliderField(c, "fov", "/camera/fov", { smin: 1, smax: 179, toValue: linear, toSlider: linear, step: 1 }),
        numberField(c, "view height", "/camera/view_height", { step: 0.1, min: 0 }),
      ]),
      section("Model", "/model", true, [
        selectField(c, "specular", "/model/specular", [["phong", "Phong"], ["blinn-phong", "Blinn-Phong"]]),
        checkField(c, "local viewer", "/model/local_viewer"),
      ]),
      section("Image", "/image", true, [
        numberField(c, "width", "/image/width", { step: 1, min: 1 }),
        numberField(c, "height", "/image/height", { step: 1, min: 1 }),
        numberField(c, "samples", "/image/samples", { step: 1, min: 1, max: 16 }),
        selectField(c, "bit depth", "/image/bit_depth", [[8, "8 bit"], [16, "16 bit"]]),
        selectField(c, "encoding", "/image/encoding", [["linear", "linear"], ["srgb", "sRGB"]]),
        vecField(c, "background", "/image/background", true),
        checkField(c, "alpha", "/image/alpha"),
      ]),
      section("Sphere", "/sphere", false, [
        vecField(c, "center", "/sphere/center", false),
        numberField(c, "radius", "/sphere/radius", { step: 0.1, min: 0 }),
      ]),
    );
  }

  // The lights section, rebuilt when the number or types of lights change.
  function buildLights() {
    const box = $("lights");
    box.replaceChildren();
    lightControls = [];
    const ls = scene.lights;
    if (!Array.isArray(ls)) {
      box.append(el("p", { class: "muted", text: "No \"lights\": the daemon's default ambient light and white " +
                                                   "directional light from the eye. Adding a light starts from those." }));
      return;
    }
    if (ls.length === 0) box.append(el("p", { class: "muted", text: "\"lights\": [] is darkness (emission only)." }));
    ls.forEach((l, i) => {
      const type = isObj(l) && LIGHT_KEYS[l.type] ? l.type : null;
      const rm = el("button", { type: "button", class: "remove", text: "×", title: "remove this light",
                                "aria-label": "remove light " + (i + 1) });
      rm.addEventListener("click", () => { scene.lights.splice(i, 1); fromScene(); });
      const card = el("div", { class: "light", "data-ptr": "/lights/" + i }, [
        el("div", { class: "lighthead" }, [el("span", { class: "badge", text: String(i + 1) }),
          el("span", { text: type || "unknown type" }), rm]),
      ]);
      for (const k of type ? LIGHT_KEYS[type] : []) {
        const ptr = "/lights/" + i + "/" + k;
        if (k === "cutoff") card.append(sliderField(lightControls, k, ptr, { smin: 0, smax: 90, toValue: linear, toSlider: linear, step: 1, min: 0 }));
        else if (k === "exponent") card.append(numberField(lightControls, k, ptr, { step: 1, min: 0 }));
        else if (k === "position" || k === "direction") card.append(vecField(lightControls, k, ptr, false));
        else if (k === "attenuation") card.append(vecField(lightControls, k, ptr, false));
        else card.append(vecField(lightControls, k, ptr, true));
      }
      box.append(card);
    });
  }

  function addLight(type) {
    if (!Array.isArray(scene.lights)) {
      // spell out the daemon's default lights first, so the picture only gains one
      const cam = cameraOf(scene);
      scene.lights = [{ type: "ambient", color: [0.2, 0.2, 0.2] }];
      if (cam) scene.lights.push({ type: "directional", direction: cam.w.map((x) => round(x, 6)),
                                   ambient: [0, 0, 0], diffuse: [1, 1, 1], specular: [1, 1, 1] });
    }
    scene.lights.push(Object.assign({ type }, clone(LIGHT_DEFAULTS[type])));
    fromScene();
  }

  function refreshControls() {
    const shape = Array.isArray(scene.lights) ? JSON.stringify(scene.lights.map((l) => (isObj(l) ? l.type : null))) : "default";
    if (shape !== lightShape) {
      lightShape = shape;
      buildLights();
    }
    for (const c of controls.concat(lightControls)) {
      const v = getAt(scene, c.ptr);
      c.show(v === undefined ? defaultAt(scene, c.ptr) : v);
    }
  }

  // ------------------------------------------------------------ text <-> scene

  const ta = $("scene");
  let version = 0;

  // The controls changed the scene: rewrite the text, render.
  function fromScene() {
    ta.value = pretty(scene);
    markText(null);
    refreshControls();
    bump();
  }

  // The text changed: take the scene from it if it is JSON, render the text as it is.
  function fromText() {
    let parsed;
    try { parsed = JSON.parse(ta.value); } catch (e) { parsed = undefined; }
    if (isObj(parsed)) {
      scene = parsed;
      refreshControls();
    }
    markText(null);
    bump();
  }

  function parsedText() {
    try {
      const p = JSON.parse(ta.value);
      return isObj(p) ? p : null;
    } catch (e) {
      return null;
    }
  }

  function bump() {
    version++;
    placeHandles();
    pump();
  }

  // Where the member at a JSON pointer is in the text: [start, end) of its
  // key and value (or the value alone in an array), or null. A hand-written
  // scanner: JSON.parse does not say where things are.
  function locate(text, pointer) {
    const spans = new Map();
    let i = 0;
    const n = text.length;
    const ws = () => { while (i < n && " \t\r\n".includes(text[i])) i++; };
    const str = () => {
      const s = i++;
      while (i < n && text[i] !== "\"") i += text[i] === "\\" ? 2 : 1;
      i++;
      return JSON.parse(text.slice(s, i));
    };
    const esc = (k) => k.replace(/~/g, "~0").replace(/\//g, "~1");
    const value = (ptr, keyStart) => {
      ws();
      const s = i;
      if (text[i] === "{") {
        i++; ws();
        if (text[i] === "}") i++;
        else for (;;) {
          ws();
          const ks = i;
          if (text[i] !== "\"") throw new Error("key");
          const k = str();
          ws();
          if (text[i] !== ":") throw new Error("colon");
          i++;
          value(ptr + "/" + esc(k), ks);
          ws();
          if (text[i] === ",") { i++; continue; }
          if (text[i] === "}") { i++; break; }
          throw new Error("object");
        }
      } else if (text[i] === "[") {
        i++; ws();
        if (text[i] === "]") i++;
        else for (let k = 0; ; k++) {
          value(ptr + "/" + k);
          ws();
          if (text[i] === ",") { i++; continue; }
          if (text[i] === "]") { i++; break; }
          throw new Error("array");
        }
      } else if (text[i] === "\"") {
        str();
      } else {
        while (i < n && !",]} \t\r\n".includes(text[i])) i++;
        if (i === s) throw new Error("value");
      }
      spans.set(ptr, [keyStart === undefined ? s : keyStart, i]);
    };
    try { value(""); } catch (e) { /* the spans found before the error still count */ }
    let p = pointer;
    for (;;) {
      if (spans.has(p) && p !== "") return spans.get(p);
      if (p === "") return null;
      p = p.slice(0, p.lastIndexOf("/"));
    }
  }

  // Highlights [start, end) of the text (null: nothing) in the backdrop behind it.
  function markText(range) {
    const bd = $("backdrop");
    const text = ta.value;
    if (!range) {
      bd.replaceChildren(document.createTextNode(text + "\n"));
      return;
    }
    const mark = el("mark", { text: text.slice(range[0], range[1]) || " " });
    bd.replaceChildren(document.createTextNode(text.slice(0, range[0])), mark,
                       document.createTextNode(text.slice(range[1]) + "\n"));
    bd.scrollTop = ta.scrollTop;
    // bring the mark into the textarea's view
    const top = mark.offsetTop - bd.clientHeight / 3;
    if (mark.offsetTop < ta.scrollTop || mark.offsetTop > ta.scrollTop + ta.clientHeight - 20) {
      ta.scrollTop = Math.max(0, top);
      bd.scrollTop = ta.scrollTop;
    }
  }

  // ------------------------------------------------------------ problems

  function clearProblem() {
    const box = $("problem");
    box.hidden = true;
    box.replaceChildren();
    for (const e of document.querySelectorAll(".invalid")) e.classList.remove("invalid");
  }

  function showProblem(p, status) {
    clearProblem();
    const box = $("problem");
    const title = (p && p.title) || "HTTP " + status;
    const ptr = p && typeof p.pointer === "string" ? p.pointer : "";
    box.append(el("strong", { text: title + " (" + (p && p.status ? p.status : status) + ")" }));
    box.append(el("p", { text: (p && p.detail) || "" }));
    if (ptr) box.append(el("p", { class: "pointer" }, [el("span", { text: "at " }), el("code", { text: ptr })]));
    if (status === 401) {
      const b = el("button", { type: "button", text: "Enter a token" });
      b.addEventListener("click", () => { tokenRefused = false; sentVersion = -1; pump(); });
      box.append(b);
    }
    box.hidden = false;
    // the controls at the pointer, or at its nearest ancestor that has one
    let q = ptr;
    for (;;) {
      const hits = [...document.querySelectorAll("[data-ptr]")].filter((e) => e.dataset.ptr === q);
      if (hits.length || q === "") {
        for (const e of hits) {
          e.classList.add("invalid");
          const d = e.closest("details");
          if (d) d.open = true;
        }
        break;
      }
      q = q.slice(0, q.lastIndexOf("/"));
    }
    // the text at the pointer; a JSON syntax error names a byte instead
    let range = ptr ? locate(ta.value, ptr) : null;
    const m = p && typeof p.detail === "string" && p.detail.match(/at byte (\d+)/);
    if (!range && m) {
      const bytes = new TextEncoder().encode(ta.value).slice(0, +m[1]);
      const at = new TextDecoder().decode(bytes).length;
      range = [at, Math.min(ta.value.length, at + 1)];
    }
    markText(range);
  }

  // ------------------------------------------------------------ requests

  const TOKEN_KEY = "phongd.token";
  let tokenAsk = null; // the pending question, shared by requests that meet a 401

  function askToken(again) {
    if (tokenAsk) return tokenAsk;
    const dlg = $("token-dialog"), inp = $("token-input");
    $("token-why").textContent = again
      ? "The daemon refused that token (401). Enter another; it is kept in this tab only (sessionStorage)."
      : "This daemon wants an access token (401). It is kept in this tab only (sessionStorage).";
    inp.value = "";
    tokenAsk = new Promise((resolve) => {
      const done = (tok) => {
        dlg.close();
        $("token-ok").onclick = $("token-cancel").onclick = inp.onkeydown = dlg.oncancel = null;
        tokenAsk = null;
        resolve(tok);
      };
      $("token-ok").onclick = () => done(inp.value.trim() || null);
      $("token-cancel").onclick = () => done(null);
      dlg.oncancel = () => done(null);
      inp.onkeydown = (e) => { if (e.key === "Enter") done(inp.value.trim() || null); };
      dlg.showModal();
      inp.focus();
    });
    return tokenAsk;
  }

  let tokenRefused = false; // the user cancelled: do not ask again at every change

  // fetch() with the token, if there is one; a 401 asks for a token (once,
  // and again only if the daemon refuses the one given) and tries again.
  async function call(path, body) {
    for (;;) {
      const headers = {};
      if (body !== undefined) headers["Content-Type"] = "application/json";
      const tok = sessionStorage.getItem(TOKEN_KEY);
      if (tok) headers.Authorization = "Bearer " + tok;
      const res = await fetch(path, body === undefined ? { headers, cache: "no-store" }
                                                       : { method: "POST", headers, body, cache: "no-store" });
      if (res.status !== 401 || tokenRefused) return res;
      const next = await askToken(!!tok);
      if (!next) {
        tokenRefused = true;
        sessionStorage.removeItem(TOKEN_KEY);
        return res;
      }
      sessionStorage.setItem(TOKEN_KEY, next);
    }
  }

  async function problemOf(res) {
    try {
      return await res.json();
    } catch (e) {
      return { title: "HTTP " + res.status, detail: res.statusText || "", status: res.status, pointer: "" };
    }
  }

  const blobToDataUrl = (blob) => new Promise((resolve, reject) => {
    const r = new FileReader();
    r.onload = () => resolve(r.result);
    r.onerror = () => reject(r.error);
    r.readAsDataURL(blob);
  });

  // Server-Timing: "parse;dur=0.1, shade;dur=1.2, encode;dur=0.8, path;desc="float""
  function serverTiming(h) {
    const out = {};
    for (const part of (h || "").split(",")) {
      const [name, ...params] = part.trim().split(";");
      for (const p of params) {
        const m = p.trim().match(/^(dur|desc)=("?)(.*)\2$/);
        if (m) out[name] = m[1] === "dur" ? Number(m[3]) : m[3];
      }
    }
    return out;
  }

  const img = $("render");
  let busy = false;        // a request is in flight
  let sentVersion = -1;    // the version of the text last sent to /v1/render
  let shownVersion = -1;   // the version of the image shown
  let retryAt = 0;         // after a 503: not before this time (ms)
  const frames = [];       // times of the frames shown while changes keep coming (fps)

  function setState() {
    const idle = !busy && sentVersion === version && !probeStale() && termChecked && !stripStale();
    document.body.dataset.state = idle ? "idle" : "busy";
  }

  // At most one request in flight: the newest render first, then the probe,
  // then the term strip.
  function pump() {
    setState();
    if (busy) return;
    const wait = retryAt - performance.now();
    if (wait > 0) { setTimeout(pump, wait); return; }
    let job = null;
    if (sentVersion !== version) job = renderJob();
    else if (probeStale()) job = probeJob();
    else if (!termChecked) job = detectTerm();
    else if (stripStale()) job = stripJob();
    if (!job) return;
    busy = true;
    setState();
    job.catch((e) => {
      showProblem({ title: "No answer from the daemon", detail: String(e && e.message || e), pointer: "" }, 0);
    }).finally(() => {
      busy = false;
      pump();
    });
  }

  async function renderJob() {
    const v = version, body = ta.value;
    sentVersion = v;
    const t0 = performance.now();
    const res = await call("/v1/render", body);
    if (res.ok) {
      const url = await blobToDataUrl(await res.blob());
      const t1 = performance.now();
      if (v <= shownVersion) return; // stale: a newer image is up already
      shownVersion = v;
      img.src = url;
      showTiming(serverTiming(res.headers.get("Server-Timing")), t1 - t0);
      if (v === version) clearProblem();
      return;
    }
    const p = await problemOf(res);
    if (res.status === 503) retryAt = performance.now() + 1000 * (+res.headers.get("Retry-After") || 1);
    if (res.status === 503 && v === version) sentVersion = -1; // try this one again
    if (v === version) showProblem(p, res.status); // else stale: the next render will tell
  }

  function showTiming(st, rtt) {
    const ms = (x) => (typeof x === "number" && isFinite(x) ? x.toFixed(2) + " ms" : "–");
    $("t-parse").textContent = ms(st.parse);
    $("t-shade").textContent = ms(st.shade);
    $("t-encode").textContent = ms(st.encode);
    $("t-path").textContent = st.path || "–";
    $("t-cache").textContent = st.cache || "–"; // "hit": the daemon's cache answered, nothing was shaded
    $("t-rtt").textContent = ms(rtt);
    // frames per second of one burst of changes (frames less than 1 s apart), over its last 2 s
    const now = performance.now();
    if (frames.length && now - frames[frames.length - 1] > 1000) frames.length = 0;
    frames.push(now);
    while (frames.length > 2 && now - frames[0] > 2000) frames.shift();
    if (frames.length >= 3) {
      const fps = (frames.length - 1) / ((now - frames[0]) / 1000);
      $("t-fps").textContent = fps < 10 ? fps.toFixed(1) : fps.toFixed(0);
    }
  }

  img.addEventListener("load", () => { sizeImage(); placeHandles(); placeProbeMark(); });
  window.addEventListener("resize", () => { sizeImage(); placeHandles(); placeProbeMark(); });

  // The image fits a box as wide as the stage and at most 600 px high; small
  // images are scaled up without smoothing, so their pixels can be seen.
  function sizeImage() {
    const W = img.naturalWidth, H = img.naturalHeight;
    if (!W || !H) return;
    const box = $("stage").parentElement.clientWidth;
    const s = Math.min(box / W, 600 / H);
    img.style.width = W * s + "px";
    img.style.height = H * s + "px";
    img.classList.toggle("pixelated", s > 1.5);
  }

  // ------------------------------------------------------------ light handles

  // The shown image's camera: from the scene last rendered (the text may be
  // ahead of it, but it is what the handles and the probe must match).
  function viewCamera() {
    return cameraOf(parsedText() || scene);
  }

  // CSS pixels on the image <-> full-image pixel coordinates
  function toImage(cam, cx, cy) {
    const [rx, ry, rw, rh] = cam.region;
    return { px: rx + (cx * rw) / img.clientWidth, py: ry + (cy * rh) / img.clientHeight };
  }
  function toCss(cam, px, py) {
    const [rx, ry, rw, rh] = cam.region;
    return { x: ((px - rx) * img.clientWidth) / rw, y: ((py - ry) * img.clientHeight) / rh };
  }

  let dragging = null; // {i, z}

  function placeHandles() {
    const box = $("handles");
    const cam = viewCamera();
    const ls = Array.isArray(scene.lights) ? scene.lights : [];
    const want = [];
    ls.forEach((l, i) => { if (isObj(l) && (l.type === "point" || l.type === "spot")) want.push(i); });
    // one handle element per positioned light, reused while dragging
    while (box.children.length > want.length) box.lastChild.remove();
    while (box.children.length < want.length) box.append(makeHandle());
    want.forEach((i, k) => {
      const h = box.children[k];
      h.dataset.light = String(i);
      h.textContent = String(i + 1);
      const l = ls[i];
      const pos = vecOr(l.position, LIGHT_DEFAULTS[l.type].position);
      const pr = cam && img.clientWidth ? project(cam, pos) : null;
      const at = pr && toCss(cam, pr.px, pr.py);
      const inside = at && at.x >= -8 && at.y >= -8 && at.x <= img.clientWidth + 8 && at.y <= img.clientHeight + 8;
      h.hidden = !inside;
      if (inside) {
        h.style.left = at.x + "px";
        h.style.top = at.y + "px";
        h.style.backgroundColor = toHex(vecOr(l.diffuse, [1, 1, 1]));
        h.title = "light " + (i + 1) + " (" + l.type + ") at " + pos.join(", ") + ": drag to move it";
      }
    });
  }

  function makeHandle() {
    const h = el("div", { class: "handle", role: "button", tabindex: "0" });
    h.addEventListener("pointerdown", (e) => {
      const cam = viewCamera();
      const i = +h.dataset.light;
      const l = scene.lights[i];
      const pr = cam && project(cam, vecOr(l.position, LIGHT_DEFAULTS[l.type].position));
      if (!pr) return;
      dragging = { i, z: pr.z };
      h.setPointerCapture(e.pointerId);
      h.classList.add("dragging");
      e.preventDefault();
    });
    h.addEventListener("pointermove", (e) => {
      if (!dragging) return;
      const cam = viewCamera();
      if (!cam) return;
      const r = img.getBoundingClientRect();
      const p = toImage(cam, e.clientX - r.left, e.clientY - r.top);
      const P = unproject(cam, p.px, p.py, dragging.z).map((x) => round(x, 3));
      changed("/lights/" + dragging.i + "/position", P);
    });
    const end = () => { dragging = null; h.classList.remove("dragging"); };
    h.addEventListener("pointerup", end);
    h.addEventListener("pointercancel", end);
    // the arrow keys move the light too (shift: further), in the image's plane
    h.addEventListener("keydown", (e) => {
      const step = { ArrowLeft: [-1, 0], ArrowRight: [1, 0], ArrowUp: [0, -1], ArrowDown: [0, 1] }[e.key];
      const cam = viewCamera();
      if (!step || !cam) return;
      const i = +h.dataset.light;
      const l = scene.lights[i];
      const pr = project(cam, vecOr(l.position, LIGHT_DEFAULTS[l.type].position));
      if (!pr) return;
      const at = toCss(cam, pr.px, pr.py), k = e.shiftKey ? 20 : 4;
      const p = toImage(cam, at.x + k * step[0], at.y + k * step[1]);
      changed("/lights/" + i + "/position", unproject(cam, p.px, p.py, pr.z).map((x) => round(x, 3)));
      e.preventDefault();
    });
    return h;
  }

  // ------------------------------------------------------------ probe

  let probe = null;          // {px, py}: full-image coordinates clicked
  let probeVersion = -1;     // the version the probe's numbers are for
  const probeStale = () => probe !== null && probeVersion !== version;

  img.addEventListener("click", (e) => {
    const cam = viewCamera();
    if (!cam) return;
    const r = img.getBoundingClientRect();
    probe = toImage(cam, e.clientX - r.left, e.clientY - r.top);
    probeVersion = -1;
    placeProbeMark();
    pump();
  });

  function placeProbeMark() {
    const m = $("probe-mark");
    const cam = viewCamera();
    if (!probe || !cam || !img.clientWidth) { m.hidden = true; return; }
    const at = toCss(cam, probe.px, probe.py);
    m.style.left = at.x + "px";
    m.style.top = at.y + "px";
    m.hidden = false;
  }

  const TERMS = ["emission", "ambient", "diffuse", "specular"];

  async function probeJob() {
    const v = version;
    probeVersion = v;
    const sc = parsedText();
    const text = $("probe-text"), table = $("probe-table");
    const cam = sc && cameraOf(sc);
    const P = cam && hit(cam, probe.px, probe.py);
    const where = "pixel (" + probe.px.toFixed(1) + ", " + probe.py.toFixed(1) + ")";
    $("probe").dataset.pixel = JSON.stringify([probe.px, probe.py]);
    if (!P) {
      delete $("probe").dataset.point;
      table.hidden = true;
      text.textContent = sc ? where + ": the ray misses the sphere (background)." : "The scene is not JSON: no probe.";
      return;
    }
    const body = JSON.stringify(Object.assign({}, sc, { points: [P], terms: true }));
    const res = await call("/v1/intensities", body);
    if (v !== version) return; // stale: the scene changed meanwhile, ask again
    if (!res.ok) {
      const p = await problemOf(res);
      table.hidden = true;
      text.textContent = "Probe: " + (p.detail || "HTTP " + res.status);
      return;
    }
    const ans = await res.json();
    if (v !== version) return;
    $("probe").dataset.point = JSON.stringify(P);
    text.replaceChildren(document.createTextNode(where + " hits the sphere at "),
                         el("code", { text: "[" + P.map((x) => x.toPrecision(6)).join(", ") + "]" }));
    const rows = TERMS.map((t) => [t, ans.terms[t][0]]).concat([["colour", ans.rgb[0]]]);
    const tb = table.tBodies[0];
    tb.replaceChildren(...rows.map(([name, c]) => {
      const sw = el("span", { class: "swatch" });
      sw.style.backgroundColor = toHex(c);
      return el("tr", { "data-term": name }, [el("th", { text: name === "colour" ? "clamped" : name }),
        ...c.map((x, ch) => el("td", { text: String(Number(x.toPrecision(6))),
                                       title: String(x), "data-value": String(x), "data-ch": String(ch) })),
        el("td", {}, [sw])]);
    }));
    table.hidden = false;
  }

  // ------------------------------------------------------------ term strip

  // image.term (contract 1.1) shows one term alone. The strip appears only
  // when the daemon takes it: its API document lists it and a 1x1 render
  // with it is a 200 (asked once; asking only the render would put a 422 in
  // the console of every daemon that does not have it).
  //
  // Each image is the scene shown above with image.term set, scaled to
  // STRIP_SIZE px on its long side (image.region dropped: the whole view).
  // One render shows one term, so there is no "emission + ambient" image:
  // emission has its own, shown only when the material emits; without
  // emission the ambient image is emission + ambient. The requests go
  // through pump() like every other, one term per job and only once the
  // main render of the newest version is shown, so a change waits for at
  // most one strip answer; an answer for an older version is dropped, and
  // the images of one version are swapped in together.
  let termChecked = false;
  let stripOn = false;
  let stripVersion = -1;     // the version the strip's images show
  let stripWork = null;      // {v, bodies: [[term, body]], got: [[term, url]]} being fetched
  const STRIP = ["emission", "ambient", "diffuse", "specular", "all"];
  const STRIP_SIZE = 128;
  const stripStale = () => stripOn && stripVersion !== version && shownVersion === version;
  const CAPTIONS = { all: "all (I)" };
  const TITLES = {
    emission: "image.term \"emission\": the material's emission alone",
    ambient: "image.term \"ambient\": the ambient lights and every light's ambient part, times att * spot " +
             "(emission is in an image of its own when the material emits)",
    diffuse: "image.term \"diffuse\": the diffuse term alone",
    specular: "image.term \"specular\": the specular term alone",
    all: "image.term \"all\": I, the picture above (each term is clamped on its own, so where I clips " +
         "the terms do not add up to it)",
  };

  async function detectTerm() {
    termChecked = true;
    try {
      const doc = await call("/v1/openapi.yaml");
      if (!doc.ok || !/^\s+term:\s*$/m.test(await doc.text())) return;
      const res = await call("/v1/render", JSON.stringify({ sphere: {}, image: { width: 1, height: 1, term: "diffuse" } }));
      if (res.status !== 200) return;
      stripOn = true;
      const strip = $("strip");
      for (const t of STRIP) {
        strip.append(el("figure", { "data-term": t, title: TITLES[t], hidden: true },
          [el("img", { alt: "the " + t + " term alone" }), el("figcaption", { text: CAPTIONS[t] || t })]));
      }
      strip.append(el("p", { class: "note muted",
        text: "One term at a time (image.term). Emission gets its own image when the material emits." }));
      strip.hidden = false;
    } catch (e) { /* no strip */ }
  }

  // The strip's bodies for the text of version v (null: the text is not a scene).
  function stripBodies(sc) {
    if (!sc) return null;
    const emissive = vecOr(getAt(sc, "/material/emission"), [0, 0, 0]).some((x) => x > 0);
    const im = isObj(sc.image) ? sc.image : {};
    const W = numOr(im.width, 512), H = numOr(im.height, 512);
    const s = STRIP_SIZE / Math.max(W, H);
    return STRIP.filter((t) => t !== "emission" || emissive).map((t) => {
      const small = Object.assign({}, sc, { image: Object.assign({}, im, {
        width: Math.max(1, Math.round(W * s)), height: Math.max(1, Math.round(H * s)), term: t }) });
      delete small.image.region;
      return [t, JSON.stringify(small)];
    });
  }

  async function stripJob() {
    const v = version;
    if (!stripWork || stripWork.v !== v) { // a newer scene: what was fetched for an older one is dropped
      const bodies = stripBodies(parsedText());
      if (!bodies) { stripVersion = v; stripWork = null; return; }
      stripWork = { v, bodies, got: [] };
    }
    const work = stripWork;
    const [t, body] = work.bodies[work.got.length];
    const res = await call("/v1/render", body);
    const url = res.ok ? await blobToDataUrl(await res.blob()) : null;
    if (v !== version || stripWork !== work) return; // stale: dropped, the next job starts over
    work.got.push([t, url]);
    if (work.got.length < work.bodies.length) return;
    const got = new Map(work.got);
    for (const fig of $("strip").querySelectorAll("figure")) {
      const term = fig.dataset.term;
      fig.hidden = !got.has(term);
      if (fig.hidden) continue;
      const im = fig.querySelector("img");
      if (got.get(term)) { im.src = got.get(term); fig.classList.remove("failed"); }
      else fig.classList.add("failed");
    }
    stripVersion = v;
    stripWork = null;
  }

  // ------------------------------------------------------------ copy as curl

  $("copy-curl").addEventListener("click", async () => {
    const q = (s) => "'" + s.replace(/'/g, "'\\''") + "'";
    const tok = sessionStorage.getItem(TOKEN_KEY);
    const cmd = "curl -s -H 'Content-Type: application/json'" +
      (tok ? " -H " + q("Authorization: Bearer " + tok) : "") +
      " --data-binary " + q(ta.value) + " " + q(location.origin + "/v1/render") + " -o render.png";
    const pre = $("curl"), note = $("curl-note");
    pre.textContent = cmd;
    pre.hidden = false;
    note.hidden = false;
    try {
      await navigator.clipboard.writeText(cmd);
      note.textContent = "Copied to the clipboard: it writes render.png, the image above.";
    } catch (e) {
      note.textContent = "The clipboard is not available here: select the command above and copy it.";
      const range = document.createRange();
      range.selectNodeContents(pre);
      const sel = window.getSelection();
      sel.removeAllRanges();
      sel.addRange(range);
    }
  });

  // ------------------------------------------------------------ start

  ta.addEventListener("input", fromText);
  ta.addEventListener("scroll", () => { $("backdrop").scrollTop = ta.scrollTop; });
  $("reset").addEventListener("click", () => { scene = clone(INITIAL); probe = null; placeProbeMark(); fromScene(); });

  buildControls();
  fromScene();
})();
