/* test_etag.c -- src/scene/canonical.c and src/service/etag.c: the normalized
 * scene and its tag. {"sphere": {}} and the same scene spelled out in full
 * share a tag; numbers count by value; every member of the contract, changed
 * alone, changes it; the version changes it; pairs that differ only in one
 * member of the output (format, bit_depth, term, encoding, alpha, region,
 * samples) have different tags and different cache keys; If-None-Match per
 * RFC 9110. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../testhelp.h"
#include "scene.h"
#include "service/etag.h"
#include "util/alloc.h"
#include "util/body.h"

/* The contract's defaults written out (the two default lights, the
 * directional one along look_at - eye = (0, 0, -4)). ' stands for ". */
static const char FULL[] =
    "{'sphere':{'center':[0,0,0],'radius':1},"
    "'material':{'ambient':[0.2,0.2,0.2],'diffuse':[0.8,0.8,0.8],'specular':[0,0,0],"
    "'shininess':0,'emission':[0,0,0]},"
    "'lights':[{'type':'ambient','color':[0.2,0.2,0.2]},"
    "{'type':'directional','direction':[0,0,-4],'ambient':[0,0,0],'diffuse':[1,1,1],"
    "'specular':[1,1,1]}],"
    "'camera':{'projection':'perspective','eye':[0,0,4],'look_at':[0,0,0],'up':[0,1,0],"
    "'fov':45,'view_height':2.5},"
    "'model':{'specular':'phong','local_viewer':true},"
    "'image':{'width':512,'height':512,'background':[0,0,0],'samples':1,'bit_depth':8,"
    "'encoding':'linear','alpha':false,'region':[0,0,512,512]}}";

/* One member of the full scene changed: "from" is replaced by "to" (once). */
struct change {
    const char *from, *to;
};

static const struct change changes[] = {
    {"'center':[0,0,0]", "'center':[0,0,1e-9]"},
    {"'radius':1", "'radius':1.0000000000000002"},
    {"'ambient':[0.2,0.2,0.2],'diffuse':[0.8", "'ambient':[0.2,0.2,0.3],'diffuse':[0.8"},
    {"'diffuse':[0.8,0.8,0.8]", "'diffuse':[0.8,0.7,0.8]"},
    {"'specular':[0,0,0],'shininess'", "'specular':[0,0,0.5],'shininess'"},
    {"'shininess':0", "'shininess':1"},
    {"'emission':[0,0,0]", "'emission':[0.1,0,0]"},
    {"'color':[0.2,0.2,0.2]", "'color':[0.2,0.2,0.25]"},
    {"'direction':[0,0,-4]", "'direction':[0,0,-1]"},
    {"'ambient':[0,0,0],'diffuse':[1,1,1]", "'ambient':[0,0.1,0],'diffuse':[1,1,1]"},
    {"'diffuse':[1,1,1],'specular':[1,1,1]}", "'diffuse':[1,1,0.5],'specular':[1,1,1]}"},
    {"'specular':[1,1,1]}", "'specular':[1,0,1]}"},
    {"'projection':'perspective'", "'projection':'orthographic'"},
    {"'eye':[0,0,4]", "'eye':[0,0,5]"},
    {"'look_at':[0,0,0]", "'look_at':[0,0,0.5]"},
    {"'up':[0,1,0]", "'up':[0,2,0]"},
    {"'fov':45", "'fov':46"},
    {"'view_height':2.5", "'view_height':2.6"},
    {"'specular':'phong'", "'specular':'blinn-phong'"},
    {"'local_viewer':true", "'local_viewer':false"},
    {"'width':512", "'width':513"},
    {"'height':512", "'height':513"},
    {"'background':[0,0,0]", "'background':[0,0,1]"},
    {"'samples':1", "'samples':2"},
    {"'bit_depth':8", "'bit_depth':16"},
    {"'encoding':'linear'", "'encoding':'srgb'"},
    {"'alpha':false", "'alpha':true"},
    {"'region':[0,0,512,512]", "'region':[0,0,512,511]"},
    {"'region':[0,0,512,512]", "'region':[1,0,511,512]"},
    {"'region':[0,0,512,512]", "'region':[0,1,512,511]"},
    {"'region':[0,0,512,512]", "'region':[0,0,511,512]"},
    /* the lights: a third one, their order, each member of a point and a spot light */
    {"'lights':[", "'lights':[{'type':'point'},"},
    {"'lights':[{'type':'ambient','color':[0.2,0.2,0.2]},",
     "'lights':[{'type':'directional','direction':[0,0,-4]},{'type':'ambient','color':[0.2,0.2,0.2]},"},
    {"'lights':[", "'lights':[{'type':'point','position':[5,5,6]},"},
    {"'lights':[", "'lights':[{'type':'point','attenuation':[1,0,1]},"},
    {"'lights':[", "'lights':[{'type':'spot'},"},
    {"'lights':[", "'lights':[{'type':'spot','cutoff':31},"},
    {"'lights':[", "'lights':[{'type':'spot','exponent':2},"},
    {"'lights':[", "'lights':[{'type':'spot','direction':[0,-1,-2]},"},
    {"'lights':[", "'lights':[{'type':'spot','attenuation':[2,0,0]},"},
    {"'lights':[{'type':'ambient','color':[0.2,0.2,0.2]},", "'lights':["},
};
#define NCHANGES (sizeof changes / sizeof changes[0])

