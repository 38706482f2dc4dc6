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

-- A whole number (a float from json.decode or tonumber included) as an
-- integer, else nil. Not math.tointeger: Aseprite's Lua floors with it
-- (math.tointeger(1.5) is 1 there), so 1.5 would pass as 1.
local function whole(v)
  if type(v) ~= "number" or v ~= v or v == math.huge or v == -math.huge or v ~= math.floor(v) then
    return nil
  end
  return math.floor(v)
end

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
  -- the canvas offset of a padded request: every frame is drawn that far
  -- from the sprite's origin
  local ox, oy = 0, 0
  local off = result.offset
  if off ~= nil then
    ox = type(off) == "table" and whole(off.x) or nil
    oy = type(off) == "table" and whole(off.y) or nil
    if not ox or not oy then
      return nil, "result.json: offset is not {\"x\": whole number, \"y\": whole number}"
    end
  end
  local cels, seen, last = {}, {}, 0
  for i, f in ipairs(result.frames) do
    local n = type(f) == "table" and whole(f.frame) or nil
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
    cels[#cels + 1] = { frame = n + 1, file = f.file, x = -ox, y = -oy }
    if n + 1 > last then
      last = n + 1
    end
  end
  table.sort(cels, function(a, b)
    return a.frame < b.frame
  end)
  local count = whole(o.frame_count) or 0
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
      file_of[whole(f.frame) + 1] = file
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

return M
