#!/usr/bin/env python3
"""k8scheck.py -- is deploy/kubernetes.yaml something kubectl would accept,
and does it say what deploy/nginx.conf and the daemon say?

    k8scheck.py deploy/kubernetes.yaml deploy/nginx.conf   -> "ok - " / "FAIL - " lines
    k8scheck.py --daemon-args deploy/kubernetes.yaml       -> the container's args, one a line

There is no API server here, so kubectl's own validation cannot run; instead
each document is checked against a JSON Schema written from the Kubernetes
API reference (apps/v1 Deployment, v1 Service, networking.k8s.io/v1 Ingress)
for the fields this manifest uses. Unknown fields are rejected, as kubectl's
strict field validation rejects them, so a misspelt "readinesProbe" fails
here too. Then the cross-checks: selectors, named ports, probe paths and
ports, the body limit and retries against nginx.conf, and the grace period
against the drain.
"""
import re
import sys

import jsonschema
import yaml

RESULTS = []  # (ok, sentence) of the check being run


def say(ok, what):
    RESULTS.append((bool(ok), what))
    return ok


# ---- schema -------------------------------------------------------------

def obj(props, required=(), extra=False):
    return {"type": "object", "properties": props, "required": list(required),
            "additionalProperties": extra}


STR = {"type": "string", "minLength": 1}
INT = {"type": "integer"}
BOOL = {"type": "boolean"}
PORTNUM = {"type": "integer", "minimum": 1, "maximum": 65535}
INT_OR_STR = {"anyOf": [PORTNUM, {"type": "string", "pattern": "^[a-z0-9]([a-z0-9-]{0,13}[a-z0-9])?$"}]}
NAME = {"type": "string", "pattern": r"^[a-z0-9]([-a-z0-9]*[a-z0-9])?$", "maxLength": 63}
LABELS = {"type": "object", "additionalProperties": {"type": "string"}}
QUANTITY = {"anyOf": [{"type": "string", "pattern": r"^[0-9]+(\.[0-9]+)?(m|Ki|Mi|Gi|Ti|k|M|G|T)?$"},
                      {"type": "number"}]}
