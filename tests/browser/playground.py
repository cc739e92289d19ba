#!/usr/bin/env python3
"""The playground (issue 15) in a real browser.

Usage: playground.py URL SCREENSHOT WORKDIR

Drives Debian's chromium, headless, through chromedriver against the daemon at
URL and prints one "PASS sentence" or "FAIL sentence" line per check (the
shell suite, tests/browser/playground.sh, counts them). The numbers the page
shows are checked against the daemon's own answers to the same bodies, posted
from here; the probe's surface point is recomputed here from the contract's
camera formulas. Saves a screenshot of the page to SCREENSHOT.
"""
import base64
import http.server
import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys

URL, SHOT, WORK = sys.argv[1].rstrip("/"), sys.argv[2], sys.argv[3]
failures = 0


def check(cond, what, why=""):
    global failures
    if cond:
        print("PASS " + what, flush=True)
    else:
        failures += 1
        print("FAIL " + what + (": " + why if why else ""), flush=True)
    return cond


def request(method, path, body=None, headers=None, base=URL):
    req = urllib.request.Request(base + path, data=body.encode() if isinstance(body, str) else body,
                                 method=method, headers=headers or {})
    if body is not None:
        req.add_header("Content-Type", "application/json")
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, r.headers, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.headers, e.read()


# ---------------------------------------------------------------- the files

status, hdr, page = request("GET", "/")
csp = hdr.get("Content-Security-Policy", "")
check(status == 200 and hdr.get("Content-Type", "").startswith("text/html"), "GET / is an HTML page",
      "%s %s" % (status, hdr.get("Content-Type")))
directives = dict((d.strip().split(" ", 1) + [""])[:2] for d in csp.split(";") if d.strip())
check(directives.get("default-src") == "'none'" and directives.get("script-src") == "'self'"
      and directives.get("style-src") == "'self'" and directives.get("connect-src") == "'self'"
      and "unsafe" not in csp, "GET / has a strict Content-Security-Policy", csp)
html = page.decode()
inline = re.findall(r"<script(?![^>]*\bsrc=)[^>]*>|<style\b|\sstyle=|\son[a-z]+=", html)
check(not inline, "index.html has no inline script, style or event handler", repr(inline))
srcs = re.findall(r'(?:src|href)="([^"]+)"', html)
for want, ctype in (("/ui/app.js", "text/javascript"), ("/ui/style.css", "text/css"),
                    ("/ui/icon.svg", "image/svg+xml")):
    st, h, _ = request("GET", want)
    check(st == 200 and h.get("Content-Type", "").startswith(ctype) and want in srcs
          and h.get("Content-Security-Policy") == csp,
          "%s is linked and served as %s with the same policy" % (want, ctype),
          "%s %s" % (st, h.get("Content-Type")))
check(all(s.startswith("/") and not s.startswith("//") for s in srcs),
      "the page links only the daemon's own files", repr(srcs))

# ---------------------------------------------------------------- the browser

opts = webdriver.ChromeOptions()
opts.binary_location = "/usr/bin/chromium"
for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             "--disable-dev-shm-usage", "--window-size=1440,1100"):
    opts.add_argument(flag)
opts.add_argument("--user-data-dir=" + tempfile.mkdtemp(dir=WORK, prefix="chromium-"))
opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
signal.signal(signal.SIGTERM, lambda *_: sys.exit(2))  # quit the browser on timeout, too
driver.set_script_timeout(60)
js = driver.execute_script
logs = []  # every console entry seen so far


def console():
    logs.extend(driver.get_log("browser"))
    return logs


# The timeouts here are bounds against a hang, left as soon as the page gets
# there: a loaded machine or a slow browser start takes seconds.
def wait(cond, what, timeout=60.0):
    end = time.time() + timeout
    while time.time() < end:
        try:
            v = cond()
            if v:
                return v
        except Exception:  # element not there yet and the like
            pass
        time.sleep(0.03)
    check(False, what, "timed out after %g s" % timeout)
    return None


def idle(timeout=60.0):
    return wait(lambda: js("return document.body.dataset.state") == "idle", "the page settles", timeout)


def text():
    return driver.find_element(By.ID, "scene").get_attribute("value")


