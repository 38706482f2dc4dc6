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

---------------------------------------------------------------------------
-- Layers (M.layers): kept in this file so the packaged extension needs no new file.
M.layers = {}
do
-- job.layers: which layers a tween takes, and which one is the line art.
--
-- A layered sprite (line art on its own layer over flat colours, shading, an
-- arm...) is tweened as one: the daemon builds one mesh over all the layers and
-- deforms every layer with it (issue 8; the paper's deformation, Kuo, Yang, Chu
-- 2016 §3, shared by the layers). The menu command takes the layers selected in
-- the timeline (app.range.layers), or the active layer. The user picks which
-- one is the line art: by default the first whose name contains "line",
-- "outline" or "ink" (any case), else none (then the daemon finds the outlines
-- in the composite, as for one layer). Aseprite layer names may hold spaces and
-- any character, the job's layer names may not (`[A-Za-z0-9_-]{1,64}`), so the
-- job names the layers `layer_1`, `layer_2`, ... in selection order and the
-- extension keeps the map. Pure: works on plain names.

M.layers.NONE = "none" -- the dialog's choice "no line-art layer"
M.layers.LINE_WORDS = { "line", "outline", "ink" }

--- Index of the default line-art layer among `names`, or nil.
function M.layers.default_lines(names)
  for i, n in ipairs(names) do
    local low = tostring(n):lower()
    for _, w in ipairs(M.layers.LINE_WORDS) do
      if low:find(w, 1, true) then
        return i
      end
    end
  end
  return nil
end

--- The job's name of the i-th selected layer.
function M.layers.safe_name(i)
  return "layer_" .. i
end

--- The sheet files of the i-th layer inside the job folder.
function M.layers.sheet_files(i)
  return M.layers.safe_name(i) .. ".json", M.layers.safe_name(i) .. ".png"
end

--- Checks a selection (`names` in selection order). Returns true, or nil
--- and a message (the export names layers, so two with one name cannot be told apart).
function M.layers.check(names)
  if #names == 0 then
    return nil, "select the image layers to animate"
  end
  local seen = {}
  for _, n in ipairs(names) do
    if seen[n] then
      return nil, "two selected layers are named \"" .. n .. "\": rename one of them (Layer Properties)"
    end
    seen[n] = true
  end
  return true
end

--- The line-art choice (a layer name or M.layers.NONE) as an index into `names`
--- (nil for none). Returns index_or_nil, or false and a message.
function M.layers.lines_index(names, choice)
  if choice == nil or choice == "" or choice == M.layers.NONE then
    return nil
  end
  for i, n in ipairs(names) do
    if n == choice then
      return i
    end
  end
  return false, "the line-art layer \"" .. tostring(choice) .. "\" is not one of the selected layers ("
    .. table.concat(names, ", ") .. ")"
end

--- The combobox options: every layer name, then M.layers.NONE; and the default.
function M.layers.options(names)
  local opts = {}
  for i, n in ipairs(names) do
    opts[i] = n
  end
  opts[#opts + 1] = M.layers.NONE
  local d = M.layers.default_lines(names)
  return opts, d and names[d] or M.layers.NONE
end

--- The job's `layers` array: {name, sheet, role} per selected layer.
function M.layers.entries(count, lines_index)
  local out = {}
  for i = 1, count do
    out[i] = { name = M.layers.safe_name(i), sheet = (M.layers.sheet_files(i)), role = (i == lines_index) and "lines" or "fill" }
  end
  return out
end

--- Splits the batch parameter `layers` ("lines,flats") into names.
function M.layers.split(text)
  local out = {}
  for part in tostring(text or ""):gmatch("[^,]+") do
    local n = part:match("^%s*(.-)%s*$")
    if n ~= "" then
      out[#out + 1] = n
    end
  end
  return out
end
end

return M
