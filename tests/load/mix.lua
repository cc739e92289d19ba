-- mix.lua -- the wrk request mix for phongd's load test (tests/load/load.sh).
--
-- Each connection cycles through a fixed list: valid renders of several sizes
-- (8 and 16 bit, alpha, sRGB, samples), intensities requests (with and
-- without terms), and invalid requests (bad JSON, an unknown key, too many
-- pixels, a wrong content type, an unknown path, a wrong method). Every
-- response is classified in the `response` hook, per thread; `done` adds the
-- threads up and prints "key value" lines the shell reads:
--   status_<code> N   responses by status
--   png_ok N / png_bad N   200 renders whose body is a whole PNG (signature,
--                          IHDR first, IEND last) / not
--   json_ok N / json_bad N 200 intensities whose body is {"rgb": ...} / not
--   bad_5xx N          5xx other than 503
--   requests, duration_s, rps, p50_ms, p99_ms, max_ms, and wrk's socket errors.
-- The offset of each thread's first request differs, so all kinds run at once.

local render = function(w, h, extra)
   return string.format('{"sphere": {"center": [0, 0, 0], "radius": 1}, ' ..
      '"material": {"specular": [0.5, 0.5, 0.5], "shininess": 20}, ' ..
      '"lights": [{"type": "ambient", "color": [0.1, 0.1, 0.1]}, ' ..
      '{"type": "point", "position": [4, 4, 6], "attenuation": [1, 0, 0.01]}], ' ..
      '"image": {"width": %d, "height": %d%s}}', w, h, extra or "")
end

local json = { ["Content-Type"] = "application/json" }
local reqs = {
   { "POST", "/v1/render", json, render(32, 32) },
   { "POST", "/v1/render", json, render(64, 48, ', "bit_depth": 16') },
   { "POST", "/v1/render", json, render(128, 128, ', "alpha": true, "encoding": "srgb"') },
   { "POST", "/v1/render", json, render(48, 48, ', "samples": 3') },
   { "POST", "/v1/render", json, render(256, 256) },
   { "POST", "/v1/render", json, render(512, 256, ', "region": [100, 50, 200, 150]') },
   { "POST", "/v1/intensities", json,
     '{"sphere": {}, "points": [[0, 0, 1], [0.6, 0.8, 0], [1, 1, 1], [-1, 0.5, 0.25]]}' },
   { "POST", "/v1/intensities", json,
     '{"sphere": {"radius": 2}, "material": {"specular": [1, 1, 1], "shininess": 1e6}, ' ..
     '"terms": true, "points": [[0, 0, 1], [0, 0.001, 1], [3, 0, 0]]}' },
   { "POST", "/v1/render", json, '{"sphere": {"radius": 1}, ' },           -- 400 bad JSON
   { "POST", "/v1/render", json, '{"sphere": {"radius": 1, "positon": 1}}' }, -- 422 unknown key
   { "POST", "/v1/render", json, render(100000, 100000) },                  -- 422 pixels
   { "POST", "/v1/render", { ["Content-Type"] = "text/plain" }, render(8, 8) }, -- 415
   { "POST", "/v1/intensities", json, '{"sphere": {}}' },                   -- 422 no points
   { "GET", "/v1/nowhere", {}, nil },                                       -- 404
   { "DELETE", "/v1/render", {}, nil },                                     -- 405
   { "GET", "/v1/render", {}, nil },                                        -- 400 no ?scene=
   { "GET", "/v1/render?scene=eyJzcGhlcmUiOiB7fSwgImltYWdlIjogeyJ3aWR0aCI6IDY0LCAiaGVpZ2h0IjogNjR9fQ", {}, nil },
   { "GET", "/healthz", {}, nil },
}

local formatted = {}
for i, r in ipairs(reqs) do
   formatted[i] = wrk.format(r[1], r[2], r[3], r[4])
end

local threads = {}
local thread_no = 0

function setup(thread)
   thread_no = thread_no + 1
   thread:set("id", thread_no)
   table.insert(threads, thread)
end

-- Per thread (each runs its own Lua state).
counts = {}
png_ok, png_bad, json_ok, json_bad, bad_5xx = 0, 0, 0, 0, 0
local next_req

function init(args)
   next_req = ((id or 1) * 5) % #formatted
end

function request()
   next_req = next_req % #formatted + 1
   return formatted[next_req]
end

local PNG_SIG = "\137PNG\r\n\26\n"

function response(status, headers, body)
   counts[status] = (counts[status] or 0) + 1
   if status >= 500 and status ~= 503 then
      bad_5xx = bad_5xx + 1
   end
   if status == 200 then
      local ct = headers["Content-Type"] or headers["content-type"] or ""
      if ct:find("image/png", 1, true) then
         if body and #body >= 45 and body:sub(1, 8) == PNG_SIG and body:sub(13, 16) == "IHDR"
            and body:sub(-8, -5) == "IEND" then
            png_ok = png_ok + 1
         else
            png_bad = png_bad + 1
         end
      elseif ct:find("json", 1, true) and body and body:sub(1, 200):find('"rgb"', 1, true) then
         json_ok = json_ok + 1
      elseif ct:find("json", 1, true) then
         json_bad = json_bad + 1
      end
   end
end

function done(summary, latency, requests)
   local total = {}
   local sums = { png_ok = 0, png_bad = 0, json_ok = 0, json_bad = 0, bad_5xx = 0 }
   for _, t in ipairs(threads) do
      local c = t:get("counts")
      for k, v in pairs(c or {}) do
         total[k] = (total[k] or 0) + v
      end
      for k, _ in pairs(sums) do
         sums[k] = sums[k] + (t:get(k) or 0)
      end
   end
   local keys = {}
   for k, _ in pairs(total) do table.insert(keys, k) end
   table.sort(keys)
   for _, k in ipairs(keys) do
      io.write(string.format("status_%d %d\n", k, total[k]))
   end
   for k, v in pairs(sums) do
      io.write(string.format("%s %d\n", k, v))
   end
   local secs = summary.duration / 1e6
   io.write(string.format("requests %d\n", summary.requests))
   io.write(string.format("duration_s %.3f\n", secs))
   io.write(string.format("rps %.1f\n", summary.requests / secs))
   io.write(string.format("p50_ms %.3f\n", latency:percentile(50) / 1000))
   io.write(string.format("p99_ms %.3f\n", latency:percentile(99) / 1000))
   io.write(string.format("max_ms %.3f\n", latency.max / 1000))
   local e = summary.errors
   io.write(string.format("err_connect %d\nerr_read %d\nerr_write %d\nerr_timeout %d\n",
      e.connect, e.read, e.write, e.timeout))
end
