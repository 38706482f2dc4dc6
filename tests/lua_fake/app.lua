-- A fake Aseprite for tests: the subset of the documented Lua API
-- (https://www.aseprite.org/api/) that the pixtween extension and the
-- conformance transcripts in ../shared/aseprite/transcripts/ use.
--
-- It is held to the real editor by those transcripts (same printed output),
-- by ../shared/notes/aseprite-facts.md and by the real sheet exports (same
-- JSON). Where neither pins a behaviour the fake refuses loudly ("not faked",
-- "not pinned") rather than guess. What it copies from the real build:
-- - API objects (sprites, layers, frames, cels, slices, tags, images, palettes,
--   app.range) are userdata made afresh on every access (07): `==` compares
--   what they stand for, `rawequal` and table keys do not; a Frame stands for
--   a frame number; a cel replaced by newCel is dead.
-- - json.decode returns userdata for every value (06, 15); json.encode writes
--   as json11 does, `{}` as `[]`, and refuses mixed or sparse tables (09).
-- - os.exit and os.tmpname raise "unsupported function" (06); os.rename and
--   os.remove answer as Aseprite's replacements do (16); math.tointeger and
--   ("%d"):format floor floats (13); print("") writes nothing (13).
-- - Group layers (11), indexed images and "the palette last changed" (12),
--   RangeType values and app.range (08), frames, durations and saving (14).
-- - In GUI mode (app.isUIAvailable = true) every call the real editor guards
--   asks for permission per Lua file and per mode (security.cpp): answers
--   come from `fake.on_permission(prompt)`; every prompt shown is recorded in
--   `fake.prompts`. Batch mode never asks.
--
-- Internally every object is a plain state table; `wrap(state)` makes the
-- userdata handed to scripts (native `N.proxy`), `S(obj)` reads it back.
--
-- Native helpers come from the Rust test as the global `__native`
-- (tests/lua_fake/native.rs). Everything the fake did is appended to `fake.log`.

local N = __native
local fake = { log = {}, out = {}, alerts = {}, timers = {}, dialogs = {}, commands = {}, prompts = {},
  permissions = {}, errors = {} }
_G.fake = fake

local FAKE_SOURCE = "@tests/lua_fake/app.lua"

local function log(...)
  local t = table.pack(...)
  for i = 1, t.n do
    t[i] = tostring(t[i])
  end
  fake.log[#fake.log + 1] = table.concat(t, " ", 1, t.n)
end

-- print collects what a script prints (tab-separated, like Lua's print); a
-- print with nothing to print writes no line at all (13).
print = function(...)
  local t = table.pack(...)
  for i = 1, t.n do
    t[i] = tostring(t[i])
  end
  local line = table.concat(t, "\t", 1, t.n)
  if line ~= "" then
    fake.out[#fake.out + 1] = line
  end
end

-- Numbers: Aseprite's Lua is built with LUA_FLOORN2I=F2Ifloor (13). -----------
local orig_tointeger, orig_format = math.tointeger, string.format
math.tointeger = function(x)
  if math.type(x) == "float" then
    if x ~= x or x == math.huge or x == -math.huge then
      return nil
    end
    return orig_tointeger(math.floor(x))
  end
  return orig_tointeger(x)
end
string.format = function(fmt, ...)
  local args = table.pack(...)
  if type(fmt) == "string" then
    local i = 0
    for spec in fmt:gmatch("%%[-+ #0]*%d*%.?%d*(%a?%%?)") do
      if spec ~= "%" then
        i = i + 1
        local v = args[i]
        if spec:match("^[dioxXc]$") and math.type(v) == "float" and v == v
          and v ~= math.huge and v ~= -math.huge then
          args[i] = math.floor(v)
        end
      end
    end
  end
  return orig_format(fmt, table.unpack(args, 1, args.n))
end

-- Permissions (security.cpp): per Lua file making the call and per mode. ------
local MODE_BIT = { execute = 1, write = 2, read = 4 }
local FULL_TRUST = 31

--- The Lua file that made the guarded call: the first Lua function on the
--- stack outside this fake (the real editor reads the caller's source).
local function calling_script()
  for level = 1, 60 do
    local info = N.getinfo(level, "S")
    if not info then
      return ""
    end
    local src = info.source or ""
    if info.what ~= "C" and src ~= FAKE_SOURCE and src:sub(1, 1) ~= "=" then
      return (src:gsub("^@", ""))
    end
  end
  return ""
end

--- Asks the user (fake.on_permission) unless batch mode or already remembered.
--- Answers: "allow" (this call only), "always" ("Don't show this again":
--- this mode for this file), "trust" ("Give full trust"), "deny".
local function ask_access(path, mode)
  if not rawget(app, "isUIAvailable") then
    return true
  end
  local script = calling_script()
  local have = fake.permissions[script] or 0
  local bit = MODE_BIT[mode]
  if have & bit == bit then
    return true
  end
  local prompt = { script = script, mode = mode, path = path }
  fake.prompts[#fake.prompts + 1] = prompt
  log("permission prompt", mode, script, path)
  local answer = fake.on_permission and fake.on_permission(prompt) or "allow"
  if answer == "always" then
    fake.permissions[script] = have | bit
    return true
  elseif answer == "trust" then
    fake.permissions[script] = have | FULL_TRUST
    return true
  elseif answer == "allow" then
    return true
  elseif answer == "deny" then
    return false
  end
  error("fake.on_permission answered " .. tostring(answer) .. " (allow, always, trust or deny)", 0)
end

-- os and io as Aseprite replaces them ------------------------------------------
local function unsupported(name)
  return function()
    error("unsupported function '" .. name .. "'", 2)
  end
end
os.exit = unsupported("exit")
os.tmpname = unsupported("tmpname")

local orig_open, orig_lines, orig_remove, orig_rename = io.open, io.lines, os.remove, os.rename
local orig_execute, orig_popen = os.execute, io.popen
local ENOENT, EACCES, EIO = 2, 13, 5
local STRERROR = { [ENOENT] = "No such file or directory", [EACCES] = "Permission denied",
  [EIO] = "Input/output error" }
local function file_fail(errno, name)
  if name == "" then
    return nil, STRERROR[errno], errno
  end
  return nil, name .. ": " .. STRERROR[errno], errno
end

io.open = function(path, mode)
  local abs = N.abs_path(path)
  local m = (type(mode) == "string" and mode:find("w")) and "write" or "read"
  if not ask_access(abs, m) then
    error("the script doesn't have access to file '" .. abs .. "'", 0)
  end
  return orig_open(path, mode)
end
io.lines = function(path, ...)
  if type(path) == "string" then
    local abs = N.abs_path(path)
    if not ask_access(abs, "read") then
      error("the script doesn't have access to file '" .. abs .. "'", 0)
    end
  end
  return orig_lines(path, ...)
end
os.execute = function(cmd)
  if cmd ~= nil and not ask_access(cmd, "execute") then
    error("the script doesn't have access to execute the command: '" .. tostring(cmd) .. "'", 0)
  end
  return orig_execute(cmd)
end
io.popen = function(cmd, mode)
  if not ask_access(cmd, "execute") then
    error("the script doesn't have access to execute the command: '" .. tostring(cmd) .. "'", 0)
  end
  return orig_popen(cmd, mode)
end
-- os.remove removes files and empty folders; a failure is EIO (16).
os.remove = function(path)
  if not N.exists(path) then
    return file_fail(ENOENT, "")
  end
  local abs = N.abs_path(path)
  if not ask_access(abs, "write") then
    return file_fail(EACCES, abs)
  end
  if N.is_dir(path) then
    if N.remove_dir(path) then
      return true
    end
    return file_fail(EIO, abs)
  end
  if orig_remove(path) then
    return true
  end
  return file_fail(EIO, abs)
end
-- os.rename asks to write the source, and the destination when it exists (16).
os.rename = function(from, to)
  if not N.exists(from) then
    return file_fail(ENOENT, "")
  end
  local src, dst = N.abs_path(from), N.abs_path(to)
  if not ask_access(src, "write") then
    return file_fail(EACCES, src)
  end
  if N.exists(to) and not ask_access(dst, "write") then
    return file_fail(EACCES, dst)
  end
  if orig_rename(from, to) then
    return true
  end
  return file_fail(EIO, src)
end

-- next() refuses userdata (decoded JSON among them) by itself; the table
-- library reads a userdata through its __index and __len, as in the real
-- editor (table.concat of a decoded array works, 15).

-- Objects: state tables inside, fresh userdata outside -------------------------
local function S(obj)
  return N.state(obj)
end

local function wrap(st)
  if st == nil then
    return nil
  end
  return N.proxy(st, st.cls)
end

local function wrap_list(list)
  local t = {}
  for i, st in ipairs(list) do
    t[i] = wrap(st)
  end
  return t
end

--- A class: getters(state, self), setters(state, value, self), methods(self, ...).
local function class(name, getters, setters, methods, extra)
  local cls = { name = name }
  cls.index = function(st, k, _)
    if st.dead then
      error(name .. " no longer exists (replaced or deleted)", 2)
    end
    local g = getters[k]
    if g then
      return g(st)
    end
    return methods[k]
  end
  cls.newindex = function(st, k, v, _)
    if st.dead then
      error(name .. " no longer exists (replaced or deleted)", 2)
    end
    local s = setters[k]
    if not s then
      error(name .. "." .. tostring(k) .. " cannot be set", 2)
    end
    s(st, v)
  end
  for k, v in pairs(extra or {}) do
    cls[k] = v
  end
  return cls
end

local function is(obj, cls)
  return N.class(obj) == cls
end

-- A number as the real editor's lua_tointeger takes it: floats floor (13;
-- math.tointeger is wrapped above to do so).
local int = math.tointeger

local function index_of(list, x)
  for i, v in ipairs(list) do
    if rawequal(v, x) then
      return i
    end
  end
  return nil
end

-- Constants -----------------------------------------------------------------
ColorMode = { RGB = 0, GRAYSCALE = 1, GRAY = 1, INDEXED = 2, TILEMAP = 4 }
SpriteSheetType = { HORIZONTAL = 1, VERTICAL = 2, ROWS = 3, COLUMNS = 4, PACKED = 5 }
SpriteSheetDataFormat = { JSON_HASH = 0, JSON_ARRAY = 1 }
BlendMode = { NORMAL = 0 }
AniDir = { FORWARD = 0, REVERSE = 1, PING_PONG = 2, PING_PONG_REVERSE = 3 }
RangeType = { EMPTY = 0, CELS = 1, FRAMES = 2, LAYERS = 4 } -- 08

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

-- Point, Rectangle, Size, ImageSpec, Color (value types) ------------------------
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

local ColorMT = { __name = "Color" }
ColorMT.__index = function(c, k)
  if k == "r" then return rawget(c, "red") end
  if k == "g" then return rawget(c, "green") end
  if k == "b" then return rawget(c, "blue") end
  if k == "a" then return rawget(c, "alpha") end
  if k == "rgbaPixel" then return pc.rgba(c.red, c.green, c.blue, c.alpha) end
  return nil
end
ColorMT.__eq = function(a, b)
  return a.red == b.red and a.green == b.green and a.blue == b.blue and a.alpha == b.alpha
end
function Color(r, g, b, a)
  if type(r) == "table" then
    local t = r
    return setmetatable({ red = t.r or t.red or 0, green = t.g or t.green or 0, blue = t.b or t.blue or 0,
      alpha = t.a or t.alpha or 255 }, ColorMT)
  elseif type(r) == "number" and g == nil then
    return setmetatable({ red = pc.rgbaR(r), green = pc.rgbaG(r), blue = pc.rgbaB(r), alpha = pc.rgbaA(r) }, ColorMT)
  end
  return setmetatable({ red = r or 0, green = g or 0, blue = b or 0, alpha = a or 255 }, ColorMT)
end

-- Palettes: a sprite's palette is { n = count, [0] = {r,g,b,a}, ... } ----------------
local function default_palette()
  local p = { n = 256 }
  for i = 0, 255 do
    p[i] = { i, i, i, 255 }
  end
  p[0] = { 0, 0, 0, 0 }
  return p
end

-- RGB -> indexed (and back) maps through the palette *last changed* by a
-- script, not the sprite's (12): loading a sprite does not change it.
fake.current_palette = default_palette()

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
    local c = (palette or fake.current_palette)[v] or { 0, 0, 0, 255 }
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
    local pal = palette or fake.current_palette
    local best, dist = transparent or 0, math.huge
    for i = 0, (pal.n or 256) - 1 do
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

local PaletteC = class("Palette", {}, {}, {
  resize = function(self, n)
    local p = S(self).sprite.palette
    for i = p.n, n - 1 do
      p[i] = { 0, 0, 0, 255 }
    end
    for i = n, p.n - 1 do
      p[i] = nil
    end
    p.n = n
    fake.current_palette = p
  end,
  setColor = function(self, i, c)
    local p = S(self).sprite.palette
    if type(c) == "number" then
      c = Color(c)
    end
    p[i] = { c.red, c.green, c.blue, c.alpha }
    fake.current_palette = p
  end,
  getColor = function(self, i)
    local c = S(self).sprite.palette[i]
    if not c then
      error("index out of bounds", 2)
    end
    return Color(c[1], c[2], c[3], c[4])
  end,
}, {
  len = function(st) return st.sprite.palette.n end,
  eq = function(a, b) return rawequal(a.sprite, b.sprite) end,
})

-- Image -------------------------------------------------------------------------
local ImageC

--- An image state; `transparent` is its mask colour (an indexed image's
--- transparent index, from the spec it was made with).
local function image_state(w, h, mode, fill, transparent)
  local px = {}
  for i = 1, w * h do
    px[i] = fill or 0
  end
  return { cls = ImageC, width = w, height = h, mode = mode or ColorMode.RGB, px = px, transparent = transparent or 0 }
end

local function image_copy(s)
  local c = image_state(s.width, s.height, s.mode, 0, s.transparent)
  for i = 1, #s.px do
    c.px[i] = s.px[i]
  end
  return c
end

local function image_pixel(s, x, y)
  if x < 0 or y < 0 or x >= s.width or y >= s.height then
    return nil
  end
  return s.px[y * s.width + x + 1]
end

--- Writes an image state as PNG: RGBA, or 8-bit indexed with `pal`.
local function write_png(path, s, pal, transparent)
  if s.mode == ColorMode.INDEXED then
    local idx, colors = {}, {}
    for i = 1, s.width * s.height do
      idx[i] = string.char(s.px[i] & 255)
    end
    pal = pal or fake.current_palette
    for i = 0, (pal.n or 256) - 1 do
      local c = pal[i] or { 0, 0, 0, 255 }
      local a = (i == (transparent or 0)) and 0 or c[4]
      colors[#colors + 1] = string.char(c[1], c[2], c[3], a)
    end
    N.png_write_indexed(path, s.width, s.height, table.concat(idx), table.concat(colors))
  else
    local bytes = {}
    for i = 1, s.width * s.height do
      local v = to_rgba(s.px[i], s.mode, pal, transparent)
      bytes[i] = string.char(pc.rgbaR(v), pc.rgbaG(v), pc.rgbaB(v), pc.rgbaA(v))
    end
    N.png_write(path, s.width, s.height, table.concat(bytes))
  end
end

ImageC = class("Image", {
  width = function(s) return s.width end,
  height = function(s) return s.height end,
  colorMode = function(s) return s.mode end,
  spec = function(s) return spec_of(s.width, s.height, s.mode, s.transparent) end,
  bounds = function(s) return Rectangle(0, 0, s.width, s.height) end,
  cel = function(s) return wrap(s.cel) end,
}, {}, {
  getPixel = function(self, x, y)
    return image_pixel(S(self), x, y) or 0
  end,
  drawPixel = function(self, x, y, v)
    local s = S(self)
    if x >= 0 and y >= 0 and x < s.width and y < s.height then
      s.px[y * s.width + x + 1] = v
    end
  end,
  putPixel = function(self, x, y, v)
    local s = S(self)
    if x >= 0 and y >= 0 and x < s.width and y < s.height then
      s.px[y * s.width + x + 1] = v
    end
  end,
  clone = function(self)
    return wrap(image_copy(S(self)))
  end,
  clear = function(self, v)
    local s = S(self)
    for i = 1, #s.px do
      s.px[i] = v or s.transparent
    end
  end,
  isEmpty = function(self)
    local s = S(self)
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
  -- Image:saveAs(filename) / saveAs{ filename, palette }: a PNG, indexed for
  -- an indexed image (with the given palette, else the current one).
  saveAs = function(self, t)
    local s = S(self)
    local path = type(t) == "table" and t.filename or t
    local pal = type(t) == "table" and t.palette and S(t.palette).sprite.palette or nil
    local abs = N.abs_path(path)
    if not ask_access(abs, "write") then
      error("script doesn't have access to write file " .. abs, 0)
    end
    write_png(path, s, pal, s.transparent)
    log("Image:saveAs", path)
    return true
  end,
  isEqual = function(self, other)
    local a, b = S(self), S(other)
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
  -- Indexed onto indexed copies indices; across modes colours map through
  -- the current palette (12).
  drawImage = function(self, src, pos)
    local d, s = S(self), S(src)
    local ox, oy = pos and pos.x or 0, pos and pos.y or 0
    log("Image:drawImage", s.width .. "x" .. s.height, "mode", s.mode, "->", d.mode)
    for y = 0, s.height - 1 do
      for x = 0, s.width - 1 do
        local dx, dy = x + ox, y + oy
        if dx >= 0 and dy >= 0 and dx < d.width and dy < d.height then
          local v = s.px[y * s.width + x + 1]
          if s.mode == d.mode then
            local empty = (s.mode == ColorMode.INDEXED and v == s.transparent)
              or (s.mode == ColorMode.RGB and pc.rgbaA(v) == 0)
              or (s.mode == ColorMode.GRAYSCALE and pc.grayaA(v) == 0)
            if not empty then
              d.px[dy * d.width + dx + 1] = v
            end
          else
            local rgba = to_rgba(v, s.mode, nil, s.transparent)
            if pc.rgbaA(rgba) ~= 0 then
              d.px[dy * d.width + dx + 1] = from_rgba(rgba, d.mode, nil, d.transparent)
            end
          end
        end
      end
    end
  end,
}, {
  eq = function(a, b) return rawequal(a, b) end,
})

local function load_image(path)
  local abs = N.abs_path(path)
  if not ask_access(abs, "read") then
    error("script doesn't have access to open file " .. abs, 0)
  end
  if not N.is_file(path) then
    print(('File not found: "%s"'):format(path))
    return nil
  end
  local w, h, bytes, idx = N.png_read(path)
  if not w then
    log("Image{fromFile} failed", path, h)
    return nil
  end
  local st
  if idx then
    st = image_state(w, h, ColorMode.INDEXED)
    for i = 1, w * h do
      st.px[i] = idx:byte(i)
    end
  else
    st = image_state(w, h, ColorMode.RGB)
    for i = 1, w * h do
      local r, g, bl, al = bytes:byte(i * 4 - 3, i * 4)
      st.px[i] = pc.rgba(r, g, bl, al)
    end
  end
  log("Image{fromFile}", path)
  return wrap(st)
end

function Image(a, b, c)
  if type(a) == "number" then
    -- Image(w, h, mode) starts at 0 (index 0 for indexed images, 12)
    return wrap(image_state(a, b, c or ColorMode.RGB, 0))
  elseif is(a, ImageC) then
    return wrap(image_copy(S(a)))
  elseif type(a) == "table" and a.fromFile then
    return load_image(a.fromFile)
  elseif type(a) == "table" and a.width then
    -- Image(spec) is cleared to the spec's transparent colour
    local t = a.transparentColor or 0
    return wrap(image_state(a.width, a.height, a.colorMode or ColorMode.RGB, t, t))
  end
  error("fake Image(): unsupported arguments", 2)
end

-- Sprite structure and undo -----------------------------------------------------
-- A sprite state `ss` holds `layers` (its root layers, bottom first; a group
-- layer state holds its own `layers`), `frames` (frame records { duration }),
-- `cels`, `slices` (newest first, as the real editor lists them), `tags`.
local SpriteC, LayerC, FrameC, CelC, SliceC, TagC, SelectionC, RangeC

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

--- Every layer of the tree, depth first, a group before what it holds.
local function all_layers(ss)
  local out = {}
  local function walk(list)
    for _, l in ipairs(list) do
      out[#out + 1] = l
      if l.group then
        walk(l.layers)
      end
    end
  end
  walk(ss.layers)
  return out
end

local function container(l)
  return l.parent and l.parent.layers or l.sprite.layers
end

local function snapshot(ss)
  local snap = { root = {}, layers = {}, frames = {}, cels = {}, slices = {}, tags = {} }
  for i, l in ipairs(ss.layers) do
    snap.root[i] = l
  end
  for i, l in ipairs(all_layers(ss)) do
    local kids
    if l.group then
      kids = {}
      for k, x in ipairs(l.layers) do
        kids[k] = x
      end
    end
    snap.layers[i] = { l, l.name, l.data, deep(l.props), l.visible, l.parent, kids }
  end
  for i, f in ipairs(ss.frames) do
    snap.frames[i] = { f, f.duration }
  end
  for i, c in ipairs(ss.cels) do
    snap.cels[i] = { c, c.layer, c.frame, c.image, c.x, c.y, deep(c.props), c.data }
  end
  for i, s in ipairs(ss.slices) do
    snap.slices[i] = { s, s.name, deep(s.keys), s.data, s.color }
  end
  for i, t in ipairs(ss.tags) do
    snap.tags[i] = { t, t.name, t.from, t.to, t.dir }
  end
  return snap
end

local function restore(ss, snap)
  for _, c in ipairs(ss.cels) do
    c.dead = true
  end
  ss.layers, ss.frames, ss.cels, ss.slices, ss.tags = {}, {}, {}, {}, {}
  for i, l in ipairs(snap.root) do
    ss.layers[i] = l
  end
  for _, e in ipairs(snap.layers) do
    local l = e[1]
    l.name, l.data, l.props, l.visible, l.parent = e[2], e[3], deep(e[4]), e[5], e[6]
    if e[7] then
      l.layers = {}
      for k, x in ipairs(e[7]) do
        l.layers[k] = x
      end
    end
  end
  for i, e in ipairs(snap.frames) do
    e[1].duration = e[2]
    ss.frames[i] = e[1]
  end
  for i, e in ipairs(snap.cels) do
    local c = e[1]
    c.layer, c.frame, c.image, c.x, c.y, c.props, c.data = e[2], e[3], e[4], e[5], e[6], deep(e[7]), e[8]
    c.dead = nil
    ss.cels[i] = c
  end
  for i, e in ipairs(snap.slices) do
    local s = e[1]
    s.name, s.keys, s.data, s.color = e[2], deep(e[3]), e[4], e[5]
    ss.slices[i] = s
  end
  for i, e in ipairs(snap.tags) do
    local t = e[1]
    t.name, t.from, t.to, t.dir = e[2], e[3], e[4], e[5]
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

local function frame_number(fr)
  return index_of(fr.sprite.frames, fr)
end

--- A frame record from a frame number or a Frame object.
local function to_frame(ss, f)
  if type(f) == "number" then
    return ss.frames[math.tointeger(f) or -1]
  end
  local st = S(f)
  if st and st.cls == FrameC then
    return ss.frames[st.n]
  end
  return nil
end

--- A Frame object stands for a frame number of a sprite (07).
local function wrap_frame(fr)
  if fr == nil then
    return nil
  end
  local n = frame_number(fr)
  return n and N.proxy({ cls = FrameC, sprite = fr.sprite, n = n }, FrameC) or nil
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

local function layer_visible(l)
  while l do
    if not l.visible then
      return false
    end
    l = l.parent
  end
  return true
end

local function cels_of_layer(l)
  local out = {}
  for _, c in ipairs(l.sprite.cels) do
    if c.layer == l then
      out[#out + 1] = c
    end
  end
  table.sort(out, function(a, b) return frame_number(a.frame) < frame_number(b.frame) end)
  return out
end

LayerC = class("Layer", {
  name = function(s) return s.name end,
  sprite = function(s) return wrap(s.sprite) end,
  parent = function(s) return wrap(s.parent or s.sprite) end,
  stackIndex = function(s) return index_of(container(s), s) end,
  isImage = function(s) return not s.group end,
  isGroup = function(s) return s.group == true end,
  isTilemap = function() return false end,
  isTransparent = function() return true end,
  isBackground = function() return false end,
  isReference = function() return false end,
  isVisible = function(s) return s.visible end,
  isEditable = function() return true end,
  isExpanded = function() return true end,
  opacity = function(s) return (not s.group) and 255 or nil end,
  blendMode = function(s) return (not s.group) and BlendMode.NORMAL or nil end,
  data = function(s) return s.data end,
  color = function() return Color(0, 0, 0, 0) end,
  properties = function(s) return props_accessor(s) end,
  layers = function(s) return s.group and wrap_list(s.layers) or nil end,
  cels = function(s) return wrap_list(cels_of_layer(s)) end,
}, {
  name = function(s, v) change(s.sprite, "layer name", function() s.name = v end) end,
  data = function(s, v) change(s.sprite, "layer data", function() s.data = v end) end,
  isVisible = function(s, v) change(s.sprite, "layer visibility", function() s.visible = v end) end,
  stackIndex = function(s, v)
    change(s.sprite, "layer order", function()
      local list = container(s)
      table.remove(list, index_of(list, s))
      local i = math.max(1, math.min(int(v), #list + 1))
      table.insert(list, i, s)
    end)
  end,
  -- layer.parent = group or sprite: the layer goes on top of its new parent (11).
  parent = function(s, v)
    local p = S(v)
    if not p or not (p.cls == SpriteC or (p.cls == LayerC and p.group)) then
      error("fake: Layer.parent must be a group layer or the sprite", 3)
    end
    local target = p.cls == SpriteC and nil or p
    change(s.sprite, "layer parent", function()
      local list = container(s)
      table.remove(list, index_of(list, s))
      s.parent = target
      local to = container(s)
      to[#to + 1] = s
    end)
  end,
}, {
  cel = function(self, f)
    local s = S(self)
    local fr = to_frame(s.sprite, f)
    for _, c in ipairs(s.sprite.cels) do
      if c.layer == s and c.frame == fr then
        return wrap(c)
      end
    end
    return nil
  end,
}, {
  eq = function(a, b) return rawequal(a, b) end,
})

FrameC = class("Frame", {
  frameNumber = function(s) return s.n end,
  duration = function(s) local fr = s.sprite.frames[s.n]; return fr and fr.duration end,
  sprite = function(s) return wrap(s.sprite) end,
  previous = function(s) return wrap_frame(s.sprite.frames[s.n - 1]) end,
  next = function(s) return wrap_frame(s.sprite.frames[s.n + 1]) end,
}, {
  -- Durations are whole milliseconds, 1 to 65535 (14).
  duration = function(s, v)
    local fr = s.sprite.frames[s.n]
    if not fr then
      error("fake: frame " .. tostring(s.n) .. " does not exist", 3)
    end
    local ms = math.max(1, math.min(65535, math.tointeger(math.floor(v * 1000)) or 1))
    change(s.sprite, "frame duration", function() fr.duration = ms / 1000 end)
  end,
}, {}, {
  eq = function(a, b) return rawequal(a.sprite, b.sprite) and a.n == b.n end,
})

CelC = class("Cel", {
  layer = function(s) return wrap(s.layer) end,
  frame = function(s) return wrap_frame(s.frame) end,
  frameNumber = function(s) return frame_number(s.frame) end,
  image = function(s) return wrap(s.image) end,
  position = function(s) return Point(s.x, s.y) end,
  bounds = function(s) return Rectangle(s.x, s.y, s.image.width, s.image.height) end,
  sprite = function(s) return wrap(s.sprite) end,
  opacity = function() return 255 end,
  data = function(s) return s.data or "" end,
  properties = function(s) return props_accessor(s) end,
}, {
  data = function(s, v) change(s.sprite, "cel data", function() s.data = v end) end,
  image = function(s, v)
    local copy = image_copy(S(v))
    copy.cel = s
    change(s.sprite, "cel image", function() s.image = copy end)
  end,
  position = function(s, v) change(s.sprite, "cel position", function() s.x, s.y = v.x, v.y end) end,
}, {}, {
  eq = function(a, b) return rawequal(a, b) end,
})

-- A slice keeps keys per 0-based frame; Lua sees and edits only the frame-0 key.
SliceC = class("Slice", {
  name = function(s) return s.name end,
  bounds = function(s) return rect_copy(s.keys[0].bounds) end,
  pivot = function(s) local p = s.keys[0].pivot; return p and Point(p.x, p.y) or nil end,
  center = function(s) return rect_copy(s.keys[0].center) end,
  sprite = function(s) return wrap(s.sprite) end,
  data = function(s) return s.data or "" end,
  color = function(s) return s.color end,
  properties = function(s) return props_accessor(s) end,
}, {
  name = function(s, v) change(s.sprite, "slice name", function() s.name = v end) end,
  bounds = function(s, v)
    change(s.sprite, "slice bounds", function() s.keys[0].bounds = rect_copy(v) end)
  end,
  pivot = function(s, v)
    change(s.sprite, "slice pivot", function() s.keys[0].pivot = v and { x = v.x, y = v.y } end)
  end,
  center = function(s, v)
    change(s.sprite, "slice center", function() s.keys[0].center = rect_copy(v) end)
  end,
  data = function(s, v) s.data = v end,
  color = function(s, v) s.color = v end,
}, {}, {
  eq = function(a, b) return rawequal(a, b) end,
})

TagC = class("Tag", {
  name = function(s) return s.name end,
  fromFrame = function(s) return wrap_frame(s.from) end,
  toFrame = function(s) return wrap_frame(s.to) end,
  frames = function(s) return frame_number(s.to) - frame_number(s.from) + 1 end,
  aniDir = function(s) return s.dir end,
  sprite = function(s) return wrap(s.sprite) end,
}, {
  name = function(s, v) s.name = v end,
  aniDir = function(s, v) s.dir = v end,
}, {}, {
  eq = function(a, b) return rawequal(a, b) end,
})

--- The sprite's cels, by layer (tree order) then frame.
local function sprite_cels_sorted(ss)
  local order = {}
  for i, l in ipairs(all_layers(ss)) do
    order[l] = i
  end
  local out = {}
  for _, c in ipairs(ss.cels) do
    out[#out + 1] = c
  end
  table.sort(out, function(a, b)
    local la, lb = order[a.layer] or 0, order[b.layer] or 0
    if la ~= lb then
      return la < lb
    end
    return frame_number(a.frame) < frame_number(b.frame)
  end)
  return out
end

local layer_serial = 0
local function new_layer(ss, name, group)
  layer_serial = layer_serial + 1
  return { cls = LayerC, sprite = ss, name = name, data = "", props = {}, visible = true, group = group or nil,
    layers = group and {} or nil, serial = layer_serial }
end

local function new_frame(ss, duration)
  return { sprite = ss, duration = duration or 0.1 }
end

local function new_cel(ss, layer, frame, image, x, y)
  local c = { cls = CelC, sprite = ss, layer = layer, frame = frame, image = image, x = x or 0, y = y or 0 }
  image.cel = c
  return c
end

local function find_layer(ss, layer)
  local st = type(layer) == "string" and nil or S(layer)
  for _, l in ipairs(all_layers(ss)) do
    if (st and l == st) or (type(layer) == "string" and l.name == layer) then
      return l
    end
  end
  return nil
end

local function is_modified(s)
  return #s.undo ~= (s.undo_saved or 0)
end

local function save_as(self, path, copy)
  local ss = S(self)
  if type(path) ~= "string" or path == "" then
    error("bad argument #1 to 'saveAs' (string expected)", 3)
  end
  local abs = N.abs_path(path)
  if not ask_access(abs, "write") then
    error("script doesn't have access to write file " .. abs, 0)
  end
  local ext = (path:match("%.([^./\\]*)$") or ""):lower()
  if not (ext == "aseprite" or ext == "ase" or ext == "png" or ext == "gif") then
    error("fake Sprite:saveAs: saving as ." .. ext .. " is not faked", 3)
  end
  fake.save_sprite(ss, path)
  if not copy then
    ss.filename = abs
    ss.undo_saved = #ss.undo
  end
  return true
end

SpriteC = class("Sprite", {
  width = function(s) return s.width end,
  height = function(s) return s.height end,
  colorMode = function(s) return s.mode end,
  spec = function(s) return spec_of(s.width, s.height, s.mode, s.transparent) end,
  bounds = function(s) return Rectangle(0, 0, s.width, s.height) end,
  layers = function(s) return wrap_list(s.layers) end,
  frames = function(s)
    local t = {}
    for i, f in ipairs(s.frames) do
      t[i] = wrap_frame(f)
    end
    return t
  end,
  cels = function(s) return wrap_list(sprite_cels_sorted(s)) end,
  slices = function(s) return wrap_list(s.slices) end,
  tags = function(s) return wrap_list(s.tags) end,
  filename = function(s) return s.filename end,
  selection = function(s) return wrap(s.selection) end,
  transparentColor = function(s) return s.transparent end,
  properties = function(s) return props_accessor(s) end,
  data = function(s) return s.data or "" end,
  isModified = function(s) return is_modified(s) end,
  palettes = function(s) return { N.proxy({ cls = PaletteC, sprite = s }, PaletteC) } end,
}, {
  filename = function(s, v) s.filename = v end,
  data = function(s, v) s.data = v end,
  transparentColor = function(s, v) s.transparent = v end,
}, {
  newLayer = function(self)
    local ss = S(self)
    return change(ss, "new layer", function()
      local l = new_layer(ss, "Layer " .. (#all_layers(ss) + 1))
      ss.layers[#ss.layers + 1] = l
      fake.active_layer = l
      return wrap(l)
    end)
  end,
  newGroup = function(self)
    local ss = S(self)
    return change(ss, "new group", function()
      local l = new_layer(ss, "Group", true)
      ss.layers[#ss.layers + 1] = l
      fake.active_layer = l
      return wrap(l)
    end)
  end,
  deleteLayer = function(self, layer)
    local ss = S(self)
    local l = find_layer(ss, layer)
    if not l then
      error("fake: deleteLayer: layer not in sprite", 2)
    end
    change(ss, "delete layer", function()
      local gone = {}
      local function mark(x)
        gone[x] = true
        if x.group then
          for _, y in ipairs(x.layers) do
            mark(y)
          end
        end
      end
      mark(l)
      local list = container(l)
      table.remove(list, index_of(list, l))
      local keep = {}
      for _, c in ipairs(ss.cels) do
        if gone[c.layer] then
          c.dead = true
        else
          keep[#keep + 1] = c
        end
      end
      ss.cels = keep
      if fake.active_layer and gone[fake.active_layer] then
        fake.active_layer = ss.layers[#ss.layers]
      end
    end)
  end,
  -- The new frame becomes the active frame (14).
  newEmptyFrame = function(self, n)
    local ss = S(self)
    n = int(n or (#ss.frames + 1))
    return change(ss, "new empty frame", function()
      local prev = ss.frames[math.min(n, #ss.frames)]
      local f = new_frame(ss, prev and prev.duration or 0.1)
      table.insert(ss.frames, math.min(n, #ss.frames + 1), f)
      fake.active_frame = f
      return wrap_frame(f)
    end)
  end,
  newFrame = function()
    error("fake: Sprite:newFrame is not used by pixtween and not faked", 2)
  end,
  deleteFrame = function(self, f)
    local ss = S(self)
    local fr = to_frame(ss, f)
    change(ss, "delete frame", function()
      table.remove(ss.frames, index_of(ss.frames, fr))
      local keep = {}
      for _, c in ipairs(ss.cels) do
        if c.frame ~= fr then
          keep[#keep + 1] = c
        else
          c.dead = true
        end
      end
      ss.cels = keep
      if fake.active_frame == fr then
        fake.active_frame = ss.frames[math.min(#ss.frames, 1)]
      end
    end)
  end,
  -- newCel copies the image; a cel it replaces is dead (07, 14).
  newCel = function(self, layer, f, image, pos)
    local ss = S(self)
    local fr = to_frame(ss, f)
    if not fr then
      error("fake: newCel: no frame " .. tostring(f), 2)
    end
    local l = S(layer)
    if not l or not find_layer(ss, layer) then
      error("fake: newCel: layer not in sprite", 2)
    end
    if l.group then
      error("fake: newCel: a group layer has no cels", 2)
    end
    local img = image and image_copy(S(image)) or image_state(ss.width, ss.height, ss.mode, ss.transparent, ss.transparent)
    if img.mode ~= ss.mode then
      error("fake: newCel: image colour mode " .. img.mode .. " differs from the sprite's " .. ss.mode, 2)
    end
    return change(ss, "new cel", function()
      local keep = {}
      for _, c in ipairs(ss.cels) do
        if c.layer == l and c.frame == fr then
          c.dead = true
        else
          keep[#keep + 1] = c
        end
      end
      ss.cels = keep
      local c = new_cel(ss, l, fr, img, pos and pos.x or 0, pos and pos.y or 0)
      ss.cels[#ss.cels + 1] = c
      return wrap(c)
    end)
  end,
  deleteCel = function(self, a, b)
    local ss = S(self)
    local cel = S(a)
    if b ~= nil then
      cel = S(a:cel(b))
    end
    local i = cel and index_of(ss.cels, cel)
    if not i then
      error("fake: deleteCel: no such cel", 2)
    end
    change(ss, "delete cel", function()
      table.remove(ss.cels, i)
      cel.dead = true
    end)
  end,
  newSlice = function(self, rect)
    local ss = S(self)
    return change(ss, "new slice", function()
      local s = { cls = SliceC, sprite = ss, name = "Slice",
        keys = { [0] = { bounds = rect_copy(rect) or Rectangle(0, 0, ss.width, ss.height) } } }
      table.insert(ss.slices, 1, s) -- newest first, as the real editor lists them
      return wrap(s)
    end)
  end,
  deleteSlice = function(self, slice)
    local ss = S(self)
    change(ss, "delete slice", function()
      table.remove(ss.slices, index_of(ss.slices, S(slice)))
    end)
  end,
  newTag = function(self, from, to)
    local ss = S(self)
    return change(ss, "new tag", function()
      local t = { cls = TagC, sprite = ss, name = "Tag", from = to_frame(ss, from), to = to_frame(ss, to),
        dir = AniDir.FORWARD }
      ss.tags[#ss.tags + 1] = t
      return wrap(t)
    end)
  end,
  saveAs = function(self, path) return save_as(self, path, false) end,
  saveCopyAs = function(self, path) return save_as(self, path, true) end,
  close = function(self)
    local ss = S(self)
    local i = index_of(fake.sprites, ss)
    if i then
      table.remove(fake.sprites, i)
    end
    ss.closed = true
    if fake.active_sprite == ss then
      fake.active_sprite = fake.sprites[#fake.sprites]
    end
    log("Sprite:close")
  end,
}, {
  eq = function(a, b) return rawequal(a, b) end,
})

SelectionC = class("Selection", {
  bounds = function(s) return rect_copy(s.rect) or Rectangle(0, 0, 0, 0) end,
  isEmpty = function(s) return s.rect == nil or s.rect.width <= 0 or s.rect.height <= 0 end,
}, {}, {
  select = function(self, r) S(self).rect = rect_copy(r) end,
  deselect = function(self) S(self).rect = nil end,
}, {
  eq = function(a, b) return rawequal(a, b) end,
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
  local ss = { cls = SpriteC, width = w, height = h, mode = mode, layers = {}, frames = {}, cels = {},
    slices = {}, tags = {}, undo = {}, redo = {}, txn = 0, filename = "", palette = default_palette(),
    transparent = 0, undo_saved = 0 }
  ss.selection = { cls = SelectionC }
  local l = new_layer(ss, "Layer 1")
  local f = new_frame(ss, 0.1)
  ss.layers[1], ss.frames[1] = l, f
  ss.cels[1] = new_cel(ss, l, f, image_state(w, h, mode, 0, 0), 0, 0)
  fake.sprites[#fake.sprites + 1] = ss
  fake.active_sprite, fake.active_layer, fake.active_frame = ss, l, f
  log("Sprite", w, h, mode)
  return wrap(ss)
end
fake.sprites = {}

-- Test hooks: what the UI (or opening a file) can do but Lua cannot ------------
--- A slice key on a 0-based frame (what the editor records with "Prefer slice keyframes").
function fake.set_slice_key(slice, frame0, rect, pivot)
  S(slice).keys[frame0] = { bounds = rect_copy(rect), pivot = pivot and { x = pivot.x, y = pivot.y } }
end
--- The palette of a sprite as a file loads it: list of {r,g,b,a}, index 0
--- first. Like opening a file, it does not change the current palette (12).
function fake.set_palette(sprite, colors)
  local p = { n = #colors }
  for i, c in ipairs(colors) do
    p[i - 1] = { c[1], c[2], c[3], c[4] or 255 }
  end
  S(sprite).palette = p
end
function fake.undo_depth(sprite)
  return #S(sprite).undo
end
function fake.undo_labels(sprite)
  local t = {}
  for i, u in ipairs(S(sprite).undo) do
    t[i] = u.label
  end
  return t
end

--- One frame of the sprite flattened (visible image layers, or `layers`):
--- RGBA values, or indices for an indexed sprite.
local function render_frame(ss, layers, fr)
  local w, h = ss.width, ss.height
  local indexed = ss.mode == ColorMode.INDEXED
  local out = {}
  for i = 1, w * h do
    out[i] = indexed and ss.transparent or 0
  end
  for _, layer in ipairs(layers) do
    for _, c in ipairs(ss.cels) do
      if c.layer == layer and c.frame == fr then
        local im = c.image
        for y = 0, im.height - 1 do
          for x = 0, im.width - 1 do
            local dx, dy = x + c.x, y + c.y
            if dx >= 0 and dy >= 0 and dx < w and dy < h then
              local v = im.px[y * im.width + x + 1]
              if indexed then
                if v ~= ss.transparent then
                  out[dy * w + dx + 1] = v
                end
              else
                v = to_rgba(v, im.mode, ss.palette, im.transparent)
                if pc.rgbaA(v) ~= 0 then
                  out[dy * w + dx + 1] = v
                end
              end
            end
          end
        end
      end
    end
  end
  return out
end

local function visible_image_layers(ss)
  local out = {}
  for _, l in ipairs(all_layers(ss)) do
    if not l.group and layer_visible(l) then
      out[#out + 1] = l
    end
  end
  return out
end

--- What Sprite:saveAs writes (and, for any other name, what a test hook
--- snapshots). `.aseprite`/`.ase`: the sprite as JSON (format
--- "fake-aseprite/1", layers bottom first with their cels' pixels), so a test
--- can read back what was saved. `.png`: one PNG per frame, `X1.png … XN.png`
--- for several frames and no `X.png` (14). `.gif`: an animated GIF. Missing
--- folders are made (14).
function fake.save_sprite(sprite, path)
  local ss = S(sprite) or sprite
  local dir = path:match("^(.*)[/\\][^/\\]*$")
  if dir and dir ~= "" then
    N.mkdirs(dir)
  end
  local ext = (path:match("%.([^./\\]*)$") or ""):lower()
  if ext == "png" then
    local layers = visible_image_layers(ss)
    local title = path:sub(1, #path - 4)
    for i, fr in ipairs(ss.frames) do
      local px = render_frame(ss, layers, fr)
      local st = { width = ss.width, height = ss.height, mode = ss.mode, px = px, transparent = ss.transparent }
      local file = #ss.frames == 1 and path or (title .. i .. ".png")
      write_png(file, st, ss.palette, ss.transparent)
    end
  elseif ext == "gif" then
    local layers = visible_image_layers(ss)
    local frames, delays = {}, {}
    for i, fr in ipairs(ss.frames) do
      local px = render_frame(ss, layers, fr)
      local bytes = {}
      for k = 1, #px do
        local v = ss.mode == ColorMode.INDEXED and to_rgba(px[k], ColorMode.INDEXED, ss.palette, ss.transparent)
          or px[k]
        bytes[k] = string.char(pc.rgbaR(v), pc.rgbaG(v), pc.rgbaB(v), pc.rgbaA(v))
      end
      frames[i] = table.concat(bytes)
      delays[i] = math.floor(fr.duration * 1000 + 0.5)
    end
    N.gif_write(path, ss.width, ss.height, frames, delays)
  else
    local doc = { format = "fake-aseprite/1", width = ss.width, height = ss.height, colorMode = ss.mode,
      frames = {}, layers = {}, slices = {} }
    for i, f in ipairs(ss.frames) do
      doc.frames[i] = f.duration
    end
    for i, l in ipairs(all_layers(ss)) do
      local ext_props = l.props and l.props["pixtween/pixtween"]
      local entry = { name = l.name, group = l.parent and l.parent.name or nil, is_group = l.group or nil,
        tween_of = ext_props and ext_props.tween_of or nil, cel_count = 0, cels = {} }
      for _, c in ipairs(sprite_cels_sorted(ss)) do
        if c.layer == l then
          local im = c.image
          local px = {}
          for k = 1, #im.px do
            px[k] = im.px[k]
          end
          entry.cel_count = entry.cel_count + 1
          entry.cels[entry.cel_count] = { frame = frame_number(c.frame), x = c.x, y = c.y, w = im.width,
            h = im.height, px = px }
        end
      end
      doc.layers[i] = entry
    end
    for i, sl in ipairs(ss.slices) do
      doc.slices[i] = sl.name
    end
    local f, err = orig_open(path, "wb")
    if not f then
      error("fake Sprite:saveAs: cannot write " .. path .. ": " .. tostring(err), 3)
    end
    f:write(json.encode(doc))
    f:close()
  end
  fake.saved[#fake.saved + 1] = path
  log("Sprite:saveAs", path)
end
fake.saved = {}

--- Runs a script as `aseprite -b ... --script path` does (app.params already
--- set); returns its exit status: 0 when it ends normally, 1 when it raises
--- an error (the real editor then exits non-zero; the message is kept in
--- fake.errors, not in what the script printed).
function fake.run_script(path)
  local ok, err = pcall(dofile, path)
  if ok then
    return 0
  end
  fake.errors[#fake.errors + 1] = tostring(err)
  log("script error", err)
  return 1
end

-- app.transaction / undo / redo ------------------------------------------------
local function active_state()
  local s = fake.active_sprite
  if not s then
    error("fake: no active sprite", 3)
  end
  return s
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

-- app.fs (16) -------------------------------------------------------------------
local fs = { pathSeparator = "/" }
local function is_sep(c) return c == "/" or c == "\\" end
--- Each part appended with one separator unless the path so far ends with one.
function fs.joinPath(first, ...)
  local result = first or ""
  for _, p in ipairs({ ... }) do
    if result ~= "" and not is_sep(result:sub(-1)) then
      result = result .. "/"
    end
    result = result .. p
  end
  return result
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
-- Making a folder that exists asks nothing; otherwise it asks to write.
function fs.makeDirectory(p)
  if N.is_dir(p) then
    return true
  end
  if not ask_access(p, "write") then
    error("the script doesn't have access to create the directory '" .. p .. "'", 0)
  end
  local parent = fs.filePath(p)
  if parent == "" or N.is_dir(parent) then
    N.mkdirs(p)
  end
  return N.is_dir(p)
end
function fs.makeAllDirectories(p)
  if N.is_dir(p) then
    return true
  end
  if not ask_access(p, "write") then
    error("the script doesn't have access to create all directories '" .. p .. "'", 0)
  end
  N.mkdirs(p)
  return N.is_dir(p)
end
-- Removes an empty folder; a file is not removed (false); a missing folder is gone already (true).
function fs.removeDirectory(p)
  if not N.is_dir(p) then
    return not N.is_file(p)
  end
  if not ask_access(p, "write") then
    error("the script doesn't have access to remove the directory '" .. p .. "'", 0)
  end
  N.remove_dir(p)
  return not N.is_dir(p)
end
function fs.fileSize(p)
  local f = orig_open(p, "rb")
  if not f then
    return 0
  end
  local n = f:seek("end")
  f:close()
  return n
end
fs.tempPath = os.getenv("TMPDIR") or "/tmp"
fs.userConfigPath = (os.getenv("HOME") or "/tmp") .. "/.config/aseprite"
fs.userDocsPath = os.getenv("HOME") or "/tmp"
fs.currentPath = N.abs_path(".")

-- ExportSpriteSheet, as the real one writes it (HORIZONTAL, JSON_ARRAY) ------------
local function jesc(s)
  return (s:gsub('[\\"]', "\\%0"))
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
  -- a layer found by its plain name anywhere in the tree (11); an unknown
  -- name exports every visible layer instead of failing (facts)
  local layers = nil
  if p.layer and p.layer ~= "" then
    local l = find_layer(ss, p.layer)
    if l and not l.group then
      layers = { l }
    elseif l then
      layers = {}
      for _, x in ipairs(all_layers(ss)) do
        local up = x.parent
        while up and up ~= l do
          up = up.parent
        end
        if up == l and not x.group then
          layers[#layers + 1] = x
        end
      end
    end
  end
  layers = layers or visible_image_layers(ss)
  local w, h, n = ss.width, ss.height, #ss.frames
  local fmt = p.filenameFormat or "{title} {frame}.{extension}"
  local lines = { '{ "frames": [' }
  local frames_json = {}
  for i, fr in ipairs(ss.frames) do
    local name = fmt:gsub("{frame}", tostring(i - 1)):gsub("{title}", "Sprite"):gsub("{extension}", "aseprite")
      :gsub("{layer}", p.layer or "")
    frames_json[#frames_json + 1] = table.concat({
      "   {",
      string.format('    "filename": "%s",', jesc(name)),
      string.format('    "frame": { "x": %d, "y": 0, "w": %d, "h": %d },', (i - 1) * w, w, h),
      '    "rotated": false,',
      '    "trimmed": false,',
      string.format('    "spriteSourceSize": { "x": 0, "y": 0, "w": %d, "h": %d },', w, h),
      string.format('    "sourceSize": { "w": %d, "h": %d },', w, h),
      string.format('    "duration": %d', math.floor(fr.duration * 1000 + 0.5)),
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
    meta[#meta + 1] = '  "image": "' .. jesc(fs.fileName(p.textureFilename)) .. '"'
  end
  meta[#meta + 1] = '  "format": "' .. (ss.mode == ColorMode.INDEXED and "I8" or "RGBA8888") .. '"'
  meta[#meta + 1] = string.format('  "size": { "w": %d, "h": %d }', w * n, h)
  meta[#meta + 1] = '  "scale": "1"'
  if p.listTags then
    local tags = {}
    for _, t in ipairs(ss.tags) do
      tags[#tags + 1] = string.format('   { "name": "%s", "from": %d, "to": %d, "direction": "%s", "color": "#000000ff" }',
        jesc(t.name), frame_number(t.from) - 1, frame_number(t.to) - 1, DIRECTIONS[t.dir] or "forward")
    end
    meta[#meta + 1] = '  "frameTags": [\n' .. (#tags > 0 and (table.concat(tags, ",\n") .. "\n") or "") .. "  ]"
  end
  if p.listLayers then
    -- each exported layer after the groups that hold it (doc_exporter)
    local listed, seen = {}, {}
    for _, l in ipairs(layers) do
      local chain = {}
      local up = l.parent
      while up do
        table.insert(chain, 1, up)
        up = up.parent
      end
      chain[#chain + 1] = l
      for _, x in ipairs(chain) do
        if not seen[x] then
          seen[x] = true
          listed[#listed + 1] = x
        end
      end
    end
    local ls = {}
    for _, l in ipairs(listed) do
      local e = '   { "name": "' .. jesc(l.name) .. '"'
      if l.parent then
        e = e .. ', "group": "' .. jesc(l.parent.name) .. '"'
      end
      if not l.group then
        e = e .. ', "opacity": 255, "blendMode": "normal"'
      end
      ls[#ls + 1] = e .. " }"
    end
    meta[#meta + 1] = '  "layers": [\n' .. (#ls > 0 and (table.concat(ls, ",\n") .. "\n") or "") .. "  ]"
  end
  if p.listSlices then
    local sl = {}
    for _, s in ipairs(ss.slices) do
      local frames = {}
      for f in pairs(s.keys) do
        frames[#frames + 1] = f
      end
      table.sort(frames)
      local keys = {}
      for _, f in ipairs(frames) do
        local k = s.keys[f]
        local txt = string.format('{ "frame": %d, "bounds": %s', f, rect_json_tight(k.bounds))
        if k.center then
          txt = txt .. ', "center": ' .. rect_json_tight(k.center)
        end
        if k.pivot then
          txt = txt .. string.format(', "pivot": {"x": %d, "y": %d }', k.pivot.x, k.pivot.y)
        end
        keys[#keys + 1] = txt .. " }"
      end
      sl[#sl + 1] = string.format('   { "name": "%s", "keys": [%s] }', jesc(s.name), table.concat(keys, ", "))
    end
    meta[#meta + 1] = '  "slices": [\n' .. (#sl > 0 and (table.concat(sl, ",\n") .. "\n") or "") .. "  ]"
  end
  lines[#lines + 1] = table.concat(meta, ",\n")
  lines[#lines + 1] = " }"
  lines[#lines + 1] = "}"
  local text = table.concat(lines, "\n") .. "\n"
  if p.textureFilename and p.textureFilename ~= "" then
    -- the sheet PNG: 8-bit indexed with the sprite's palette for an indexed sprite (as the real one)
    local rendered = {}
    for i, fr in ipairs(ss.frames) do
      rendered[i] = render_frame(ss, layers, fr)
    end
    local sheet = { width = w * n, height = h, px = {}, transparent = ss.transparent,
      mode = ss.mode == ColorMode.INDEXED and ColorMode.INDEXED or ColorMode.RGB }
    for y = 0, h - 1 do
      for i = 1, n do
        local px = rendered[i]
        for x = 0, w - 1 do
          sheet.px[y * w * n + (i - 1) * w + x + 1] = px[y * w + x + 1]
        end
      end
    end
    write_png(p.textureFilename, sheet, ss.palette, ss.transparent)
  end
  if p.dataFilename and p.dataFilename ~= "" then
    local f = assert(orig_open(p.dataFilename, "wb"))
    f:write(text)
    f:close()
  end
  return true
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
-- app.range: the timeline selection (08) -----------------------------------------
-- Without a UI it is empty (its `layers` hold the active layer, `frames` the
-- active frame) and a script can set `range.layers`; non-empty, `layers`
-- come in creation order. Tests select layers with fake.select_layers (as a
-- user would in the timeline) and may set fake.range_type.
fake.selected_layers = nil
function fake.select_layers(layers)
  local t = {}
  for i, l in ipairs(layers or {}) do
    t[i] = S(l)
  end
  fake.selected_layers = t
end

local function range_layers()
  local sel = fake.selected_layers
  if sel == nil or #sel == 0 then
    return { fake.active_layer }, true
  end
  local t = {}
  for i, l in ipairs(sel) do
    t[i] = l
  end
  table.sort(t, function(a, b) return a.serial < b.serial end)
  return t, false
end

RangeC = class("Range", {
  isEmpty = function() local _, empty = range_layers(); return empty end,
  type = function()
    local _, empty = range_layers()
    return empty and RangeType.EMPTY or (fake.range_type or RangeType.LAYERS)
  end,
  sprite = function() return wrap(fake.active_sprite) end,
  layers = function() return wrap_list((range_layers())) end,
  frames = function() return { wrap_frame(fake.active_frame) } end,
  cels = function()
    local out = {}
    for _, l in ipairs((range_layers())) do
      for _, c in ipairs(l.sprite.cels) do
        if c.layer == l and c.frame == fake.active_frame then
          out[#out + 1] = wrap(c)
        end
      end
    end
    return out
  end,
}, {
  layers = function(_, v) fake.select_layers(v) end,
}, {
  clear = function() fake.selected_layers = nil end,
}, {
  eq = function() return true end,
})

-- app ----------------------------------------------------------------------------
-- A plugin command runs only when its onenabled allows it (it returns false
-- otherwise); its onclick gets no parameters (facts).
local command = setmetatable({}, {
  __index = function(_, name)
    if name == "ExportSpriteSheet" then
      return export_sprite_sheet
    end
    local c = fake.commands[name]
    if c then
      return function()
        log("command", name)
        if c.onenabled and not c.onenabled() then
          log("command disabled", name)
          return false
        end
        c.onclick()
        return true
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
      return wrap(fake.active_sprite)
    elseif k == "layer" or k == "activeLayer" then
      return wrap(fake.active_layer)
    elseif k == "frame" or k == "activeFrame" then
      return wrap_frame(fake.active_frame)
    elseif k == "cel" or k == "activeCel" then
      local l, f = fake.active_layer, fake.active_frame
      if l then
        for _, c in ipairs(l.sprite.cels) do
          if c.layer == l and c.frame == f then
            return wrap(c)
          end
        end
      end
      return nil
    elseif k == "sprites" then
      return wrap_list(fake.sprites)
    elseif k == "editor" then
      return fake.editor
    elseif k == "range" then
      return N.proxy({ cls = RangeC }, RangeC)
    end
    return nil
  end,
  __newindex = function(_, k, v)
    if k == "sprite" or k == "activeSprite" then
      fake.active_sprite = S(v)
    elseif k == "layer" or k == "activeLayer" then
      fake.active_layer = S(v)
    elseif k == "frame" or k == "activeFrame" then
      fake.active_frame = to_frame(fake.active_sprite, v)
    else
      error("fake app." .. tostring(k) .. " cannot be set", 2)
    end
  end,
})

-- json (json_class.cpp over json11) -----------------------------------------------
local JSON_ESC = { ["\\"] = "\\\\", ['"'] = '\\"', ["\b"] = "\\b", ["\f"] = "\\f", ["\n"] = "\\n",
  ["\r"] = "\\r", ["\t"] = "\\t" }
local function json_string(s)
  s = s:gsub('[%z\1-\31\\"]', function(c) return JSON_ESC[c] or orig_format("\\u%04x", c:byte()) end)
  s = s:gsub("\226\128\168", "\\u2028"):gsub("\226\128\169", "\\u2029")
  return '"' .. s .. '"'
end

--- A table is an array when its keys, in traversal order, are 1, 2, 3, ... (an empty one too).
local function is_array_table(t)
  local i = 0
  for k in next, t do
    if math.type(k) ~= "integer" then
      return false
    end
    i = i + 1
    if k ~= i then
      return false
    end
  end
  return true
end

local function json_value(v)
  local tv = type(v)
  if tv == "nil" then
    return "null"
  elseif tv == "boolean" then
    return v and "true" or "false"
  elseif tv == "number" then
    return N.fmt_g17(v)
  elseif tv == "string" then
    return json_string(v)
  elseif tv == "table" then
    if is_array_table(v) then
      local items = {}
      for _, x in next, v do
        items[#items + 1] = json_value(x)
      end
      return "[" .. table.concat(items, ", ") .. "]"
    end
    -- An object: a number key is turned into a string in place by Aseprite's
    -- encoder, and the traversal then fails (09).
    local keys, vals = {}, {}
    for k, x in next, v do
      if type(k) == "number" then
        error("invalid key to 'next'", 0)
      elseif type(k) == "string" then
        keys[#keys + 1] = k
        vals[k] = json_value(x)
      end
    end
    table.sort(keys)
    local items = {}
    for i, k in ipairs(keys) do
      items[i] = json_string(k) .. ": " .. vals[k]
    end
    return "{" .. table.concat(items, ", ") .. "}"
  end
  -- userdata (decoded JSON included) and functions inside a table: null (09)
  return "null"
end

json = {
  decode = function(s)
    if type(s) ~= "string" and type(s) ~= "number" then
      return
    end
    return N.json_decode(tostring(s))
  end,
  -- A decoded value is written as it is, a Lua table as above; anything else gives nothing.
  encode = function(v)
    local dumped = N.json_dump(v)
    if dumped then
      return dumped
    end
    if type(v) == "table" then
      return json_value(v)
    end
  end,
}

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
