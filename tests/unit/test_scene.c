/* test_scene.c -- src/scene/scene.c and src/scene/json_check.c against shared/scene-v1.1.md.
 *
 * One table row per rule: the body, the endpoint, the expected status, the
 * expected pointer and a fragment of the detail. Bodies are written with '
 * for " (turned back before parsing) so the table stays readable. Then: every
 * default read back from {"sphere": {}}, the examples in examples/, the
 * configurable limits, document order, the raw-JSON edge cases (depth,
 * long numbers, U+0000, huge objects), allocation failure on every path.
 */
#include <cjson/cJSON.h>
#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../testhelp.h"
#include "util/alloc.h"
#include "scene.h"

#define R SCENE_FOR_RENDER
#define I SCENE_FOR_INTENSITIES

struct row {
    enum scene_endpoint ep;
    const char *body; /* ' stands for " */
    int status;       /* 0: must parse */
    const char *pointer;
    const char *frag; /* must occur in the detail */
};

static const struct row rows[] = {
    /* ---- valid documents ---- */
    {R, "{'sphere':{}}", 0, NULL, NULL},
    {R, " \t\r\n{'sphere':{}} \n", 0, NULL, NULL},
    {I, "{'sphere':{},'points':[[0,0,1]]}", 0, NULL, NULL},
    {I, "{'sphere':{},'points':[[0,0,1]],'terms':true}", 0, NULL, NULL},
    {I, "{'sphere':{},'points':[[0,0,1]],'terms':false}", 0, NULL, NULL},
    {R, "{'sphere':{},'lights':[]}", 0, NULL, NULL},
    {R, "{'sphere':{'radius':1e-100,'center':[1e100,-1e100,0]}}", 0, NULL, NULL},
    {R, "{'sphere':{'radius':1e100}}", 0, NULL, NULL},
    {R, "{'sphere':{},'image':{'width':512.0,'height':5.12e2}}", 0, NULL, NULL},
    {R, "{'sphere':{},'image':{'bit_depth':16,'samples':16,'encoding':'srgb','alpha':true}}", 0,
     NULL, NULL},
    {R, "{'sphere':{},'image':{'bit_depth':8.0,'samples':1}}", 0, NULL, NULL},
    {R, "{'sphere':{},'image':{'width':10,'height':10,'region':[5,5,5,5]}}", 0, NULL, NULL},
    {R, "{'sphere':{},'image':{'region':[0,0,512,512]}}", 0, NULL, NULL},
    {R, "{'sphere':{},'image':{'width':4096,'height':4096}}", 0, NULL, NULL},
    {R, "{'sphere':{},'camera':{'fov':179.9,'view_height':1e100,'projection':'orthographic'}}", 0,
     NULL, NULL},
    {R, "{'sphere':{},'model':{'specular':'blinn-phong','local_viewer':false}}", 0, NULL, NULL},
    {R,
     "{'sphere':{},'lights':[{'type':'spot','cutoff':180},{'type':'spot','cutoff':90},"
     "{'type':'spot','cutoff':0,'exponent':1e6}]}",
     0, NULL, NULL},
    {R, "{'sphere':{},'lights':[{'type':'point','attenuation':[0,0,1e-300]}]}", 0, NULL, NULL},
    {R, "{'sphere':{'radius':-0.0e0,'center':[0,0,0]}}", 422, "/sphere/radius", "found -0"},
    /* the contract's full example, both endpoints */
    {I,
     "{'sphere':{'center':[0,0,0],'radius':1},"
     "'material':{'ambient':[0.2,0.2,0.2],'diffuse':[0.8,0.8,0.8],'specular':[0,0,0],"
     "'shininess':0,'emission':[0,0,0]},"
     "'lights':[{'type':'ambient','color':[0.2,0.2,0.2]},"
     "{'type':'directional','direction':[-1,-1,-1],'ambient':[0,0,0],'diffuse':[1,1,1],"
     "'specular':[1,1,1]},"
     "{'type':'point','position':[5,5,5],'attenuation':[1,0,0],'ambient':[0,0,0],"
     "'diffuse':[1,1,1],'specular':[1,1,1]},"
     "{'type':'spot','position':[0,5,5],'direction':[0,-1,-1],'cutoff':30,'exponent':0,"
     "'attenuation':[1,0,0],'ambient':[0,0,0],'diffuse':[1,1,1],'specular':[1,1,1]}],"
     "'camera':{'projection':'perspective','eye':[0,0,4],'look_at':[0,0,0],'up':[0,1,0],"
     "'fov':45,'view_height':2.5},"
     "'model':{'specular':'phong','local_viewer':true},"
     "'image':{'width':512,'height':512,'background':[0,0,0],'samples':1,'bit_depth':8,"
     "'encoding':'linear','alpha':false,'region':[0,0,512,512]},"
     "'points':[[0,0,1],[0.6,0.8,0]]}",
     0, NULL, NULL},

    /* ---- 400: not JSON ---- */
    {R, "", 400, "", "empty"},
    {R, "   \n", 400, "", "empty"},
    {R, "{", 400, "", "expected a key"},
    {R, "{'sphere':{}", 400, "", "expected ',' or '}'"},
    {R, "{'sphere':{}} x", 400, "", "after the JSON value"},
    {R, "{'sphere':{}}{}", 400, "", "after the JSON value"},
    {R, "{'sphere':{}} null", 400, "", "after the JSON value"},
    {R, "{'sphere':{},}", 400, "", "expected a key"},
    {R, "{'sphere':{},'lights':[1,]}", 400, "", "expected a value"},
    {R, "{'sphere':{'radius':01}}", 400, "", "leading zero"},
    {R, "{'sphere':{'radius':+1}}", 400, "", "expected a value"},
    {R, "{'sphere':{'radius':.5}}", 400, "", "expected a value"},
    {R, "{'sphere':{'radius':1.}}", 400, "", "decimal point"},
    {R, "{'sphere':{'radius':1e}}", 400, "", "exponent"},
    {R, "{'sphere':{'radius':-}}", 400, "", "digit after '-'"},
    {R, "{'sphere':{'radius':NaN}}", 400, "", "expected a value"},
    {R, "{'sphere':{'radius':Infinity}}", 400, "", "expected a value"},
    {R, "{'sphere' {}}", 400, "", "':'"},
    {R, "{sphere:{}}", 400, "", "expected a key"},
    {R, "{'sphere':nul}", 400, "", "expected a value"},
    {R, "{'sphere':tru}", 400, "", "expected a value"},
    {R, "{'sphere':{}, 'x':'abc}", 400, "", "unterminated string"},
    {R, "\x01{'sphere':{}}", 400, "", "byte 0x01"},
    {R, "{'sphere':{}}\x01", 400, "", "byte 0x01"},
    {R, "{'sphere':{},'x\x01':1}", 400, "", "control character U+0001"},
    {R, "{'sphere':{},'x':'a\tb'}", 400, "", "control character U+0009"},
    {R, "{'sphere':{},'x':'\\x'}", 400, "", "invalid escape"},
    {R, "{'sphere':{},'x':'\\u12'}", 400, "", "four hex digits"},
    {R, "{'sphere':{},'x':'\\udc00'}", 400, "", "low surrogate"},
    {R, "{'sphere':{},'x':'\\ud800'}", 400, "", "high surrogate"},
    {R, "{'sphere':{},'x':'\\ud800\\u0041'}", 400, "", "high surrogate"},
    {R, "{'sphere':{},'x':'//comment'} // c", 400, "", "after the JSON value"},
    /* byte-order mark and invalid UTF-8, inside and outside strings */
    {R, "\xEF\xBB\xBF{'sphere':{}}", 400, "", "byte-order mark"},
    {R, "{'sphere':{},'x':'\xFF'}", 400, "", "not valid UTF-8"},
    {R, "{'sphere':{},'x':'\xC0\xAF'}", 400, "", "not valid UTF-8"},         /* overlong '/' */
    {R, "{'sphere':{},'x':'\xE0\x80\xAF'}", 400, "", "not valid UTF-8"},     /* overlong */
    {R, "{'sphere':{},'x':'\xF0\x80\x80\xAF'}", 400, "", "not valid UTF-8"}, /* overlong */
    {R, "{'sphere':{},'x':'\xED\xA0\x80'}", 400, "", "not valid UTF-8"},     /* U+D800 */
    {R, "{'sphere':{},'x':'\xF4\x90\x80\x80'}", 400, "", "not valid UTF-8"}, /* > U+10FFFF */
    {R, "{'sphere':{},'x':'\xE2\x82'}", 400, "", "not valid UTF-8"},         /* truncated */
    {R, "{'sphere':{},'x':'\x80'}", 400, "", "not valid UTF-8"},             /* lone continuation */
    {R, "{'sphere':{}}\xC3", 400, "", "not valid UTF-8"},
    /* duplicate keys at any depth: the pointer of the second one */
    {R, "{'sphere':{},'sphere':{}}", 400, "/sphere", "duplicate key"},
    {R, "{'sphere':{'radius':1,'radius':2}}", 400, "/sphere/radius", "duplicate key"},
    {R, "{'sphere':{},'lights':[{'type':'point'},{'type':'point','type':'spot'}]}", 400,
     "/lights/1/type", "duplicate key"},
    {R, "{'sphere':{},'\\u0073phere':{}}", 400, "/sphere", "duplicate key"},
    {R, "{'x':{'a~/':1,'a~/':2},'sphere':{}}", 400, "/x/a~0~1", "duplicate key"},
    {R, "{'x':[{},[{'b':1,'b':1}]]}", 400, "/x/1/0/b", "duplicate key"},
    /* a syntax error beats any 422; the first 400 in the text wins */
    {R, "{'sphre':{},'sphere':{},'sphere':1}", 400, "/sphere", "duplicate"},

    /* ---- 422: JSON but not an object ---- */
    {R, "null", 422, "", "found null"},
    {R, "[]", 422, "", "expected a JSON object"},
    {R, "[{'sphere':{}}]", 422, "", "found an array"},
    {R, "'x'", 422, "", "found the string"},
    {R, "3", 422, "", "found 3"},
    {I, "true", 422, "", "found true"},

    /* ---- required members ---- */
    {R, "{}", 422, "/sphere", "`sphere`"},
    {R, "{'material':{}}", 422, "/sphere", "`sphere`"},
    {I, "{'sphere':{}}", 422, "/points", "`points`"},
    {R, "{'sphere':{},'lights':[{'color':[1,1,1]}]}", 422, "/lights/0/type", "needs a `type`"},
    {R, "{'sphere':{},'lights':[{'type':'ambient'},{}]}", 422, "/lights/1/type", "`type`"},

    /* ---- unknown keys: the key's own pointer, the closest valid key ---- */
    {R, "{'sphre':{}}", 422, "/sphre", "did you mean `sphere`?"},
    {R, "{'sphere':{},'ligths':[]}", 422, "/ligths", "did you mean `lights`?"},
    {R, "{'sphere':{'centre':[0,0,0]}}", 422, "/sphere/centre", "did you mean `center`?"},
    {R, "{'sphere':{'radius':1,'Radius':1}}", 422, "/sphere/Radius", "did you mean `radius`?"},
    {R, "{'sphere':{},'material':{'shine':1}}", 422, "/material/shine", "`shininess`"},
    {R, "{'sphere':{},'lights':[{'type':'point','positon':[1,2,3]}]}", 422, "/lights/0/positon",
     "did you mean `position`?"},
    {R, "{'sphere':{},'lights':[{'type':'spot','cutof':3}]}", 422, "/lights/0/cutof",
     "did you mean `cutoff`?"},
    {R, "{'sphere':{},'camera':{'lookat':[1,1,1]}}", 422, "/camera/lookat", "`look_at`"},
    {R, "{'sphere':{},'model':{'local_view':true}}", 422, "/model/local_view", "`local_viewer`"},
    {R, "{'sphere':{},'image':{'bitdepth':8}}", 422, "/image/bitdepth", "`bit_depth`"},
    {R, "{'sphere':{},'a~b/c':1}", 422, "/a~0b~1c", "unknown key `a~b/c`"},
    {R, "{'sphere':{},'~':1}", 422, "/~0", "unknown key"},
    {R, "{'sphere':{},'':1}", 422, "/", "unknown key ``"},
    {R, "{'sphere':{},'sph\xC3\xA8re':1}", 422, "/sph\xC3\xA8re", "did you mean `sphere`?"},
    {I, "{'sphere':{},'points':[[1,0,0]],'pionts':1}", 422, "/pionts", "did you mean `points`?"},
    {R, "{'sphere':{},'lights':[{'typ':'point'}]}", 422, "/lights/0/typ", "did you mean `type`?"},
    /* each light type takes only its own keys */
    {R, "{'sphere':{},'lights':[{'type':'ambient','direction':[1,1,1]}]}", 422,
     "/lights/0/direction", "not a member of an ambient light"},
    {R, "{'sphere':{},'lights':[{'type':'ambient','diffuse':[1,1,1]}]}", 422, "/lights/0/diffuse",
     "not a member of an ambient light"},
    {R, "{'sphere':{},'lights':[{'type':'directional','position':[1,1,1]}]}", 422,
     "/lights/0/position", "not a member of a directional light"},
    {R, "{'sphere':{},'lights':[{'type':'directional','attenuation':[1,0,0]}]}", 422,
     "/lights/0/attenuation", "not a member of a directional light"},
    {R, "{'sphere':{},'lights':[{'type':'directional','color':[1,1,1]}]}", 422, "/lights/0/color",
     "not a member"},
    {R, "{'sphere':{},'lights':[{'type':'point','direction':[1,1,1]}]}", 422, "/lights/0/direction",
     "not a member of a point light"},
    {R, "{'sphere':{},'lights':[{'type':'point','cutoff':10}]}", 422, "/lights/0/cutoff",
     "not a member of a point light"},
    {R, "{'sphere':{},'lights':[{'type':'point','exponent':1}]}", 422, "/lights/0/exponent",
     "not a member"},
    {R, "{'sphere':{},'lights':[{'type':'spot','color':[1,1,1]}]}", 422, "/lights/0/color",
     "not a member of a spot light"},
    /* points and terms: /v1/intensities only */
    {R, "{'sphere':{},'points':[[1,2,3]]}", 422, "/points", "POST /v1/intensities only"},
    {R, "{'sphere':{},'terms':true}", 422, "/terms", "POST /v1/intensities only"},

    /* ---- types ---- */
    {R, "{'sphere':[]}", 422, "/sphere", "expected an object"},
    {R, "{'sphere':null}", 422, "/sphere", "found null"},
    {R, "{'sphere':{},'material':[]}", 422, "/material", "expected an object"},
    {R, "{'sphere':{},'camera':1}", 422, "/camera", "expected an object"},
    {R, "{'sphere':{},'model':'phong'}", 422, "/model", "expected an object"},
    {R, "{'sphere':{},'image':true}", 422, "/image", "expected an object"},
    {R, "{'sphere':{},'lights':{}}", 422, "/lights", "expected an array of lights"},
    {R, "{'sphere':{},'lights':[1]}", 422, "/lights/0", "expected a light object"},
    {R, "{'sphere':{'radius':'1'}}", 422, "/sphere/radius", "expected a number, found the string"},
    {R, "{'sphere':{'radius':null}}", 422, "/sphere/radius", "expected a number, found null"},
    {R, "{'sphere':{'radius':[1]}}", 422, "/sphere/radius", "expected a number, found an array"},
    {R, "{'sphere':{'center':{}}}", 422, "/sphere/center", "exactly 3 numbers, found an object"},
    {R, "{'sphere':{'center':[0,0]}}", 422, "/sphere/center", "found an array of 2 elements"},
    {R, "{'sphere':{'center':[0,0,0,0]}}", 422, "/sphere/center", "found an array of 4"},
    {R, "{'sphere':{'center':[0,'0',0]}}", 422, "/sphere/center/1", "expected a number"},
    {R, "{'sphere':{'center':[0,0,true]}}", 422, "/sphere/center/2", "found true"},
    {R, "{'sphere':{},'material':{'shininess':'5'}}", 422, "/material/shininess", "a number"},
    {R, "{'sphere':{},'model':{'local_viewer':1}}", 422, "/model/local_viewer", "a boolean"},
    {R, "{'sphere':{},'model':{'local_viewer':'true'}}", 422, "/model/local_viewer", "boolean"},
    {R, "{'sphere':{},'image':{'alpha':0}}", 422, "/image/alpha", "a boolean"},
    {I, "{'sphere':{},'points':[[1,0,0]],'terms':1}", 422, "/terms", "a boolean"},
    {R, "{'sphere':{},'lights':[{'type':'spot','cutoff':'30'}]}", 422, "/lights/0/cutoff",
     "found the string"},
    {R, "{'sphere':{},'lights':[{'type':5}]}", 422, "/lights/0/type", "expected one of"},
    {R, "{'sphere':{},'camera':{'projection':0}}", 422, "/camera/projection", "one of"},
    {R, "{'sphere':{},'image':{'bit_depth':'8'}}", 422, "/image/bit_depth", "8 or 16"},
    {R, "{'sphere':{},'image':{'width':'512'}}", 422, "/image/width", "integer width"},

    /* ---- finiteness: 1e999 is infinity ---- */
    {R, "{'sphere':{'center':[0,0,1e999]}}", 422, "/sphere/center/2", "finite"},
    {R, "{'sphere':{'radius':1e999}}", 422, "/sphere/radius", "finite"},
    {R, "{'sphere':{},'material':{'ambient':[-1e999,0,0]}}", 422, "/material/ambient/0", "finite"},
    {R, "{'sphere':{},'material':{'shininess':1e400}}", 422, "/material/shininess", "finite"},
    {R, "{'sphere':{},'lights':[{'type':'spot','cutoff':1e999}]}", 422, "/lights/0/cutoff",
     "infinity"},
    {R, "{'sphere':{},'image':{'width':1e999}}", 422, "/image/width", "infinity"},
    {R, "{'sphere':{},'image':{'region':[0,0,1e999,1]}}", 422, "/image/region/2", "integer"},
    {R, "{'sphere':{},'camera':{'fov':1e999}}", 422, "/camera/fov", "finite"},

    /* ---- magnitudes ---- */
    {R, "{'sphere':{'center':[1.0000001e100,0,0]}}", 422, "/sphere/center/0", "at most 1e100"},
    {R, "{'sphere':{'radius':1.0000001e100}}", 422, "/sphere/radius", "at most 1e100"},
    {R, "{'sphere':{'radius':9.99e-101}}", 422, "/sphere/radius", "at least 1e-100"},
    {R, "{'sphere':{'radius':0}}", 422, "/sphere/radius", "found 0"},
    {R, "{'sphere':{'radius':-1}}", 422, "/sphere/radius", "found -1"},
    {R, "{'sphere':{},'camera':{'eye':[0,-2e100,0]}}", 422, "/camera/eye/1", "at most 1e100"},
    {R, "{'sphere':{},'camera':{'look_at':[0,0,-2e100]}}", 422, "/camera/look_at/2", "1e100"},
    {R, "{'sphere':{},'camera':{'up':[0,1e101,0]}}", 422, "/camera/up/1", "1e100"},
    {R, "{'sphere':{},'camera':{'view_height':1e101}}", 422, "/camera/view_height", "1e100"},
    {R, "{'sphere':{},'lights':[{'type':'point','position':[1e101,0,0]}]}", 422,
     "/lights/0/position/0", "1e100"},
    {R, "{'sphere':{},'lights':[{'type':'directional','direction':[0,0,-1e101]}]}", 422,
     "/lights/0/direction/2", "1e100"},
    {I, "{'sphere':{},'points':[[0,0,1e101]]}", 422, "/points/0/2", "1e100"},

    /* ---- ranges: colours, shininess, exponent, attenuation >= 0 ---- */
    {R, "{'sphere':{},'material':{'ambient':[0,-0.5,0]}}", 422, "/material/ambient/1",
     "expected a number >= 0, found -0.5"},
    {R, "{'sphere':{},'material':{'diffuse':[1,-0.5,1]}}", 422, "/material/diffuse/1", ">= 0"},
    {R, "{'sphere':{},'material':{'specular':[0,0,-1]}}", 422, "/material/specular/2", ">= 0"},
    {R, "{'sphere':{},'material':{'emission':[-1,0,0]}}", 422, "/material/emission/0", ">= 0"},
    {R, "{'sphere':{},'material':{'shininess':-1}}", 422, "/material/shininess", ">= 0"},
    {R, "{'sphere':{},'image':{'background':[0,0,-0.1]}}", 422, "/image/background/2", ">= 0"},
    {R, "{'sphere':{},'lights':[{'type':'ambient','color':[-1,0,0]}]}", 422, "/lights/0/color/0",
     ">= 0"},
    {R, "{'sphere':{},'lights':[{'type':'point','ambient':[0,-1,0]}]}", 422, "/lights/0/ambient/1",
     ">= 0"},
    {R, "{'sphere':{},'lights':[{'type':'point','diffuse':[0,0,-1]}]}", 422, "/lights/0/diffuse/2",
     ">= 0"},
    {R, "{'sphere':{},'lights':[{'type':'spot','specular':[-2,0,0]}]}", 422, "/lights/0/specular/0",
     ">= 0"},
    {R, "{'sphere':{},'lights':[{'type':'spot','exponent':-1}]}", 422, "/lights/0/exponent",
     ">= 0"},
    {R, "{'sphere':{},'lights':[{'type':'point','attenuation':[1,-1,0]}]}", 422,
     "/lights/0/attenuation/1", ">= 0"},
    {R, "{'sphere':{},'lights':[{'type':'spot','attenuation':[0,0,0]}]}", 422,
     "/lights/0/attenuation", "not all zero"},
    {R, "{'sphere':{},'lights':[{'type':'point','attenuation':[0,0]}]}", 422,
     "/lights/0/attenuation", "exactly 3"},

    /* ---- integers ---- */
    {R, "{'sphere':{},'image':{'width':10.5}}", 422, "/image/width", "not an integer"},
    {R, "{'sphere':{},'image':{'height':1.5e0}}", 422, "/image/height", "not an integer"},
    {R, "{'sphere':{},'image':{'width':0}}", 422, "/image/width", "found 0"},
    {R, "{'sphere':{},'image':{'height':-1}}", 422, "/image/height", "found -1"},
    {R, "{'sphere':{},'image':{'width':5e9,'height':1}}", 422, "/image/width", "too large"},
    {R, "{'sphere':{},'image':{'width':1,'height':4294967296}}", 422, "/image/height", "too large"},
    {R, "{'sphere':{},'image':{'samples':2.5}}", 422, "/image/samples", "not an integer"},
    {R, "{'sphere':{},'image':{'samples':0}}", 422, "/image/samples", "from 1 to 16"},
    {R, "{'sphere':{},'image':{'samples':17}}", 422, "/image/samples", "from 1 to 16"},
    {R, "{'sphere':{},'image':{'bit_depth':12}}", 422, "/image/bit_depth", "8 or 16, found 12"},
    {R, "{'sphere':{},'image':{'bit_depth':8.5}}", 422, "/image/bit_depth", "8 or 16"},

    /* ---- enums ---- */
    {R, "{'sphere':{},'lights':[{'type':'spott'}]}", 422, "/lights/0/type",
     "one of \"ambient\", \"directional\", \"point\" or \"spot\""},
    {R, "{'sphere':{},'lights':[{'type':'Point'}]}", 422, "/lights/0/type", "found the string"},
    {R, "{'sphere':{},'lights':[{'type':'ambient\\u0000'}]}", 422, "/lights/0/type", "U+0000"},
    {R, "{'sphere':{},'camera':{'projection':'ortho'}}", 422, "/camera/projection",
     "\"perspective\" or \"orthographic\""},
    {R, "{'sphere':{},'model':{'specular':'blinn'}}", 422, "/model/specular",
     "\"phong\" or \"blinn-phong\""},
    {R, "{'sphere':{},'image':{'encoding':'sRGB'}}", 422, "/image/encoding",
     "\"linear\" or \"srgb\""},

    /* ---- image.format and image.term (1.1) ---- */
    {R, "{'sphere':{},'image':{'format':'exr'}}", 0, NULL, NULL},
    {R, "{'sphere':{},'image':{'format':'png','term':'all'}}", 0, NULL, NULL},
    {R, "{'sphere':{},'image':{'bit_depth':32,'format':'exr','alpha':true}}", 0, NULL, NULL},
    {R, "{'sphere':{},'image':{'format':'exr','bit_depth':16,'encoding':'linear'}}", 0, NULL, NULL},
    {R, "{'sphere':{},'image':{'term':'emission'}}", 0, NULL, NULL},
    {R, "{'sphere':{},'image':{'term':'ambient'}}", 0, NULL, NULL},
    {R, "{'sphere':{},'image':{'term':'diffuse','format':'exr'}}", 0, NULL, NULL},
    {R, "{'sphere':{},'image':{'term':'specular','bit_depth':16}}", 0, NULL, NULL},
    {I, "{'sphere':{},'points':[[0,0,1]],'image':{'term':'diffuse','format':'exr'}}", 0, NULL, NULL},
    {R, "{'sphere':{},'image':{'format':'EXR'}}", 422, "/image/format", "\"png\" or \"exr\""},
    {R, "{'sphere':{},'image':{'format':'tiff'}}", 422, "/image/format", "found the string \"tiff\""},
    {R, "{'sphere':{},'image':{'format':1}}", 422, "/image/format", "\"png\" or \"exr\", found 1"},
    {R, "{'sphere':{},'image':{'term':'spec'}}", 422, "/image/term",
     "one of \"all\", \"emission\", \"ambient\", \"diffuse\" or \"specular\""},
    {R, "{'sphere':{},'image':{'term':null}}", 422, "/image/term", "found null"},
    {R, "{'sphere':{},'image':{'term':['diffuse']}}", 422, "/image/term", "an array"},
    {I, "{'sphere':{},'points':[[0,0,1]],'image':{'term':'Diffuse'}}", 422, "/image/term", "\"diffuse\""},
    {R, "{'sphere':{},'image':{'terms':'diffuse'}}", 422, "/image/terms", "`term`"},
    {R, "{'sphere':{},'image':{'fromat':'exr'}}", 422, "/image/fromat", "`format`"},
    {R, "{'sphere':{},'image':{'format':'exr','bit_depth':8}}", 422, "/image/bit_depth",
     "16 (half) or 32 (float) for \"format\": \"exr\", found 8"},
    {R, "{'sphere':{},'image':{'bit_depth':8,'format':'exr'}}", 422, "/image/bit_depth",
     "16 (half) or 32 (float)"},
    {R, "{'sphere':{},'image':{'format':'exr','bit_depth':12}}", 422, "/image/bit_depth",
     "16 (half) or 32 (float) for \"format\": \"exr\", found 12"},
    {R, "{'sphere':{},'image':{'bit_depth':32}}", 422, "/image/bit_depth",
     "8 or 16 (32-bit float is for \"format\": \"exr\"), found 32"},
    {R, "{'sphere':{},'image':{'format':'png','bit_depth':32}}", 422, "/image/bit_depth",
     "32-bit float is for"},
    {R, "{'sphere':{},'image':{'format':'exr','encoding':'srgb'}}", 422, "/image/encoding",
     "expected \"linear\" for \"format\": \"exr\""},
    {R, "{'sphere':{},'image':{'encoding':'srgb','bit_depth':32,'format':'exr'}}", 422,
     "/image/encoding", "found the string \"srgb\""},
    /* document order across the members: the first wrong one is reported */
    {R, "{'sphere':{},'image':{'bit_depth':8,'encoding':'srgb','format':'exr'}}", 422,
     "/image/bit_depth", "found 8"},
    {R, "{'sphere':{},'image':{'encoding':'srgb','bit_depth':8,'format':'exr'}}", 422,
     "/image/encoding", "\"linear\""},
    {R, "{'sphere':{},'image':{'format':'tiff','bit_depth':32}}", 422, "/image/format", "tiff"},
    {R, "{'sphere':{},'image':{'bit_depth':12,'format':'tiff'}}", 422, "/image/bit_depth",
     "8 or 16 (\"png\"), or 16 or 32 (\"exr\"), found 12"},
    {R, "{'sphere':{},'image':{'bit_depth':32,'format':'tiff'}}", 422, "/image/format", "tiff"},
    {R, "{'sphere':{},'image':{'format':'exr','bit_depth':'16'}}", 422, "/image/bit_depth",
     "found the string \"16\""},
    {R, "{'sphere':{},'image':{'format':'exr','term':'none'}}", 422, "/image/term", "\"none\""},

    /* ---- degenerate geometry ---- */
    {R, "{'sphere':{},'lights':[{'type':'directional','direction':[0,0,0]}]}", 422,
     "/lights/0/direction", "non-zero direction"},
    {R, "{'sphere':{},'lights':[{'type':'spot','direction':[0,-0.0,0]}]}", 422,
     "/lights/0/direction", "non-zero direction"},
    {R, "{'sphere':{},'camera':{'up':[0,0,0]}}", 422, "/camera/up", "non-zero up"},
    {R, "{'sphere':{},'camera':{'up':[0,0,1]}}", 422, "/camera/up", "parallel"},
    {R, "{'sphere':{},'camera':{'up':[0,0,-1e-300]}}", 422, "/camera/up", "parallel"},
    {R, "{'sphere':{},'camera':{'eye':[0,5,0]}}", 422, "/camera/up", "the default"},
    {R, "{'sphere':{},'camera':{'eye':[1,2,3],'look_at':[1,2,3]}}", 422, "/camera/look_at",
     "different from the eye"},
    {R, "{'sphere':{},'camera':{'eye':[0,0,0]}}", 422, "/camera/look_at", "sphere.center"},
    {R, "{'sphere':{},'camera':{'look_at':[0,0,4]}}", 422, "/camera/look_at", "eye"},
    {R, "{'sphere':{'center':[0,0,1e100],'radius':1}}", 422, "/camera/look_at",
     "sphere.center + (0, 0, 4r)"},
    {R, "{'sphere':{},'camera':{'up':[1e-300,1e-300,0],'eye':[0,0,1e-300],'look_at':[0,0,0]}}", 0,
     NULL, NULL},

    /* ---- fov, view_height (checked whatever the projection), cutoff ---- */
    {R, "{'sphere':{},'camera':{'fov':0}}", 422, "/camera/fov", "0 < fov < 180"},
    {R, "{'sphere':{},'camera':{'fov':180}}", 422, "/camera/fov", "found 180"},
    {R, "{'sphere':{},'camera':{'fov':-5}}", 422, "/camera/fov", "found -5"},
    {R, "{'sphere':{},'camera':{'projection':'orthographic','fov':200}}", 422, "/camera/fov",
     "found 200"},
    {R, "{'sphere':{},'camera':{'view_height':0}}", 422, "/camera/view_height", "> 0"},
    {R, "{'sphere':{},'camera':{'projection':'perspective','view_height':-1}}", 422,
     "/camera/view_height", "found -1"},
    {R, "{'sphere':{},'lights':[{'type':'spot','cutoff':90.5}]}", 422, "/lights/0/cutoff",
     "[0, 90] or exactly 180"},
    {R, "{'sphere':{},'lights':[{'type':'spot','cutoff':-1}]}", 422, "/lights/0/cutoff",
     "found -1"},
    {R, "{'sphere':{},'lights':[{'type':'spot','cutoff':179.99}]}", 422, "/lights/0/cutoff",
     "found 179.99"},

    /* ---- region ---- */
    {R, "{'sphere':{},'image':{'region':[0,0,0,1]}}", 422, "/image/region/2", "w >= 1"},
    {R, "{'sphere':{},'image':{'region':[0,0,1,-1]}}", 422, "/image/region/3",
     "h >= 1 (region [x, y, w, h]), found -1"},
    {R, "{'sphere':{},'image':{'region':[0,0,513,1]}}", 422, "/image/region",
     "inside the 512 x 512 image"},
    {R, "{'sphere':{},'image':{'region':[-1,0,1,1]}}", 422, "/image/region/0", "x >= 0"},
    {R, "{'sphere':{},'image':{'region':[0,-0.5,1,1]}}", 422, "/image/region/1", "not an integer"},
    {R, "{'sphere':{},'image':{'region':[0,0,1e999,1]}}", 422, "/image/region/2", "infinity"},
    {R, "{'sphere':{},'image':{'region':[0,512,1,1]}}", 422, "/image/region", "inside"},
    {R, "{'sphere':{},'image':{'region':[0,0,1e300,1]}}", 422, "/image/region", "inside"},
    {R, "{'sphere':{},'image':{'width':10,'height':10,'region':[5,5,6,5]}}", 422, "/image/region",
     "10 x 10"},
    {R, "{'sphere':{},'image':{'region':[0,0,20,1],'width':10}}", 422, "/image/region", "10 x"},
    {R, "{'sphere':{},'image':{'region':[0,0,1]}}", 422, "/image/region", "4 integers"},
    {R, "{'sphere':{},'image':{'region':{}}}", 422, "/image/region", "4 integers"},
    {R, "{'sphere':{},'image':{'region':[0,0.5,1,1]}}", 422, "/image/region/1", "integer"},
    {R, "{'sphere':{},'image':{'region':[0,0,'1',1]}}", 422, "/image/region/2", "integer"},

    /* ---- points ---- */
    {I, "{'sphere':{},'points':[]}", 422, "/points", "expected 1 to 1000000 points"},
    {I, "{'sphere':{},'points':{}}", 422, "/points", "array of points"},
    {I, "{'sphere':{},'points':[[1,0]]}", 422, "/points/0", "exactly 3"},
    {I, "{'sphere':{},'points':[[1,0,0],5]}", 422, "/points/1", "exactly 3"},
    {I, "{'sphere':{},'points':[[1,0,0],[0,'x',0]]}", 422, "/points/1/1", "a number"},
    {I, "{'sphere':{},'points':[[1,0,0],[0,0,0]]}", 422, "/points/1", "sphere.center"},
    {I, "{'points':[[1,0,0],[5,5,5]],'sphere':{'center':[5,5,5]}}", 422, "/points/1",
     "sphere.center"},
    {I, "{'points':[[5,5,5],[1e999,0,0]],'sphere':{'center':[5,5,5]}}", 422, "/points/0",
     "sphere.center"},

    /* ---- limits (defaults; custom limits are tested below) ---- */
    {R, "{'sphere':{},'image':{'width':4097,'height':4096}}", 422, "/image",
     "at most 16777216 pixels"},
    {R, "{'sphere':{},'image':{'width':4294967295,'height':4294967295}}", 422, "/image",
     "4294967295 * 4294967295 = 18446744065119617025"},

    /* ---- document order: the first error in the text wins ---- */
    {R, "{'image':{'width':0},'sphere':{'radius':0}}", 422, "/image/width", "found 0"},
    {R, "{'sphere':{'radius':0},'image':{'width':0}}", 422, "/sphere/radius", "found 0"},
    {R, "{'camera':{'look_at':[0,0,4]},'sphere':{'center':[0,0,0]},'bogus':1}", 422,
     "/camera/look_at", "different from the eye"},
    {R, "{'bogus':1,'camera':{'look_at':[0,0,4]},'sphere':{}}", 422, "/bogus", "unknown key"},
    {R, "{'camera':{'up':[0,0,1],'fov':0},'sphere':{}}", 422, "/camera/up", "parallel"},
    {R, "{'camera':{'fov':0,'up':[0,0,1]},'sphere':{}}", 422, "/camera/fov", "fov"},
    {R, "{'camera':{'eye':[0,5,0],'fov':0},'sphere':{}}", 422, "/camera/fov", "fov"},
    {R, "{'camera':{'eye':[0,5,0]},'image':{'width':0},'sphere':{}}", 422, "/camera/up",
     "parallel"},
    {R, "{'lights':[{'color':[-1,0,0]}],'sphere':{}}", 422, "/lights/0/color/0", ">= 0"},
    {R, "{'sphere':{},'lights':[{'color':[-1,0,0],'type':'bogus'}]}", 422, "/lights/0/color/0",
     ">= 0"},
    {R, "{'sphere':{},'lights':[{'type':'bogus','color':[-1,0,0]}]}", 422, "/lights/0/type",
     "one of"},
    {R, "{'sphere':{},'lights':[{'type':'ambient','direction':[0,0,0],'color':[-1,0,0]}]}", 422,
     "/lights/0/direction", "not a member"},
    {R, "{'sphere':{},'material':{'diffuse':[-1,-2],'ambient':[-1,0,0]}}", 422, "/material/diffuse",
     "exactly 3"},
    {R, "{'sphere':{},'image':{'width':10,'height':10,'region':[0,0,20,20],'alpha':1}}", 422,
     "/image/region", "inside"},
    {R, "{'sphere':{},'image':{'alpha':1,'region':[0,0,20,20],'width':10}}", 422, "/image/alpha",
     "boolean"},
    {R, "{'sphre':{},'image':{'width':0}}", 422, "/sphre", "did you mean `sphere`"},
    {I, "{'image':{'width':0},'sphere':{}}", 422, "/image/width", "found 0"},
    {I, "{'points':[[1,0,0]],'sphere':{'radius':0},'image':{'width':0}}", 422, "/sphere/radius",
     "found 0"},
    {R, "{'sphere':{},'terms':1,'points':[[1,0,0]]}", 422, "/terms", "intensities only"},

    /* ---- regressions found by fuzz_scene ---- */
    /* crash-cec08677...: a region checked against an invalid height was cast
     * from 2.561e103 to uint32_t (UBSan: outside the range of unsigned int) */
    {R, "{\n  'sphere': {},\n  'image':  { 'width': 255, 'height':null, 'region': [2561e100, 0, "
        "256,56] }}\n",
     422, "/image/height", "expected an integer height"},
    {R, "{'sphere':{},'image':{'width':0.5,'region':[1e300,0,1,1]}}", 422, "/image/width",
     "not an integer"},
};

