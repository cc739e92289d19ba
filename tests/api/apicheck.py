#!/usr/bin/env python3
"""apicheck.py -- the checks of api/openapi.yaml, with Debian's python3-jsonschema.

  apicheck.py lint DOC                 DOC against the vendored OpenAPI 3.1 meta-schema
                                       (api/meta/), every Schema Object against the OAS
                                       dialect, every $ref resolved
  apicheck.py response DOC PATH METHOD STATUS CONTENT-TYPE BODY [HEADERS]
                                       a live response against the document
  apicheck.py contract DOC SCENE-V1.MD the schema's members and defaults against the
                                       contract's example scene
  apicheck.py selftest DOC             mutations of DOC that the lint must reject
  apicheck.py validate DOC SCHEMA F... each JSON file F against components/schemas/SCHEMA
  apicheck.py verdict DOC SCHEMA F     prints "valid" or "invalid POINTER" for one file
  apicheck.py cases DOC DIR [PHONGD]   the agreement test: for every DIR/*.json case,
                                       the schema's verdict and (with PHONGD) the real
                                       parser's (`PHONGD render|intensities FILE`) against
                                       the case's expected status and pointer

Each check prints one line "PASS sentence" or "FAIL sentence"; the shell suites count
them. Everything resolves locally: a reference to anything outside the vendored
meta-schemas and the JSON Schema 2020-12 meta-schemas that python3-jsonschema ships is
an error, never a download. Works with python3-jsonschema 4.10 (Debian 12, RefResolver)
and with jsonschema >= 4.18 (the referencing library).
"""
import json
import os
import sys
import warnings

import yaml
import jsonschema
from jsonschema import Draft202012Validator

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
META = os.path.join(ROOT, "api", "meta", "v3.1")
DOC_BASE = "https://phongd.invalid/api/openapi.yaml"  # never fetched: it is in the store

try:  # jsonschema >= 4.18
    import referencing
    import referencing.jsonschema
    HAVE_REFERENCING = True
except ImportError:  # Debian 12: jsonschema 4.10
    HAVE_REFERENCING = False


def load_json(path):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def load_doc(path):
    with open(path, encoding="utf-8") as f:
        return yaml.safe_load(f)


def meta_schemas():
    """The vendored OpenAPI 3.1 meta-schemas, by $id. The packaged schema-base.json
    (iteration 2021-04-15) spells its reference to the dialect as the key `$ref"`
    (a typo fixed upstream in later iterations), which silently disables the check
    of every Schema Object against the dialect; we read it as `$ref`."""
    docs = {}
    for rel in ("schema.json", "schema-base.json", "dialect/base.schema.json",
                "meta/base.schema.json"):
        d = load_json(os.path.join(META, rel))
        docs[d["$id"]] = d
    base = [d for d in docs.values() if "/schema-base/" in d["$id"]][0]
    sch = base["$defs"]["schema"]
    if '$ref"' in sch:
        sch["$ref"] = sch.pop('$ref"')
    return docs, base["$id"]


def json_schema_metas():
    """The JSON Schema 2020-12 meta-schemas that the installed jsonschema ships,
    by $id (the OAS dialect builds on them)."""
    try:
        import jsonschema_specifications as js
        return {u: js.REGISTRY[u].contents for u in js.REGISTRY if "/draft/2020-12/" in u}
    except ImportError:
        d = os.path.join(os.path.dirname(jsonschema.__file__), "schemas")
        metas = {u: v for u, v in load_json(os.path.join(d, "vocabularies.json")).items()
                 if "/draft/2020-12/" in u}
        main = load_json(os.path.join(d, "draft2020-12.json"))
        metas[main["$id"]] = main
        return metas


def static_dynamic_refs(node, target):
    """A copy of node with every `$dynamicRef: "#meta"` replaced by a plain
    `$ref` to target. When the validation starts at the resource that holds
    the outermost `$dynamicAnchor: meta` (target), this is what the dynamic
    reference resolves to, by definition; python3-jsonschema 4.10 does not
    follow dynamic references across resources, so on it we resolve them
    statically."""
    if isinstance(node, dict):
        return {("$ref" if k == "$dynamicRef" and v == "#meta" else k):
                (target if k == "$dynamicRef" and v == "#meta" else static_dynamic_refs(v, target))
                for k, v in node.items()}
    if isinstance(node, list):
        return [static_dynamic_refs(v, target) for v in node]
    return node