METADATA = obj({"name": NAME, "namespace": NAME, "labels": LABELS, "annotations": LABELS}, ["name"])
STRLIST = {"type": "array", "items": {"type": "string"}}
PROBE = obj({
    "httpGet": obj({"path": {"type": "string", "pattern": "^/"}, "port": INT_OR_STR,
                    "scheme": {"enum": ["HTTP", "HTTPS"]}}, ["port"]),
    "initialDelaySeconds": INT, "periodSeconds": INT, "timeoutSeconds": INT,
    "failureThreshold": INT, "successThreshold": INT, "terminationGracePeriodSeconds": INT,
})
CONTAINER = obj({
    "name": NAME, "image": STR, "imagePullPolicy": {"enum": ["Always", "IfNotPresent", "Never"]},
    "command": STRLIST, "args": STRLIST,
    "ports": {"type": "array", "items": obj({"name": NAME, "containerPort": PORTNUM,
                                             "protocol": {"enum": ["TCP", "UDP", "SCTP"]}},
                                            ["containerPort"])},
    "env": {"type": "array", "items": obj({"name": STR, "value": {"type": "string"}}, ["name"])},
    "livenessProbe": PROBE, "readinessProbe": PROBE, "startupProbe": PROBE,
    "lifecycle": obj({"preStop": obj({"exec": obj({"command": STRLIST}, ["command"]),
                                      "httpGet": PROBE["properties"]["httpGet"],
                                      "sleep": obj({"seconds": INT}, ["seconds"])})}),
    "resources": obj({"requests": obj({"cpu": QUANTITY, "memory": QUANTITY}),
                      "limits": obj({"cpu": QUANTITY, "memory": QUANTITY})}),
    "securityContext": obj({"allowPrivilegeEscalation": BOOL, "readOnlyRootFilesystem": BOOL,
                            "runAsNonRoot": BOOL, "runAsUser": INT,
                            "capabilities": obj({"drop": STRLIST, "add": STRLIST})}),
}, ["name", "image"])
SELECTOR = obj({"matchLabels": LABELS}, ["matchLabels"])
DEPLOYMENT = obj({
    "apiVersion": {"const": "apps/v1"}, "kind": {"const": "Deployment"}, "metadata": METADATA,
    "spec": obj({
        "replicas": {"type": "integer", "minimum": 0}, "revisionHistoryLimit": INT,
        "selector": SELECTOR, "minReadySeconds": INT, "progressDeadlineSeconds": INT,
        "strategy": obj({"type": {"enum": ["RollingUpdate", "Recreate"]},
                         "rollingUpdate": obj({"maxSurge": {"anyOf": [INT, {"type": "string"}]},
                                               "maxUnavailable": {"anyOf": [INT, {"type": "string"}]}})}),
        "template": obj({
            "metadata": obj({"labels": LABELS, "annotations": LABELS}, ["labels"]),
            "spec": obj({
                "containers": {"type": "array", "minItems": 1, "items": CONTAINER},
                "terminationGracePeriodSeconds": {"type": "integer", "minimum": 0},
                "automountServiceAccountToken": BOOL,
                "securityContext": obj({"runAsNonRoot": BOOL, "runAsUser": INT, "runAsGroup": INT,
                                        "fsGroup": INT}),
            }, ["containers"]),
        }, ["metadata", "spec"]),
    }, ["selector", "template"]),
}, ["apiVersion", "kind", "metadata", "spec"])
SERVICE = obj({
    "apiVersion": {"const": "v1"}, "kind": {"const": "Service"}, "metadata": METADATA,
    "spec": obj({
        "type": {"enum": ["ClusterIP", "NodePort", "LoadBalancer", "ExternalName"]},
        "selector": LABELS, "sessionAffinity": {"enum": ["None", "ClientIP"]},
        "ports": {"type": "array", "minItems": 1,
                  "items": obj({"name": NAME, "port": PORTNUM, "targetPort": INT_OR_STR,
                                "protocol": {"enum": ["TCP", "UDP", "SCTP"]}, "nodePort": PORTNUM},
                               ["port"])},
    }, ["ports"]),
}, ["apiVersion", "kind", "metadata", "spec"])
BACKEND = obj({"service": obj({"name": NAME, "port": obj({"name": NAME, "number": PORTNUM})},
                              ["name", "port"])}, ["service"])
INGRESS = obj({
    "apiVersion": {"const": "networking.k8s.io/v1"}, "kind": {"const": "Ingress"}, "metadata": METADATA,
    "spec": obj({
        "ingressClassName": STR, "defaultBackend": BACKEND,
        "rules": {"type": "array", "items": obj({
            "host": STR,
            "http": obj({"paths": {"type": "array", "minItems": 1, "items": obj({
                "path": {"type": "string", "pattern": "^/"},
                "pathType": {"enum": ["Exact", "Prefix", "ImplementationSpecific"]},
                "backend": BACKEND}, ["pathType", "backend"])}}, ["paths"])})},
    }),
}, ["apiVersion", "kind", "metadata", "spec"])
PDB = obj({
    "apiVersion": {"const": "policy/v1"}, "kind": {"const": "PodDisruptionBudget"}, "metadata": METADATA,
    "spec": obj({"minAvailable": INT_OR_STR, "maxUnavailable": INT_OR_STR, "selector": SELECTOR,
                 "unhealthyPodEvictionPolicy": {"enum": ["IfHealthyBudget", "AlwaysAllow"]}},
                ["selector"]),
}, ["apiVersion", "kind", "metadata", "spec"])
SCHEMAS = {"Deployment": DEPLOYMENT, "Service": SERVICE, "Ingress": INGRESS, "PodDisruptionBudget": PDB}


# ---- helpers --------------------------------------------------------------

def size_bytes(s):
    """'8m' (nginx), '8M' / '8MiB' (phongd), '8388608' -> bytes; binary units all."""
    m = re.fullmatch(r"(\d+)\s*([kKmMgG]?)(i?[bB])?", str(s))
    if not m:
        raise ValueError("not a size: %r" % s)
    return int(m.group(1)) << {"": 0, "k": 10, "m": 20, "g": 30}[m.group(2).lower()]