/* ' -> " for the table's bodies. */
static char *unquote(const char *s)
{
    size_t n = strlen(s);
    char *b = malloc(n + 1);
    for (size_t i = 0; i <= n; i++)
        b[i] = s[i] == '\'' ? '"' : s[i];
    return b;
}

static int parse(const char *body, size_t len, enum scene_endpoint ep, const struct limits *lim,
                 struct scene *sc, struct problem *pb)
{
    memset(pb, 0, sizeof *pb);
    return scene_parse(body, len, ep, lim, sc, pb);
}

/* The problem's JSON reads back (with cJSON) as the same fields. */
static int problem_json_ok(const struct problem *pb)
{
    size_t n = 0;
    char *j = problem_to_json(pb, &n);
    if (!j) return 0;
    cJSON *o = cJSON_ParseWithLength(j, n);
    int ok = o != NULL;
    if (ok) {
        const cJSON *st = cJSON_GetObjectItemCaseSensitive(o, "status");
        const cJSON *pt = cJSON_GetObjectItemCaseSensitive(o, "pointer");
        const cJSON *dt = cJSON_GetObjectItemCaseSensitive(o, "detail");
        const cJSON *ty = cJSON_GetObjectItemCaseSensitive(o, "type");
        const cJSON *ti = cJSON_GetObjectItemCaseSensitive(o, "title");
        ok = cJSON_IsNumber(st) && st->valueint == pb->status && cJSON_IsString(pt) &&
             strcmp(pt->valuestring, pb->pointer) == 0 && cJSON_IsString(dt) &&
             strcmp(dt->valuestring, pb->detail) == 0 && cJSON_IsString(ty) && cJSON_IsString(ti);
    }
    cJSON_Delete(o);
    mem_free(j);
    return ok;
}