def make_validator(schema, resources, dynamic_target=None):
    """A Draft 2020-12 validator for schema whose references resolve only in
    resources (a dict uri -> document) and the 2020-12 meta-schemas.
    dynamic_target: where `$dynamicRef: "#meta"` lands (see static_dynamic_refs),
    used only where the installed jsonschema cannot resolve it dynamically."""
    if HAVE_REFERENCING:
        reg = referencing.Registry()
        for uri, doc in resources.items():
            reg = reg.with_resource(uri, referencing.Resource.from_contents(
                doc, default_specification=referencing.jsonschema.DRAFT202012))
        return Draft202012Validator(schema, registry=reg)

    if dynamic_target:
        resources = dict(json_schema_metas(), **resources)
        resources = {u: static_dynamic_refs(d, dynamic_target) for u, d in resources.items()}
        schema = static_dynamic_refs(schema, dynamic_target)

    class LocalResolver(jsonschema.RefResolver):
        def resolve_remote(self, uri):
            raise jsonschema.RefResolutionError("not available locally: %s" % uri)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        res = LocalResolver(base_uri=schema.get("$id", ""), referrer=schema, store=resources)
        return Draft202012Validator(schema, resolver=res)


def pointer_escape(token):
    return str(token).replace("~", "~0").replace("/", "~1")


def pointer_of(path):
    return "".join("/" + pointer_escape(t) for t in path)


def resolve_pointer(doc, ptr):
    """The member of doc at the JSON pointer ptr (without '#'), or KeyError."""
    if ptr == "":
        return doc
    if not ptr.startswith("/"):
        raise KeyError(ptr)
    cur = doc
    for tok in ptr[1:].split("/"):
        tok = tok.replace("~1", "/").replace("~0", "~")
        if isinstance(cur, list):
            if not tok.isdigit() or int(tok) >= len(cur):
                raise KeyError(tok)
            cur = cur[int(tok)]
        elif isinstance(cur, dict) and tok in cur:
            cur = cur[tok]
        else:
            raise KeyError(tok)
    return cur


