-- locks.lua: frames the artist fixed by hand stay fixed (issue 7).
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
-- The hash (`M.hash`) is FNV-1a, 32 bits (offset basis 2166136261, prime
-- 16777619), over this byte string: the canvas width and height (4 bytes
-- each, little endian), then every canvas pixel in row order, each as one
-- byte 0 when it is transparent, else a byte 1 and the pixel value's 4 bytes
-- (little endian; the value as Image:getPixel gives it in the sprite's colour
-- mode). Pixels are taken on the canvas, not in the cel image, so moving the
-- image bounds without changing what is seen is no edit; every transparent
-- pixel counts the same, whatever its colour bytes. Written "fnv1a32:xxxxxxxx".
-- Pure: works on getters and plain tables.

local M = {}

M.PREFIX = "fnv1a32:"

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
function M.fnv1a(s)
  local h = OFFSET
  for i = 1, #s do
    h = step(h, s:byte(i))
  end
  return h
end

--- The hash of a w x h canvas; get(x, y) gives a pixel value, or nil when
--- the pixel is transparent.
function M.hash(w, h, get)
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
  return string.format("%s%08x", M.PREFIX, x0)
end

--- Which pixel values are transparent: `kind` is "rgb" (alpha byte 0),
--- "gray" (alpha 0) or "indexed" (the transparent index). Returns a function
--- value -> value, or nil when transparent.
function M.normalizer(kind, transparent_index)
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
function M.canvas_getter(img_get, iw, ih, ox, oy, norm)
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
function M.edited(cels)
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
M.and_list = and_list

--- "Frames 3 and 7 were edited by hand and stay as they are" (1-based frames);
--- nil when there are none. `where` (optional) names the layer: "... in body tween".
function M.note(frames, where)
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
function M.kept(frames, unticked)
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
function M.file_name(f, layer)
  if layer then
    return string.format("locked_%s_%04d.png", layer, f - 1)
  end
  return string.format("locked_%04d.png", f - 1)
end

--- Splits kept frames into those the job can lock (inside from..to, 1-based)
--- and those outside the range (left on the layer as they are).
function M.in_range(frames, from, to)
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
function M.parse_frames(text)
  local set = {}
  if text == nil or text == "" then
    return set
  end
  for part in tostring(text):gmatch("[^,]+") do
    -- not math.tointeger: it floors in Aseprite's Lua, 1.5 would pass as 1
    local v = tonumber(part:match("^%s*(.-)%s*$"))
    local n = (v and v == v and v ~= math.huge and v == math.floor(v)) and math.floor(v) or nil
    if not n or n < 1 then
      return nil, "parameter unlock must list frame numbers from 1, e.g. 3,7 (got \"" .. tostring(text) .. "\")"
    end
    set[n] = true
  end
  return set
end

return M