static void run_table(void)
{
    struct limits lim = limits_default();
    for (size_t i = 0; i < sizeof rows / sizeof rows[0]; i++) {
        const struct row *r = &rows[i];
        char *body = unquote(r->body);
        struct scene sc;
        struct problem pb;
        int rc = parse(body, strlen(body), r->ep, &lim, &sc, &pb);
        const char *ep = r->ep == R ? "render" : "intensities";
        if (r->status == 0) {
            checkf(rc == 0, "row %zu (%s) %.60s parses (got %d %s: %s)", i, ep, r->body, pb.status,
                   pb.pointer, pb.detail);
            if (rc == 0) scene_free(&sc);
        } else {
            checkf(rc == -1 && pb.status == r->status,
                   "row %zu (%s) %.70s is %d (got %d at '%s': %s)", i, ep, r->body, r->status,
                   pb.status, pb.pointer, pb.detail);
            checkf(strcmp(pb.pointer, r->pointer) == 0,
                   "row %zu %.70s points at '%s' (got '%s': %s)", i, r->body, r->pointer,
                   pb.pointer, pb.detail);
            checkf(strstr(pb.detail, r->frag) != NULL, "row %zu detail has \"%s\" (got: %s)", i,
                   r->frag, pb.detail);
            checkf(problem_json_ok(&pb), "row %zu problem renders as valid JSON", i);
            checkf(sc.lights == NULL && sc.points == NULL,
                   "row %zu leaves nothing to free on error", i);
        }
        free(body);
    }
}