def all_refs(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            if k in ("$ref", "$dynamicRef") and isinstance(v, str):
                yield path, v
            # examples are data, not schemas: a "$ref" key there is a value
            if k in ("example", "examples") and path and path[-1] != "properties":
                continue
            yield from all_refs(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from all_refs(v, path + (i,))


def schema_objects(doc):
    """(path, Schema Object) for every schema of the document: the component
    schemas and the `schema` of every media type, header and parameter."""
    for name, s in doc.get("components", {}).get("schemas", {}).items():
        yield ("components", "schemas", name), s

    def walk(node, path):
        if isinstance(node, dict):
            for k, v in node.items():
                if k in ("example", "examples"):
                    continue
                if k == "schema" and isinstance(v, (dict, bool)):
                    yield path + (k,), v
                elif not (path == ("components",) and k == "schemas"):
                    yield from walk(v, path + (k,))
        elif isinstance(node, list):
            for i, v in enumerate(node):
                yield from walk(v, path + (i,))
    yield from walk(doc.get("paths", {}), ("paths",))
    yield from walk(doc.get("components", {}), ("components",))


def out(ok, sentence):
    print(("PASS " if ok else "FAIL ") + sentence)
    return ok


# ---------------------------------------------------------------- lint
def lint(doc_path):
    doc = load_doc(doc_path)
    name = os.path.relpath(doc_path, ROOT)
    metas, base_id = meta_schemas()
    v = make_validator(metas[base_id], metas, base_id + "#/$defs/schema")
    errs = sorted(v.iter_errors(doc), key=lambda e: list(e.absolute_path))
    for e in errs[:20]:
        print("# meta-schema: %s: %s" % (pointer_of(e.absolute_path) or "/", e.message[:300]))
    out(not errs, "%s is valid against the OpenAPI 3.1 meta-schema (schema-base %s, %d errors)"
        % (name, base_id.rsplit("/", 1)[-1], len(errs)))
    out(str(doc.get("openapi", "")).startswith("3.1."), "%s declares openapi 3.1.x" % name)

    # Every Schema Object once more against the OAS dialect directly: the
    # meta-schema reaches them through $dynamicRef, which python3-jsonschema
    # 4.10 does not follow into the dialect; this check does not depend on it.
    dialect = [d for u, d in metas.items() if "/dialect/" in u][0]
    dv = make_validator(dialect, metas, dialect["$id"])
    found = list(schema_objects(doc))
    bad = 0
    for where, s in found:
        for e in dv.iter_errors(s):
            bad += 1
            print("# dialect: %s%s: %s" % (pointer_of(where), pointer_of(e.absolute_path),
                                            e.message[:200]))
    out(bad == 0 and len(found) > 0,
        "every one of the %d Schema Objects is valid against the OAS 3.1 dialect" % len(found))

    refs = list(all_refs(doc))
    dangling = []
    for where, ref in refs:
        if not ref.startswith("#"):
            dangling.append((where, ref, "not a local reference"))
            continue
        try:
            resolve_pointer(doc, ref[1:])
        except KeyError:
            dangling.append((where, ref, "does not resolve"))
    for where, ref, why in dangling:
        print("# $ref at %s: %s %s" % (pointer_of(where), ref, why))
    out(refs and not dangling, "all %d $ref in %s resolve inside the document" % (len(refs), name))

    # Every schema reachable from a request body compiles as a 2020-12 schema
    # and the validator can resolve every reference it meets.
    for sname in ("Scene", "IntensitiesRequest", "IntensitiesResponse", "Problem"):
        try:
            scene_validator(doc, sname).is_valid({})
            out(True, "components/schemas/%s is usable by a validator" % sname)
        except Exception as exc:  # unresolvable reference and the like
            out(False, "components/schemas/%s is usable by a validator: %s" % (sname, exc))

    # The contract's endpoints, each with the methods it must serve.
    want = {"/v1/render": ["post"], "/v1/intensities": ["post"], "/healthz": ["get"],
            "/readyz": ["get"], "/metrics": ["get"], "/v1/openapi.yaml": ["get"]}
    paths = doc.get("paths", {})
    for p, methods in want.items():
        out(p in paths and all(m in paths[p] for m in methods),
            "%s describes %s %s" % (name, "/".join(m.upper() for m in methods), p))
    statuses = {"400", "413", "415", "422", "503", "500"}
    for p in ("/v1/render", "/v1/intensities"):
        got = set(paths.get(p, {}).get("post", {}).get("responses", {}))
        out(statuses <= got, "POST %s documents every error status (%s)"
            % (p, ", ".join(sorted(statuses - got)) or "none missing"))
    responses = doc.get("components", {}).get("responses", {})
    for rname, hdr in (("MethodNotAllowed", "Allow"), ("Overloaded", "Retry-After")):
        out(hdr in responses.get(rname, {}).get("headers", {}),
            "the %s response documents the %s header" % (rname, hdr))


def scene_validator(doc, schema_name):
    return make_validator({"$ref": DOC_BASE + "#/components/schemas/" + schema_name},
                          {DOC_BASE: doc})


# ------------------------------------------------------------- verdicts
def position(instance, ptr_tokens):
    """A sort key placing a pointer where its member is in the document
    (key order as written); a missing member sorts after its siblings."""
    key = []
    cur = instance
    for tok in ptr_tokens:
        if isinstance(cur, dict):
            keys = list(cur)
            if tok in cur:
                key.append(keys.index(tok))
                cur = cur[tok]
            else:
                key.append(len(keys))
                cur = None
        elif isinstance(cur, list) and isinstance(tok, int) and tok < len(cur):
            key.append(tok)
            cur = cur[tok]
        else:
            key.append(1 << 30)
            cur = None
    return key


def error_pointers(err, instance_root):
    """The pointers (as token lists) that an error stands for, the way phongd
    reports them: a missing required member at its own pointer, an unknown key
    at the key, a discriminated oneOf through the branch its `type` selects."""
    path = list(err.absolute_path)
    inst = err.instance
    sch = err.schema if isinstance(err.schema, dict) else {}
    if err.validator == "required" and isinstance(inst, dict):
        return [path + [k] for k in err.validator_value if k not in inst][:1] or [path]
    if err.validator == "additionalProperties" and isinstance(inst, dict):
        known = set(sch.get("properties", {}))
        extra = [k for k in inst if k not in known]
        return [path + [extra[0]]] if extra else [path]
    if err.validator == "oneOf" and "discriminator" in sch:
        prop = sch["discriminator"]["propertyName"]
        mapping = sch["discriminator"].get("mapping", {})
        if not isinstance(inst, dict):
            return [path]
        tag = inst.get(prop)
        if not isinstance(tag, str) or tag not in mapping:
            return [path + [prop]]
        refs = [b.get("$ref", "").rsplit("/", 1)[-1] for b in err.validator_value]
        branch = refs.index(mapping[tag].rsplit("/", 1)[-1])
        subs = [e for e in (err.context or []) if e.relative_schema_path
                and e.relative_schema_path[0] == branch]
        ptrs = []
        for s in subs:
            ptrs.extend(error_pointers(s, instance_root))
        return ptrs or [path]
    return [path]


def verdict(validator, instance):
    """(True, None) or (False, first pointer in document order)."""
    ptrs = []
    for e in validator.iter_errors(instance):
        ptrs.extend(error_pointers(e, instance))
    if not ptrs:
        return True, None
    ptrs.sort(key=lambda p: (position(instance, p), len(p)))
    return False, pointer_of(ptrs[0])


def load_instance(path):
    """A JSON file as Python; infinity for 1e999 (as JSON parsers read it)."""
    with open(path, "rb") as f:
        return json.loads(f.read().decode("utf-8"))


def validate(doc_path, schema_name, files):
    doc = load_doc(doc_path)
    v = scene_validator(doc, schema_name)
    for f in files:
        try:
            ok, ptr = verdict(v, load_instance(f))
            out(ok, "%s is a valid %s%s" % (os.path.relpath(f, ROOT), schema_name,
                                           "" if ok else " (first error at %r)" % ptr))
        except ValueError as exc:
            out(False, "%s is JSON (%s)" % (f, exc))


def case_body(case):
    """The case's request body as bytes: `raw` verbatim, else `body` as JSON."""
    if "raw" in case:
        return case["raw"].encode("utf-8")
    return json.dumps(case["body"], ensure_ascii=False).encode("utf-8")


def png_size(data):
    """(width, height) from a PNG's IHDR, or None if data is not a PNG."""
    if len(data) < 24 or data[:8] != b"\x89PNG\r\n\x1a\n" or data[12:16] != b"IHDR":
        return None
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def expected_png_size(body):
    im = body.get("image", {}) if isinstance(body, dict) else {}
    if "region" in im:
        return int(im["region"][2]), int(im["region"][3])
    return int(im.get("width", 512)), int(im.get("height", 512))


def run_phongd(phongd, endpoint, path, tmp):
    """Runs the one-shot mode; returns (exit status, stdout bytes, stderr text, png bytes)."""
    import subprocess
    png = os.path.join(tmp, "out.png")
    if os.path.exists(png):
        os.unlink(png)
    cmd = [phongd, "render", path, "-o", png] if endpoint == "render" else [phongd, "intensities", path]
    try:
        r = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, timeout=30)
    except subprocess.TimeoutExpired:
        return None, b"", "timed out after 30 s", b""
    data = b""
    if os.path.exists(png):
        with open(png, "rb") as f:
            data = f.read()
    return r.returncode, r.stdout, r.stderr.decode("utf-8", "replace"), data


def stderr_problem(text):
    """The problem+json object phongd printed on stderr (the last line that is one)."""
    for line in reversed(text.splitlines()):
        line = line.strip()
        if line.startswith("{"):
            try:
                obj = json.loads(line)
            except ValueError:
                continue
            if isinstance(obj, dict) and "status" in obj:
                return obj
    return None


def parser_side(n, case, path, phongd, tmp):
    """Part (b): the real parser, through `phongd render|intensities FILE`."""
    ep = case.get("endpoint", "render")
    about = case.get("about", n)
    rc, stdout, stderr, png = run_phongd(phongd, ep, path, tmp)
    if rc is None:
        out(False, "%s: phongd %s finishes (%s)" % (n, ep, stderr))
        return
    if case["status"] == 200:
        if rc != 0:
            out(False, "%s: phongd %s accepts it (%s), but exit %d: %s"
                % (n, ep, about, rc, stderr.strip()[-300:]))
            return
        if ep == "render":
            want = expected_png_size(case.get("body") if "body" in case else json.loads(case["raw"]))
            got = png_size(png)
            out(got == want, "%s: phongd render writes a %dx%d PNG (%s)%s"
                % (n, want[0], want[1], about, "" if got == want else ", got %r" % (got,)))
        else:
            try:
                res = json.loads(stdout.decode("utf-8"))
                body = case.get("body") if "body" in case else json.loads(case["raw"])
                good = (isinstance(res, dict) and len(res.get("rgb", [])) == len(body["points"])
                        and ("terms" in res) == bool(body.get("terms", False)))
            except (ValueError, KeyError, TypeError):
                good = False
            out(good, "%s: phongd intensities prints one rgb per point%s (%s)"
                % (n, " and the terms" if case.get("body", {}).get("terms") else "", about))
        return
    prob = stderr_problem(stderr)
    if rc == 0 or prob is None:
        out(False, "%s: phongd %s rejects it with a problem on stderr (%s); exit %d, stderr %r"
            % (n, ep, about, rc, stderr.strip()[-300:]))
        return
    want = (case["status"], case.get("pointer", ""))
    got = (prob.get("status"), prob.get("pointer"))
    out(got == want and rc == 1, "%s: phongd %s says %d at %r (%s)%s"
        % (n, ep, want[0], want[1], about,
           "" if got == want and rc == 1 else ", but exit %d, %r at %r: %s"
           % (rc, got[0], got[1], prob.get("detail", ""))))


def cases(doc_path, case_dir, phongd=None):
    """The agreement test over every case_dir/*.json: (a) the schema's verdict
    against the case's expectation; (b) with phongd, the real parser's."""
    import tempfile
    doc = load_doc(doc_path)
    vs = {"render": scene_validator(doc, "Scene"),
          "intensities": scene_validator(doc, "IntensitiesRequest")}
    names = sorted(n for n in os.listdir(case_dir) if n.endswith(".json"))
    tmp = tempfile.mkdtemp(prefix="phongd-cases.")
    counts = {"valid": 0, "invalid": 0, "n/a": 0}
    for n in names:
        case = load_json(os.path.join(case_dir, n))
        ep = case.get("endpoint", "render")
        body = case_body(case)
        about = case.get("about", n)
        want = case.get("schema", "valid" if case["status"] == 200 else "invalid")
        counts[want] += 1
        if phongd:
            path = os.path.join(tmp, n)
            with open(path, "wb") as f:
                f.write(body)
            parser_side(n, case, path, phongd, tmp)
        if want == "n/a":
            continue
        try:
            inst = json.loads(body.decode("utf-8"))
        except ValueError as exc:
            out(False, "%s: body is JSON for the schema (%s)" % (n, exc))
            continue
        ok, ptr = verdict(vs[ep], inst)
        if want == "valid":
            out(ok, "%s: the schema accepts it (%s)%s" % (n, about, "" if ok else
                                                         ", but it says %r" % ptr))
        elif ok:
            out(False, "%s: the schema rejects it (%s), but it accepts it" % (n, about))
        elif case.get("schema_pointer", True):
            out(ptr == case["pointer"], "%s: the schema rejects it at %r (%s)%s"
                % (n, case["pointer"], about,
                   "" if ptr == case["pointer"] else ", but at %r" % ptr))
        else:
            out(True, "%s: the schema rejects it (%s)" % (n, about))
    import shutil
    shutil.rmtree(tmp, ignore_errors=True)
    print("# cases: %d (schema-valid %d, schema-invalid %d, not JSON %d)"
          % (len(names), counts["valid"], counts["invalid"], counts["n/a"]))
    out(len(names) >= 40, "there are at least 40 agreement cases (%d)" % len(names))


def response_check(doc_path, path, method, status, ctype, body_file, headers_file=None):
    """A live response against the document: the operation (or, for 404 and
    405, the components' NotFound / MethodNotAllowed) declares this status and
    media type, the body is valid against that schema, and every header the
    document lists for it is present."""
    doc = load_doc(doc_path)
    what = "%s %s -> %s" % (method.upper(), path, status)
    if status == "404":
        resp = doc["components"]["responses"]["NotFound"]
    elif status == "405":
        resp = doc["components"]["responses"]["MethodNotAllowed"]
    else:
        op = doc.get("paths", {}).get(path, {}).get(method.lower())
        if op is None or status not in op.get("responses", {}):
            out(False, "%s: the document declares this response" % what)
            return
        resp = op["responses"][status]
    if "$ref" in resp:
        resp = resolve_pointer(doc, resp["$ref"][1:])
    base = ctype.split(";")[0].strip().lower()
    content = resp.get("content", {})
    keys = {k.split(";")[0].strip().lower(): k for k in content}
    if base not in keys:
        out(False, "%s: the document declares the media type %s (it has %s)"
            % (what, base, ", ".join(sorted(keys)) or "none"))
        return
    out(True, "%s: the document declares %s" % (what, base))
    schema = content[keys[base]].get("schema")
    with open(body_file, "rb") as f:
        raw = f.read()
    if schema is not None:
        if base.endswith("json"):
            try:
                inst = json.loads(raw.decode("utf-8"))
            except ValueError as exc:
                out(False, "%s: the body is JSON (%s)" % (what, exc))
                return
        elif base.startswith("image/"):
            inst = None
        else:
            inst = raw.decode("utf-8")
        if inst is not None:
            v = make_validator({"$ref": DOC_BASE + "#" + "/__schema"},
                               {DOC_BASE: dict(doc, __schema=schema)})
            errs = list(v.iter_errors(inst))
            out(not errs, "%s: the body is valid against the document's schema%s"
                % (what, "" if not errs else " (%s)" % errs[0].message[:200]))
    if headers_file and resp.get("headers"):
        with open(headers_file, encoding="latin-1") as f:
            got = {l.split(":", 1)[0].strip().lower() for l in f if ":" in l}
        for h in resp["headers"]:
            out(h.lower() in got, "%s: the response has the %s header" % (what, h))


def deref(doc, node):
    while isinstance(node, dict) and "$ref" in node and len(node) == 1:
        node = resolve_pointer(doc, node["$ref"][1:])
    if isinstance(node, dict) and "$ref" in node:  # $ref with siblings: merge, siblings win
        base = deref(doc, resolve_pointer(doc, node["$ref"][1:]))
        node = dict(base, **{k: v for k, v in node.items() if k != "$ref"})
    return node


def contract(doc_path, contract_path):
    """The document against the contract's own example scene: every member the
    contract shows is in the schema and every member of the schema is in the
    contract (`terms` aside); the `default:` of each is the value shown, except
    the derived ones (eye, look_at, region, and lights as a whole); every
    `default:` in the document is valid against its own schema."""
    doc = load_doc(doc_path)
    with open(contract_path, encoding="utf-8") as f:
        text = f.read()
    start = text.index("```json") + len("```json")
    example = json.loads(text[start:text.index("```", start)])
    comp = doc["components"]["schemas"]
    scene = comp["Scene"]["properties"]
    req = comp["IntensitiesRequest"]["properties"]
    derived = {("camera", "eye"), ("camera", "look_at"), ("image", "region")}
    missing, wrong, extra = [], [], []

    def compare(where, shown, schema_props, skip=()):
        for k, v in shown.items():
            if k in skip:
                continue
            if k not in schema_props:
                missing.append(where + "/" + k)
                continue
            sch = deref(doc, schema_props[k])
            if (where.strip("/"), k) in derived:
                if "default" in sch:
                    wrong.append("%s/%s has a constant default but is derived" % (where, k))
            elif sch.get("default") != v:
                wrong.append("%s/%s: default %r, the contract shows %r"
                             % (where, k, sch.get("default"), v))
        for k in schema_props:
            if k not in shown and k not in skip:
                extra.append(where + "/" + k)

    for m, v in example.items():
        if m in ("points", "lights"):
            continue
        if m not in scene:
            missing.append("/" + m)
            continue
        compare("/" + m, v, deref(doc, scene[m]).get("properties", {}))
    branches = {}
    for b in deref(doc, comp["Light"])["oneOf"]:
        b = deref(doc, b)
        branches[b["properties"]["type"]["const"]] = b["properties"]
    shown_types = [l["type"] for l in example["lights"]]
    for l in example["lights"]:
        if l["type"] not in branches:
            missing.append("/lights type %s" % l["type"])
        else:
            compare("/lights(%s)" % l["type"], l, branches[l["type"]], skip=("type",))
    for t in branches:
        if t not in shown_types:
            extra.append("/lights type %s" % t)
    for k in scene:
        if k not in example:
            extra.append("/" + k)
    out(not missing, "every member of the contract's example scene is in the schema%s"
        % ("" if not missing else " (missing: %s)" % ", ".join(missing)))
    out(not extra, "the schema has no member the contract does not show%s"
        % ("" if not extra else " (extra: %s)" % ", ".join(extra)))
    out(not wrong, "every default in the schema is the contract's%s"
        % ("" if not wrong else ": " + "; ".join(wrong)))
    out("points" in req and "points" not in scene and "terms" in req and "terms" not in scene
        and "points" in comp["IntensitiesRequest"].get("required", []),
        "points (required) and terms belong to the intensities request only")
    # every default is valid against its own schema
    bad = []

    def walk(node, path):
        if isinstance(node, dict):
            if "default" in node and path and path[-1] != "properties":
                sch = {k: v for k, v in node.items() if k not in ("default",)}
                v = make_validator({"$ref": DOC_BASE + "#/__schema"}, {DOC_BASE: dict(doc, __schema=sch)})
                if not v.is_valid(node["default"]):
                    bad.append(pointer_of(path))
            for k, v in node.items():
                if k not in ("default", "example", "examples", "const", "enum"):
                    walk(v, path + (k,))
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, path + (i,))
    walk(comp, ("components", "schemas"))
    out(not bad, "every default is valid against its own schema%s"
        % ("" if not bad else " (not: %s)" % ", ".join(bad)))


