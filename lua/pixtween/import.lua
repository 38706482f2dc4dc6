-- import.lua: plans how the daemon's frames come back into the sprite.
--
-- done/<id>/result.json ({"format":"pixtween/1-result","frames":[{"frame":0,
-- "file":"frame_0000.png","keyframe":true},...]}) lists one PNG per produced
-- frame; `frame` is the sheet's 0-based frame index. The import puts them on a
-- new layer above the source layer, one cel per frame at the canvas origin,
-- adds frames at the end when the range reaches past the last frame (they take
-- the last frame's duration; existing durations are kept) and never touches
-- any other layer. Running again replaces only a layer pixtween made itself
-- (marked in its extension properties). A layered job (job.layers) has each
-- layer's frames in its own folder, done/<id>/<layer>/frame_NNNN.png, listed
-- in result.json's `layers[].files` in the order of `frames`; each comes back
-- as a new layer above its source. Pure: works on plain tables.
local M = {}

M.RESULT_FORMAT = "pixtween/1-result"
M.PROPERTY_KEY = "pixtween/pixtween" -- publisher/name, as Aseprite's properties require

-- A plain file name inside the job folder: no separators, no "..", not hidden.
local function plain(name)
  return type(name) == "string" and name ~= "" and not name:find("[/\\:]") and name:sub(1, 1) ~= "."
end

--- `result` is result.json decoded; `o` = { frame_count, last_duration }.
--- Returns { add_frames, new_duration, cels = {{frame (1-based), file, x, y}} }
--- or nil and a message.
function M.plan(result, o)
  if type(result) ~= "table" or result.format ~= M.RESULT_FORMAT then
    return nil, "the daemon's result.json is missing or not in the pixtween/1-result format"
  end
  if type(result.frames) ~= "table" or #result.frames == 0 then
    return nil, "the daemon produced no frames"
  end
  local cels, seen, last = {}, {}, 0
  for i, f in ipairs(result.frames) do
    local n = type(f.frame) == "number" and math.tointeger(f.frame) or nil
    if not n or n < 0 then
      return nil, "result.json: frames[" .. (i - 1) .. "].frame is not a frame number"
    end
    if not plain(f.file) then
      return nil, "result.json: frames[" .. (i - 1) .. "].file is not a file in the job folder"
    end
    if seen[n] then
      return nil, "result.json: frame " .. n .. " is listed twice"
    end
    seen[n] = true
    local ox, oy = 0, 0
    if type(result.offset) == "table" then
      ox, oy = math.tointeger(result.offset.x) or 0, math.tointeger(result.offset.y) or 0
    end
    cels[#cels + 1] = { frame = n + 1, file = f.file, x = -ox, y = -oy }
    if n + 1 > last then
      last = n + 1
    end
  end
  table.sort(cels, function(a, b)
    return a.frame < b.frame
  end)
  local count = math.tointeger(o.frame_count) or 0
  return {
    add_frames = math.max(0, last - count),
    new_duration = o.last_duration,
    cels = cels,
  }
end

--- The plan of a layered result: as M.plan, plus `layers[name]` = the cels of
--- the job's layer `name` ({frame, file = "<name>/frame_NNNN.png", x, y}).
--- `names` are the job's layer names. Returns the plan or nil and a message.
function M.plan_layers(result, o, names)
  local plan, err = M.plan(result, o)
  if not plan then
    return nil, err
  end
  local listed = {}
  if type(result.layers) == "table" then
    for _, l in ipairs(result.layers) do
      if type(l) == "table" and type(l.name) == "string" and type(l.files) == "table" then
        listed[l.name] = l.files
      end
    end
  end
  -- result.frames[i] -> its frame number, to pair listed files with frames
  local file_of = {}
  plan.layers = {}
  for _, name in ipairs(names) do
    local files = listed[name]
    if files and #files ~= #result.frames then
      return nil, "result.json: layer " .. name .. " lists " .. #files .. " files for " .. #result.frames .. " frames"
    end
    for i, f in ipairs(result.frames) do
      local file = files and files[i] or (name .. "/" .. tostring(f.file))
      local dir, base = tostring(file):match("^([^/\\]+)/([^/\\]+)$")
      if not dir or not plain(dir) or not plain(base) then
        return nil, "result.json: layer " .. name .. " file " .. tostring(file) .. " is not a file in the job folder"
      end
      file_of[math.tointeger(f.frame) + 1] = file
    end
    local cels = {}
    for i, c in ipairs(plan.cels) do
      cels[i] = { frame = c.frame, file = file_of[c.frame], x = c.x, y = c.y }
    end
    plan.layers[name] = cels
  end
  return plan
end

--- A name not used by any of `names` ("body tween", "body tween 2", ...).
function M.unique_name(names, base)
  local used = {}
  for _, n in ipairs(names) do
    used[n] = true
  end
  if not used[base] then
    return base
  end
  local i = 2
  while used[base .. " " .. i] do
    i = i + 1
  end
  return base .. " " .. i
end

--- Which layer receives the frames. `layers` = {{name, ours (bool)}} in stack
--- order; `target` is the wanted name. Returns one of
---   { action = "create", name = target }
---   { action = "replace", index = i, name = target }   (a layer pixtween made)
---   { action = "create", name = "<target> 2", clash = i } (the artist's layer keeps its name)
function M.choose_layer(layers, target)
  local names = {}
  for _, l in ipairs(layers) do
    names[#names + 1] = l.name
  end
  for i, l in ipairs(layers) do
    if l.name == target then
      if l.ours then
        return { action = "replace", index = i, name = target }
      end
      return { action = "create", name = M.unique_name(names, target), clash = i }
    end
  end
  return { action = "create", name = target }
end

--- Default name of the tween layer for a source layer.
function M.default_layer_name(source_name)
  return tostring(source_name) .. " tween"
end

---------------------------------------------------------------------------
-- Hand edits (M.locks): kept in this file so the packaged extension needs no new file.
M.locks = {}
do
-- import.locks: frames the artist fixed by hand stay fixed (issue 7).
--
-- Every cel pixtween imports carries a marker, the hash of the pixels it
-- wrote (in the cel's extension properties, `cel.properties("pixtween/pixtween").hash`).
-- On a re-run, a cel of pixtween's layer whose pixels no longer match its hash
-- (or a cel without a marker: one the artist added) was edited by hand: the
-- job sends it as a locked frame (`locked` in the job, the cel drawn on a
-- full-canvas PNG), the daemon writes it back exactly and tweens the frames
-- around it against it (temporal coherence with the locked frame's lines, the
-- paper's E_tc, Kuo, Yang, Chu 2016 §4.1), and the import leaves that cel as
-- it is. The dialog says which frames are kept; each can be unticked to let
-- pixtween redo it.
--
-- The hash (`M.locks.hash`) is FNV-1a, 32 bits (offset basis 2166136261, prime
-- 16777619), over this byte string: the canvas width and height (4 bytes
-- each, little endian), then every canvas pixel in row order, each as one
-- byte 0 when it is transparent, else a byte 1 and the pixel value's 4 bytes
-- (little endian; the value as Image:getPixel gives it in the sprite's colour
-- mode). Pixels are taken on the canvas, not in the cel image, so moving the
-- image bounds without changing what is seen is no edit; every transparent
-- pixel counts the same, whatever its colour bytes. Written "fnv1a32:xxxxxxxx".
-- Pure: works on getters and plain tables.

M.locks.PREFIX = "fnv1a32:"

local OFFSET, PRIME, MASK = 2166136261, 16777619, 0xffffffff

local function step(h, b)
  return ((h ~ b) * PRIME) & MASK
end

local function step32(h, v)
  for _ = 1, 4 do
    h = step(h, v & 255)
    v = v >> 8
  end
  return h
end

--- FNV-1a 32 of a byte string (for checking against the published vectors).
function M.locks.fnv1a(s)
  local h = OFFSET
  for i = 1, #s do
    h = step(h, s:byte(i))
  end
  return h
end

--- The hash of a w x h canvas; get(x, y) gives a pixel value, or nil when
--- the pixel is transparent.
function M.locks.hash(w, h, get)
  local x0 = OFFSET
  x0 = step32(x0, w)
  x0 = step32(x0, h)
  for y = 0, h - 1 do
    for x = 0, w - 1 do
      local v = get(x, y)
      if v == nil then
        x0 = step(x0, 0)
      else
        x0 = step32(step(x0, 1), math.tointeger(v) or 0)
      end
    end
  end
  return string.format("%s%08x", M.locks.PREFIX, x0)
end

--- Which pixel values are transparent: `kind` is "rgb" (alpha byte 0),
--- "gray" (alpha 0) or "indexed" (the transparent index). Returns a function
--- value -> value, or nil when transparent.
function M.locks.normalizer(kind, transparent_index)
  if kind == "indexed" then
    local t = transparent_index or 0
    return function(v)
      if v == t then
        return nil
      end
      return v
    end
  elseif kind == "gray" then
    return function(v)
      if (v >> 8) & 255 == 0 then
        return nil
      end
      return v
    end
  end
  return function(v)
    if (v >> 24) & 255 == 0 then
      return nil
    end
    return v
  end
end

--- A canvas getter for a cel: its image (img_get(x, y), iw x ih) placed at
--- (ox, oy); outside the image every pixel is transparent.
function M.locks.canvas_getter(img_get, iw, ih, ox, oy, norm)
  return function(x, y)
    local ix, iy = x - ox, y - oy
    if ix < 0 or iy < 0 or ix >= iw or iy >= ih then
      return nil
    end
    return norm(img_get(ix, iy))
  end
end

--- The frames edited by hand: `cels` = {{frame, stored (hash or nil), current}}.
--- Returns their frame numbers, sorted.
function M.locks.edited(cels)
  local out = {}
  for _, c in ipairs(cels) do
    if c.stored ~= c.current then
      out[#out + 1] = c.frame
    end
  end
  table.sort(out)
  return out
end

local function and_list(items)
  if #items == 1 then
    return tostring(items[1])
  end
  local head = {}
  for i = 1, #items - 1 do
    head[i] = tostring(items[i])
  end
  return table.concat(head, ", ") .. " and " .. tostring(items[#items])
end
M.locks.and_list = and_list

--- "Frames 3 and 7 were edited by hand and stay as they are" (1-based frames);
--- nil when there are none. `where` (optional) names the layer: "... in body tween".
function M.locks.note(frames, where)
  if #frames == 0 then
    return nil
  end
  local place = where and (" in " .. where) or ""
  if #frames == 1 then
    return "Frame " .. frames[1] .. place .. " was edited by hand and stays as it is"
  end
  return "Frames " .. and_list(frames) .. place .. " were edited by hand and stay as they are"
end

--- The edited frames minus those the user unticked (`unticked[frame] = true`).
function M.locks.kept(frames, unticked)
  local out = {}
  for _, f in ipairs(frames) do
    if not (unticked and unticked[f]) then
      out[#out + 1] = f
    end
  end
  return out
end

--- The PNG a locked frame is written to (f is 1-based; the name carries the
--- sheet's 0-based number like the daemon's frame_NNNN.png); with `layer`
--- (the job's layer name) the name carries it too.
function M.locks.file_name(f, layer)
  if layer then
    return string.format("locked_%s_%04d.png", layer, f - 1)
  end
  return string.format("locked_%04d.png", f - 1)
end

--- Splits kept frames into those the job can lock (inside from..to, 1-based)
--- and those outside the range (left on the layer as they are).
function M.locks.in_range(frames, from, to)
  local inside, outside = {}, {}
  for _, f in ipairs(frames) do
    if f >= from and f <= to then
      inside[#inside + 1] = f
    else
      outside[#outside + 1] = f
    end
  end
  return inside, outside
end

--- Parses the batch parameter `unlock` ("3,7"): 1-based frames to redo.
--- Returns a set, or nil and a message.
function M.locks.parse_frames(text)
  local set = {}
  if text == nil or text == "" then
    return set
  end
  for part in tostring(text):gmatch("[^,]+") do
    local n = math.tointeger(tonumber(part:match("^%s*(.-)%s*$")))
    if not n or n < 1 then
      return nil, "parameter unlock must list frame numbers from 1, e.g. 3,7 (got \"" .. tostring(text) .. "\")"
    end
    set[n] = true
  end
  return set
end
end

return M