static const struct phong_light *light(const struct scene *sc, size_t i)
{
    return i < sc->core.nlights ? &sc->core.lights[i] : NULL;
}

static int eq3(const double *a, double x, double y, double z)
{
    return a[0] == x && a[1] == y && a[2] == z;
}

static void test_defaults(void)
{
    struct scene sc;
    struct problem pb;
    const char *b = "{\"sphere\": {}}";
    int rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == 0, "{\"sphere\": {}} is a valid scene");
    if (rc) return;
    const struct phong_scene *s = &sc.core;
    check(eq3(s->center, 0, 0, 0), "default sphere.center is [0, 0, 0]");
    check(s->radius == 1, "default sphere.radius is 1");
    check(eq3(s->material.ambient, 0.2, 0.2, 0.2), "default material.ambient is 0.2");
    check(eq3(s->material.diffuse, 0.8, 0.8, 0.8), "default material.diffuse is 0.8");
    check(eq3(s->material.specular, 0, 0, 0), "default material.specular is 0");
    check(eq3(s->material.emission, 0, 0, 0), "default material.emission is 0");
    check(s->material.shininess == 0, "default material.shininess is 0");
    check(s->camera.projection == PHONG_PERSPECTIVE, "default projection is perspective");
    check(eq3(s->camera.eye, 0, 0, 4), "default eye is center + (0, 0, 4r) = [0, 0, 4]");
    check(eq3(s->camera.look_at, 0, 0, 0), "default look_at is the centre");
    check(eq3(s->camera.up, 0, 1, 0), "default up is [0, 1, 0]");
    check(s->camera.fov == 45, "default fov is 45");
    check(s->camera.view_height == 2.5, "default view_height is 2.5");
    check(s->specular_model == PHONG_MODEL_PHONG, "default model.specular is phong");
    check(s->local_viewer == true, "default local_viewer is true");
    check(s->image.width == 512 && s->image.height == 512, "default image is 512 x 512");
    check(eq3(s->image.background, 0, 0, 0), "default background is black");
    check(s->image.samples == 1, "default samples is 1");
    check(s->image.bit_depth == 8, "default bit_depth is 8");
    check(s->image.encoding == PHONG_ENCODING_LINEAR, "default encoding is linear");
    check(s->image.alpha == false, "default alpha is false");
    check(s->image.region[0] == 0 && s->image.region[1] == 0 && s->image.region[2] == 512 &&
              s->image.region[3] == 512,
          "default region is the whole image");
    check(s->nlights == 2 && s->lights == sc.lights, "lights left out means two lights");
    const struct phong_light *a = light(&sc, 0), *d = light(&sc, 1);
    check(a && a->type == PHONG_LIGHT_AMBIENT && eq3(a->color, 0.2, 0.2, 0.2),
          "default light 0 is ambient [0.2, 0.2, 0.2]");
    check(d && d->type == PHONG_LIGHT_DIRECTIONAL && eq3(d->diffuse, 1, 1, 1) &&
              eq3(d->specular, 1, 1, 1) && eq3(d->ambient, 0, 0, 0),
          "default light 1 is directional white (diffuse, specular 1; ambient 0)");
    check(d && eq3(d->direction, 0, 0, -4), "default light 1 shines from the eye towards look_at");
    check(sc.points == NULL && sc.npoints == 0 && sc.terms == false, "no points on render");
    check(sc.format == SCENE_FORMAT_PNG, "default image.format is png");
    check(sc.term == SCENE_TERM_ALL, "default image.term is all");
    scene_free(&sc);
    check(sc.lights == NULL && sc.core.lights == NULL, "scene_free clears the scene");
    scene_free(&sc); /* twice is harmless */

    /* derived defaults follow the sphere and the camera actually given */
    b = "{\"sphere\":{\"center\":[1,2,3],\"radius\":2}}";
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == 0 && eq3(sc.core.camera.eye, 1, 2, 11) && eq3(sc.core.camera.look_at, 1, 2, 3),
          "eye = center + (0, 0, 4r) and look_at = center for a moved sphere");
    check(rc == 0 && eq3(sc.lights[1].direction, 0, 0, -8),
          "the default light's direction is look_at - eye");
    if (rc == 0) scene_free(&sc);
    b = "{\"sphere\":{},\"camera\":{\"eye\":[1,2,3],\"look_at\":[0,1,0]}}";
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == 0 && eq3(sc.lights[1].direction, -1, -1, -3),
          "the default light uses the given eye and look_at");
    if (rc == 0) scene_free(&sc);
    b = "{\"sphere\":{},\"camera\":{\"eye\":[0,0,9]}}";
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == 0 && eq3(sc.core.camera.look_at, 0, 0, 0) && eq3(sc.lights[1].direction, 0, 0, -9),
          "a given eye with the default look_at");
    if (rc == 0) scene_free(&sc);
    b = "{\"sphere\":{},\"lights\":[]}";
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == 0 && sc.core.nlights == 0, "\"lights\": [] means no light at all");
    if (rc == 0) scene_free(&sc);
    b = "{\"sphere\":{},\"image\":{\"width\":30,\"height\":20}}";
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == 0 && sc.core.image.region[2] == 30 && sc.core.image.region[3] == 20,
          "the default region follows width and height");
    if (rc == 0) scene_free(&sc);

    /* per-type light defaults, unused members zero */
    b = "{\"sphere\":{},\"lights\":[{\"type\":\"directional\"},{\"type\":\"point\"},"
        "{\"type\":\"spot\"},{\"type\":\"ambient\"}]}";
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == 0 && sc.core.nlights == 4, "four typed lights with only `type`");
    if (rc == 0) {
        const struct phong_light *l = sc.lights;
        check(eq3(l[0].direction, -1, -1, -1) && eq3(l[0].diffuse, 1, 1, 1) &&
                  eq3(l[0].specular, 1, 1, 1) && eq3(l[0].ambient, 0, 0, 0) &&
                  eq3(l[0].attenuation, 0, 0, 0) && eq3(l[0].color, 0, 0, 0),
              "directional light defaults");
        check(eq3(l[1].position, 5, 5, 5) && eq3(l[1].attenuation, 1, 0, 0) &&
                  eq3(l[1].diffuse, 1, 1, 1) && eq3(l[1].direction, 0, 0, 0),
              "point light defaults");
        check(eq3(l[2].position, 0, 5, 5) && eq3(l[2].direction, 0, -1, -1) && l[2].cutoff == 30 &&
                  l[2].exponent == 0 && eq3(l[2].attenuation, 1, 0, 0) &&
                  eq3(l[2].specular, 1, 1, 1),
              "spot light defaults");
        check(l[3].type == PHONG_LIGHT_AMBIENT && eq3(l[3].color, 0.2, 0.2, 0.2) &&
                  eq3(l[3].diffuse, 0, 0, 0),
              "ambient light defaults");
        scene_free(&sc);
    }
}

