-- glue.lua: one tween through Aseprite's API, shared by the menu and batch mode.
--
-- The steps every tween takes, whoever starts it (the dialog of extension.lua,
-- `app.command.PixtweenTween()` in a batch script, or batch.lua run as
-- `aseprite -b IN --script batch.lua`): export the layer with Aseprite's own
-- sprite-sheet export (anchors are slices, the paper's control handles, Kuo,
-- Yang, Chu 2016 §3), write the `pixtween/1-aseprite` job into ROOT/tmp/<id>/
-- and rename it into ROOT/new/<id>/, follow the daemon through the job folder
-- (docs/protocol.md), and import ROOT/done/<id>/ as a new layer in one
-- app.transaction. The decisions stay in the pure modules (job, anchors,
-- import, paths, progress, params); this file only calls the Aseprite API.
--
-- Loaded as `loadfile("glue.lua")(P)` with P the pure modules (see load.lua).
-- Failures come back as a list of lines, the first one the message itself:
-- the dialog shows them in an alert, batch mode prints them.
local P = ...
local M = {}

M.active = {} -- jobs in flight, by id: { ctx, timer }
M.DEFAULTS = { method = "optimized", easing = "ease-in-out", threshold = "auto", deformation = "rigid",
  timeout = 300 }

local function join(...)
  return app.fs.joinPath(...)
end
M.join = join

local function sep()
  return app.fs.pathSeparator or "/"
end

---------------------------------------------------------------------------
-- Files. Every call Aseprite guards with a permission question (io.open,
-- os.rename, os.remove, os.execute, Image{fromFile=}, Image:saveAs,
-- Sprite:saveAs, app.fs.makeAllDirectories, app.fs.removeDirectory) is made
-- in this section and nowhere else in the extension: the editor asks per Lua
-- file and per mode, so the user is asked about this one file, once for
-- reading and once for writing (when they tick "Don't show this again").
-- Batch mode never asks. Each call runs in a closure defined here (so the
-- caller Aseprite sees is this file, not pcall) under pcall: a refusal is an
-- error from io.open, Image{fromFile=}, saveAs and app.fs.make*, and
-- nil, message, EACCES from os.rename/os.remove. A refusal is remembered in
-- M.refusal = { mode = "read"|"write", path } for the message the user sees.

local EACCES = 13
M.refusal = nil

local function refused(err)
  return tostring(err or ""):find("have access", 1, true) ~= nil
end

-- Runs fn under pcall; returns its first result, or nil and a message (a
-- refusal of `mode` on `path` is recorded in M.refusal).
local function guarded(mode, path, fn)
  local ok, v, err, code = pcall(fn)
  if not ok then
    if refused(v) then
      M.refusal = { mode = mode, path = path }
    end
    return nil, tostring(v)
  end
  if v == nil and code == EACCES then
    M.refusal = { mode = mode, path = path }
  end
  if v == nil then
    return nil, tostring(err or "failed")
  end
  return v
end

local function read_file(path)
  local f, err = guarded("read", path, function()
    return io.open(path, "rb")
  end)
  if not f then
    return nil, err
  end
  local ok, s = pcall(function()
    local text = f:read("a")
    f:close()
    return text
  end)
  if not ok then
    return nil, tostring(s)
  end
  return s
end

local function write_file(path, text)
  local f, err = guarded("write", path, function()
    return io.open(path, "wb")
  end)
  if not f then
    return nil, err
  end
  local ok, werr = pcall(function()
    f:write(text)
    f:close()
  end)
  if not ok then
    return nil, tostring(werr)
  end
  return true
end

-- Creates a folder and its parents. Aseprite asks only when the folder does
-- not exist yet, so an existing one costs no question.
local function make_dirs(path)
  if app.fs.isDirectory(path) then
    return true
  end
  local ok, err = guarded("write", path, function()
    return app.fs.makeAllDirectories(path)
  end)
  if not ok or not app.fs.isDirectory(path) then
    return nil, err or ("could not create the folder " .. path)
  end
  return true
end

local function rename(from, to)
  return guarded("write", from, function()
    return os.rename(from, to)
  end)
end

local function remove_file(path)
  return guarded("write", path, function()
    return os.remove(path)
  end)
end

local function remove_dir(path)
  return guarded("write", path, function()
    return app.fs.removeDirectory(path)
  end)
end

-- Image{fromFile=}: nil and a message when the file is missing or unreadable.
local function load_image(path)
  if not app.fs.isFile(path) then
    return nil, "no file " .. path
  end
  return guarded("read", path, function()
    return Image { fromFile = path }
  end)
end

local function save_image(image, path, palette)
  return guarded("write", path, function()
    if palette then
      image:saveAs { filename = path, palette = palette }
    else
      image:saveAs(path)
    end
    return true
  end)
end

local function save_sprite(sprite, path)
  return guarded("write", path, function()
    sprite:saveAs(path)
    return true
  end)
end

local function sleep(seconds)
  pcall(function()
    if app.os and app.os.windows then
      os.execute("ping -n 1 -w " .. math.floor(seconds * 1000) .. " 127.0.0.1 >NUL")
    else
      os.execute("sleep " .. seconds)
    end
  end)
end

-- What json.decode gives, as plain Lua tables. The real json.decode returns
-- userdata for every object and array (`v.key`, `v[i]`, `#v`, ipairs over
-- an array and pairs over an object work on it; next and the table library
-- do not), numbers as floats: converted once, here, the pure modules work
-- on tables. An array has #v > 0 and v[1]; anything else is an object
-- (an empty one becomes {}).
local function to_plain(v, depth)
  local t = type(v)
  if t ~= "userdata" and t ~= "table" then
    return v
  end
  depth = (depth or 0) + 1
  if depth > 64 then
    return nil
  end
  local out = {}
  if #v > 0 and v[1] ~= nil then
    for i, x in ipairs(v) do
      out[i] = to_plain(x, depth)
    end
  else
    for k in pairs(v) do
      out[k] = to_plain(v[k], depth)
    end
  end
  return out
