-- job.lua: builds the `pixtween/1-aseprite` job that the daemon runs.
--
-- A job folder holds Aseprite's own sprite-sheet export of one layer
-- (sheet.json + sheet.png, anchors are its slices) and job.json:
--   {"format": "pixtween/1-aseprite", "sheet": "sheet.json", "layer": "body",
--    "source_frame": 0, "frames": {"from": 0, "to": 11}, "method": "optimized",
--    "easing": "ease-in-out", "features": {"threshold": "auto"}}
-- A layered job names one sheet per layer instead (`"layers": [{"name":
-- "layer_1", "sheet": "layer_1.json", "role": "lines"}, ...]`, no `sheet`,
-- no `layer`, no `features` when a layer has the role `lines`), and a re-run
-- may lock frames edited by hand (`"locked": [{"frame": 3, "file":
-- "locked_0003.png"}]`, plus `"layer"` in a layered job; see import.locks).
-- Frame numbers in job.json are 0-based like the sheet's; the dialog shows
-- Aseprite's 1-based numbers, so the conversion happens here and only here.
-- (Protocol: issue 4 / docs/protocol.md. The pipeline behind it is the paper's,
-- Kuo, Yang, Chu 2016.) Pure: no Aseprite API.
local M = {}

M.FORMAT = "pixtween/1-aseprite"
M.SHEET_JSON = "sheet.json"
M.SHEET_PNG = "sheet.png"
M.METHODS = { "optimized", "bresenham", "nearest" }
M.EASINGS = { "linear", "ease-in", "ease-out", "ease-in-out" }
-- "stretch" lets the anchors scale, squash and stretch the art (issue 17);
-- "rigid" (the daemon's default) is left out of job.json.
M.DEFORMATIONS = { "rigid", "stretch" }

local function member(list, v)
  for _, x in ipairs(list) do
    if x == v then
      return true
    end
  end
  return false
end

--- An integer from a number or numeric string (json and dialogs give floats).
local function int(v)
  if type(v) == "string" then
    v = tonumber(v)
  end
  if type(v) ~= "number" or v ~= v or v ~= math.floor(v) then
    return nil
  end
  return math.tointeger(v)
end
M.int = int

--- Parses the outline threshold field: "auto" (or empty) or an integer 0..255.
function M.parse_threshold(v)
  if v == nil or v == "" or v == "auto" then
    return "auto"
  end
  local n = int(type(v) == "string" and v:match("^%s*(.-)%s*$") or v)
  if n == nil or n < 0 or n > 255 then
    return nil, "outline threshold must be \"auto\" or a whole number from 0 to 255"
  end
  return n
end

--- A fresh job id from the layer name, the time and a random number.
function M.new_id(layer_name, now, rand)
  local clean = tostring(layer_name or "layer"):gsub("[^A-Za-z0-9_-]", "_"):sub(1, 24)
  if clean == "" then
    clean = "layer"
  end
  return string.format("ase-%s-%d-%d", clean, int(now) or 0, int(rand) or 0)
end

--- Builds job.json's table from the dialog's values (1-based frames):
--- { layer, source_frame, from, to, frame_count, method, easing, threshold,
---   deformation = nil | "rigid" | "stretch",
---   layers = nil | {{name, sheet, role}}, locked = nil | {{frame, file, layer?}} }.
--- Returns the table, or nil and a message a user understands.
function M.build(o)
  local layered = type(o.layers) == "table" and #o.layers > 0
  if not layered and (type(o.layer) ~= "string" or o.layer == "") then
    return nil, "the layer has no name: give it one in Layer Properties"
  end
  local n = int(o.frame_count)
  local src, from, to = int(o.source_frame), int(o.from), int(o.to)
  if not src or src < 1 or (n and src > n) then
    return nil, "the source frame must be one of the sprite's frames (1.." .. tostring(n) .. ")"
  end
  if not from or not to or from < 1 or to < from then
    return nil, "the frame range must go from a frame to the same or a later one"
  end
  if to == from then
    return nil, "the frame range has one frame only: pose the anchors on a later frame"
  end
  local method = o.method or "optimized"
  if not member(M.METHODS, method) then
    return nil, "unknown method " .. tostring(method)
  end
  local easing = o.easing or "ease-in-out"
  if not member(M.EASINGS, easing) then
    return nil, "unknown easing " .. tostring(easing)
  end
  local deformation = o.deformation or "rigid"
  if not member(M.DEFORMATIONS, deformation) then
    return nil, "unknown deformation " .. tostring(deformation) .. " (rigid or stretch)"
  end
  local threshold, err = M.parse_threshold(o.threshold)
  if threshold == nil then
    return nil, err
  end
  local job = {
    format = M.FORMAT,
    source_frame = src - 1,
    frames = { from = from - 1, to = to - 1 },
    method = method,
    easing = easing,
    features = { threshold = threshold },
  }
  if deformation ~= "rigid" then
    job.deformation = deformation
  end
  if layered then
    local lines, names = 0, {}
    job.layers = {}
    for i, l in ipairs(o.layers) do
      if l.role ~= "lines" and l.role ~= "fill" then
        return nil, "layer " .. tostring(l.name) .. ": the role must be lines or fill"
      end
      if names[l.name] then
        return nil, "two layers are named " .. tostring(l.name)
      end
      names[l.name] = true
      lines = lines + ((l.role == "lines") and 1 or 0)
      job.layers[i] = { name = l.name, sheet = l.sheet, role = l.role }
    end
    if lines > 1 then
      return nil, "only one layer can be the line art"
    end
    if lines == 1 then
      job.features = nil -- the daemon takes the feature lines from that layer
    end
  else
    job.sheet = M.SHEET_JSON
    job.layer = o.layer
  end
  if type(o.locked) == "table" and #o.locked > 0 then
    job.locked = {}
    for i, l in ipairs(o.locked) do
      local f = int(l.frame)
      if not f or f < from or f > to then
        return nil, "locked frame " .. tostring(l.frame) .. " is outside the frames " .. from .. ".." .. to
      end
      if (l.layer ~= nil) ~= layered then
        return nil, "a locked frame names its layer exactly when the job has layers"
      end
      job.locked[i] = { frame = f - 1, file = l.file, layer = l.layer }
    end
  end
  return job
end

return M