def set_text(t):
    js("const ta = document.getElementById('scene'); ta.value = arguments[0];"
       "ta.dispatchEvent(new Event('input', {bubbles: true}));", t)


def shown_png():
    src = driver.find_element(By.ID, "render").get_attribute("src") or ""
    prefix = "data:image/png;base64,"
    return base64.b64decode(src[len(prefix):]) if src.startswith(prefix) else None


def image_matches(what):
    body = text()
    st, _, png = request("POST", "/v1/render", body)
    got = shown_png()
    return check(st == 200 and got == png, what,
                 "status %s, %s bytes shown, %s posted" % (st, len(got or b""), len(png)))


STRIP = ("emission", "ambient", "diffuse", "specular", "all")
FOUR = ("ambient", "diffuse", "specular", "all")  # the strip of a material that emits nothing


def strip_body(term, sc=None):
    """The page's strip image for term: the scene with image.term set, 128 px on its long side."""
    sc = json.loads(text()) if sc is None else sc
    im = dict(sc.get("image") or {})
    W, H = im.get("width", 512), im.get("height", 512)
    s = 128 / max(W, H)
    im.update(width=max(1, math.floor(W * s + 0.5)), height=max(1, math.floor(H * s + 0.5)), term=term)
    im.pop("region", None)
    return json.dumps(dict(sc, image=im))


def strip_shown():
    """term -> the PNG its figure shows, or None when the figure is not shown."""
    out = {}
    prefix = "data:image/png;base64,"
    for f in driver.find_elements(By.CSS_SELECTOR, "#strip figure"):
        src = f.find_element(By.TAG_NAME, "img").get_attribute("src") or ""
        out[f.get_attribute("data-term")] = (base64.b64decode(src[len(prefix):])
                                             if f.is_displayed() and src.startswith(prefix) else None)
    return out


def strip_matches(what, terms):
    shown, bad = strip_shown(), []
    for t in STRIP:
        if t in terms:
            st, _, png = request("POST", "/v1/render", strip_body(t))
            if st != 200 or shown.get(t) != png:
                bad.append("%s: status %s, %s bytes shown, %s posted" % (t, st, len(shown.get(t) or b""), len(png)))
        elif shown.get(t) is not None:
            bad.append(t + " is shown")
    return check(driver.find_element(By.ID, "strip").is_displayed() and not bad, what, "; ".join(bad))


def alert():
    a = driver.find_elements(By.CSS_SELECTOR, "[role=alert]")
    return a[0] if a and a[0].is_displayed() else None


def marked():
    return [m.text for m in driver.find_elements(By.CSS_SELECTOR, "#backdrop mark")]


def invalid(ptr):
    return js("return [...document.querySelectorAll('.invalid')].some(e => e.dataset.ptr === arguments[0])", ptr)