# Mutations of the real document that the lint must catch: proof that the
# validator is wired up and reaches every part (a lint that passes everything
# would pass these too).
MUTANTS = [
    ("openapi 3.0.3", "openapi: 3.1.0", "openapi: 3.0.3"),
    ("an unknown key in an operation", "      operationId: render\n",
     "      operationId: render\n      bogus: 1\n"),
    ("a response without description",
     "          description: 'The image: PNG, or OpenEXR with `\"format\": \"exr\"`.'\n", ""),
    ("a bad type in a response schema", "                type: string\n                contentMediaType: image/png",
     "                type: strung\n                contentMediaType: image/png"),
    ("a string where a component schema wants a number", "          minimum: 1.0e-100\n",
     "          minimum: tiny\n"),
    ("a negative minItems", "      minItems: 3\n      maxItems: 3\n", "      minItems: -3\n      maxItems: 3\n"),
    ("a dangling $ref", "$ref: '#/components/schemas/Sphere'", "$ref: '#/components/schemas/Spere'"),
    ("a missing endpoint", "  /readyz:\n", "  /ready:\n"),
]


def selftest(doc_path):
    import subprocess
    import tempfile
    with open(doc_path, encoding="utf-8") as f:
        text = f.read()
    tmp = tempfile.mkdtemp(prefix="phongd-lint.")
    for what, old, new in MUTANTS:
        if old not in text:
            out(False, "the lint self-test finds %r to mutate in the document" % old)
            continue
        path = os.path.join(tmp, "mutant.yaml")
        with open(path, "w", encoding="utf-8") as f:
            f.write(text.replace(old, new, 1))
        r = subprocess.run([sys.executable, os.path.abspath(__file__), "lint", path],
                           capture_output=True, text=True, timeout=120)
        fails = [l for l in r.stdout.splitlines() if l.startswith("FAIL ")]
        out(bool(fails) and r.returncode == 0, "the lint catches %s (%d failed checks)" % (what, len(fails)))
    import shutil
    shutil.rmtree(tmp, ignore_errors=True)


def main(argv):
    if len(argv) >= 3 and argv[1] == "lint":
        lint(argv[2])
    elif len(argv) in (8, 9) and argv[1] == "response":
        response_check(*argv[2:])
    elif len(argv) == 4 and argv[1] == "contract":
        contract(argv[2], argv[3])
    elif len(argv) == 3 and argv[1] == "selftest":
        selftest(argv[2])
    elif len(argv) >= 5 and argv[1] == "validate":
        validate(argv[2], argv[3], argv[4:])
    elif len(argv) == 5 and argv[1] == "verdict":
        ok, ptr = verdict(scene_validator(load_doc(argv[2]), argv[3]), load_instance(argv[4]))
        print("valid" if ok else "invalid %s" % ptr)
    elif len(argv) in (4, 5) and argv[1] == "cases":
        cases(argv[2], argv[3], argv[4] if len(argv) == 5 else None)
    else:
        sys.stderr.write(__doc__)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