static void test_values_read(void)
{
    const char *b =
        "{\"points\":[[0,0,1],[0.6,0.8,0]],\"terms\":true,"
        "\"sphere\":{\"center\":[1,2,3],\"radius\":0.5},"
        "\"material\":{\"ambient\":[0.1,0.2,0.3],\"diffuse\":[0.4,0.5,0.6],"
        "\"specular\":[0.7,0.8,0.9],\"shininess\":12.5,\"emission\":[1,2,3]},"
        "\"lights\":[{\"type\":\"spot\",\"position\":[1,1,1],\"direction\":[0,0,-1],"
        "\"cutoff\":45,\"exponent\":2,\"attenuation\":[1,0.1,0.01],\"ambient\":[0.1,0,0],"
        "\"diffuse\":[0,0.5,0],\"specular\":[0,0,0.25]}],"
        "\"camera\":{\"projection\":\"orthographic\",\"eye\":[0,0,10],\"look_at\":[0,0,1],"
        "\"up\":[1,0,0],\"fov\":30,\"view_height\":7},"
        "\"model\":{\"specular\":\"blinn-phong\",\"local_viewer\":false},"
        "\"image\":{\"width\":64,\"height\":32,\"background\":[0.3,0.1,0.7],\"samples\":4,"
        "\"bit_depth\":16,\"encoding\":\"srgb\",\"alpha\":true,\"region\":[8,4,16,8]}}";
    struct scene sc;
    struct problem pb;
    int rc = parse(b, strlen(b), I, NULL, &sc, &pb);
    checkf(rc == 0, "a scene with every member parses (%s %s)", pb.pointer, pb.detail);
    if (rc) return;
    const struct phong_scene *s = &sc.core;
    check(eq3(s->center, 1, 2, 3) && s->radius == 0.5, "sphere read");
    check(eq3(s->material.ambient, 0.1, 0.2, 0.3) && eq3(s->material.diffuse, 0.4, 0.5, 0.6) &&
              eq3(s->material.specular, 0.7, 0.8, 0.9) && s->material.shininess == 12.5 &&
              eq3(s->material.emission, 1, 2, 3),
          "material read");
    const struct phong_light *l = &s->lights[0];
    check(s->nlights == 1 && l->type == PHONG_LIGHT_SPOT && eq3(l->position, 1, 1, 1) &&
              eq3(l->direction, 0, 0, -1) && l->cutoff == 45 && l->exponent == 2 &&
              eq3(l->attenuation, 1, 0.1, 0.01) && eq3(l->ambient, 0.1, 0, 0) &&
              eq3(l->diffuse, 0, 0.5, 0) && eq3(l->specular, 0, 0, 0.25),
          "spot light read");
    check(s->camera.projection == PHONG_ORTHOGRAPHIC && eq3(s->camera.eye, 0, 0, 10) &&
              eq3(s->camera.look_at, 0, 0, 1) && eq3(s->camera.up, 1, 0, 0) &&
              s->camera.fov == 30 && s->camera.view_height == 7,
          "camera read");
    check(s->specular_model == PHONG_MODEL_BLINN_PHONG && !s->local_viewer, "model read");
    check(s->image.width == 64 && s->image.height == 32 &&
              eq3(s->image.background, 0.3, 0.1, 0.7) && s->image.samples == 4 &&
              s->image.bit_depth == 16 && s->image.encoding == PHONG_ENCODING_SRGB &&
              s->image.alpha && s->image.region[0] == 8 && s->image.region[1] == 4 &&
              s->image.region[2] == 16 && s->image.region[3] == 8,
          "image read");
    check(sc.npoints == 2 && eq3(sc.points[0], 0, 0, 1) && eq3(sc.points[1], 0.6, 0.8, 0) &&
              sc.terms,
          "points and terms read");
    scene_free(&sc);
}

