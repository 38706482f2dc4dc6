-- A fake Aseprite for tests: the subset of the documented Lua API
-- (https://www.aseprite.org/api/) that the pixtween extension and the
-- conformance transcripts in ../shared/aseprite/transcripts/ use.
--
-- It is held to the real editor by those transcripts (same printed output)
-- and by the real sheet exports (same JSON). Behaviour copied from the real
-- build: a new sprite has one layer "Layer 1", one frame of 0.1 s and one
-- cel; slices are listed newest first; Lua sees only a slice's frame-0 key;
-- json numbers decode as floats; Dialog() is nil and app.isUIAvailable is
-- false in batch; one app.undo() reverts a whole app.transaction.
--
-- Batch mode: app.params holds the --script-param values, app.command.<id>()
-- runs a plugin's command (its onclick gets no parameters), Sprite:saveAs
-- writes the sprite as JSON, os.exit ends the script (fake.run_script).
--
-- Native helpers come from the Rust test as the global `__native`:
-- png_read, png_write, json_decode, json_encode, is_file, is_dir, list_dir,
-- mkdirs, rmdir. Everything the fake did is appended to `fake.log`.

local N = __native
local fake = { log = {}, out = {}, alerts = {}, timers = {}, dialogs = {}, commands = {} }
_G.fake = fake

local function log(...)
  local t = table.pack(...)
  for i = 1, t.n do
    t[i] = tostring(t[i])
  end
  fake.log[#fake.log + 1] = table.concat(t, " ", 1, t.n)
end

-- print collects what a script prints (tab-separated, like Lua's print).
print = function(...)
  local t = table.pack(...)
  for i = 1, t.n do
    t[i] = tostring(t[i])
  end
  fake.out[#fake.out + 1] = table.concat(t, "\t", 1, t.n)
end

-- Objects are proxies: state in rawget(obj, "_"), properties through getters/setters.
local function class(name, getters, setters, methods)
  local mt = { __name = name }
  mt.__index = function(t, k)
    local g = getters[k]
    if g then
      return g(rawget(t, "_"), t)
    end
    return methods[k]
  end
  mt.__newindex = function(t, k, v)
    local s = setters[k]
    if not s then
      error(name .. "." .. tostring(k) .. " cannot be set", 2)
    end
    s(rawget(t, "_"), v, t)
  end
  return mt
end

local function new(mt, state)
  return setmetatable({ _ = state }, mt)
end

local function is(obj, mt)
  return type(obj) == "table" and getmetatable(obj) == mt
end

local function int(v)
  return math.tointeger(v) or math.tointeger(math.floor(v + 0.5))
end

-- Constants -----------------------------------------------------------------
ColorMode = { RGB = 0, GRAYSCALE = 1, GRAY = 1, INDEXED = 2, TILEMAP = 4 }
SpriteSheetType = { HORIZONTAL = 1, VERTICAL = 2, ROWS = 3, COLUMNS = 4, PACKED = 5 }
SpriteSheetDataFormat = { JSON_HASH = 0, JSON_ARRAY = 1 }
BlendMode = { NORMAL = 0 }
AniDir = { FORWARD = 0, REVERSE = 1, PING_PONG = 2, PING_PONG_REVERSE = 3 }

-- app.pixelColor --------------------------------------------------------------
local pc = {}
function pc.rgba(r, g, b, a)
  return (r & 255) | ((g & 255) << 8) | ((b & 255) << 16) | (((a or 255) & 255) << 24)
end
function pc.rgbaR(v) return v & 255 end
function pc.rgbaG(v) return (v >> 8) & 255 end
function pc.rgbaB(v) return (v >> 16) & 255 end
function pc.rgbaA(v) return (v >> 24) & 255 end
function pc.graya(v, a) return (v & 255) | (((a or 255) & 255) << 8) end
function pc.grayaV(v) return v & 255 end
function pc.grayaA(v) return (v >> 8) & 255 end

-- Point, Rectangle, Size, ImageSpec ---------------------------------------------
local PointMT = { __name = "Point" }
PointMT.__index = PointMT
PointMT.__eq = function(a, b) return a.x == b.x and a.y == b.y end
function Point(x, y)
  if type(x) == "table" then
    return setmetatable({ x = x.x or x[1] or 0, y = x.y or x[2] or 0 }, PointMT)
  end
  return setmetatable({ x = x or 0, y = y or 0 }, PointMT)
end

local RectMT = { __name = "Rectangle" }
RectMT.__index = function(r, k)
  if k == "w" then return rawget(r, "width") end
  if k == "h" then return rawget(r, "height") end
  if k == "isEmpty" then return rawget(r, "width") <= 0 or rawget(r, "height") <= 0 end
  if k == "origin" then return Point(r.x, r.y) end
  return nil
end
function Rectangle(x, y, w, h)
  if type(x) == "table" then
    local t = x
    return setmetatable({ x = t.x or t[1] or 0, y = t.y or t[2] or 0,
      width = t.width or t.w or t[3] or 0, height = t.height or t.h or t[4] or 0 }, RectMT)
  end
  return setmetatable({ x = x or 0, y = y or 0, width = w or 0, height = h or 0 }, RectMT)
end
local function rect_copy(r)
  return r and Rectangle(r.x, r.y, r.width, r.height) or nil
end

function Size(w, h)
  return { width = w, height = h, w = w, h = h }
end

local function spec_of(w, h, mode, transparent)
  return { width = w, height = h, colorMode = mode or ColorMode.RGB, transparentColor = transparent or 0 }
end
function ImageSpec(t)
  return spec_of(t.width, t.height, t.colorMode, t.transparentColor)
end

-- Colour conversion (the active sprite's palette for indexed images) -----------
local function default_palette()
  local p = {}
  for i = 0, 255 do
    p[i] = { i, i, i, 255 }
  end
  p[0] = { 0, 0, 0, 0 }
  return p
end

local function current_palette()
  local s = fake.active_sprite
  return (s and rawget(s, "_").palette) or default_palette()
end

local function to_rgba(v, mode, palette, transparent)
  if mode == ColorMode.RGB then
    return v
  elseif mode == ColorMode.GRAYSCALE then
    local g, a = pc.grayaV(v), pc.grayaA(v)
    return pc.rgba(g, g, g, a)
  else
    if v == (transparent or 0) then
      return 0
    end
    local c = (palette or current_palette())[v] or { 0, 0, 0, 255 }
    return pc.rgba(c[1], c[2], c[3], c[4])
  end
end

local function from_rgba(v, mode, palette, transparent)
  if mode == ColorMode.RGB then
    return v
  elseif mode == ColorMode.GRAYSCALE then
    local r, g, b, a = pc.rgbaR(v), pc.rgbaG(v), pc.rgbaB(v), pc.rgbaA(v)
    return pc.graya((r * 2126 + g * 7152 + b * 722 + 5000) // 10000, a)
  else
    if pc.rgbaA(v) == 0 then
      return transparent or 0
    end
    local pal = palette or current_palette()
    local best, dist = transparent or 0, math.huge
    for i = 0, 255 do
      local c = pal[i]
      if c and i ~= (transparent or 0) then
        local d = (c[1] - pc.rgbaR(v)) ^ 2 + (c[2] - pc.rgbaG(v)) ^ 2 + (c[3] - pc.rgbaB(v)) ^ 2
        if d < dist then
          best, dist = i, d
        end
      end
    end
    return best
  end
end

-- Image -------------------------------------------------------------------------
local ImageMT
local function image_new(w, h, mode, transparent)
  local px = {}
  local fill = (mode == ColorMode.INDEXED) and (transparent or 0) or 0
  for i = 1, w * h do
    px[i] = fill
  end
  return new(ImageMT, { width = w, height = h, mode = mode or ColorMode.RGB,
    transparent = transparent or 0, px = px })
end

local function image_pixel(s, x, y)
  if x < 0 or y < 0 or x >= s.width or y >= s.height then
    return nil
  end
  return s.px[y * s.width + x + 1]
end

ImageMT = class("Image", {
  width = function(s) return s.width end,
  height = function(s) return s.height end,
  colorMode = function(s) return s.mode end,
  spec = function(s) return spec_of(s.width, s.height, s.mode, s.transparent) end,
  bounds = function(s) return Rectangle(0, 0, s.width, s.height) end,
  cel = function(s) return s.cel end,
}, {}, {
  getPixel = function(self, x, y)
    return image_pixel(rawget(self, "_"), x, y) or 0
  end,
  drawPixel = function(self, x, y, v)
    local s = rawget(self, "_")
    if x >= 0 and y >= 0 and x < s.width and y < s.height then
      s.px[y * s.width + x + 1] = v
    end
  end,
  clone = function(self)
    local s = rawget(self, "_")
    local c = image_new(s.width, s.height, s.mode, s.transparent)
    local cs = rawget(c, "_")
    for i = 1, #s.px do
      cs.px[i] = s.px[i]
    end
    return c
  end,
  clear = function(self)
    local s = rawget(self, "_")
    for i = 1, #s.px do
      s.px[i] = (s.mode == ColorMode.INDEXED) and s.transparent or 0
    end
  end,
  isEmpty = function(self)
    local s = rawget(self, "_")
    for i = 1, #s.px do
      local v = s.px[i]
      if s.mode == ColorMode.INDEXED then
        if v ~= s.transparent then return false end
      elseif s.mode == ColorMode.GRAYSCALE then
        if pc.grayaA(v) ~= 0 then return false end
      elseif pc.rgbaA(v) ~= 0 then
        return false
      end
    end
    return true
  end,
  -- Image:saveAs(filename) / saveAs{ filename, palette }: writes a PNG (RGBA
  -- here; an indexed image is drawn with the given palette, else the active sprite's).
  saveAs = function(self, t)
    local s = rawget(self, "_")
    local path = type(t) == "table" and t.filename or t
    local pal = type(t) == "table" and t.palette and t.palette._fake_palette or nil
    local bytes = {}
    for i = 1, s.width * s.height do
      local v = to_rgba(s.px[i], s.mode, pal, s.transparent)
      bytes[i] = string.char(pc.rgbaR(v), pc.rgbaG(v), pc.rgbaB(v), pc.rgbaA(v))
    end
    N.png_write(path, s.width, s.height, table.concat(bytes))
    log("Image:saveAs", path)
    return true
  end,
  isEqual = function(self, other)
    local a, b = rawget(self, "_"), rawget(other, "_")
    if a.width ~= b.width or a.height ~= b.height or a.mode ~= b.mode then
      return false
    end
    for i = 1, #a.px do
      if a.px[i] ~= b.px[i] then
        return false
      end
    end
    return true
  end,
  drawImage = function(self, src, pos)
    local d, s = rawget(self, "_"), rawget(src, "_")
    local ox, oy = pos and pos.x or 0, pos and pos.y or 0
    log("Image:drawImage", s.width .. "x" .. s.height, "mode", s.mode, "->", d.mode)
    for y = 0, s.height - 1 do
      for x = 0, s.width - 1 do
        local dx, dy = x + ox, y + oy
        if dx >= 0 and dy >= 0 and dx < d.width and dy < d.height then
          local rgba = to_rgba(s.px[y * s.width + x + 1], s.mode, nil, s.transparent)
          if pc.rgbaA(rgba) ~= 0 then
            d.px[dy * d.width + dx + 1] = from_rgba(rgba, d.mode, nil, d.transparent)
          end
        end
      end
    end
  end,
})
ImageMT.__eq = nil

function Image(a, b, c)
  if type(a) == "number" then
    return image_new(a, b, c or ColorMode.RGB)
  elseif is(a, ImageMT) then
    return a:clone()
  elseif type(a) == "table" and a.fromFile then
    local w, h, bytes = N.png_read(a.fromFile)
    if not w then
      log("Image{fromFile} failed", a.fromFile, h)
      return nil
    end
    local img = image_new(w, h, ColorMode.RGB)
    local px = rawget(img, "_").px
    for i = 1, w * h do
      local r, g, bl, al = bytes:byte(i * 4 - 3, i * 4)
      px[i] = pc.rgba(r, g, bl, al)
    end
    log("Image{fromFile}", a.fromFile)
    return img
  elseif type(a) == "table" and a.width then
    return image_new(a.width, a.height, a.colorMode or ColorMode.RGB, a.transparentColor)
  end
  error("fake Image(): unsupported arguments", 2)
end

-- Sprite structure and undo -----------------------------------------------------
local SpriteMT, LayerMT, FrameMT, CelMT, SliceMT, TagMT

local function deep(v)
  if type(v) ~= "table" or getmetatable(v) then
    return v
  end
  local t = {}
  for k, x in pairs(v) do
    t[k] = deep(x)
  end
  return t
end

local function snapshot(ss)
  local snap = { layers = {}, frames = {}, cels = {}, slices = {}, tags = {} }
  for i, l in ipairs(ss.layers) do
    local st = rawget(l, "_")
    snap.layers[i] = { l, st.name, st.data, deep(st.props), st.visible }
  end
  for i, f in ipairs(ss.frames) do
    snap.frames[i] = { f, rawget(f, "_").duration }
  end
  for i, c in ipairs(ss.cels) do
    local st = rawget(c, "_")
    snap.cels[i] = { c, st.layer, st.frame, st.image, st.x, st.y, deep(st.props), st.data }
  end
  for i, s in ipairs(ss.slices) do
    local st = rawget(s, "_")
    snap.slices[i] = { s, st.name, deep(st.keys), st.data, st.color }
  end
  for i, t in ipairs(ss.tags) do
    snap.tags[i] = { t, deep(rawget(t, "_")) }
  end
  return snap
end

local function restore(ss, snap)
  ss.layers, ss.frames, ss.cels, ss.slices, ss.tags = {}, {}, {}, {}, {}
  for i, e in ipairs(snap.layers) do
    local st = rawget(e[1], "_")
    st.name, st.data, st.props, st.visible = e[2], e[3], deep(e[4]), e[5]
    ss.layers[i] = e[1]
  end
  for i, e in ipairs(snap.frames) do
    rawget(e[1], "_").duration = e[2]
    ss.frames[i] = e[1]
  end
  for i, e in ipairs(snap.cels) do
    local st = rawget(e[1], "_")
    st.layer, st.frame, st.image, st.x, st.y, st.props, st.data = e[2], e[3], e[4], e[5], e[6], deep(e[7]), e[8]
    ss.cels[i] = e[1]
  end
  for i, e in ipairs(snap.slices) do
    local st = rawget(e[1], "_")
    st.name, st.keys, st.data, st.color = e[2], deep(e[3]), e[4], e[5]
    ss.slices[i] = e[1]
  end
  for i, e in ipairs(snap.tags) do
    local t = e[1]
    local keep = deep(e[2])
    for k, v in pairs(keep) do
      rawget(t, "_")[k] = v
    end
    ss.tags[i] = t
  end
end

-- Every undoable change goes through here: one undo step, unless a transaction is open.
local function change(ss, what, fn)
  if ss.txn == 0 then
    ss.undo[#ss.undo + 1] = { label = what, snap = snapshot(ss) }
    ss.redo = {}
  end
  log("change", what)
  return fn()
end

local function index_of(list, x)
  for i, v in ipairs(list) do
    if v == x then
      return i
    end
  end
  return nil
end

local function frame_number(f)
  local st = rawget(f, "_")
  return index_of(rawget(st.sprite, "_").frames, f)
end

local function to_frame(ss, f)
  if type(f) == "number" then
    return ss.frames[f]
  end
  return f
end

local function props_accessor(st)
  -- obj.properties: user properties (key ""); obj.properties(key): extension ones.
  st.props = st.props or {}
  local function bucket(key)
    st.props[key] = st.props[key] or {}
    return st.props[key]
  end
  return setmetatable({}, {
    __index = function(_, k) return bucket("")[k] end,
    __newindex = function(_, k, v) bucket("")[k] = v end,
    __call = function(_, key, values)
      if values then
        st.props[key] = deep(values)
      end
      return setmetatable({}, {
        __index = function(_, k) return bucket(key)[k] end,
        __newindex = function(_, k, v) bucket(key)[k] = v end,
      })
    end,
  })
end

LayerMT = class("Layer", {
  name = function(s) return s.name end,
  sprite = function(s) return s.sprite end,
  parent = function(s) return s.sprite end,
  stackIndex = function(s, self) return index_of(rawget(s.sprite, "_").layers, self) end,
  isImage = function() return true end,
  isGroup = function() return false end,
  isTilemap = function() return false end,
  isTransparent = function() return true end,
  isBackground = function() return false end,
  isReference = function() return false end,
  isVisible = function(s) return s.visible end,
  isEditable = function() return true end,
  opacity = function() return 255 end,
  blendMode = function() return BlendMode.NORMAL end,
  data = function(s) return s.data end,
  properties = function(s) return props_accessor(s) end,
  layers = function() return nil end,
  cels = function(s, self)
    local out = {}
    for _, c in ipairs(rawget(s.sprite, "_").cels) do
      if rawget(c, "_").layer == self then
        out[#out + 1] = c
      end
    end
    table.sort(out, function(a, b) return a.frameNumber < b.frameNumber end)
    return out
  end,
}, {
  name = function(s, v) change(rawget(s.sprite, "_"), "layer name", function() s.name = v end) end,
  data = function(s, v) change(rawget(s.sprite, "_"), "layer data", function() s.data = v end) end,
  isVisible = function(s, v) change(rawget(s.sprite, "_"), "layer visibility", function() s.visible = v end) end,
  stackIndex = function(s, v, self)
    local ss = rawget(s.sprite, "_")
    change(ss, "layer order", function()
      table.remove(ss.layers, index_of(ss.layers, self))
      local i = math.max(1, math.min(int(v), #ss.layers + 1))
      table.insert(ss.layers, i, self)
    end)
  end,
}, {
  cel = function(self, f)
    local ss = rawget(rawget(self, "_").sprite, "_")
    local fr = to_frame(ss, f)
    for _, c in ipairs(ss.cels) do
      local cs = rawget(c, "_")
      if cs.layer == self and cs.frame == fr then
        return c
      end
    end
    return nil
  end,
})

FrameMT = class("Frame", {
  frameNumber = function(_, self) return frame_number(self) end,
  duration = function(s) return s.duration end,
  sprite = function(s) return s.sprite end,
  previous = function(s, self)
    local n = frame_number(self)
    return n and rawget(s.sprite, "_").frames[n - 1]
  end,
  next = function(s, self)
    local n = frame_number(self)
    return n and rawget(s.sprite, "_").frames[n + 1]
  end,
}, {
  duration = function(s, v)
    change(rawget(s.sprite, "_"), "frame duration", function() s.duration = v end)
  end,
}, {})

CelMT = class("Cel", {
  layer = function(s) return s.layer end,
  frame = function(s) return s.frame end,
  frameNumber = function(s) return frame_number(s.frame) end,
  image = function(s) return s.image end,
  position = function(s) return Point(s.x, s.y) end,
  bounds = function(s) return Rectangle(s.x, s.y, s.image.width, s.image.height) end,
  sprite = function(s) return s.sprite end,
  opacity = function() return 255 end,
  data = function(s) return s.data or "" end,
  properties = function(s) return props_accessor(s) end,
}, {
  data = function(s, v) change(rawget(s.sprite, "_"), "cel data", function() s.data = v end) end,
  image = function(s, v) change(rawget(s.sprite, "_"), "cel image", function() s.image = v end) end,
  position = function(s, v) change(rawget(s.sprite, "_"), "cel position", function() s.x, s.y = v.x, v.y end) end,
}, {})

-- A slice keeps keys per 0-based frame; Lua sees and edits only the frame-0 key.
SliceMT = class("Slice", {
  name = function(s) return s.name end,
  bounds = function(s) return rect_copy(s.keys[0].bounds) end,
  pivot = function(s) local p = s.keys[0].pivot; return p and Point(p.x, p.y) or nil end,
  center = function(s) return rect_copy(s.keys[0].center) end,
  sprite = function(s) return s.sprite end,
  data = function(s) return s.data or "" end,
  color = function(s) return s.color end,
  properties = function(s) return props_accessor(s) end,
}, {
  name = function(s, v) change(rawget(s.sprite, "_"), "slice name", function() s.name = v end) end,
  bounds = function(s, v)
    change(rawget(s.sprite, "_"), "slice bounds", function() s.keys[0].bounds = rect_copy(v) end)
  end,
  pivot = function(s, v)
    change(rawget(s.sprite, "_"), "slice pivot", function() s.keys[0].pivot = v and { x = v.x, y = v.y } end)
  end,
  center = function(s, v)
    change(rawget(s.sprite, "_"), "slice center", function() s.keys[0].center = rect_copy(v) end)
  end,
  data = function(s, v) s.data = v end,
  color = function(s, v) s.color = v end,
}, {})

TagMT = class("Tag", {
  name = function(s) return s.name end,
  fromFrame = function(s) return s.from end,
  toFrame = function(s) return s.to end,
  frames = function(s) return frame_number(s.to) - frame_number(s.from) + 1 end,
  aniDir = function(s) return s.dir end,
  sprite = function(s) return s.sprite end,
}, {
  name = function(s, v) s.name = v end,
  aniDir = function(s, v) s.dir = v end,
}, {})

local function sprite_cels_sorted(ss)
  local out = {}
  for _, c in ipairs(ss.cels) do
    out[#out + 1] = c
  end
  table.sort(out, function(a, b)
    local la, lb = index_of(ss.layers, rawget(a, "_").layer), index_of(ss.layers, rawget(b, "_").layer)
    if la ~= lb then
      return la < lb
    end
    return frame_number(rawget(a, "_").frame) < frame_number(rawget(b, "_").frame)
  end)
  return out
end

local function new_layer(sprite, name)
  return new(LayerMT, { sprite = sprite, name = name, data = "", props = {}, visible = true })
end

local function new_frame(sprite, duration)
  return new(FrameMT, { sprite = sprite, duration = duration or 0.1 })
end

local function new_cel(sprite, layer, frame, image, x, y)
  local c = new(CelMT, { sprite = sprite, layer = layer, frame = frame, image = image, x = x or 0, y = y or 0 })
  return c
end

SpriteMT = class("Sprite", {
  width = function(s) return s.width end,
  height = function(s) return s.height end,
  colorMode = function(s) return s.mode end,
  spec = function(s) return spec_of(s.width, s.height, s.mode, 0) end,
  bounds = function(s) return Rectangle(0, 0, s.width, s.height) end,
  layers = function(s) local t = {}; for i, l in ipairs(s.layers) do t[i] = l end; return t end,
  frames = function(s) local t = {}; for i, f in ipairs(s.frames) do t[i] = f end; return t end,
  cels = function(s) return sprite_cels_sorted(s) end,
  slices = function(s) local t = {}; for i, x in ipairs(s.slices) do t[i] = x end; return t end,
  tags = function(s) local t = {}; for i, x in ipairs(s.tags) do t[i] = x end; return t end,
  filename = function(s) return s.filename end,
  selection = function(s) return s.selection end,
  transparentColor = function() return 0 end,
  properties = function(s) return props_accessor(s) end,
  data = function(s) return s.data or "" end,
  isModified = function(s) return #s.undo > 0 end,
  palettes = function(s) return { { _fake_palette = s.palette } } end,
}, {
  filename = function(s, v) s.filename = v end,
  data = function(s, v) s.data = v end,
}, {
  newLayer = function(self)
    local ss = rawget(self, "_")
    return change(ss, "new layer", function()
      local l = new_layer(self, "Layer " .. (#ss.layers + 1))
      ss.layers[#ss.layers + 1] = l
      fake.active_layer = l
      return l
    end)
  end,
  deleteLayer = function(self, layer)
    local ss = rawget(self, "_")
    if type(layer) == "string" then
      for _, l in ipairs(ss.layers) do
        if rawget(l, "_").name == layer then
          layer = l
          break
        end
      end
    end
    local i = index_of(ss.layers, layer)
    if not i then
      error("fake: deleteLayer: layer not in sprite", 2)
    end
    change(ss, "delete layer", function()
      table.remove(ss.layers, i)
      local keep = {}
      for _, c in ipairs(ss.cels) do
        if rawget(c, "_").layer ~= layer then
          keep[#keep + 1] = c
        end
      end
      ss.cels = keep
    end)
  end,
  newEmptyFrame = function(self, n)
    local ss = rawget(self, "_")
    n = int(n or (#ss.frames + 1))
    return change(ss, "new empty frame", function()
      local prev = ss.frames[math.min(n, #ss.frames)]
      local f = new_frame(self, prev and rawget(prev, "_").duration or 0.1)
      table.insert(ss.frames, math.min(n, #ss.frames + 1), f)
      return f
    end)
  end,
  newFrame = function(self, n)
    error("fake: Sprite:newFrame is not used by pixtween and not faked", 2)
  end,
  deleteFrame = function(self, f)
    local ss = rawget(self, "_")
    local fr = to_frame(ss, f)
    change(ss, "delete frame", function()
      table.remove(ss.frames, index_of(ss.frames, fr))
      local keep = {}
      for _, c in ipairs(ss.cels) do
        if rawget(c, "_").frame ~= fr then
          keep[#keep + 1] = c
        end
      end
      ss.cels = keep
    end)
  end,
  newCel = function(self, layer, f, image, pos)
    local ss = rawget(self, "_")
    local fr = to_frame(ss, f)
    if not fr then
      error("fake: newCel: no frame " .. tostring(f), 2)
    end
    if not index_of(ss.layers, layer) then
      error("fake: newCel: layer not in sprite", 2)
    end
    image = image or image_new(ss.width, ss.height, ss.mode)
    if image.colorMode ~= ss.mode then
      error("fake: newCel: image colour mode " .. image.colorMode .. " differs from the sprite's " .. ss.mode, 2)
    end
    return change(ss, "new cel", function()
      local keep = {}
      for _, c in ipairs(ss.cels) do
        local cs = rawget(c, "_")
        if not (cs.layer == layer and cs.frame == fr) then
          keep[#keep + 1] = c
        end
      end
      ss.cels = keep
      local c = new_cel(self, layer, fr, image, pos and pos.x or 0, pos and pos.y or 0)
      ss.cels[#ss.cels + 1] = c
      return c
    end)
  end,
  deleteCel = function(self, a, b)
    local ss = rawget(self, "_")
    local cel = a
    if b ~= nil then
      cel = a:cel(b)
    end
    local i = cel and index_of(ss.cels, cel)
    if not i then
      error("fake: deleteCel: no such cel", 2)
    end
    change(ss, "delete cel", function()
      table.remove(ss.cels, i)
    end)
  end,
  newSlice = function(self, rect)
    local ss = rawget(self, "_")
    return change(ss, "new slice", function()
      local s = new(SliceMT, { sprite = self, name = "Slice", keys = { [0] = { bounds = rect_copy(rect) or Rectangle(0, 0, ss.width, ss.height) } } })
      table.insert(ss.slices, 1, s) -- newest first, as the real editor lists them
      return s
    end)
  end,
  deleteSlice = function(self, slice)
    local ss = rawget(self, "_")
    change(ss, "delete slice", function()
      table.remove(ss.slices, index_of(ss.slices, slice))
    end)
  end,
  newTag = function(self, from, to)
    local ss = rawget(self, "_")
    return change(ss, "new tag", function()
      local t = new(TagMT, { sprite = self, name = "Tag", from = to_frame(ss, from), to = to_frame(ss, to), dir = AniDir.FORWARD })
      ss.tags[#ss.tags + 1] = t
      return t
    end)
  end,
  -- The fake cannot write .aseprite files: it writes what the sprite holds as
  -- JSON (format "fake-aseprite/1"), so a test can read back what was saved.
  saveAs = function(self, path)
    fake.save_sprite(self, path)
    rawget(self, "_").filename = path
    rawget(self, "_").undo_saved = #rawget(self, "_").undo
  end,
  saveCopyAs = function(self, path)
    fake.save_sprite(self, path)
  end,
  close = function(self)
    local i = index_of(fake.sprites, self)
    if i then
      table.remove(fake.sprites, i)
    end
    rawget(self, "_").closed = true
    if fake.active_sprite == self then
      fake.active_sprite = fake.sprites[#fake.sprites]
    end
    log("Sprite:close")
  end,
})

local SelectionMT = class("Selection", {
  bounds = function(s) return rect_copy(s.rect) or Rectangle(0, 0, 0, 0) end,
  isEmpty = function(s) return s.rect == nil or s.rect.width <= 0 or s.rect.height <= 0 end,
}, {}, {
  select = function(self, r) rawget(self, "_").rect = rect_copy(r) end,
  deselect = function(self) rawget(self, "_").rect = nil end,
})

function Sprite(a, b, c)
  local w, h, mode
  if type(a) == "number" then
    w, h, mode = a, b, c or ColorMode.RGB
  elseif type(a) == "table" and a.width then
    w, h, mode = a.width, a.height, a.colorMode or ColorMode.RGB
  else
    error("fake Sprite(): unsupported arguments", 2)
  end
  local st = { width = w, height = h, mode = mode, layers = {}, frames = {}, cels = {}, slices = {}, tags = {},
    undo = {}, redo = {}, txn = 0, filename = "", palette = default_palette() }
  local s = new(SpriteMT, st)
  st.selection = new(SelectionMT, {})
  local l = new_layer(s, "Layer 1")
  local f = new_frame(s, 0.1)
  st.layers[1], st.frames[1] = l, f
  st.cels[1] = new_cel(s, l, f, image_new(w, h, mode), 0, 0)
  fake.sprites[#fake.sprites + 1] = s
  fake.active_sprite, fake.active_layer, fake.active_frame = s, l, f
  log("Sprite", w, h, mode)
  return s
end
fake.sprites = {}

-- Test hooks: what the UI can do but Lua cannot ---------------------------------
--- A slice key on a 0-based frame (what the editor records with "Prefer slice keyframes").
function fake.set_slice_key(slice, frame0, rect, pivot)
  rawget(slice, "_").keys[frame0] = { bounds = rect_copy(rect), pivot = pivot and { x = pivot.x, y = pivot.y } }
end
--- The palette of an indexed sprite: list of {r,g,b,a}, index 0 first.
function fake.set_palette(sprite, colors)
  local p = {}
  for i, c in ipairs(colors) do
    p[i - 1] = c
  end
  rawget(sprite, "_").palette = p
end
function fake.undo_depth(sprite)
  return #rawget(sprite, "_").undo
end
function fake.undo_labels(sprite)
  local t = {}
  for i, u in ipairs(rawget(sprite, "_").undo) do
    t[i] = u.label
  end
  return t
end

--- What Sprite:saveAs writes: the sprite as JSON (layers bottom first, cels with pixels).
function fake.save_sprite(sprite, path)
  local ss = rawget(sprite, "_")
  if type(path) ~= "string" or path == "" then
    error("fake Sprite:saveAs: no file name", 3)
  end
  local doc = { format = "fake-aseprite/1", width = ss.width, height = ss.height, colorMode = ss.mode,
    frames = {}, layers = {}, slices = {} }
  for i, f in ipairs(ss.frames) do
    doc.frames[i] = rawget(f, "_").duration
  end
  for i, l in ipairs(ss.layers) do
    local ls = rawget(l, "_")
    local ext = ls.props and ls.props["pixtween/pixtween"]
    local entry = { name = ls.name, tween_of = ext and ext.tween_of or nil, cel_count = 0, cels = {} }
    for _, c in ipairs(sprite_cels_sorted(ss)) do
      local cs = rawget(c, "_")
      if cs.layer == l then
        local im = rawget(cs.image, "_")
        local px = {}
        for k = 1, #im.px do
          px[k] = im.px[k]
        end
        entry.cel_count = entry.cel_count + 1
        entry.cels[entry.cel_count] = { frame = frame_number(cs.frame), x = cs.x, y = cs.y, w = im.width,
          h = im.height, px = px }
      end
    end
    doc.layers[i] = entry
  end
  for i, sl in ipairs(ss.slices) do
    doc.slices[i] = rawget(sl, "_").name
  end
  local f, err = io.open(path, "wb")
  if not f then
    error("fake Sprite:saveAs: cannot write " .. path .. ": " .. tostring(err), 3)
  end
  f:write(N.json_encode(doc))
  f:close()
  fake.saved[#fake.saved + 1] = path
  log("Sprite:saveAs", path)
end
fake.saved = {}

-- os.exit ends Aseprite (the real one works in batch mode). Here it ends the
-- script only: fake.run_script returns the exit code, nothing after it runs.
local ExitMT = { __tostring = function(e) return "os.exit(" .. tostring(e.code) .. ")" end }
os.exit = function(code)
  if code == nil or code == true then
    code = 0
  elseif code == false then
    code = 1
  end
  fake.exit_code = code
  log("os.exit", code)
  error(setmetatable({ code = code }, ExitMT), 0)
end

--- Runs a script as `aseprite -b ... --script path` does (app.params already
--- set); returns its exit code: 0 when it ends normally, else os.exit's code.
function fake.run_script(path)
  local ok, err = pcall(dofile, path)
  if ok then
    return 0
  end
  if type(err) == "table" and getmetatable(err) == ExitMT then
    return err.code
  end
  error(err, 0)
end

-- app.transaction / undo / redo ------------------------------------------------
local function active_state()
  local s = fake.active_sprite
  if not s then
    error("fake: no active sprite", 3)
  end
  return rawget(s, "_")
end

local function transaction(label, fn)
  if type(label) == "function" then
    label, fn = "Script", label
  end
  local ss = active_state()
  local outer = ss.txn == 0
  local snap
  if outer then
    snap = snapshot(ss)
  end
  ss.txn = ss.txn + 1
  log("transaction begin", label)
  local ok, err = pcall(fn)
  ss.txn = ss.txn - 1
  if not ok then
    if outer then
      restore(ss, snap)
    end
    log("transaction rolled back", label)
    error(err, 0)
  end
  if outer then
    ss.undo[#ss.undo + 1] = { label = label, snap = snap }
    ss.redo = {}
  end
  log("transaction end", label)
  fake.transactions = (fake.transactions or 0) + 1
end

local function undo()
  local ss = active_state()
  local u = table.remove(ss.undo)
  if u then
    ss.redo[#ss.redo + 1] = { label = u.label, snap = snapshot(ss) }
    restore(ss, u.snap)
    log("undo", u.label)
  end
end

local function redo()
  local ss = active_state()
  local r = table.remove(ss.redo)
  if r then
    ss.undo[#ss.undo + 1] = { label = r.label, snap = snapshot(ss) }
    restore(ss, r.snap)
    log("redo", r.label)
  end
end

-- app.fs ----------------------------------------------------------------------
local fs = { pathSeparator = "/" }
function fs.joinPath(...)
  local parts = {}
  for _, p in ipairs({ ... }) do
    if p ~= "" then
      parts[#parts + 1] = p
    end
  end
  local s = table.concat(parts, "/")
  return (s:gsub("//+", "/"))
end
function fs.fileName(p) return p:match("([^/\\]*)$") end
function fs.filePath(p) return p:match("^(.*)[/\\][^/\\]*$") or "" end
function fs.fileExtension(p) return fs.fileName(p):match("%.([^.]*)$") or "" end
function fs.fileTitle(p) local n = fs.fileName(p); return n:match("^(.*)%.[^.]*$") or n end
function fs.filePathAndTitle(p) return fs.joinPath(fs.filePath(p), fs.fileTitle(p)) end
function fs.normalizePath(p) return (p:gsub("//+", "/")) end
function fs.isFile(p) return N.is_file(p) end
function fs.isDirectory(p) return N.is_dir(p) end
function fs.listFiles(p) return N.list_dir(p) end
function fs.makeDirectory(p) return N.mkdirs(p) end
function fs.makeAllDirectories(p) return N.mkdirs(p) end
function fs.removeDirectory(p) return N.rmdir(p) end
function fs.fileSize(p) local f = io.open(p, "rb"); if not f then return 0 end; local n = f:seek("end"); f:close(); return n end
fs.tempPath = os.getenv("TMPDIR") or "/tmp"
fs.userConfigPath = (os.getenv("HOME") or "/tmp") .. "/.config/aseprite"
fs.userDocsPath = os.getenv("HOME") or "/tmp"

-- ExportSpriteSheet, as the real one writes it (HORIZONTAL, JSON_ARRAY) ------------
local function layer_by_name(ss, name)
  for _, l in ipairs(ss.layers) do
    if rawget(l, "_").name == name then
      return l
    end
  end
  return nil
end

local function render_frame(ss, layers, fr)
  local w, h = ss.width, ss.height
  local out = {}
  for i = 1, w * h do
    out[i] = 0
  end
  for _, layer in ipairs(layers) do
    for _, c in ipairs(ss.cels) do
      local cs = rawget(c, "_")
      if cs.layer == layer and cs.frame == fr then
        local im = rawget(cs.image, "_")
        for y = 0, im.height - 1 do
          for x = 0, im.width - 1 do
            local dx, dy = x + cs.x, y + cs.y
            if dx >= 0 and dy >= 0 and dx < w and dy < h then
              local v = to_rgba(im.px[y * im.width + x + 1], im.mode, ss.palette, im.transparent)
              if pc.rgbaA(v) ~= 0 then
                out[dy * w + dx + 1] = v
              end
            end
          end
        end
      end
    end
  end
  return out
end

local function rect_json(r)
  return string.format('{ "x": %d, "y": %d, "w": %d, "h": %d }', r.x, r.y, r.width, r.height)
end
local function rect_json_tight(r)
  return string.format('{"x": %d, "y": %d, "w": %d, "h": %d }', r.x, r.y, r.width, r.height)
end
local DIRECTIONS = { [0] = "forward", "reverse", "pingpong", "pingpong_reverse" }

local function export_sprite_sheet(p)
  log("ExportSpriteSheet", "layer=" .. tostring(p.layer), "type=" .. tostring(p.type),
    "dataFormat=" .. tostring(p.dataFormat), "listSlices=" .. tostring(p.listSlices))
  if p.type == nil then
    error("fake ExportSpriteSheet: always pass `type` (the default depends on the last export)", 2)
  end
  if p.type ~= SpriteSheetType.HORIZONTAL or p.dataFormat ~= SpriteSheetDataFormat.JSON_ARRAY then
    error("fake ExportSpriteSheet: only HORIZONTAL + JSON_ARRAY are faked", 2)
  end
  if p.ui ~= false then
    error("fake ExportSpriteSheet: pass ui=false (no dialog in batch)", 2)
  end
  local ss = active_state()
  local layers = {}
  if p.layer and p.layer ~= "" then
    local l = layer_by_name(ss, p.layer)
    if not l then
      error("fake ExportSpriteSheet: no layer " .. p.layer, 2)
    end
    layers = { l }
  else
    for _, l in ipairs(ss.layers) do
      if rawget(l, "_").visible then
        layers[#layers + 1] = l
      end
    end
  end
  local w, h, n = ss.width, ss.height, #ss.frames
  local fmt = p.filenameFormat or "{title} {frame}.{extension}"
  local lines = { '{ "frames": [' }
  local frames_json = {}
  for i, fr in ipairs(ss.frames) do
    local name = fmt:gsub("{frame}", tostring(i - 1)):gsub("{title}", "Sprite"):gsub("{extension}", "aseprite")
      :gsub("{layer}", p.layer or "")
    frames_json[#frames_json + 1] = table.concat({
      "   {",
      string.format('    "filename": "%s",', name),
      string.format('    "frame": { "x": %d, "y": 0, "w": %d, "h": %d },', (i - 1) * w, w, h),
      '    "rotated": false,',
      '    "trimmed": false,',
      string.format('    "spriteSourceSize": { "x": 0, "y": 0, "w": %d, "h": %d },', w, h),
      string.format('    "sourceSize": { "w": %d, "h": %d },', w, h),
      string.format('    "duration": %d', int(rawget(fr, "_").duration * 1000)),
      "   }",
    }, "\n")
  end
  lines[#lines + 1] = table.concat(frames_json, ",\n")
  lines[#lines + 1] = " ],"
  lines[#lines + 1] = ' "meta": {'
  local meta = {
    '  "app": "http://www.aseprite.org/"',
    '  "version": "' .. fake.version .. '"',
  }
  if p.textureFilename and p.textureFilename ~= "" then
    meta[#meta + 1] = '  "image": "' .. fs.fileName(p.textureFilename) .. '"'
  end
  meta[#meta + 1] = '  "format": "' .. (ss.mode == ColorMode.INDEXED and "I8" or "RGBA8888") .. '"'
  meta[#meta + 1] = string.format('  "size": { "w": %d, "h": %d }', w * n, h)
  meta[#meta + 1] = '  "scale": "1"'
  if p.listTags then
    local tags = {}
    for _, t in ipairs(ss.tags) do
      local ts = rawget(t, "_")
      tags[#tags + 1] = string.format('   { "name": "%s", "from": %d, "to": %d, "direction": "%s", "color": "#000000ff" }',
        ts.name, frame_number(ts.from) - 1, frame_number(ts.to) - 1, DIRECTIONS[ts.dir] or "forward")
    end
    meta[#meta + 1] = '  "frameTags": [\n' .. (#tags > 0 and (table.concat(tags, ",\n") .. "\n") or "") .. "  ]"
  end
  if p.listLayers then
    local ls = {}
    for _, l in ipairs(layers) do
      ls[#ls + 1] = '   { "name": "' .. rawget(l, "_").name .. '", "opacity": 255, "blendMode": "normal" }'
    end
    meta[#meta + 1] = '  "layers": [\n' .. (#ls > 0 and (table.concat(ls, ",\n") .. "\n") or "") .. "  ]"
  end
  if p.listSlices then
    local sl = {}
    for _, s in ipairs(ss.slices) do
      local st = rawget(s, "_")
      local frames = {}
      for f in pairs(st.keys) do
        frames[#frames + 1] = f
      end
      table.sort(frames)
      local keys = {}
      for _, f in ipairs(frames) do
        local k = st.keys[f]
        local txt = string.format('{ "frame": %d, "bounds": %s', f, rect_json_tight(k.bounds))
        if k.center then
          txt = txt .. ', "center": ' .. rect_json_tight(k.center)
        end
        if k.pivot then
          txt = txt .. string.format(', "pivot": {"x": %d, "y": %d }', k.pivot.x, k.pivot.y)
        end
        keys[#keys + 1] = txt .. " }"
      end
      sl[#sl + 1] = string.format('   { "name": "%s", "keys": [%s] }', st.name, table.concat(keys, ", "))
    end
    meta[#meta + 1] = '  "slices": [\n' .. (#sl > 0 and (table.concat(sl, ",\n") .. "\n") or "") .. "  ]"
  end
  lines[#lines + 1] = table.concat(meta, ",\n")
  lines[#lines + 1] = " }"
  lines[#lines + 1] = "}"
  local text = table.concat(lines, "\n") .. "\n"
  if p.textureFilename and p.textureFilename ~= "" then
    local bytes = {}
    local rendered = {}
    for i, fr in ipairs(ss.frames) do
      rendered[i] = render_frame(ss, layers, fr)
    end
    for y = 0, h - 1 do
      for i = 1, n do
        local px = rendered[i]
        for x = 0, w - 1 do
          local v = px[y * w + x + 1]
          bytes[#bytes + 1] = string.char(pc.rgbaR(v), pc.rgbaG(v), pc.rgbaB(v), pc.rgbaA(v))
        end
      end
    end
    N.png_write(p.textureFilename, w * n, h, table.concat(bytes))
  end
  if p.dataFilename and p.dataFilename ~= "" then
    local f = assert(io.open(p.dataFilename, "wb"))
    f:write(text)
    f:close()
  end
end

-- Dialog and Timer: nil / inert in batch; scriptable when fake.ui is on -------------
local DialogMT = {}
DialogMT.__index = function(d, k)
  if k == "data" then
    local t = {}
    for id, w in pairs(rawget(d, "_widgets")) do
      t[id] = w.value
    end
    return t
  end
  return DialogMT[k]
end
local function widget(kind, value_key)
  return function(self, t)
    t = t or {}
    local w = { kind = kind, t = t, value = t[value_key] }
    if kind == "button" or kind == "check" then
      w.value = t.selected or false
    end
    if t.id then
      rawget(self, "_widgets")[t.id] = w
    end
    local order = rawget(self, "_order")
    order[#order + 1] = w
    return self
  end
end
DialogMT.label = widget("label", "text")
DialogMT.entry = widget("entry", "text")
DialogMT.number = widget("number", "text")
DialogMT.combobox = widget("combobox", "option")
DialogMT.button = widget("button", "text")
DialogMT.check = widget("check", "selected")
DialogMT.separator = function(self) return self end
DialogMT.newrow = function(self) return self end
function DialogMT:modify(t)
  local w = rawget(self, "_widgets")[t.id]
  if w then
    for k, v in pairs(t) do
      w.t[k] = v
    end
    if t.text ~= nil and (w.kind == "label" or w.kind == "entry") then
      w.value = t.text
    end
  end
  return self
end
function DialogMT:show(t)
  rawset(self, "_shown", true)
  rawset(self, "_wait", not (t and t.wait == false))
  log("Dialog:show", rawget(self, "_title"))
  return self
end
function DialogMT:close()
  rawset(self, "_shown", false)
  local onclose = rawget(self, "_onclose")
  if onclose then
    onclose()
  end
  return self
end
--- Test helper: what the user would do.
function DialogMT:set(id, v)
  rawget(self, "_widgets")[id].value = v
end
function DialogMT:press(id)
  local w = rawget(self, "_widgets")[id]
  assert(w, "fake Dialog: no widget " .. tostring(id))
  if w.t.onclick then
    w.t.onclick()
  else
    w.value = true
    self:close()
  end
end
function DialogMT:text(id)
  local w = rawget(self, "_widgets")[id]
  return w and (w.t.text or w.value)
end

function Dialog(t)
  if not app.isUIAvailable then
    return nil
  end
  local title = type(t) == "string" and t or (type(t) == "table" and t.title) or ""
  local d = setmetatable({ _widgets = {}, _order = {}, _title = title,
    _onclose = type(t) == "table" and t.onclose or nil }, DialogMT)
  fake.dialogs[#fake.dialogs + 1] = d
  return d
end

local TimerMT = {}
TimerMT.__index = TimerMT
function TimerMT:start() self.isRunning = true end
function TimerMT:stop() self.isRunning = false end
function Timer(t)
  local timer = setmetatable({ interval = t.interval, ontick = t.ontick, isRunning = false }, TimerMT)
  fake.timers[#fake.timers + 1] = timer
  return timer
end
--- Test helper: one tick of every running timer (no event loop runs them in batch).
function fake.tick()
  for _, t in ipairs(fake.timers) do
    if t.isRunning then
      t.ontick()
    end
  end
end
function fake.running_timers()
  local n = 0
  for _, t in ipairs(fake.timers) do
    if t.isRunning then
      n = n + 1
    end
  end
  return n
end

-- app.range: the timeline selection (set by tests with fake.select_layers) ------------
-- As documented: when nothing is selected, isEmpty is true and `layers` holds
-- just the active layer (and `frames` the active frame). fake.range_type sets
-- the kind of a non-empty range (RangeType.LAYERS by default).
fake.selected_layers = nil
function fake.select_layers(layers)
  fake.selected_layers = layers
end
function fake.range()
  local sel = fake.selected_layers
  local empty = sel == nil or #sel == 0
  local layers = {}
  if empty then
    layers = { fake.active_layer }
  else
    for i, l in ipairs(sel) do
      layers[i] = l
    end
  end
  return {
    isEmpty = empty,
    type = empty and 0 or (fake.range_type or 1), -- RangeType.EMPTY / LAYERS (or what a test sets)
    sprite = fake.active_sprite,
    layers = layers,
    frames = { fake.active_frame },
  }
end
RangeType = { EMPTY = 0, LAYERS = 1, FRAMES = 2, CELS = 4 }

-- app ----------------------------------------------------------------------------
local command = setmetatable({}, {
  __index = function(_, name)
    if name == "ExportSpriteSheet" then
      return export_sprite_sheet
    end
    local c = fake.commands[name]
    if c then
      return function()
        log("command", name)
        c.onclick() -- the real editor passes no parameters to a plugin's onclick
      end
    end
    error("fake app.command." .. tostring(name) .. " is not faked", 2)
  end,
})

fake.version = "1.x--dev"
app = setmetatable({
  isUIAvailable = false,
  params = {},
  pixelColor = pc,
  fs = fs,
  command = command,
  transaction = transaction,
  undo = undo,
  redo = redo,
  apiVersion = 30,
  version = fake.version,
  os = { name = "Linux", linux = true, windows = false, macos = false },
  events = { on = function() end, off = function() end },
  refresh = function() end,
  alert = function(t)
    local text = type(t) == "table" and t.text or t
    if type(text) == "table" then
      text = table.concat(text, "\n")
    end
    fake.alerts[#fake.alerts + 1] = tostring(text)
    log("alert", text)
    return fake.alert_answer or 1
  end,
}, {
  __index = function(_, k)
    if k == "sprite" or k == "activeSprite" then
      return fake.active_sprite
    elseif k == "layer" or k == "activeLayer" then
      return fake.active_layer
    elseif k == "frame" or k == "activeFrame" then
      return fake.active_frame
    elseif k == "cel" or k == "activeCel" then
      return fake.active_layer and fake.active_layer:cel(fake.active_frame)
    elseif k == "sprites" then
      local t = {}
      for i, s in ipairs(fake.sprites) do
        t[i] = s
      end
      return t
    elseif k == "editor" then
      return fake.editor
    elseif k == "range" then
      return fake.range()
    end
    return nil
  end,
  __newindex = function(_, k, v)
    if k == "sprite" or k == "activeSprite" then
      fake.active_sprite = v
    elseif k == "layer" or k == "activeLayer" then
      fake.active_layer = v
    elseif k == "frame" or k == "activeFrame" then
      if type(v) == "number" then
        v = rawget(fake.active_sprite, "_").frames[v]
      end
      fake.active_frame = v
    else
      error("fake app." .. tostring(k) .. " cannot be set", 2)
    end
  end,
})

json = { decode = N.json_decode, encode = N.json_encode }

-- Aseprite opens Lua's debug library (a script can find its own file with
-- debug.getinfo(1, "S").source, "@/path/script.lua"); mlua's safe mode does not.
if debug == nil and N.getinfo then
  debug = { getinfo = N.getinfo }
end

-- Extensions: load like the editor does (init at start, exit at the end) ---------
function fake.load_extension(dir, preferences)
  local plugin = {
    name = "pixtween",
    displayName = "pixtween",
    path = dir,
    preferences = preferences or {},
  }
  function plugin:newCommand(t)
    assert(type(t.id) == "string" and type(t.onclick) == "function", "newCommand needs id and onclick")
    assert(not fake.commands[t.id], "duplicate command id " .. t.id)
    fake.commands[t.id] = t
    log("newCommand", t.id, t.group, t.title)
  end
  function plugin:newMenuGroup(t) log("newMenuGroup", t.id, t.group) end
  function plugin:newMenuSeparator(t) log("newMenuSeparator", t.group) end
  dofile(dir .. "/extension.lua")
  init(plugin)
  fake.plugin = plugin
  return plugin
end

function fake.unload_extension()
  exit(fake.plugin)
end

return fake