end

-- A JSON file as plain tables, or nil (and a message) when it is missing,
-- unreadable or not JSON.
local function read_json(path)
  local s, err = read_file(path)
  if not s then
    return nil, err
  end
  local ok, v = pcall(function()
    return to_plain(json.decode(s))
  end)
  if ok and v ~= nil then
    return v
  end
  return nil, "not JSON: " .. path
end

-- Removes a folder this extension wrote (its files, then the folder).
local function remove_tree(dir)
  if not app.fs.isDirectory(dir) then
    return true
  end
  for _, name in ipairs(app.fs.listFiles(dir)) do
    local p = join(dir, name)
    if app.fs.isDirectory(p) then
      remove_tree(p)
    else
      remove_file(p)
    end
  end
  remove_dir(dir)
  return not app.fs.isDirectory(dir)
end

--- The lines to show when Aseprite refused a file access (M.refusal):
--- which permission pixtween needs, and why.
function M.refusal_lines(refusal, root)
  local where = root and (" (" .. root .. ")") or ""
  local lines
  if refusal.mode == "read" then
    lines = {
      "Aseprite did not let pixtween read " .. tostring(refusal.path) .. ".",
      "pixtween needs to read files in its job folder" .. where .. ": the daemon's heartbeat,",
      "the sprite sheet Aseprite exports for the daemon, and the frames the daemon sends back.",
    }
  else
    lines = {
      "Aseprite did not let pixtween write " .. tostring(refusal.path) .. ".",
      "pixtween needs to write files in its job folder" .. where .. ": it hands the layer to the",
      "daemon there (a folder in tmp/ with job.json, then renaming that folder into new/).",
    }
  end
  lines[#lines + 1] = "Nothing was changed in your sprite. Tween again and answer \"Allow\" (tick"
  lines[#lines + 1] = "\"Don't show this again\", or \"Give full trust\", to be asked only once)."
  return lines
end

-- The lines for a failed file step: the refusal's, when Aseprite refused.
local function file_failure(ctx_root, message)
  local r = M.refusal
  if r then
    M.refusal = nil
    return M.refusal_lines(r, ctx_root)
  end
  return { message }
end
M.file_failure = file_failure

local function sprite_is_open(sprite)
  for _, s in ipairs(app.sprites) do
    if s == sprite then
      return true
    end
  end
  return false
end

--- Is a daemon serving ROOT `r`? (One read of r/daemon.json.)
function M.daemon_alive(r)
  return P.progress.daemon_alive(read_json(join(r, "daemon.json")), os.time())
end

function M.no_daemon_lines(r)
  return {
    "No pixtween daemon is running on the job folder " .. r,
    "Start it in a terminal with:",
    '    pixtween watch "' .. r .. '"',
    "and leave it running, then tween again. (The folder is set in pixtween: Settings,",
    "or with --script-param root=FOLDER in batch mode.)",
  }
end

M.NO_ANCHORS = {
  "this sprite has no anchors: pixtween moves the sprite by a few anchor points",
  "1. On the source frame, put anchors on the joints that should move",
  "   (Frame > pixtween: Add anchor, or slices drawn with the Slice tool).",
  "2. On a later frame, move them to the new pose (turn on Edit > Preferences >",
  '   Guides & Slices > "Prefer slice keyframes" first), or add a slice named NAME@F',
  "   to place anchor NAME on frame F.",
}

--- The job folder: the given one, else the daemon's default ROOT.
function M.root(given)
  if given and given ~= "" then
    return given
  end
  return P.paths.default_root(os.getenv, app.os and app.os.name, sep())
end

---------------------------------------------------------------------------
-- Export and submit

-- Aseprite's own sheet export of one layer: the sheet JSON is the only place
-- where per-frame slice keys (the anchors' poses) can be read.
local function export_layer(layer, dir, json_name, png_name)
  app.command.ExportSpriteSheet {
    ui = false,
    askOverwrite = false,
    recent = false,
    type = SpriteSheetType.HORIZONTAL,
    dataFormat = SpriteSheetDataFormat.JSON_ARRAY,
    layer = layer.name,
    textureFilename = join(dir, png_name or P.job.SHEET_PNG),
    dataFilename = join(dir, json_name or P.job.SHEET_JSON),
    listSlices = true,
    listTags = true,
    listLayers = true,
    filenameFormat = "{frame}",
    trim = false,
    borderPadding = 0,
    shapePadding = 0,
    innerPadding = 0,
  }
end

local function names_of(layers)
  local names = {}
  for i, l in ipairs(layers) do
    names[i] = l.name
  end
  return names
end

-- A layer's place in the stack: the stackIndex of each group from the root
-- down to it, then its own (Aseprite objects are fresh userdata on every
-- access, so a table keyed by a layer never finds it again: places are
-- compared instead).
local function stack_path(sprite, layer)
  local path, l = {}, layer
  for _ = 1, 64 do
    table.insert(path, 1, l.stackIndex)
    local parent = l.parent
    if parent == nil or parent == sprite then
      break
    end
    l = parent
  end
  return path
end

-- Is place `a` above place `b` in the stack?
local function is_above(a, b)
  for i = 1, math.max(#a, #b) do
    local x, y = a[i], b[i]
    if x == nil or y == nil then
      return y == nil and x ~= nil
    end
    if x ~= y then
      return x > y
    end
  end
  return false
end

local function path_key(path)
  return table.concat(path, "/")
end

--- `layers` sorted top first, the order of a layered job (protocol: the
--- composite is drawn from its last layer up).
function M.top_first(sprite, layers)
  local items = {}
  for i, l in ipairs(layers) do
    items[i] = { layer = l, place = stack_path(sprite, l) }
  end
  table.sort(items, function(a, b)
    return is_above(a.place, b.place)
  end)
  local out = {}
  for i, it in ipairs(items) do
    out[i] = it.layer
  end
  return out
end

-- Every layer of the sprite, groups and the layers inside them (depth first).
local function all_layers(layers, out)
  for _, l in ipairs(layers) do
    out[#out + 1] = l
    if l.isGroup then
      all_layers(l.layers, out)
    end
  end
  return out
end

-- How many layers of the sprite are named `name` (the sheet export finds a
-- layer by its name, nested or not).
local function count_named(sprite, name)
  local n = 0
  for _, l in ipairs(all_layers(sprite.layers, {})) do
    if l.name == name then
      n = n + 1
    end
  end
  return n
end

--- Checks the daemon, exports the layer (or each of a list of layers, top
--- first: one sheet per layer, layers.lua) into ROOT/tmp/<id>/ and reads the
--- anchors (from the first sheet: slices are sprite-wide). Returns ctx, info
--- (anchors.from_sheet) — or nil and the lines to show.
function M.prepare(sprite, list, r)
  M.refusal = nil
  local sources = M.top_first(sprite, list)
  if #sources == 0 then
    return nil, { "select the image layer to animate" }
  end
  local layered = #sources > 1
  if layered then
    local ok, err = P.layers.check(names_of(sources))
    if not ok then
      return nil, { err }
    end
  end
  for _, l in ipairs(sources) do
    if count_named(sprite, l.name) > 1 then
      return nil, { "the sprite has " .. count_named(sprite, l.name) .. " layers named \"" .. l.name
        .. "\": rename one of them (Aseprite's sheet export finds a layer by its name)" }
    end
  end
  -- no slice at all: said before any file is touched (the poses need the
  -- sheet, but that there are no anchors the Lua API can tell)
  if #sprite.slices == 0 then
    return nil, M.NO_ANCHORS
  end
  if not M.daemon_alive(r) then
    if M.refusal then
      return nil, file_failure(r)
    end
    return nil, M.no_daemon_lines(r)
  end
  local id = P.job.new_id(sources[1].name, os.time(), math.random(0, 999999))
  local ctx = { sprite = sprite, layer = sources[1], sources = sources, layered = layered, id = id, root = r,
    paths = P.paths.job_paths(r, id, sep()) }
  local made, merr = make_dirs(ctx.paths.tmp)
  if not made then
    return nil, file_failure(r, "could not create the job folder " .. ctx.paths.tmp .. ": " .. tostring(merr))
  end
  local first
  for i, l in ipairs(sources) do
    local json_name, png_name
    if layered then
      json_name, png_name = P.layers.sheet_files(i)
    end
    export_layer(l, ctx.paths.tmp, json_name, png_name)
    -- the anchors are read from the first sheet (slices are sprite-wide); the
    -- others need only be there (app.fs.isFile asks no permission)
    local path = join(ctx.paths.tmp, json_name or P.job.SHEET_JSON)
    local sheet
    if first then
      sheet = app.fs.isFile(path) and first or nil
    else
      sheet = read_json(path)
    end
    if not sheet then
      local lines = file_failure(r, "Aseprite did not write the sprite sheet of layer \"" .. l.name .. "\" into "
        .. ctx.paths.tmp)
      remove_tree(ctx.paths.tmp)
      M.refusal = nil
      return nil, lines
    end
    first = first or sheet
  end
  local info = P.anchors.from_sheet(first)
  if #info.names == 0 then
    remove_tree(ctx.paths.tmp)
    return nil, M.NO_ANCHORS
  end
  return ctx, info
end

--- The job's options (job.build's input, 1-based frames) for a tween of
--- `layer` from frame `src`: what `given` says, else the dialog's defaults
--- (`defaults`, then M.DEFAULTS; the range from the source frame to the last
--- pose). Returns them, and the reason when no pose gives a default range
--- (then `to` is nil unless given).
function M.job_options(sprite, layer, info, src, given, defaults)
  given, defaults = given or {}, defaults or {}
  local from, to_or_err = P.anchors.default_range(info, src)
  local o = {
    layer = layer.name,
    source_frame = src,
    from = given.from or from or src,
    to = given.to or (from and to_or_err) or nil,
    frame_count = #sprite.frames,
    method = given.method or defaults.method or M.DEFAULTS.method,
    easing = given.easing or defaults.easing or M.DEFAULTS.easing,
    threshold = given.threshold or defaults.threshold or M.DEFAULTS.threshold,
    deformation = given.deformation or defaults.deformation or M.DEFAULTS.deformation,
    target = given.target or P.import.default_layer_name(layer.name),
  }
  return o, (from == nil) and to_or_err or nil
end

--- Forgets a prepared job that was never submitted.
function M.discard(ctx)
  if not ctx.submitted then
    remove_tree(ctx.paths.tmp)
  end
end

---------------------------------------------------------------------------
-- Markers and hand edits (locks.lua)

local function is_ours(layer)
  local ok, v = pcall(function()
    return layer.properties(P.import.PROPERTY_KEY).tween_of
  end)
  return ok and v ~= nil
end

local function color_kind(mode)
  if mode == ColorMode.INDEXED then
    return "indexed"
  elseif mode == ColorMode.GRAYSCALE then
    return "gray"
  end
  return "rgb"
end

--- The hash of `image` placed at `pos` on the sprite's canvas (locks.hash).
local function canvas_hash(sprite, image, pos)
  local norm = P.locks.normalizer(color_kind(image.colorMode), sprite.transparentColor)
  local get = P.locks.canvas_getter(function(x, y)
    return image:getPixel(x, y)
  end, image.width, image.height, pos.x, pos.y, norm)
  return P.locks.hash(sprite.width, sprite.height, get)
end
M.canvas_hash = canvas_hash

local function stored_hash(cel)
  local ok, v = pcall(function()
    return cel.properties(P.import.PROPERTY_KEY).hash
  end)
  return ok and v or nil
end

local function mark(sprite, cel, image, pos, id)
  local props = cel.properties(P.import.PROPERTY_KEY)
  props.hash = canvas_hash(sprite, image, pos)
  props.job = id
end

local function edited_cels(sprite, layer)
  local list, by_frame = {}, {}
  for _, cel in ipairs(layer.cels) do
    local f = cel.frameNumber
    list[#list + 1] = { frame = f, stored = stored_hash(cel), current = canvas_hash(sprite, cel.image, cel.position) }
    by_frame[f] = cel
  end
  return P.locks.edited(list), by_frame
end

-- The layer each source's frames go to: the choice of import.choose_layer
-- among every layer of the sprite, groups included (a source inside a group
-- has its tween layer beside it, in the group), the source's own siblings
-- looked at first. Returns the choices and every layer's name.
local function choices(ctx, targets)
  local sprite = ctx.sprite
  local every = {}
  for i, l in ipairs(all_layers(sprite.layers, {})) do
    every[i] = { name = l.name, layer = l, key = path_key(stack_path(sprite, l)) }
  end
  local names = {}
  for i, e in ipairs(every) do
    names[i] = e.name
  end
  local out = {}
  for i, t in ipairs(targets) do
    local source = ctx.sources[i]
    local parent = source.parent
    local siblings = (parent and parent ~= sprite) and parent.layers or sprite.layers
    local list, seen = {}, {}
    for _, l in ipairs(siblings) do
      local key = path_key(stack_path(sprite, l))
      seen[key] = true
      list[#list + 1] = { name = l.name, layer = l }
    end
    for _, e in ipairs(every) do
      if not seen[e.key] then
        list[#list + 1] = { name = e.name, layer = e.layer }
      end
    end
    for _, e in ipairs(list) do
      if e.name == t then
        e.ours = is_ours(e.layer)
      end
    end
    local c = P.import.choose_layer(list, t)
    if c.action == "replace" then
      c.layer = list[c.index].layer
    end
    out[i] = c
  end
  return out, names
end

-- The wanted tween layer name of each source.
local function targets_of(ctx, o)
  local t = {}
  for i, l in ipairs(ctx.sources) do
    if ctx.layered then
      t[i] = (o.targets and o.targets[i]) or P.import.default_layer_name(l.name)
    else
      t[i] = o.target or P.import.default_layer_name(l.name)
    end
  end
  return t
end
M.targets_of = targets_of

--- The frames edited by hand in the layers pixtween made last time for these
--- sources: {{source = i, layer = tween layer, name, frames = {1-based}}},
--- only sources that have some.
function M.find_edits(ctx, o)
  local out = {}
  local cs = choices(ctx, targets_of(ctx, o))
  for i, c in ipairs(cs) do
    if c.action == "replace" then
      local frames = edited_cels(ctx.sprite, c.layer)
      if #frames > 0 then
        out[#out + 1] = { source = i, layer = c.layer, name = c.name, frames = frames }
      end
    end
  end
  return out
end

--- The dialog's note on `edits` (one line per layer).
function M.edits_note(ctx, edits)
  local lines = {}
  for _, e in ipairs(edits) do
    lines[#lines + 1] = P.locks.note(e.frames, ctx.layered and e.name or nil)
  end
  return lines
end

-- An empty image in the sprite's colour mode: every pixel transparent (for
-- an indexed sprite its transparent index, which need not be 0, while
-- Image(w, h, INDEXED) starts at index 0). Its spec carries the sprite's
-- transparent colour too (what Image:saveAs writes as transparent), and
-- every pixel is set, whatever the image starts with.
local function blank_image(sprite, w, h)
  local mode = sprite.colorMode
  local img = Image(ImageSpec { width = w, height = h, colorMode = mode, transparentColor = sprite.transparentColor })
  if mode == ColorMode.INDEXED then
    local t = sprite.transparentColor
    for y = 0, h - 1 do
      for x = 0, w - 1 do
        img:drawPixel(x, y, t)
      end
    end
  end
  return img
end

-- Is pixel value v transparent in the sprite's colour mode?
local function clear_pixel(sprite, v)
  local mode = sprite.colorMode
  if mode == ColorMode.INDEXED then
    return v == sprite.transparentColor
  elseif mode == ColorMode.GRAYSCALE then
    return app.pixelColor.grayaA(v) == 0
  end
  return app.pixelColor.rgbaA(v) == 0
end

-- Copies the opaque pixels of `src` (in the sprite's colour mode) onto `dst` at `pos`.
local function copy_pixels(sprite, dst, src, pos)
  local ox, oy = pos and pos.x or 0, pos and pos.y or 0
  for y = 0, src.height - 1 do
    for x = 0, src.width - 1 do
      local dx, dy = x + ox, y + oy
      if dx >= 0 and dy >= 0 and dx < dst.width and dy < dst.height then
        local v = src:getPixel(x, y)
        if not clear_pixel(sprite, v) then
          dst:drawPixel(dx, dy, v)
        end
      end
    end
  end
end

-- Writes the kept edited cels as full-canvas PNGs into tmp/<id>/ and returns
-- the job's `locked` entries (1-based frames) and, per source, the set of
-- locked frames; or nil and the lines to show.
local function write_locks(ctx, o)
  local entries, sets = {}, {}
  local from, to = P.job.int(o.from), P.job.int(o.to)
  if not from or not to then
    return entries, sets
  end
  local sprite = ctx.sprite
  for _, e in ipairs(M.find_edits(ctx, o)) do
    local unticked = o.unticked and o.unticked[e.source] or nil
    local kept = P.locks.in_range(P.locks.kept(e.frames, unticked), from, to)
    local layer_name = ctx.layered and P.layers.safe_name(e.source) or nil
    sets[e.source] = {}
    for _, f in ipairs(kept) do
      local cel = e.layer:cel(f)
      local file = P.locks.file_name(f, layer_name)
      local canvas = blank_image(sprite, sprite.width, sprite.height)
      copy_pixels(sprite, canvas, cel.image, cel.position)
      local palette = (sprite.colorMode == ColorMode.INDEXED) and sprite.palettes[1] or nil
      local saved, serr = save_image(canvas, join(ctx.paths.tmp, file), palette)
      if not saved then
        return nil, file_failure(ctx.root, "could not write " .. join(ctx.paths.tmp, file) .. ": " .. tostring(serr))
      end
      entries[#entries + 1] = { frame = f, file = file, layer = layer_name }
      sets[e.source][f] = true
    end
  end
  return entries, sets
end

--- Writes job.json into tmp/<id>/ and renames the folder into new/<id>/.
--- `o` are the dialog's values (see job.build; for a layered ctx also
--- `lines` = the line-art layer's name or "none"; `unticked[source][frame]`
--- = edited frames to redo). Returns true or nil and the lines to show
--- (tmp/<id>/ is then left for M.discard).
function M.submit(ctx, o)
  if ctx.layered then
    local idx, lerr = P.layers.lines_index(names_of(ctx.sources), o.lines)
    if idx == false then
      return nil, { lerr }
    end
    o.layers = P.layers.entries(#ctx.sources, idx)
  end
  M.refusal = nil
  local locked, sets = write_locks(ctx, o)
  if not locked then
    return nil, sets
  end
  o.locked, ctx.locked = locked, sets
  local job, err = P.job.build(o)
  if not job then
    return nil, { err }
  end
  local encoded, eerr = pcall(json.encode, job)
  if not encoded or type(eerr) ~= "string" then
    return nil, { "could not encode job.json (please report it): " .. tostring(eerr) }
  end
  local ok, werr = write_file(join(ctx.paths.tmp, "job.json"), eerr)
  if not ok then
    return nil, file_failure(ctx.root, "could not write job.json: " .. tostring(werr))
  end
  local made, merr = make_dirs(join(ctx.root, "new"))
  if not made then
    return nil, file_failure(ctx.root, "could not create " .. join(ctx.root, "new") .. ": " .. tostring(merr))
  end
  local renamed, rerr = rename(ctx.paths.tmp, ctx.paths.new)
  if not renamed then
    return nil, file_failure(ctx.root, "could not move the job into " .. ctx.paths.new .. ": " .. tostring(rerr))
  end
  ctx.submitted = true
  ctx.submitted_at = os.time()
  ctx.o = o
  M.active[ctx.id] = M.active[ctx.id] or { ctx = ctx }
  return true
end

--- Cancels a job: cancel/<id> once submitted, else its tmp folder goes.
--- Returns true, or nil and the lines to show (Aseprite refused the write).
function M.cancel(ctx)
  local ok, lines = true, nil
  if ctx.submitted and not ctx.finished then
    M.refusal = nil
    local made, merr = make_dirs(ctx.paths.cancel_dir)
    local wrote, werr = false, merr
    if made then
      wrote, werr = write_file(ctx.paths.cancel, "")
    end
    if not wrote then
      ok = nil
      lines = file_failure(ctx.root, "could not write " .. ctx.paths.cancel .. ": " .. tostring(werr))
      table.insert(lines, 1, "The job could not be cancelled: the daemon finishes it, nothing is imported.")
    end
  elseif not ctx.submitted then
    remove_tree(ctx.paths.tmp)
  end
  ctx.finished = true
  local a = M.active[ctx.id]
  if a and a.timer then
    a.timer:stop()
  end
  M.active[ctx.id] = nil
  return ok, lines
end

---------------------------------------------------------------------------
-- Import

-- The palette index of each colour the daemon sends back, for the frames of
-- `source` in an indexed sprite. Drawing RGB into an indexed image would map
-- through the palette Aseprite changed last, not necessarily this sprite's,
-- so the sprite's own palette is matched here: an exact colour among the
-- entries the source layer uses, else an exact colour anywhere in the
-- palette, else the nearest entry the source uses; transparent pixels get
-- the sprite's transparent index. Returns function(rgba) -> index.
local function palette_mapper(sprite, source)
  local pc = app.pixelColor
  local t = sprite.transparentColor
  local used = {}
  for _, cel in ipairs(source.cels) do
    local img = cel.image
    for y = 0, img.height - 1 do
      for x = 0, img.width - 1 do
        used[img:getPixel(x, y)] = true
      end
    end
  end
  local pal = sprite.palettes[1]
  local exact_used, exact_any, near_used, near_any = {}, {}, {}, {}
  for i = 0, #pal - 1 do
    local c = pal:getColor(i)
    if i ~= t and c.alpha > 0 then
      local key = pc.rgba(c.red, c.green, c.blue, c.alpha)
      local entry = { i = i, r = c.red, g = c.green, b = c.blue }
      if used[i] then
        exact_used[key] = exact_used[key] or i
        near_used[#near_used + 1] = entry
      end
      exact_any[key] = exact_any[key] or i
      near_any[#near_any + 1] = entry
    end
  end
  local memo = {}
  return function(v)
    if pc.rgbaA(v) == 0 then
      return t
    end
    local i = exact_used[v] or exact_any[v] or memo[v]
    if i then
      return i
    end
    local r, g, b = pc.rgbaR(v), pc.rgbaG(v), pc.rgbaB(v)
    local best, dist = t, math.huge
    for _, e in ipairs(#near_used > 0 and near_used or near_any) do
      local d = (e.r - r) ^ 2 + (e.g - g) ^ 2 + (e.b - b) ^ 2
      if d < dist then
        best, dist = e.i, d
      end
    end
    memo[v] = best
    return best
  end
end

-- A frame the daemon wrote (RGBA PNG), in the sprite's colour mode; `map`
-- is the source's palette_mapper for an indexed sprite. Returns the image,
-- or nil and a message.
local function read_image(sprite, path, map)
  local img, err = load_image(path)
  if not img then
    return nil, err
  end
  local mode = sprite.colorMode
  if img.colorMode == mode or img.colorMode ~= ColorMode.RGB then
    return img
  end
  local pc = app.pixelColor
  local out = blank_image(sprite, img.width, img.height)
  for y = 0, img.height - 1 do
    for x = 0, img.width - 1 do
      local v = img:getPixel(x, y)
      local a = pc.rgbaA(v)
      if a > 0 then
        if mode == ColorMode.INDEXED then
          out:drawPixel(x, y, map(v))
        else
          local r, g, b = pc.rgbaR(v), pc.rgbaG(v), pc.rgbaB(v)
          local k = (r == g and g == b) and r or ((r * 299 + g * 587 + b * 114 + 500) // 1000)
          out:drawPixel(x, y, pc.graya(k, a))
        end
      end
    end
  end
  return out
end

-- Puts one source's frames on its tween layer: a new layer above the source,
-- or, replacing pixtween's layer, in place: its locked cels stay as they are,
-- the other produced frames are replaced, and its cels on frames the result
-- does not cover go unless they were edited by hand.
local function place(ctx, source, choice, cels, images, locked)
  local sprite = ctx.sprite
  local layer = choice.layer
  if choice.action == "replace" then
    local produced = {}
    for _, c in ipairs(cels) do
      produced[c.frame] = true
    end
    local edited = edited_cels(sprite, layer)
    local keep = {}
    for _, f in ipairs(edited) do
      keep[f] = true
    end
    for _, cel in ipairs(layer.cels) do
      local f = cel.frameNumber
      if not produced[f] and not keep[f] then
        sprite:deleteCel(cel)
      end
    end
  else
    layer = sprite:newLayer()
    layer.name = choice.name
    -- right above the source, inside the source's group if it is in one
    local parent = source.parent
    if parent ~= nil and parent ~= sprite then
      layer.parent = parent
    end
    layer.stackIndex = source.stackIndex + 1
  end
  local props = layer.properties(P.import.PROPERTY_KEY)
  props.tween_of = source.name
  props.job = ctx.id
  for i, c in ipairs(cels) do
    local old = layer:cel(c.frame)
    if not (choice.action == "replace" and locked and locked[c.frame] and old) then
      if old then
        sprite:deleteCel(old)
      end
      local pos = Point(c.x, c.y)
      local cel = sprite:newCel(layer, c.frame, images[i], pos)
      mark(sprite, cel, images[i], pos, ctx.id)
    end
  end
  return layer
end

--- Imports done/<id>/ in one transaction. Returns the number of cels made
--- per layer, or nil and the lines to show (the sprite is then untouched).
function M.import_result(ctx)
  local sprite = ctx.sprite
  local frames = sprite.frames
  M.refusal = nil
  local result, rerr = read_json(join(ctx.paths.done, "result.json"))
  if not result and M.refusal then
    return nil, file_failure(ctx.root)
  end
  local o = { frame_count = #frames, last_duration = frames[#frames].duration }
  local plan, err
  local per_source = {}
  if ctx.layered then
    local safe = {}
    for i = 1, #ctx.sources do
      safe[i] = P.layers.safe_name(i)
    end
    plan, err = P.import.plan_layers(result, o, safe)
    if plan then
      for i = 1, #ctx.sources do
        per_source[i] = plan.layers[safe[i]]
      end
    end
  else
    plan, err = P.import.plan(result, o)
    if plan then
      per_source[1] = plan.cels
    end
  end
  if not plan then
    return nil, { err }
  end
  -- Read every frame first, so a bad file leaves the sprite untouched.
  local images = {}
  for i, cels in ipairs(per_source) do
    images[i] = {}
    local map = (sprite.colorMode == ColorMode.INDEXED) and palette_mapper(sprite, ctx.sources[i]) or nil
    for k, c in ipairs(cels) do
      local path = join(ctx.paths.done, c.file)
      local img, ierr = read_image(sprite, path, map)
      if not img then
        return nil, file_failure(ctx.root, "could not read " .. path .. ": " .. tostring(ierr))
      end
      images[i][k] = img
    end
  end
  local targets = targets_of(ctx, ctx.o)
  local cs, names = choices(ctx, targets)
  local replacing = {}
  for _, c in ipairs(cs) do
    if c.action == "replace" then
      replacing[#replacing + 1] = '"' .. c.name .. '"'
    end
  end
  if #replacing > 0 and app.isUIAvailable then
    local what = #replacing == 1 and ("the layer " .. replacing[1]) or ("the layers " .. P.locks.and_list(replacing))
    local answer = app.alert {
      title = "pixtween",
      text = { "Replace " .. what .. " that pixtween made last time?" },
      buttons = { "Replace", "Keep both" },
    }
    if answer ~= 1 then
      for i, c in ipairs(cs) do
        if c.action == "replace" then
          cs[i] = { action = "create", name = P.import.unique_name(names, c.name) }
          names[#names + 1] = cs[i].name
        end
      end
    end
  end
  if app.sprite ~= sprite then
    pcall(function() app.sprite = sprite end)
  end
  local label = ctx.layered and ("pixtween: tween " .. #ctx.sources .. " layers") or ("pixtween: tween " .. ctx.layer.name)
  local made = {}
  local frame_before = app.frame and app.frame.frameNumber
  app.transaction(label, function()
    for _ = 1, plan.add_frames do
      local f = sprite:newEmptyFrame(#sprite.frames + 1)
      f.duration = plan.new_duration
    end
    for i, source in ipairs(ctx.sources) do
      local l = place(ctx, source, cs[i], per_source[i], images[i], ctx.locked and ctx.locked[i])
      made[i] = l.name
    end
  end)
  ctx.layer_name = made[1]
  ctx.layer_names = made
  -- keep the artist on the layer and frame they tweened from (newEmptyFrame
  -- makes the new frame active), so running again replaces the tween
  pcall(function() app.layer = ctx.layer end)
  if frame_before then
    pcall(function() app.frame = sprite.frames[frame_before] end)
  end
  return #per_source[1]
end

---------------------------------------------------------------------------
-- Following a job

-- Seconds a job may wait in new/ (or be worked on in cur/) before a quiet
-- poll reads daemon.json, once for each of the two.
M.QUIET_DAEMON_CHECK = { queued = 10, running = 30 }

local function job_io(reads)
  return {
    is_dir = app.fs.isDirectory,
    read_json = reads and read_json or function()
      return nil
    end,
    join = join,
  }
end

--- Where the job is now (progress.job_state, plus "closed", daemon_gone
--- and, quiet, `elapsed` seconds since the job was submitted). A `quiet`
--- poll (the dialog's Timer, four times a second) looks at the folders
--- only, with app.fs.isDirectory, which asks no permission: it never reads
--- progress.json, reads error.json once when the job has failed, and reads
--- daemon.json at most twice per job (once when it has waited in new/, once
--- when it has been in cur/, for QUIET_DAEMON_CHECK s), so a user who lets
--- each file access through one at a time is not asked at every tick.
--- Otherwise (batch mode, where Aseprite never asks) it reads progress.json
--- and daemon.json at every poll.
function M.poll(ctx, quiet)
  if not sprite_is_open(ctx.sprite) then
    return { state = "closed" }
  end
  M.refusal = nil
  local st = P.progress.job_state(job_io(not quiet), ctx.paths)
  if quiet and st.state == "failed" then
    st = P.progress.job_state(job_io(true), ctx.paths)
    if M.refusal then
      st.refused = file_failure(ctx.root)
    end
  end
  if quiet then
    st.elapsed = os.time() - (ctx.submitted_at or os.time())
  end
  -- A job between two folders (a daemon renaming it) is not lost yet: allow 2 s.
  if st.state == "missing" then
    ctx.missing_since = ctx.missing_since or os.time()
    if os.time() - ctx.missing_since <= 2 then
      return { state = "running", stage = "moving" }
    end
  else
    ctx.missing_since = nil
  end
  if quiet then
    if st.state ~= ctx.last_state then
      ctx.last_state, ctx.daemon_gone = st.state, nil
    end
    local wait = M.QUIET_DAEMON_CHECK[st.state]
    if wait then
      ctx.since = ctx.since or {}
      ctx.checked = ctx.checked or {}
      ctx.since[st.state] = ctx.since[st.state] or os.time()
      if not ctx.checked[st.state] and os.time() - ctx.since[st.state] >= wait then
        ctx.checked[st.state] = true
        ctx.daemon_gone = not M.daemon_alive(ctx.root) and not M.refusal
        M.refusal = nil
      end
      st.daemon_gone = ctx.daemon_gone
    end
  elseif st.state == "queued" or st.state == "running" then
    if not M.daemon_alive(ctx.root) then
      st.daemon_gone = true
    end
  end
  return st
end

M.TERMINAL = { done = true, failed = true, missing = true, closed = true }

--- Ends a job in a terminal state. Returns the number of cels imported, or
--- nil and the lines to show (nil alone when the sprite was closed).
function M.finish(ctx, st)
  if st.state == "closed" then
    M.cancel(ctx) -- the sprite is gone: stop the daemon's work, import nothing
    return nil
  end
  ctx.finished = true
  M.active[ctx.id] = nil
  if st.state == "done" then
    return M.import_result(ctx)
  elseif st.state == "failed" then
    if st.refused then
      return nil, st.refused
    end
    local lines = { "the daemon could not tween layer " .. ctx.layer.name .. ": " .. tostring(st.message) }
    if st.field then
      lines[#lines + 1] = "(in " .. tostring(st.field) .. ")"
    end
    if st.retry then
      lines[#lines + 1] = "(the daemon's machine failed, not your sprite: free some disk space and tween again)"
    end
    return nil, lines
  end
  return nil, { "the job folder " .. ctx.paths.new .. " disappeared" }
end

--- Without an event loop (batch mode) a Timer never ticks: poll synchronously
--- until the job ends or `timeout` seconds have passed (then it is cancelled).
function M.wait(ctx, timeout)
  local start = os.time()
  while true do
    local st = M.poll(ctx)
    if M.TERMINAL[st.state] then
      local n, lines = M.finish(ctx, st)
      if not n and not lines then
        lines = { "the sprite was closed while the job ran: the job was cancelled" }
      end
      return n, lines
    end
    if st.daemon_gone then
      M.cancel(ctx)
      return nil, M.no_daemon_lines(ctx.root)
    end
    if os.time() - start > timeout then
      M.cancel(ctx)
      return nil, { "no result from the daemon after " .. timeout .. " s: the job was cancelled",
        "(a larger --script-param timeout=SECONDS waits longer)" }
    end
    sleep(0.05)
  end
end

---------------------------------------------------------------------------
-- Batch mode: the whole tween from app.params, without a dialog

local function find_layer(layers, name, found)
  for _, l in ipairs(layers) do
    if l.name == name then
      found[#found + 1] = l
    end
    if l.isGroup then
      find_layer(l.layers, name, found)
    end
  end
  return found
end

local function image_layers(layers, out)
  for _, l in ipairs(layers) do
    if l.isGroup then
      image_layers(l.layers, out)
    elseif l.isImage then
      out[#out + 1] = l
    end
  end
  return out
end

-- The layer to tween: by name, else the active layer (menu command), else
-- the only image layer (batch.lua with `layer` required otherwise).
local function batch_layer(sprite, name, opts)
  if name then
    local found = find_layer(sprite.layers, name, {})
    if #found == 0 then
      local names = {}
      for _, l in ipairs(image_layers(sprite.layers, {})) do
        names[#names + 1] = '"' .. l.name .. '"'
      end
      return nil, "the sprite has no layer \"" .. name .. "\" (its layers: " .. table.concat(names, ", ") .. ")"
    elseif #found > 1 then
      return nil, "the sprite has " .. #found .. " layers named \"" .. name .. "\": rename one of them"
    end
    return found[1]
  end
  if opts.layer_from_ui then
    return app.layer
  end
  local all = image_layers(sprite.layers, {})
  if #all == 1 then
    return all[1]
  end
  return nil, "missing parameter layer: the sprite has " .. #all .. " layers, give --script-param layer=NAME"
end

local function frame_of(f)
  return f and f.frameNumber or nil
end

--- The image layers selected in the timeline (app.range.layers of a layer
--- or cel range; Aseprite lists them in creation order, so callers sort them
--- with M.top_first); with no range, or a range of frames (which spans every
--- layer), the active layer.
function M.selected_layers()
  local out = {}
  local ok, range = pcall(function() return app.range end)
  local frames_only = ok and range and RangeType and range.type == RangeType.FRAMES
  if ok and range and not range.isEmpty and not frames_only then
    for _, l in ipairs(range.layers or {}) do
      if l.isImage and not l.isGroup then
        out[#out + 1] = l
      end
    end
  end
  if #out == 0 and app.layer then
    out[1] = app.layer
  end
  return out
end

-- The layers to tween: `layers` (names, comma-separated), else `layer` or
-- the selection / only layer (batch_layer); a list of one or more.
local function batch_sources(sprite, o, opts)
  if o.layers then
    local out = {}
    for _, name in ipairs(P.layers.split(o.layers)) do
      local l, err = batch_layer(sprite, name, {})
      if not l then
        return nil, "parameter layers: " .. err
      end
      out[#out + 1] = l
    end
    if #out == 0 then
      return nil, "parameter layers: give layer names separated by commas"
    end
    return out
  end
  if not o.layer and opts.layer_from_ui then
    local sel = M.selected_layers()
    if #sel > 0 then
      return sel
    end
  end
  local layer, lerr = batch_layer(sprite, o.layer, opts)
  if not layer then
    return nil, lerr
  end
  return { layer }
end

--- A whole tween without a dialog: options from `params` (see params.lua),
--- `opts` = { strict, required = {names}, layer_from_ui = bool,
--- defaults = { root, method, easing, threshold, deformation } }.
--- Returns true and the line to print, or nil and the lines to print.
function M.batch(params, opts)
  opts = opts or {}
  local defaults = opts.defaults or {}
  local o, perr = P.params.read(params, {
    strict = opts.strict,
    required = opts.required,
    methods = P.job.METHODS,
    easings = P.job.EASINGS,
    deformations = P.job.DEFORMATIONS,
  })
  if not o then
    return nil, { perr }
  end
  local sprite = app.sprite
  if not sprite then
    return nil, { "no sprite is open: give the .aseprite file before --script (aseprite -b IN.aseprite ... --script batch.lua)" }
  end
  local sources, lerr = batch_sources(sprite, o, opts)
  if not sources then
    return nil, { lerr or "select the image layer to animate (or give --script-param layer=NAME)" }
  end
  for _, layer in ipairs(sources) do
    if not layer or layer.isGroup or not layer.isImage then
      return nil, { layer and ("layer \"" .. layer.name .. "\" is not an image layer")
        or "select the image layer to animate (or give --script-param layer=NAME)" }
    end
  end
  sources = M.top_first(sprite, sources)
  local layer = sources[1]
  local unlock, uerr = P.locks.parse_frames(o.unlock)
  if not unlock then
    return nil, { uerr }
  end
  local names = names_of(sources)
  if #sources > 1 then
    local ok, cerr = P.layers.check(names)
    if not ok then
      return nil, { cerr }
    end
    local idx, ierr = P.layers.lines_index(names, o.lines)
    if idx == false then
      return nil, { "parameter lines: " .. ierr }
    end
  end
  if o.out then
    local dir = app.fs.filePath(o.out)
    if dir ~= "" and not app.fs.isDirectory(dir) then
      return nil, { "parameter out: the folder " .. dir .. " does not exist" }
    end
  end
  local threshold, terr = P.job.parse_threshold(o.threshold or defaults.threshold)
  if threshold == nil then
    return nil, { "parameter threshold: " .. terr }
  end
  local r = M.root(o.root or defaults.root)
  if not r then
    return nil, { "no job folder: give --script-param root=FOLDER (the folder of pixtween watch)" }
  end
  local ctx, info = M.prepare(sprite, sources, r)
  if not ctx then
    return nil, info
  end
  local src = o.source or o.from or frame_of(app.frame) or 1
  local job_o, no_range = M.job_options(sprite, layer, info, src, {
    from = o.from, to = o.to, method = o.method, easing = o.easing, threshold = threshold, target = o.target,
    deformation = o.deformation,
  }, defaults)
  if job_o.to == nil then
    M.discard(ctx)
    return nil, { no_range .. " (or give --script-param to=FRAME)" }
  end
  if ctx.layered then
    local _, default = P.layers.options(names)
    job_o.lines = o.lines or default
  end
  job_o.unticked = {}
  for i = 1, #sources do
    job_o.unticked[i] = unlock
  end
  local ok, serr = M.submit(ctx, job_o)
  if not ok then
    M.discard(ctx)
    return nil, serr
  end
  local n, lines = M.wait(ctx, o.timeout or defaults.timeout or M.DEFAULTS.timeout)
  if not n then
    return nil, lines
  end
  if not o.out then
    local made = {}
    for i, name in ipairs(ctx.layer_names or { ctx.layer_name }) do
      made[i] = '"' .. name .. '"'
    end
    return true, "done " .. n .. " frames -> " .. (#made > 1 and "layers " or "layer ") .. table.concat(made, ", ")
      .. " (not saved: no out parameter)"
  end
  local saved, err = save_sprite(sprite, o.out)
  if not saved or not app.fs.isFile(o.out) then
    return nil, { "could not save " .. o.out .. (saved and "" or (": " .. tostring(err))) }
  end
  return true, "done " .. n .. " frames -> " .. o.out
end

--- Prints the outcome of M.batch: `pixtween: done ...` or `pixtween: error: ...`.
function M.report(ok, res)
  if ok then
    print("pixtween: " .. res)
    return
  end
  if type(res) == "string" then
    res = { res }
  end
  for i, l in ipairs(res) do
    print((i == 1 and "pixtween: error: " or "pixtween: ") .. l)
  end
end

return M