static void test_limits(void)
{
    struct limits lim = limits_default();
    struct scene sc;
    struct problem pb;
    lim.max_pixels = 100;
    const char *b = "{\"sphere\":{},\"image\":{\"width\":10,\"height\":10}}";
    int rc = parse(b, strlen(b), R, &lim, &sc, &pb);
    check(rc == 0, "10 x 10 fits a pixel limit of 100");
    if (rc == 0) scene_free(&sc);
    b = "{\"sphere\":{},\"image\":{\"width\":11,\"height\":10}}";
    rc = parse(b, strlen(b), R, &lim, &sc, &pb);
    check(rc == -1 && pb.status == 422 && strcmp(pb.pointer, "/image") == 0 &&
              strstr(pb.detail, "110") && strstr(pb.detail, "at most 100 pixels"),
          "11 x 10 breaks a pixel limit of 100: 422 at /image, product and limit stated");
    b = "{\"sphere\":{}}";
    rc = parse(b, strlen(b), R, &lim, &sc, &pb);
    check(rc == -1 && strcmp(pb.pointer, "/image") == 0 && strstr(pb.detail, "262144"),
          "the default 512 x 512 image breaks a pixel limit of 100");

    lim = limits_default();
    lim.max_lights = 1;
    b = "{\"sphere\":{},\"lights\":[{\"type\":\"ambient\"}]}";
    rc = parse(b, strlen(b), R, &lim, &sc, &pb);
    check(rc == 0, "one light fits a light limit of 1");
    if (rc == 0) scene_free(&sc);
    b = "{\"sphere\":{},\"lights\":[{\"type\":\"ambient\"},{\"type\":\"bogus\"}]}";
    rc = parse(b, strlen(b), R, &lim, &sc, &pb);
    check(rc == -1 && pb.status == 422 && strcmp(pb.pointer, "/lights") == 0 &&
              strstr(pb.detail, "at most 1 lights"),
          "two lights break a light limit of 1: 422 at /lights (before the lights' own errors)");
    b = "{\"sphere\":{}}";
    rc = parse(b, strlen(b), R, &lim, &sc, &pb);
    check(rc == 0 && sc.core.nlights == 2, "the two default lights are not held to the limit");
    if (rc == 0) scene_free(&sc);

    lim = limits_default();
    lim.max_points = 2;
    b = "{\"sphere\":{},\"points\":[[1,0,0],[0,1,0]]}";
    rc = parse(b, strlen(b), I, &lim, &sc, &pb);
    check(rc == 0 && sc.npoints == 2, "two points fit a point limit of 2");
    if (rc == 0) scene_free(&sc);
    b = "{\"sphere\":{},\"points\":[[1,0,0],[0,1,0],[0,0,1]]}";
    rc = parse(b, strlen(b), I, &lim, &sc, &pb);
    check(rc == -1 && strcmp(pb.pointer, "/points") == 0 && strstr(pb.detail, "1 to 2 points"),
          "three points break a point limit of 2: 422 at /points");

    /* 65 lights against the default limit of 64 */
    size_t cap = 65 * 24 + 64;
    char *big = malloc(cap);
    strcpy(big, "{\"sphere\":{},\"lights\":[");
    for (int i = 0; i < 65; i++)
        strcat(big, i ? ",{\"type\":\"ambient\"}" : "{\"type\":\"ambient\"}");
    strcat(big, "]}");
    rc = parse(big, strlen(big), R, NULL, &sc, &pb);
    check(rc == -1 && strcmp(pb.pointer, "/lights") == 0 && strstr(pb.detail, "at most 64"),
          "65 lights break the default limit of 64");
    big[strlen(big) - 2] = '\0';
    char *last = strrchr(big, ',');
    strcpy(last, "]}");
    rc = parse(big, strlen(big), R, NULL, &sc, &pb);
    check(rc == 0 && sc.core.nlights == 64, "64 lights are fine");
    if (rc == 0) scene_free(&sc);
    free(big);
}

/* The work limit: w * h * samples^2 * (1 + non-ambient lights) of the
 * region, points * (1 + m); equal to the limit is accepted, one more refused. */
