-- anchors.lua: anchors are slices; their poses come from the sheet export.
--
-- pixtween animates a sprite by moving a few anchor points (the paper's
-- control handles, Kuo, Yang, Chu 2016 §3, deformed as-rigid-as-possible).
-- In Aseprite an anchor is a slice: its point is the slice's pivot if it has
-- one (relative to the bounds' origin), else the centre of its bounds in
-- pixel-centre coordinates (x + (w-1)/2, y + (h-1)/2). A pose on a later frame
-- is either a slice key on that frame (the sheet JSON lists `keys[].frame`,
-- 0-based; Lua cannot read per-frame keys) or a slice named NAME@F, which puts
-- anchor NAME on frame F (1-based, as Aseprite numbers frames).
-- Pure: works on the decoded sheet JSON and on plain names.
local M = {}

M.PREFIX = "anchor"

--- "head@7" -> "head", 7 ; "head" -> "head", nil.
function M.parse_name(name)
  local base, f = tostring(name):match("^(.-)@(%d+)$")
  if base and base ~= "" then
    local n = math.tointeger(tonumber(f))
    if n and n >= 1 then
      return base, n
    end
  end
  return tostring(name), nil
end

--- The anchor point of one slice key (bounds and optional pivot).
function M.key_point(key)
  local b = key.bounds
  if key.pivot then
    return b.x + key.pivot.x, b.y + key.pivot.y
  end
  return b.x + (b.w - 1) / 2, b.y + (b.h - 1) / 2
end

local function as_int(v)
  return math.tointeger(v) or math.tointeger(math.floor(v))
end

--- Reads the anchors of a decoded sheet JSON (JSON_ARRAY with listSlices).
--- Returns { names = {sorted base names}, poses = {name -> {frame0 -> {x, y}}},
---           pose_frames = {sorted 0-based frames where some anchor has a key} }.
function M.from_sheet(doc)
  local poses, names = {}, {}
  local slices = (doc and doc.meta and doc.meta.slices) or {}
  for _, slice in ipairs(slices) do
    local base, frame1 = M.parse_name(slice.name)
    if not poses[base] then
      poses[base] = {}
      names[#names + 1] = base
    end
    local keys = slice.keys or {}
    if frame1 then
      if keys[1] then
        local x, y = M.key_point(keys[1])
        poses[base][frame1 - 1] = { x = x, y = y }
      end
    else
      for _, key in ipairs(keys) do
        local x, y = M.key_point(key)
        poses[base][as_int(key.frame)] = { x = x, y = y }
      end
    end
  end
  table.sort(names)
  local seen, frames = {}, {}
  for _, name in ipairs(names) do
    for f in pairs(poses[name]) do
      if not seen[f] then
        seen[f] = true
        frames[#frames + 1] = f
      end
    end
  end
  table.sort(frames)
  return { names = names, poses = poses, pose_frames = frames }
end

--- Default frame range (1-based, inclusive) for a tween from `source1`:
--- from the source frame to the last frame where an anchor has a pose.
--- Returns from, to — or nil and a message when no later pose exists.
function M.default_range(info, source1)
  local last = nil
  for _, f in ipairs(info.pose_frames) do
    if f + 1 > source1 and (last == nil or f + 1 > last) then
      last = f + 1
    end
  end
  if not last then
    return nil, "no anchor has a pose after frame " .. source1
      .. ": go to a later frame and move an anchor there (with \"Prefer slice keyframes\" on), "
      .. "or add a slice named NAME@F"
  end
  return source1, last
end

--- The next free anchor name: anchor1, anchor2, ... (NAME@F poses count as NAME).
function M.next_name(existing)
  local max = 0
  for _, name in ipairs(existing) do
    local base = M.parse_name(name)
    local n = math.tointeger(tonumber(base:match("^" .. M.PREFIX .. "(%d+)$")))
    if n and n > max then
      max = n
    end
  end
  return M.PREFIX .. (max + 1)
end

--- The pixel at the centre of a rectangle (where "Add anchor" puts the slice).
function M.center(x, y, w, h)
  return x + (w - 1) // 2, y + (h - 1) // 2
end

return M