def quantity(q, cpu):
    q = str(q)
    if cpu:
        return float(q[:-1]) / 1000 if q.endswith("m") else float(q)
    m = re.fullmatch(r"([0-9.]+)(Ki|Mi|Gi|Ti|k|M|G|T)?", q)
    mult = {None: 1, "Ki": 2**10, "Mi": 2**20, "Gi": 2**30, "Ti": 2**40,
            "k": 1e3, "M": 1e6, "G": 1e9, "T": 1e12}[m.group(2)]
    return float(m.group(1)) * mult


def opt(args, name):
    """The value of --name in an args list (or None)."""
    for i, a in enumerate(args):
        if a == name and i + 1 < len(args):
            return args[i + 1]
        if a.startswith(name + "="):
            return a.split("=", 1)[1]
    return None


def nginx_directives(text):
    text = re.sub(r"#[^\n]*", "", text)
    return [(m.group(1), m.group(2).split()) for m in re.finditer(r"(?m)^\s*([a-z_]+)\s+([^;{]*);", text)]


# Each must make the check fail: the checker is tested as well.
MUTANTS = [
    ("a misspelt readinessProbe", r"readinessProbe:", "readinesProbe:"),
    ("--bind 127.0.0.1", r"- 0\.0\.0\.0", "- 127.0.0.1"),
    ("liveness on /readyz", r"path: /healthz", "path: /readyz"),
    ("a 16M body limit", r"- 8M\n", "- 16M\n"),
    ("a tab-broken YAML", r"\n  replicas:", "\n\treplicas:"),
    ("containerPort as a string", r"containerPort: 8080", 'containerPort: "8080"'),
    ("no memory limit", r"\n              memory: 2Gi", ""),
    ("a grace period shorter than the drain", r"terminationGracePeriodSeconds: \d+",
     "terminationGracePeriodSeconds: 20"),
    ("a command that is not the image's", r'command: \["/usr/local/bin/phongd"\]', 'command: ["phongd-x"]'),
    ("runAsNonRoot without a numeric user", r"\n        runAsUser: 65534", ""),
    ("a Service selecting other pods", r"  selector:\n    app.kubernetes.io/name: phongd",
     "  selector:\n    app.kubernetes.io/name: other"),
]


def main():
    if sys.argv[1] == "--daemon-args":
        docs = list(yaml.safe_load_all(open(sys.argv[2])))
        dep = [d for d in docs if d and d.get("kind") == "Deployment"][0]
        print("\n".join(dep["spec"]["template"]["spec"]["containers"][0]["args"]))
        return 0
    kpath, npath = sys.argv[1], sys.argv[2]
    ktext, ntext = open(kpath).read(), open(npath).read()
    check(kpath, ktext, ntext)
    for ok, what in RESULTS:
        print(("ok - " if ok else "FAIL - ") + what)
    for name, pat, repl in MUTANTS:
        RESULTS.clear()
        mtext, n = re.subn(pat, repl, ktext, count=1)
        if n != 1:
            print("FAIL - mutation '%s' does not apply to %s" % (name, kpath))
            continue
        check(kpath, mtext, ntext)
        bad = [w for ok, w in RESULTS if not ok]
        print(("ok - the check rejects a manifest with %s (%s)" % (name, bad[0])) if bad
              else "FAIL - the check accepts a manifest with %s" % name)
    return 0