static void test_work_limit(void)
{
    struct limits lim = limits_default();
    struct scene sc;
    struct problem pb;
    check(lim.max_work == (uint64_t)1 << 31, "the default work limit is 2^31");
    /* 10 x 10, samples 3, two default lights (one non-ambient): 100 * 9 * 2 = 1800 */
    const char *b = "{\"sphere\":{},\"image\":{\"width\":10,\"height\":10,\"samples\":3}}";
    lim.max_work = 1800;
    int rc = parse(b, strlen(b), R, &lim, &sc, &pb);
    check(rc == 0 && scene_work(&sc, R) == 1800, "work 1800 (10 x 10 x 3^2 x 2) fits a limit of 1800");
    if (rc == 0) scene_free(&sc);
    lim.max_work = 1799;
    memset(&pb, 0, sizeof pb);
    rc = parse(b, strlen(b), R, &lim, &sc, &pb);
    check(rc == -1 && pb.status == 422 && strcmp(pb.pointer, "/image") == 0 &&
              strstr(pb.detail, "at most 1799") && strstr(pb.detail, "= 1800") &&
              strstr(pb.detail, "samples"),
          "work 1800 breaks a limit of 1799: 422 at /image, work, limit and what to lower stated");
    /* the region counts, not the image; ambient lights do not count */
    b = "{\"sphere\":{},\"image\":{\"width\":100,\"height\":100,\"region\":[3,4,5,6],"
        "\"samples\":2},\"lights\":[{\"type\":\"ambient\"},{\"type\":\"point\"},"
        "{\"type\":\"spot\"},{\"type\":\"ambient\"}]}";
    lim.max_work = 5 * 6 * 4 * 3;
    memset(&pb, 0, sizeof pb);
    rc = parse(b, strlen(b), R, &lim, &sc, &pb);
    check(rc == 0, "a 5 x 6 region, samples 2, two non-ambient lights: work 360 fits 360");
    if (rc == 0) scene_free(&sc);
    lim.max_work--;
    memset(&pb, 0, sizeof pb);
    rc = parse(b, strlen(b), R, &lim, &sc, &pb);
    check(rc == -1 && strcmp(pb.pointer, "/image") == 0 && strstr(pb.detail, "= 360"),
          "the same region breaks a limit of 359");
    /* no lights at all: work = pixels */
    b = "{\"sphere\":{},\"image\":{\"width\":7,\"height\":3},\"lights\":[]}";
    lim.max_work = 21;
    memset(&pb, 0, sizeof pb);
    rc = parse(b, strlen(b), R, &lim, &sc, &pb);
    check(rc == 0, "no lights: work is the pixels, 21 fits 21");
    if (rc == 0) scene_free(&sc);
    /* another error wins over the work limit */
    b = "{\"sphere\":{\"radius\":-1},\"image\":{\"width\":100,\"height\":100}}";
    lim.max_work = 1;
    memset(&pb, 0, sizeof pb);
    rc = parse(b, strlen(b), R, &lim, &sc, &pb);
    check(rc == -1 && strcmp(pb.pointer, "/sphere/radius") == 0,
          "an invalid scene is reported for its error, not for its work");
    /* intensities: points * (1 + m) */
    b = "{\"sphere\":{},\"points\":[[1,0,0],[0,1,0],[0,0,1]],\"lights\":[{\"type\":"
        "\"directional\"},{\"type\":\"point\"}]}";
    lim.max_work = 9;
    memset(&pb, 0, sizeof pb);
    rc = parse(b, strlen(b), I, &lim, &sc, &pb);
    check(rc == 0 && scene_work(&sc, I) == 9, "3 points, 2 non-ambient lights: work 9 fits 9");
    if (rc == 0) scene_free(&sc);
    lim.max_work = 8;
    memset(&pb, 0, sizeof pb);
    rc = parse(b, strlen(b), I, &lim, &sc, &pb);
    check(rc == -1 && pb.status == 422 && strcmp(pb.pointer, "/points") == 0 &&
              strstr(pb.detail, "at most 8") && strstr(pb.detail, "= 9") &&
              strstr(pb.detail, "fewer points"),
          "work 9 breaks a limit of 8 on intensities: 422 at /points");
    /* the default limit: 4096 x 4096, samples 2, 31 non-ambient lights = 2^31 exactly */
    lim = limits_default();
    size_t cap = 4096;
    char *big = malloc(cap);
    strcpy(big, "{\"sphere\":{},\"image\":{\"width\":4096,\"height\":4096,\"samples\":2},"
                "\"lights\":[");
    for (int i = 0; i < 31; i++) strcat(big, i ? ",{\"type\":\"point\"}" : "{\"type\":\"point\"}");
    strcat(big, "]}");
    memset(&pb, 0, sizeof pb);
    rc = parse(big, strlen(big), R, &lim, &sc, &pb);
    check(rc == 0 && scene_work(&sc, R) == (uint64_t)1 << 31,
          "4096^2 x 2^2 x (1 + 31) = 2^31 fits the default limit");
    if (rc == 0) scene_free(&sc);
    big[strlen(big) - 2] = '\0';
    strcat(big, ",{\"type\":\"point\"}]}");
    memset(&pb, 0, sizeof pb);
    rc = parse(big, strlen(big), R, &lim, &sc, &pb);
    check(rc == -1 && pb.status == 422 && strcmp(pb.pointer, "/image") == 0,
          "one light more (2^31 + 4096^2 x 4) breaks the default limit");
    free(big);
}

/* Builds a body of n bytes with f. */
static char *repeat(const char *pre, const char *unit, size_t n, const char *post)
{
    size_t lp = strlen(pre), lu = strlen(unit), lq = strlen(post);
    char *b = malloc(lp + lu * n + lq + 1);
    memcpy(b, pre, lp);
    for (size_t i = 0; i < n; i++)
        memcpy(b + lp + i * lu, unit, lu);
    memcpy(b + lp + lu * n, post, lq + 1);
    return b;
}

static void test_raw_edges(void)
{
    struct scene sc;
    struct problem pb;
    int rc;
    /* 100 000 '[' and '{"a":': a clean 400, no stack overflow */
    char *b = repeat("", "[", 100000, "");
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == -1 && pb.status == 400 && strstr(pb.detail, "nesting deeper than 512"),
          "100 000 '[' is a 400 for nesting");
    free(b);
    b = repeat("", "{\"a\":", 100000, "");
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == -1 && pb.status == 400 && strstr(pb.detail, "nesting"),
          "100 000 nested objects is a 400 for nesting");
    free(b);
    /* 512 levels are JSON we read (and an unknown key); 513 are not */
    char *inner = repeat("", "[", 511, "");
    char *tail = repeat("", "]", 511, "}");
    size_t n = strlen(inner) + strlen(tail) + 64;
    b = malloc(n);
    snprintf(b, n, "{\"sphere\":{},\"x\":%s%s", inner, tail);
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == -1 && pb.status == 422 && strcmp(pb.pointer, "/x") == 0,
          "512 levels deep is read (422 for the unknown key /x)");
    free(b);
    b = malloc(n + 2);
    snprintf(b, n + 2, "{\"sphere\":{},\"x\":[%s]%s", inner, tail);
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == -1 && pb.status == 400, "513 levels deep is a 400");
    free(b);
    free(inner);
    free(tail);

    /* numbers longer than cJSON's 63-character buffer are read exactly */
    for (size_t zeros = 55; zeros <= 200; zeros += 1) {
        char *z = repeat("{\"sphere\":{\"radius\":2.", "0", zeros, "5e-1}}");
        rc = parse(z, strlen(z), R, NULL, &sc, &pb);
        double want = 0.2; /* 2.000...05e-1 rounds to 0.2 once there are enough zeros */
        if (zeros < 17) want = strtod(z + 20, NULL);
        int ok = rc == 0 && sc.core.radius == want;
        if (!ok || zeros == 55 || zeros == 200)
            checkf(ok, "a %zu-character number reads as 0.2 (rc %d, radius %.17g, %s)", zeros + 5,
                   rc, rc == 0 ? sc.core.radius : 0.0, pb.detail);
        if (rc == 0) scene_free(&sc);
        free(z);
    }
    b = repeat("{\"sphere\":{\"radius\":1", "0", 100, "e-100}}");
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == 0 && sc.core.radius == 1, "1 followed by 100 zeros e-100 is 1");
    if (rc == 0) scene_free(&sc);
    free(b);
    b = repeat("{\"sphere\":{\"radius\":1", "0", 101, "}}");
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == -1 && strcmp(pb.pointer, "/sphere/radius") == 0 && strstr(pb.detail, "1e+101"),
          "a 102-digit radius (1e101) is too large, at /sphere/radius");
    free(b);

    /* U+0000: cJSON would cut the string short; we do not */
    const char *s = "{\"sphere\":{},\"lights\\u0000\":[]}";
    rc = parse(s, strlen(s), R, NULL, &sc, &pb);
    check(rc == -1 && pb.status == 422 && strcmp(pb.pointer, "") == 0 &&
              strstr(pb.detail, "U+0000"),
          "a key with U+0000 is unknown (pointer of its object)");
    s = "{\"sphere\":{},\"a\\u0000b\":1,\"a\\u0000c\":1}";
    rc = parse(s, strlen(s), R, NULL, &sc, &pb);
    check(rc == -1 && pb.status == 422, "keys differing after U+0000 are not duplicates");
    s = "{\"sphere\":{},\"model\":{\"specular\":\"phong\\u0000x\"}}";
    rc = parse(s, strlen(s), R, NULL, &sc, &pb);
    check(rc == -1 && strcmp(pb.pointer, "/model/specular") == 0,
          "\"phong\\u0000x\" is not \"phong\"");
    /* a NUL byte in the body is a control character outside a string */
    const char nulbody[] = "{\"sphere\":{}}\0";
    rc = parse(nulbody, sizeof nulbody - 1, R, NULL, &sc, &pb);
    check(rc == -1 && pb.status == 400, "a raw NUL byte after the object is a 400");
    /* the body need not be NUL-terminated */
    char exact[13];
    memcpy(exact, "{\"sphere\":{}}", 13);
    rc = parse(exact, 13, R, NULL, &sc, &pb);
    check(rc == 0, "a body without a terminating NUL parses");
    if (rc == 0) scene_free(&sc);
    rc = parse(exact, 12, R, NULL, &sc, &pb);
    check(rc == -1 && pb.status == 400, "the length is honoured (12 bytes is cut short)");

    /* an object with 20 000 keys, then a duplicate of the first */
    size_t cap = 20000 * 16 + 64;
    b = malloc(cap);
    size_t len = (size_t)snprintf(b, cap, "{\"sphere\":{}");
    for (int i = 0; i < 20000; i++)
        len += (size_t)snprintf(b + len, cap - len, ",\"k%d\":%d", i, i);
    memcpy(b + len, "}", 2);
    rc = parse(b, len + 1, R, NULL, &sc, &pb);
    check(rc == -1 && pb.status == 422 && strcmp(pb.pointer, "/k0") == 0,
          "20 000 unknown keys: the first is reported");
    len += (size_t)snprintf(b + len, cap - len, ",\"k0\":1}");
    rc = parse(b, len, R, NULL, &sc, &pb);
    check(rc == -1 && pb.status == 400 && strcmp(pb.pointer, "/k0") == 0,
          "a duplicate after 20 000 keys is found");
    free(b);

    /* the same key in different objects is no duplicate */
    s = "{\"sphere\":{\"radius\":1},\"x\":{\"radius\":1},\"lights\":[{\"type\":\"ambient\"},"
        "{\"type\":\"ambient\"}]}";
    rc = parse(s, strlen(s), R, NULL, &sc, &pb);
    check(rc == -1 && pb.status == 422 && strcmp(pb.pointer, "/x") == 0,
          "the same key in sibling objects is not a duplicate");

    /* a key too long for the pointer */
    b = repeat("{\"sphere\":{},\"", "k", 5000, "\":1}");
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == -1 && pb.status == 422 && strcmp(pb.pointer, "") == 0 &&
              strstr(pb.detail, "too long"),
          "an unknown key too long for a pointer names its object");
    check(problem_json_ok(&pb), "and the problem is still valid JSON");
    free(b);
    /* a long non-ASCII key is shortened on a character boundary */
    b = repeat("{\"sphere\":{},\"", "\xC3\xA9", 100, "\":1}");
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == -1 && strstr(pb.detail, "...") && problem_json_ok(&pb),
          "a long non-ASCII key is quoted shortened, still valid UTF-8");
    free(b);
}