static char *quote(const char *s)
{
    char *out = malloc(strlen(s) + 1);
    for (size_t i = 0;; i++) {
        out[i] = s[i] == '\'' ? '"' : s[i];
        if (!s[i]) break;
    }
    return out;
}

static char *replace(const char *s, const char *from, const char *to)
{
    const char *at = strstr(s, from);
    if (!at) return NULL;
    size_t n = strlen(s) - strlen(from) + strlen(to);
    char *out = malloc(n + 1);
    size_t k = (size_t)(at - s);
    memcpy(out, s, k);
    strcpy(out + k, to);
    strcat(out, at + strlen(from));
    return out;
}

/* The tag (and, with key, the canonical form) of a scene; 0 or -1 if invalid. */
static int tag_of(const char *scene, enum scene_endpoint ep, const char *version,
                  char tag[ETAG_SIZE], struct body *key)
{
    char *json = quote(scene);
    struct scene sc;
    struct problem pb = {0};
    struct limits lim = limits_default();
    int r = scene_parse(json, strlen(json), ep, &lim, &sc, &pb);
    free(json);
    if (r != 0) {
        printf("# invalid: %s: %s\n", pb.pointer, pb.detail);
        return -1;
    }
    etag_scene(&sc, ep, version, tag, key);
    scene_free(&sc);
    return 0;
}