try:
    t0 = time.time()
    driver.get(URL + "/")
    idle()
    check(shown_png() is not None, "img#render shows a PNG once the page has loaded")
    errors = [e for e in console() if e["level"] == "SEVERE"]
    check(not errors, "the page loads with no error in the browser console", json.dumps(errors)[:600])
    statuses = js("return performance.getEntriesByType('resource')"
                  ".map(e => [e.name, e.responseStatus === undefined ? 200 : e.responseStatus])")
    bad = [s for s in statuses if s[1] not in (200, 0)]
    check(not bad and any(n.endswith("/ui/icon.svg") for n, _ in statuses),
          "every file the page asked for (the icon too) was there", repr(bad))
    check(json.loads(text()) is not None, "textarea#scene holds JSON")
    image_matches("img#render is exactly POST /v1/render of the textarea's scene")
    # -- the term strip: this daemon has image.term (contract 1.1)
    check(driver.find_element(By.ID, "strip").is_displayed(), "the daemon takes image.term, so the term strip is shown")
    strip_matches("the strip shows ambient, diffuse, specular and all, each exactly POST /v1/render of the scene"
                  " with that image.term (at 128 px); no emission image for a material that emits none", FOUR)
    st = {k: driver.find_element(By.ID, "t-" + k).text for k in ("parse", "shade", "encode", "path", "cache")}
    check(all(re.fullmatch(r"\d+\.\d\d ms", st[k]) for k in ("parse", "shade", "encode")) and st["path"] not in ("", "–")
          and st["cache"] == "miss",
          "the Server-Timing figures are shown", repr(st))

    # -- shininess: the slider re-renders and the text follows
    before_png, before = shown_png(), json.loads(text())["material"]["shininess"]
    slider = driver.find_element(By.ID, "shininess")
    slider.send_keys(Keys.ARROW_RIGHT * 4)
    idle()
    pos = int(slider.get_attribute("value"))
    want = float("%.3g" % 10 ** (5 * pos / 1000 - 1))
    now = json.loads(text())["material"]["shininess"]
    check(now == want and now != before, "moving #shininess puts its value in the textarea",
          "slider %d: textarea %r, wanted %r (was %r)" % (pos, now, want, before))
    check(shown_png() != before_png, "moving #shininess re-renders")
    image_matches("after #shininess, img#render is POST /v1/render of the textarea's scene")
    strip_matches("after #shininess, the strip shows the new scene's terms", FOUR)
    check(float(driver.find_element(By.ID, "shininess-value").get_attribute("value") or "nan") == now,
          "the shininess number follows the slider")

    # -- the point light's handle: dragging moves the light, renders follow
    handle = driver.find_element(By.CSS_SELECTOR, "#handles .handle:not([hidden])")
    k = int(handle.get_attribute("data-light"))
    pos0 = json.loads(text())["lights"][k]["position"]
    chain = ActionChains(driver).click_and_hold(handle)
    for _ in range(8):  # chromedriver takes a frame or more per move
        chain.move_by_offset(-10, 6)
    chain.release().perform()
    idle()
    pos1 = json.loads(text())["lights"][k]["position"]
    check(pos1 != pos0, "dragging the light's handle moves the light in the textarea", "%r -> %r" % (pos0, pos1))
    fps = driver.find_element(By.ID, "t-fps").text
    print("# drag: %s fps, round trip %s, shade %s" % (fps, driver.find_element(By.ID, "t-rtt").text,
                                                   driver.find_element(By.ID, "t-shade").text))
    check(re.fullmatch(r"\d+(\.\d)?", fps) is not None and float(fps) > 0, "the frames per second of the drag are shown", fps)
    image_matches("after the drag, img#render is POST /v1/render of the textarea's scene")

    # -- an invalid value: the problem, naming the member, at the control and in the text
    num = driver.find_element(By.ID, "shininess-value")
    num.clear()
    num.send_keys("-1")
    a = wait(alert, "a negative shininess shows an alert")
    msg = a.text if a else ""
    check("shininess" in msg and "/material/shininess" in msg, "the alert names the member (shininess)", msg)
    check(invalid("/material/shininess"), "the shininess control is highlighted")
    check(any(m.startswith('"shininess": -1') for m in marked()), "the text at the pointer is highlighted",
          repr(marked()))
    num.clear()
    num.send_keys("32")
    idle()
    check(alert() is None and not invalid("/material/shininess"), "a valid shininess clears the alert")

    # -- an invalid text: a misspelt key
    good = text()
    set_text(good.replace('"position"', '"positon"', 1))
    a = wait(alert, "a misspelt key in the text shows an alert")
    msg = a.text if a else ""
    check("positon" in msg, "the alert names the misspelt member", msg)
    check(any(m.startswith('"positon"') for m in marked()), "the misspelt key is highlighted in the text",
          repr(marked()))
    set_text(good)
    idle()
    check(alert() is None, "putting the text back clears the alert")
    image_matches("after the text edit, img#render is POST /v1/render of the textarea's scene")
    check(driver.find_element(By.ID, "t-cache").text == "hit",
          "the text put back is a scene rendered before: the header says the daemon's cache answered",
          driver.find_element(By.ID, "t-cache").text)

    # -- an emitting material: emission gets its own image in the strip
    sc = json.loads(good)
    sc["material"]["emission"] = [0.15, 0.05, 0.0]
    set_text(json.dumps(sc, indent=2))
    idle()
    strip_matches("with an emitting material the strip adds the emission image, each still POST /v1/render of the"
                  " scene with that image.term", STRIP)
    set_text(good)
    idle()
    strip_matches("without the emission again, the emission image goes", FOUR)

    # -- lights: add a spot light, then remove it
    n0 = len(json.loads(text())["lights"])
    driver.find_element(By.ID, "add-spot").click()
    idle()
    lights = json.loads(text())["lights"]
    check(len(lights) == n0 + 1 and lights[-1].get("type") == "spot"
          and {"position", "direction", "cutoff", "exponent", "attenuation"} <= set(lights[-1]),
          "adding a spot light adds it, with its members, to the scene", json.dumps(lights[-1:]))
    check(len(driver.find_elements(By.CSS_SELECTOR, "#lights .light")) == n0 + 1, "the new light has its controls")
    image_matches("with the new light, img#render is POST /v1/render of the textarea's scene")
    driver.find_elements(By.CSS_SELECTOR, "#lights .light .remove")[-1].click()
    idle()
    check(len(json.loads(text())["lights"]) == n0, "removing the light takes it out of the scene")

    # -- probe: a click on the sphere, the contract's ray, POST /v1/intensities
    img = driver.find_element(By.ID, "render")
    dx, dy = 30, -50  # near the highlight: every term but emission is non-zero there
    ActionChains(driver).move_to_element_with_offset(img, dx, dy).click().perform()
    wait(lambda: driver.find_element(By.ID, "probe-table").is_displayed(), "the probe shows its table")
    idle()
    probe = driver.find_element(By.ID, "probe")
    pixel = json.loads(probe.get_attribute("data-pixel"))
    point = json.loads(probe.get_attribute("data-point"))
    sc = json.loads(text())
    W, H = sc["image"]["width"], sc["image"]["height"]
    cw, ch = img.size["width"], img.size["height"]
    check(abs(pixel[0] - (W / 2 + dx * W / cw)) <= 1.5 and abs(pixel[1] - (H / 2 + dy * H / ch)) <= 1.5,
          "the probe is at the pixel clicked", "%r" % pixel)
    # the contract's camera and ray, here in Python
    cam = sc["camera"]
    C, r = sc["sphere"]["center"], sc["sphere"]["radius"]
    E, T, up = cam["eye"], cam["look_at"], cam["up"]
    sub = lambda a, b: [a[i] - b[i] for i in range(3)]
    dot = lambda a, b: sum(a[i] * b[i] for i in range(3))
    nrm = lambda a: [x / math.sqrt(dot(a, a)) for x in a]
    crs = lambda a, b: [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    w = nrm(sub(T, E))
    u = nrm(crs(w, up))
    v = crs(u, w)
    t = math.tan(math.radians(cam["fov"]) / 2)
    x, y = 2 * pixel[0] / W - 1, 1 - 2 * pixel[1] / H
    D = nrm([w[i] + x * (W / H) * t * u[i] + y * t * v[i] for i in range(3)])
    oc = sub(E, C)
    b, c = dot(oc, D), dot(oc, oc) - r * r
    tt = -b - math.sqrt(b * b - c)
    P = [E[i] + tt * D[i] for i in range(3)]
    check(max(abs(P[i] - point[i]) for i in range(3)) < 1e-9,
          "the probe's point is the contract's ray's hit with the sphere", "%r vs %r" % (point, P))
    st, _, body = request("POST", "/v1/intensities", json.dumps(dict(sc, points=[point], terms=True)))
    ans = json.loads(body) if st == 200 else {}
    cells = {(row.get_attribute("data-term"), int(td.get_attribute("data-ch"))): float(td.get_attribute("data-value"))
             for row in probe.find_elements(By.CSS_SELECTOR, "tbody tr")
             for td in row.find_elements(By.CSS_SELECTOR, "td[data-ch]")}
    want = {(term, i): ans["terms"][term][0][i] for term in ("emission", "ambient", "diffuse", "specular")
            for i in range(3)} if ans else {}
    want.update({("colour", i): ans["rgb"][0][i] for i in range(3)} if ans else {})
    check(st == 200 and cells == want, "the probe shows the four terms and the colour of POST /v1/intensities",
          "%s: %r vs %r" % (st, cells, want))
    shown = {(row.get_attribute("data-term"), int(td.get_attribute("data-ch"))): td.text
             for row in probe.find_elements(By.CSS_SELECTOR, "tbody tr")
             for td in row.find_elements(By.CSS_SELECTOR, "td[data-ch]")}
    check(all(abs(float(shown[key]) - want[key]) <= 1e-5 * max(1, abs(want[key])) for key in want),
          "the probe's figures read as those numbers", repr(shown))

    # -- copy as curl: the command writes the image shown
    driver.find_element(By.ID, "copy-curl").click()
    cmd = wait(lambda: driver.find_element(By.ID, "curl").text, "Copy as curl shows the command")
    out = os.path.join(WORK, "curl")
    os.makedirs(out, exist_ok=True)
    run = subprocess.run(["sh", "-c", cmd or "false"], cwd=out, timeout=120, capture_output=True)
    png = open(os.path.join(out, "render.png"), "rb").read() if run.returncode == 0 else b""
    check(png and png == shown_png(), "the curl command of Copy as curl writes exactly the image shown",
          run.stderr.decode()[-300:])

    os.makedirs(os.path.dirname(SHOT) or ".", exist_ok=True)
    js("document.activeElement.blur(); document.getElementById('scene').scrollTop = 0;"
       "document.getElementById('backdrop').scrollTop = 0")
    check(driver.save_screenshot(SHOT), "a screenshot is saved to " + SHOT)

    # nothing but the 422s asked for above in the console
    errors = [e for e in console() if e["level"] == "SEVERE"
              and not (e.get("source") == "network" and "422" in e["message"])]
    check(not errors, "no other error in the browser console", json.dumps(errors)[:600])

    # -- access tokens: a front that wants "Bearer sekrit" on /v1/, as --auth-token-file will.
    # While seen["old"] it plays a daemon before contract 1.1: no image.term in its API document
    # and a 422 for it. It holds each strip request (image.term, larger than the page's 1x1
    # question) seen["hold"] s, and counts the page's /v1/ requests in flight.
    seen = {"401": 0, "bearer": 0, "render": None, "old": True, "gate": None, "terms": [], "held": 0,
            "inflight": 0, "most": 0}
    lock = threading.Lock()

    class Front(http.server.BaseHTTPRequestHandler):
        def log_message(self, *a):
            pass

        def answer(self, st, h, data):
            self.send_response(st)
            for k in ("Content-Type", "Content-Security-Policy", "Server-Timing", "WWW-Authenticate"):
                if h.get(k):
                    self.send_header(k, h[k])
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

        def relay(self):
            n = int(self.headers.get("Content-Length") or 0)
            body = self.rfile.read(n) if n else None
            if not self.path.startswith("/v1/"):
                self.answer(*request(self.command, self.path, body))
                return
            with lock:
                seen["inflight"] += 1
                seen["most"] = max(seen["most"], seen["inflight"])
            try:
                reply = self.v1(body)
            finally:
                # before the answer goes out: the page cannot ask again before it has it
                with lock:
                    seen["inflight"] -= 1
            self.answer(*reply)

        def v1(self, body):
            if self.headers.get("Authorization") != "Bearer sekrit":
                seen["401"] += 1
                return (401, {"WWW-Authenticate": "Bearer", "Content-Type": "application/problem+json"},
                        b'{"type":"urn:phongd:problem:unauthorized","title":"Unauthorized","status":401,'
                        b'"detail":"a valid access token is needed","pointer":""}')
            seen["bearer"] += 1
            if self.path == "/v1/render" and body is not None:
                try:
                    sc = json.loads(body)
                    im = sc.get("image") or {}
                except (ValueError, AttributeError):
                    sc, im = None, {}
                if "term" not in im:
                    seen["render"] = body.decode()  # the main render's body
                elif seen["old"]:
                    return (422, {"Content-Type": "application/problem+json"},
                            b'{"type":"urn:phongd:problem:invalid-scene","title":"Scene breaks the contract",'
                            b'"status":422,"detail":"unknown member \\"term\\"","pointer":"/image/term"}')
                elif im.get("width") != 1:
                    seen["terms"].append((im["term"], (sc.get("material") or {}).get("shininess")))
                    seen["held"] += 1
                    # held until the test opens the gate (60 s against a hang)
                    gate = seen["gate"]
                    if gate is not None:
                        gate.wait(60)
            st, h, data = request(self.command, self.path, body)
            if seen["old"] and self.path == "/v1/openapi.yaml":
                data = re.sub(rb"(?m)^( +)term:\n(?:\1 .*\n)*", b"", data)
            return st, h, data

        do_GET = do_POST = relay

    front = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Front)
    threading.Thread(target=front.serve_forever, daemon=True).start()
    furl = "http://127.0.0.1:%d/" % front.server_address[1]
    driver.get(furl)
    dlg = wait(lambda: js("return document.getElementById('token-dialog').open"), "a 401 opens the token dialog")
    if dlg:
        tok = driver.find_element(By.ID, "token-input")
        tok.send_keys("sekrit")
        tok.send_keys(Keys.ENTER)
    idle()
    check(shown_png() is not None and seen["bearer"] > 0, "with the token given, the page renders through the 401",
          repr(seen))
    check(js("return sessionStorage.getItem('phongd.token')") == "sekrit", "the token is kept in sessionStorage")
    asked = seen["401"]
    driver.get(furl)
    idle()
    check(seen["401"] == asked and not js("return document.getElementById('token-dialog').open")
          and shown_png() is not None, "after a reload the page does not ask again", repr(seen))
    check(seen["render"] == text(), "the body of the last render is the textarea's text, byte for byte")
    check(not driver.find_element(By.ID, "strip").is_displayed() and not seen["terms"],
          "without image.term (a daemon before contract 1.1) the strip is hidden and no term is asked for",
          repr(seen["terms"]))

    # -- the same front, now passing image.term on: the strip, one request at a time
    seen["old"] = False
    before = len(console())
    driver.get(furl)
    idle()
    strip_matches("through the front, the strip shows ambient, diffuse, specular and all of the scene", FOUR)
    check(sorted(t for t, _ in seen["terms"]) == sorted(FOUR), "the strip asks for each term once",
          repr(seen["terms"]))
    check(seen["render"] == text(), "with the strip's renders after it, the body of the last render without"
          " image.term is still the textarea's text, byte for byte")
    # a change while a strip request is in flight: that answer is dropped, the rest of the older strip
    # is never asked for, the strip is redone for the newest scene
    # The strip request is held at the front until the second change is in
    # the page's text (a gate, not a time: a fixed hold assumed the browser
    # takes the key within it), then let go.
    gate = threading.Event()
    seen["gate"] = gate
    mark, held = len(seen["terms"]), seen["held"]
    slider = driver.find_element(By.ID, "shininess")
    slider.send_keys(Keys.ARROW_RIGHT)
    wait(lambda: seen["held"] > held, "the strip asks again after a change")
    older = json.loads(text())["material"]["shininess"]
    slider.send_keys(Keys.ARROW_RIGHT)
    wait(lambda: json.loads(text())["material"]["shininess"] != older,
         "the second change reaches the text while the strip request is held")
    seen["gate"] = None
    gate.set()
    idle()
    newest = json.loads(text())["material"]["shininess"]
    asked = seen["terms"][mark:]
    check(newest != older and [t for t, n in asked if n == older] == ["ambient"]
          and sorted(t for t, n in asked if n == newest) == sorted(FOUR),
          "a change while a strip request is in flight ends the older strip; the newest scene gets the whole strip",
          "%r -> %r: %r" % (older, newest, asked))
    strip_matches("after that change, the strip shows the newest scene's terms", FOUR)
    image_matches("and img#render is POST /v1/render of the newest text")
    check(seen["most"] == 1, "the page never had more than one request in flight (the strip's included)",
          "%d at once" % seen["most"])
    errors = [e for e in console()[before:] if e["level"] == "SEVERE"]
    check(not errors, "the strip puts no error in the console", json.dumps(errors)[:600])
    front.shutdown()
    # how long is a figure, not a check (a wall-clock bound is the machine's)
    print("# the browser checks took %.1f s" % (time.time() - t0))
finally:
    driver.quit()
sys.exit(1 if failures else 0)