static void test_examples(void)
{
    DIR *d = opendir("examples");
    int seen = 0;
    if (d) {
        struct dirent *e;
        while ((e = readdir(d)) != NULL) {
            size_t n = strlen(e->d_name);
            if (n < 6 || strcmp(e->d_name + n - 5, ".json") != 0) continue;
            char path[512];
            snprintf(path, sizeof path, "examples/%s", e->d_name);
            FILE *f = fopen(path, "rb");
            if (!f) continue;
            char *buf = malloc(1 << 24);
            size_t len = fread(buf, 1, (1 << 24), f);
            fclose(f);
            seen++;
            /* a document with points is for /v1/intensities */
            cJSON *peek = cJSON_ParseWithLength(buf, len);
            int intens = peek && cJSON_GetObjectItemCaseSensitive(peek, "points") != NULL;
            cJSON_Delete(peek);
            struct scene sc;
            struct problem pb;
            int rc = parse(buf, len, intens ? I : R, NULL, &sc, &pb);
            checkf(rc == 0, "example %s is a valid scene for %s (got %d at '%s': %s)", path,
                   intens ? "/v1/intensities" : "/v1/render", pb.status, pb.pointer, pb.detail);
            if (rc == 0) scene_free(&sc);
            free(buf);
        }
        closedir(d);
    }
    /* run from the repository's root (tests/run.sh does): no examples there
     * means nothing was checked, which is a failure, not a skip */
    checkf(seen > 0, "examples/*.json are found and checked (%d; opendir: %s)", seen,
           d ? "ok" : "failed");
    printf("# %d examples parsed\n", seen);
}

/* Every allocation, failed in turn: a 500 (or success when the failed one
 * was not needed), never a crash, and no leak (ASan / valgrind see that). */
static void test_alloc_failure(void)
{
    const char *bodies[] = {
        "{\"sphere\":{},\"lights\":[{\"type\":\"point\"},{\"type\":\"spot\"}],"
        "\"camera\":{\"eye\":[0,0,5]},\"image\":{\"width\":4,\"height\":4}}",
        "{\"sphere\":{},\"sphere\":1}",
        "{\"sphere\":{},\"bogus\":{\"a\":[1,2,{\"b\":3}]}}",
        "{\"sphere\":{\"radius\":1."
        "00000000000000000000000000000000000000000000000000000000000000000000001}}",
        "{\"sphere\":{},\"points\":[[1,0,0],[0,1,0]],\"terms\":true}",
    };
    for (size_t k = 0; k < sizeof bodies / sizeof bodies[0]; k++) {
        int bad = 0, fails = 0;
        long n;
        for (n = 0; n < 200; n++) {
            struct scene sc;
            struct problem pb;
            mem_fail_after(n);
            int rc = parse(bodies[k], strlen(bodies[k]), k == 4 ? I : R, NULL, &sc, &pb);
            mem_fail_after(-1);
            if (rc == 0) {
                scene_free(&sc);
                break; /* n allocations were enough: every earlier failure was seen */
            }
            if (pb.status == 500)
                fails++;
            else if (pb.status != 400 && pb.status != 422)
                bad++;
        }
        checkf(bad == 0 && (fails > 0 || k == 1 || k == 2),
               "body %zu: every failed allocation is a 500 or the document's own error "
               "(%d 500s, %d bad, %ld allocations)",
               k, fails, bad, n);
    }
}

/* image.format's bit depth, and image.term as the material a render gets */
static void test_format_term(void)
{
    struct scene sc;
    struct problem pb;
    const char *b = "{\"sphere\": {}, \"image\": {\"format\": \"exr\"}}";
    int rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == 0 && sc.format == SCENE_FORMAT_EXR && sc.core.image.bit_depth == 16,
          "format exr reads back, and its bit_depth defaults to 16 (half)");
    if (rc == 0) scene_free(&sc);
    b = "{\"sphere\": {}, \"image\": {\"bit_depth\": 32, \"format\": \"exr\"}}";
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == 0 && sc.core.image.bit_depth == 32, "bit_depth 32 before format exr is read");
    if (rc == 0) scene_free(&sc);
    b = "{\"sphere\": {}, \"image\": {\"format\": \"png\", \"bit_depth\": 16}}";
    rc = parse(b, strlen(b), R, NULL, &sc, &pb);
    check(rc == 0 && sc.format == SCENE_FORMAT_PNG && sc.core.image.bit_depth == 16,
          "format png with bit_depth 16 reads back");
    if (rc == 0) scene_free(&sc);

    static const char *const names[] = {"all", "emission", "ambient", "diffuse", "specular"};
    for (int t = 0; t < 5; t++) {
        for (int ep = 0; ep < 2; ep++) {
            char body[512];
            snprintf(body, sizeof body,
                     "{\"sphere\": {}, \"material\": {\"ambient\": [1, 2, 3], \"diffuse\": [4, 5, 6], "
                     "\"specular\": [7, 8, 9], \"emission\": [10, 11, 12], \"shininess\": 13}, "
                     "\"image\": {\"term\": \"%s\"}%s}",
                     names[t], ep ? ", \"points\": [[0, 0, 1]]" : "");
            rc = parse(body, strlen(body), ep ? I : R, NULL, &sc, &pb);
            checkf(rc == 0 && sc.term == (enum scene_term)t, "term %s reads back (%s)", names[t],
                   ep ? "intensities" : "render");
            if (rc) continue;
            const struct phong_material *m = &sc.core.material, *g = &sc.material_given;
            int keep = ep == 1 || t == 0; /* intensities: the terms are their own output */
            int ok = g->ambient[0] == 1 && g->diffuse[1] == 5 && g->specular[2] == 9 &&
                     g->emission[0] == 10 && g->shininess == 13 && m->shininess == 13;
            ok = ok && eq3(m->emission, keep || t == 1 ? 10 : 0, keep || t == 1 ? 11 : 0,
                           keep || t == 1 ? 12 : 0);
            ok = ok && eq3(m->ambient, keep || t == 2 ? 1 : 0, keep || t == 2 ? 2 : 0,
                           keep || t == 2 ? 3 : 0);
            ok = ok && eq3(m->diffuse, keep || t == 3 ? 4 : 0, keep || t == 3 ? 5 : 0,
                           keep || t == 3 ? 6 : 0);
            ok = ok && eq3(m->specular, keep || t == 4 ? 7 : 0, keep || t == 4 ? 8 : 0,
                           keep || t == 4 ? 9 : 0);
            checkf(ok,
                   "term %s on %s: the core's material keeps %s, material_given the request's",
                   names[t], ep ? "intensities" : "render",
                   keep ? "every coefficient" : "that term's coefficient only");
            scene_free(&sc);
        }
    }
}

int main(void)
{
    run_table();
    test_format_term();
    test_defaults();
    test_values_read();
    test_limits();
    test_work_limit();
    test_raw_edges();
    test_examples();
    test_alloc_failure();
    printf("# %zu table rows\n", sizeof rows / sizeof rows[0]);
    return test_report("test_scene");
}