def check(kpath, ktext, ntext):
    try:
        docs = [d for d in yaml.safe_load_all(ktext) if d is not None]
    except yaml.YAMLError as e:
        say(False, "%s is not valid YAML: %s" % (kpath, str(e).replace("\n", " ")))
        return 0
    say(True, "%s parses as YAML (%d documents)" % (kpath, len(docs)))
    kinds = {}
    for i, d in enumerate(docs):
        k = d.get("kind") if isinstance(d, dict) else None
        if k not in SCHEMAS:
            say(False, "document %d: kind %r is not one of %s" % (i, k, sorted(SCHEMAS)))
            continue
        errs = sorted(jsonschema.Draft7Validator(SCHEMAS[k]).iter_errors(d), key=lambda e: list(e.path))
        for e in errs[:5]:
            say(False, "%s: /%s: %s" % (k, "/".join(map(str, e.path)), e.message))
        if not errs:
            say(True, "%s %s matches the %s schema (apiVersion, kind, metadata, spec, no unknown field)"
                % (k, d["metadata"]["name"], d["apiVersion"]))
        kinds[k] = d
    dep, svc, ing = kinds.get("Deployment"), kinds.get("Service"), kinds.get("Ingress")
    if not dep or not svc:
        say(False, "the manifest needs a Deployment and a Service")
        return 0

    pdb = kinds.get("PodDisruptionBudget")
    if say(pdb is not None, "a PodDisruptionBudget"):
        sel = pdb["spec"].get("selector", {}).get("matchLabels", {})
        labels = dep["spec"]["template"]["metadata"]["labels"]
        say(sel and all(labels.get(k) == v for k, v in sel.items()),
            "the PodDisruptionBudget selects the Deployment's pods")
        ma = pdb["spec"].get("minAvailable")
        say(isinstance(ma, int) and 0 < ma < dep["spec"].get("replicas", 1),
            "minAvailable %s leaves room for one eviction among %s replicas" % (ma, dep["spec"].get("replicas")))

    ps = dep["spec"]["template"]["spec"]
    c = ps["containers"][0]
    args = c.get("args", [])
    labels = dep["spec"]["template"]["metadata"]["labels"]
    ports = {p.get("name"): p["containerPort"] for p in c.get("ports", [])}
    say(all(labels.get(k) == v for k, v in dep["spec"]["selector"]["matchLabels"].items()),
        "the Deployment's selector matches its pod template's labels")
    say(all(labels.get(k) == v for k, v in svc["spec"].get("selector", {}).items()) and svc["spec"].get("selector"),
        "the Service selects the Deployment's pods")
    say(dep["spec"].get("replicas", 1) >= 2, "more than one replica (%s)" % dep["spec"].get("replicas"))
    say(any(args[i:i + 2] == ["--bind", "0.0.0.0"] for i in range(len(args))) or "--bind=0.0.0.0" in args,
        "the container's args include --bind 0.0.0.0")
    port = opt(args, "--port")
    say(port is not None and int(port) in ports.values(),
        "--port %s is a declared containerPort (%s)" % (port, sorted(ports.values())))

    def probe_port(p):
        v = p["httpGet"]["port"]
        return ports.get(v) if isinstance(v, str) else v

    lp, rp = c.get("livenessProbe"), c.get("readinessProbe")
    say(bool(lp) and lp["httpGet"]["path"] == "/healthz" and probe_port(lp) == int(port or 0),
        "liveness probes GET /healthz on the daemon's port")
    say(bool(rp) and rp["httpGet"]["path"] == "/readyz" and probe_port(rp) == int(port or 0),
        "readiness probes GET /readyz on the daemon's port")
    for sp in svc["spec"]["ports"]:
        tp = sp.get("targetPort", sp["port"])
        say((tp in ports) if isinstance(tp, str) else tp in ports.values(),
            "Service port %d targets a container port (%s)" % (sp["port"], tp))
    res = c.get("resources", {})
    rq, lm = res.get("requests", {}), res.get("limits", {})
    ok = all(k in rq and k in lm for k in ("cpu", "memory"))
    say(ok and all(quantity(rq[k], k == "cpu") <= quantity(lm[k], k == "cpu") for k in ("cpu", "memory")),
        "resources: cpu and memory requests and limits, requests <= limits (%s / %s)" % (rq, lm))
    threads = opt(args, "--threads")
    if threads and "cpu" in lm:
        say(int(threads) <= max(1, quantity(lm["cpu"], True)),
            "--threads %s does not exceed the CPU limit %s" % (threads, lm["cpu"]))
    pre = c.get("lifecycle", {}).get("preStop", {})
    cmd = pre.get("exec", {}).get("command", [])
    pre_s = int(cmd[1]) if len(cmd) == 2 and cmd[0] == "sleep" else pre.get("sleep", {}).get("seconds")
    grace = ps.get("terminationGracePeriodSeconds", 30)
    # The daemon's drain bound: the manifest's --drain-timeout, else the
    # default from the source that sets it; 0 (no bound) cannot be covered.
    drain = opt(args, "--drain-timeout")
    if drain is None:
        m = re.search(r"#define\s+PHONGD_DEFAULT_DRAIN_TIMEOUT\s+(\d+)u?", open("src/service/config.h").read())
        if not say(m is not None, "src/service/config.h sets the SIGTERM drain's default bound"):
            return 0
        drain = m.group(1)
    drain = int(drain)
    say(drain > 0, "the SIGTERM drain is bounded (--drain-timeout %d)" % drain)
    say(pre_s is not None and pre_s > 0, "a preStop pause (%s s) before SIGTERM" % pre_s)
    say(pre_s is not None and grace >= pre_s + drain,
        "terminationGracePeriodSeconds %d covers preStop %s s + the %d s SIGTERM drain" % (grace, pre_s, drain))

    # The image is the Dockerfile's: the same program, port and user rules.
    try:
        dfile = open("Dockerfile").read()
    except OSError:
        dfile = None
    if say(dfile is not None, "a Dockerfile builds the image"):
        ep = re.search(r"(?m)^ENTRYPOINT\s+(\[.*\])", dfile)
        entry = yaml.safe_load(ep.group(1)) if ep else None
        say(c.get("command", entry) == entry,
            "the container runs the Dockerfile's ENTRYPOINT (%s)" % (entry,))
        expose = [int(p) for p in re.findall(r"(?m)^EXPOSE\s+(\d+)", dfile)]
        say(int(port or 0) in expose, "--port %s is the port the Dockerfile EXPOSEs (%s)" % (port, expose))
        user = re.findall(r"(?m)^USER\s+(\S+)", dfile)
        sc = dict(ps.get("securityContext", {}), **c.get("securityContext", {}))
        if user and not user[-1].isdigit() and sc.get("runAsNonRoot"):
            say(isinstance(sc.get("runAsUser"), int) and sc["runAsUser"] != 0,
                "runAsNonRoot with the image's named USER %s needs a numeric runAsUser (%s)"
                % (user[-1], sc.get("runAsUser")))

    # Mirrors nginx.conf.
    nd = nginx_directives(ntext)
    nget = lambda name: [v for k, v in nd if k == name]  # noqa: E731
    nbody = nget("client_max_body_size")
    mb = opt(args, "--max-body")
    say(bool(nbody) and mb is not None and size_bytes(nbody[0][0]) == size_bytes(mb) == 8 << 20,
        "the body limit is the same: --max-body %s, nginx client_max_body_size %s (8 MiB)"
        % (mb, nbody[0][0] if nbody else None))
    for path in ("/healthz", "/readyz"):
        say(re.search(r"location\s+=\s+%s\s*\{[^}]*proxy_pass" % re.escape(path), ntext) is not None,
            "nginx passes %s (the %s probe) through to the replicas"
            % (path, "liveness" if path == "/healthz" else "readiness"))
    if ing:
        an = ing["metadata"].get("annotations", {})
        say(size_bytes(an.get("nginx.ingress.kubernetes.io/proxy-body-size", "0")) == size_bytes(mb or "0"),
            "the Ingress body limit is --max-body too")
        nnext = nget("proxy_next_upstream")
        say(bool(nnext) and an.get("nginx.ingress.kubernetes.io/proxy-next-upstream", "").split() == nnext[0],
            "the Ingress retries what nginx.conf retries (%s)" % (" ".join(nnext[0]) if nnext else None))
        ntries = nget("proxy_next_upstream_tries")
        say(bool(ntries) and an.get("nginx.ingress.kubernetes.io/proxy-next-upstream-tries") == ntries[0][0],
            "the Ingress tries as many replicas as nginx.conf (%s)" % (ntries[0][0] if ntries else None))
        nread = nget("proxy_read_timeout")
        say(bool(nread) and an.get("nginx.ingress.kubernetes.io/proxy-read-timeout") == nread[0][0].rstrip("s"),
            "the Ingress read timeout is nginx.conf's (%s)" % (nread[0][0] if nread else None))
        names = {p.get("name") for p in svc["spec"]["ports"]}
        for r in ing["spec"].get("rules", []):
            for p in r["http"]["paths"]:
                b = p["backend"]["service"]
                say(b["name"] == svc["metadata"]["name"] and b["port"].get("name", "") in names | {""},
                    "the Ingress backend is the Service (%s:%s)" % (b["name"], b["port"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