int main(void)
{
    char t_min[ETAG_SIZE], t_full[ETAG_SIZE], t[ETAG_SIZE];
    struct body k_min, k_full;
    body_init(&k_min, 1 << 20);
    body_init(&k_full, 1 << 20);
    check(tag_of("{'sphere':{}}", SCENE_FOR_RENDER, "1.1.0", t_min, &k_min) == 0 &&
              tag_of(FULL, SCENE_FOR_RENDER, "1.1.0", t_full, &k_full) == 0,
          "the minimal and the spelled-out default scene both parse");
    check(!strcmp(t_min, t_full), "{\"sphere\": {}} and the defaults spelled out share a tag");
    check(k_min.len == k_full.len && !memcmp(k_min.data, k_full.data, k_min.len),
          "and the same canonical bytes");
    check(strlen(t_min) == 34 && t_min[0] == '"' && t_min[33] == '"' &&
              strspn(t_min + 1, "0123456789abcdef") == 32,
          "a tag is 32 lowercase hex digits in quotes (a strong entity-tag)");
    printf("# the default scene's tag: %s, its form %zu bytes\n", t_min, k_min.len);

    /* numbers by value, key order and whitespace do not matter */
    const char *same[] = {
        "{'sphere':{'radius':1.0}}", "{'sphere':{'radius':1e0}}", "{'sphere':{'radius':10e-1}}",
        "{'sphere':{'radius':0.1e1,'center':[0.0,0e5,0E-3]}}", "{ 'sphere' : { } , 'image':{'width':512.0} }",
        "{'image':{'height':512},'sphere':{}}", "{'sphere':{},'camera':{'eye':[0,0,4]}}",
        "{'sphere':{},'image':{'region':[0,0,512,512]}}",
    };
    for (size_t i = 0; i < sizeof same / sizeof same[0]; i++) {
        int ok = tag_of(same[i], SCENE_FOR_RENDER, "1.1.0", t, NULL) == 0 && !strcmp(t, t_min);
        checkf(ok, "%s has the default's tag", same[i]);
    }
    /* -0 is not 0 (a different form can only cost a cache miss) */
    check(tag_of("{'sphere':{'center':[-0.0,0,0]}}", SCENE_FOR_RENDER, "1.1.0", t, NULL) == 0 &&
              strcmp(t, t_min),
          "-0 and 0 differ (bits, not value, on purpose)");

    /* every member changed alone: a tag different from the base and from each other */
    char tags[NCHANGES][ETAG_SIZE];
    int distinct = 1;
    for (size_t i = 0; i < NCHANGES; i++) {
        char *s = replace(FULL, changes[i].from, changes[i].to);
        int ok = s && tag_of(s, SCENE_FOR_RENDER, "1.1.0", tags[i], NULL) == 0 &&
                 strcmp(tags[i], t_full);
        checkf(ok, "changing %s to %s changes the tag", changes[i].from, changes[i].to);
        for (size_t j = 0; j < i; j++)
            if (!strcmp(tags[i], tags[j])) {
                printf("# changes %zu and %zu share a tag\n", i, j);
                distinct = 0;
            }
        free(s);
    }
    checkf(distinct, "the %zu changed scenes have %zu different tags", NCHANGES, NCHANGES);

    /* Pairs that differ in one member of the image only, each valid on its
     * own: a cache that ignored that member would serve one for the other
     * (an EXR's bytes for a PNG), so both the tag and the key must differ. */
    static const struct {
        const char *a, *b;
    } pairs[] = {
        {"'format':'png','bit_depth':16", "'format':'exr','bit_depth':16"},
        {"'format':'png'", "'format':'exr'"}, /* each at its own default depth */
        {"'bit_depth':8", "'bit_depth':16"},
        {"'format':'exr','bit_depth':16", "'format':'exr','bit_depth':32"},
        {"'term':'all'", "'term':'emission'"},
        {"'term':'all'", "'term':'ambient'"},
        {"'term':'all'", "'term':'diffuse'"},
        {"'term':'all'", "'term':'specular'"},
        {"'term':'diffuse'", "'term':'specular'"},
        /* with the default material both terms' coefficients are 0: only the
         * term itself tells them apart */
        {"'term':'emission'", "'term':'specular'"},
        {"'format':'exr','term':'ambient'", "'format':'exr','term':'diffuse'"},
        {"'encoding':'linear'", "'encoding':'srgb'"},
        {"'alpha':false", "'alpha':true"},
        {"'format':'exr','alpha':false", "'format':'exr','alpha':true"},
        {"'region':[0,0,8,8]", "'region':[0,0,8,7]"},
        {"'region':[0,0,4,4]", "'region':[4,4,4,4]"},
        {"'samples':1", "'samples':3"},
        {"'samples':2", "'samples':3"},
    };
    for (size_t i = 0; i < sizeof pairs / sizeof pairs[0]; i++) {
        char sa[256], sb[256], ta[ETAG_SIZE], tb[ETAG_SIZE];
        snprintf(sa, sizeof sa, "{'sphere':{},'image':{'width':8,'height':8,%s}}", pairs[i].a);
        snprintf(sb, sizeof sb, "{'sphere':{},'image':{'width':8,'height':8,%s}}", pairs[i].b);
        struct body ka, kb;
        body_init(&ka, 1 << 20);
        body_init(&kb, 1 << 20);
        int ok = tag_of(sa, SCENE_FOR_RENDER, "1.1.0", ta, &ka) == 0 &&
                 tag_of(sb, SCENE_FOR_RENDER, "1.1.0", tb, &kb) == 0;
        checkf(ok && strcmp(ta, tb) != 0, "{%s} and {%s}: different tags", pairs[i].a, pairs[i].b);
        checkf(ok && (ka.len != kb.len || memcmp(ka.data, kb.data, ka.len) != 0),
               "{%s} and {%s}: different cache keys", pairs[i].a, pairs[i].b);
        body_free(&ka);
        body_free(&kb);
    }
    /* the defaults written out are the defaults: no pair where there is none */
    {
        char ta[ETAG_SIZE], tb[ETAG_SIZE];
        check(tag_of("{'sphere':{},'image':{'width':8,'height':8}}", SCENE_FOR_RENDER, "1.1.0", ta,
                     NULL) == 0 &&
                  tag_of("{'sphere':{},'image':{'width':8,'height':8,'format':'png','bit_depth':8,"
                         "'term':'all','encoding':'linear','alpha':false,'region':[0,0,8,8],"
                         "'samples':1}}",
                         SCENE_FOR_RENDER, "1.1.0", tb, NULL) == 0 &&
                  !strcmp(ta, tb),
              "format, bit_depth, term, encoding, alpha, region, samples at their defaults: the "
              "default's tag");
    }

    /* the version and the endpoint */
    check(tag_of("{'sphere':{}}", SCENE_FOR_RENDER, "1.1.1", t, NULL) == 0 && strcmp(t, t_min),
          "another server version, another tag");
    char ti[ETAG_SIZE], ti2[ETAG_SIZE], ti3[ETAG_SIZE], ti4[ETAG_SIZE];
    struct body k_i;
    body_init(&k_i, 1 << 20);
    check(tag_of("{'sphere':{},'points':[[0,0,1],[1,0,0]]}", SCENE_FOR_INTENSITIES, "1.1.0", ti,
                 &k_i) == 0 &&
              strcmp(ti, t_min),
          "intensities have a tag of their own");
    check(k_i.len == k_min.len + 2 * 24, "the points are in the form, 24 bytes each");
    check(tag_of("{'sphere':{},'points':[[1,0,0],[0,0,1]]}", SCENE_FOR_INTENSITIES, "1.1.0", ti2,
                 NULL) == 0 &&
              strcmp(ti, ti2),
          "the points' order changes the tag");
    check(tag_of("{'sphere':{},'points':[[0,0,1],[1,0,0]],'terms':true}", SCENE_FOR_INTENSITIES,
                 "1.1.0", ti3, NULL) == 0 &&
              strcmp(ti, ti3),
          "terms changes the tag");
    check(tag_of("{'sphere':{},'points':[[0,0,1],[1,0,0.5]]}", SCENE_FOR_INTENSITIES, "1.1.0", ti4,
                 NULL) == 0 &&
              strcmp(ti, ti4),
          "one coordinate of one point changes the tag");
    body_free(&k_i);

    /* a key that does not fit its body's limit is given up, the tag is not */
    struct body small;
    body_init(&small, 16);
    {
        char *json = quote("{'sphere':{}}");
        struct scene sc;
        struct problem pb = {0};
        struct limits lim = limits_default();
        scene_parse(json, strlen(json), SCENE_FOR_RENDER, &lim, &sc, &pb);
        free(json);
        bool keyed = etag_scene(&sc, SCENE_FOR_RENDER, "1.1.0", t, &small);
        check(!keyed && small.len == 0 && !strcmp(t, t_min),
              "a form larger than the key's limit: no key, the same tag");
        keyed = etag_scene(&sc, SCENE_FOR_RENDER, "1.1.0", t, NULL);
        check(!keyed && !strcmp(t, t_min), "no key asked: the same tag");
        scene_free(&sc);
    }
    body_free(&small);
    body_free(&k_min);
    body_free(&k_full);

    /* If-None-Match (RFC 9110 §13.1.2): weak comparison, lists, "*" */
    const char *tag = "\"0123456789abcdef0123456789abcdef\"";
    check(etag_none_match(tag, tag), "the tag itself matches");
    check(etag_none_match("W/\"0123456789abcdef0123456789abcdef\"", tag), "its weak form matches");
    check(etag_none_match("\"a\", \"0123456789abcdef0123456789abcdef\"", tag), "in a list");
    check(etag_none_match("\"a\",W/\"0123456789abcdef0123456789abcdef\" ,\"b\"", tag),
          "in a list without spaces, weak");
    check(etag_none_match(" , \"0123456789abcdef0123456789abcdef\",", tag), "with empty list elements");
    check(etag_none_match("*", tag) && etag_none_match("  * ", tag), "* matches any tag");
    check(!etag_none_match(NULL, tag), "no header matches nothing");
    check(!etag_none_match("", tag), "an empty header matches nothing");
    check(!etag_none_match("\"0123456789abcdef0123456789abcdee\"", tag), "another tag does not match");
    check(!etag_none_match("0123456789abcdef0123456789abcdef", tag), "an unquoted tag does not match");
    check(!etag_none_match("\"0123456789abcdef0123456789abcdef", tag), "an unterminated tag does not match");
    check(!etag_none_match("\"0123456789abcdef\"", tag), "a prefix does not match");
    check(!etag_none_match("w/\"0123456789abcdef0123456789abcdef\"", tag), "a lowercase w/ is not weak");
    check(!etag_none_match("*, \"0123456789abcdef0123456789abcdef\"", tag), "* in a list is invalid");
    check(!etag_none_match("\"a\" junk, \"0123456789abcdef0123456789abcdef\"", tag),
          "garbage before the tag stops the list");
    return test_report("test_etag");
}
