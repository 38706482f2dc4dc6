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
M.DEFAULTS = { method = "optimized", easing = "ease-in-out", threshold = "auto", timeout = 300 }

local function join(...)
  return app.fs.joinPath(...)
end
M.join = join

local function sep()
  return app.fs.pathSeparator or "/"
end

local function read_file(path)
  local f = io.open(path, "rb")
  if not f then
    return nil
  end
  local s = f:read("a")
  f:close()
  return s
end

local function write_file(path, text)
  local f, err = io.open(path, "wb")
  if not f then
    return nil, err
  end
  f:write(text)
  f:close()
  return true
end

local function read_json(path)
  local s = read_file(path)
  if not s then
    return nil
  end
  local ok, v = pcall(json.decode, s)
  if ok and type(v) == "table" then
    return v
  end
  return nil
end

-- Removes a folder this extension wrote (its files, then the folder).
local function remove_tree(dir)
  if not app.fs.isDirectory(dir) then
    return
  end
  for _, name in ipairs(app.fs.listFiles(dir)) do
    os.remove(join(dir, name))
  end
  app.fs.removeDirectory(dir)
end

local function sleep(seconds)
  if app.os and app.os.windows then
    os.execute("ping -n 1 -w " .. math.floor(seconds * 1000) .. " 127.0.0.1 >NUL")
  else
    os.execute("sleep " .. seconds)
  end
end

local function sprite_is_open(sprite)
  for _, s in ipairs(app.sprites) do
    if s == sprite then
      return true
    end
  end
  return false
end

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
  '   Editor > "Prefer slice keyframes" first), or add a slice named NAME@F',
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

-- Every layer's place in the stack, bottom = 1 (a group's layers below the group).
local function stack_positions(layers, pos, n)
  for _, l in ipairs(layers) do
    if l.isGroup then
      n = stack_positions(l.layers, pos, n)
    end
    n = n + 1
    pos[l] = n
  end
  return n
end

--- `layers` sorted top first, the order of a layered job (protocol: the
--- composite is drawn from its last layer up).
function M.top_first(sprite, layers)
  local pos = {}
  stack_positions(sprite.layers, pos, 0)
  local out = {}
  for i, l in ipairs(layers) do
    out[i] = l
  end
  table.sort(out, function(a, b)
    return (pos[a] or 0) > (pos[b] or 0)
  end)
  return out
end

--- Checks the daemon, exports the layer (or each of a list of layers, top
--- first: one sheet per layer, layers.lua) into ROOT/tmp/<id>/ and reads the
--- anchors (from the first sheet: slices are sprite-wide). Returns ctx, info
--- (anchors.from_sheet) — or nil and the lines to show.
function M.prepare(sprite, layer_or_list, r)
  local sources = layer_or_list
  if type(sources) ~= "table" or sources.name ~= nil or #sources == 0 then
    sources = { layer_or_list }
  end
  sources = M.top_first(sprite, sources)
  local layered = #sources > 1
  if layered then
    local ok, err = P.layers.check(names_of(sources))
    if not ok then
      return nil, { err }
    end
  end
  if not M.daemon_alive(r) then
    return nil, M.no_daemon_lines(r)
  end
  local id = P.job.new_id(sources[1].name, os.time(), math.random(0, 999999))
  local ctx = { sprite = sprite, layer = sources[1], sources = sources, layered = layered, id = id, root = r,
    paths = P.paths.job_paths(r, id, sep()) }
  app.fs.makeAllDirectories(ctx.paths.tmp)
  local first
  for i, l in ipairs(sources) do
    local json_name, png_name
    if layered then
      json_name, png_name = P.layers.sheet_files(i)
    end
    export_layer(l, ctx.paths.tmp, json_name, png_name)
    local sheet = read_json(join(ctx.paths.tmp, json_name or P.job.SHEET_JSON))
    if not sheet then
      remove_tree(ctx.paths.tmp)
      return nil, { "Aseprite did not write the sprite sheet of layer \"" .. l.name .. "\" into " .. ctx.paths.tmp }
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

-- The layer each source's frames go to: the choice of import.choose_layer.
local function choices(sprite, targets)
  local layers = {}
  for i, l in ipairs(sprite.layers) do
    layers[i] = { name = l.name, ours = is_ours(l), layer = l }
  end
  local out = {}
  for i, t in ipairs(targets) do
    local c = P.import.choose_layer(layers, t)
    if c.action == "replace" then
      c.layer = layers[c.index].layer
    end
    out[i] = c
  end
  return out, layers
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
  local cs = choices(ctx.sprite, targets_of(ctx, o))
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

-- Writes the kept edited cels as full-canvas PNGs into tmp/<id>/ and returns
-- the job's `locked` entries (1-based frames) and, per source, the set of locked frames.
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
      local canvas = Image(sprite.spec)
      canvas:drawImage(cel.image, cel.position)
      if sprite.colorMode == ColorMode.INDEXED then
        canvas:saveAs { filename = join(ctx.paths.tmp, file), palette = sprite.palettes[1] }
      else
        canvas:saveAs(join(ctx.paths.tmp, file))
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
--- = edited frames to redo). Returns true or nil, message.
function M.submit(ctx, o)
  if ctx.layered then
    local idx, lerr = P.layers.lines_index(names_of(ctx.sources), o.lines)
    if idx == false then
      return nil, lerr
    end
    o.layers = P.layers.entries(#ctx.sources, idx)
  end
  o.locked, ctx.locked = write_locks(ctx, o)
  local job, err = P.job.build(o)
  if not job then
    return nil, err
  end
  local ok, werr = write_file(join(ctx.paths.tmp, "job.json"), json.encode(job))
  if not ok then
    return nil, "could not write job.json: " .. tostring(werr)
  end
  app.fs.makeAllDirectories(join(ctx.root, "new"))
  local renamed, rerr = os.rename(ctx.paths.tmp, ctx.paths.new)
  if not renamed then
    return nil, "could not move the job into " .. ctx.paths.new .. ": " .. tostring(rerr)
  end
  ctx.submitted = true
  ctx.o = o
  M.active[ctx.id] = M.active[ctx.id] or { ctx = ctx }
  return true
end

--- Cancels a job: cancel/<id> once submitted, else its tmp folder goes.
function M.cancel(ctx)
  if ctx.submitted and not ctx.finished then
    app.fs.makeAllDirectories(ctx.paths.cancel_dir)
    write_file(ctx.paths.cancel, "")
  elseif not ctx.submitted then
    remove_tree(ctx.paths.tmp)
  end
  ctx.finished = true
  local a = M.active[ctx.id]
  if a and a.timer then
    a.timer:stop()
  end
  M.active[ctx.id] = nil
end

---------------------------------------------------------------------------
-- Import

local function read_image(sprite, path)
  local img = Image { fromFile = path }
  if not img then
    return nil
  end
  if img.colorMode ~= sprite.colorMode then
    -- back to the sprite's colour mode (indexed or grayscale)
    local conv = Image(img.width, img.height, sprite.colorMode)
    conv:drawImage(img)
    img = conv
  end
  return img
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
    if source.parent ~= sprite then
      layer.parent = source.parent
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
  local result = read_json(join(ctx.paths.done, "result.json"))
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
    for k, c in ipairs(cels) do
      local img = read_image(sprite, join(ctx.paths.done, c.file))
      if not img then
        return nil, { "could not read " .. join(ctx.paths.done, c.file) }
      end
      images[i][k] = img
    end
  end
  local targets = targets_of(ctx, ctx.o)
  local cs, layers = choices(sprite, targets)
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
      local names = {}
      for i, l in ipairs(layers) do
        names[i] = l.name
      end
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
  -- keep the artist on the layer they tweened, so running again replaces the tween
  pcall(function() app.layer = ctx.layer end)
  return #per_source[1]
end

---------------------------------------------------------------------------
-- Following a job

--- Where the job is now (progress.job_state, plus "closed" and daemon_gone).
function M.poll(ctx)
  if not sprite_is_open(ctx.sprite) then
    return { state = "closed" }
  end
  local st = P.progress.job_state({
    is_dir = app.fs.isDirectory,
    read_json = read_json,
    join = join,
  }, ctx.paths)
  -- A job between two folders (a daemon renaming it) is not lost yet: allow 2 s.
  if st.state == "missing" then
    ctx.missing_since = ctx.missing_since or os.time()
    if os.time() - ctx.missing_since <= 2 then
      return { state = "running", stage = "moving" }
    end
  else
    ctx.missing_since = nil
  end
  if st.state == "queued" or st.state == "running" then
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
    local lines = { "the daemon could not tween layer " .. ctx.layer.name .. ": " .. tostring(st.message) }
    if st.field then
      lines[#lines + 1] = "(in " .. tostring(st.field) .. ")"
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
--- or cel range); with no range, or a range of frames (which spans every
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
--- defaults = { root, method, easing, threshold } }.
--- Returns true and the line to print, or nil and the lines to print.
function M.batch(params, opts)
  opts = opts or {}
  local defaults = opts.defaults or {}
  local o, perr = P.params.read(params, {
    strict = opts.strict,
    required = opts.required,
    methods = P.job.METHODS,
    easings = P.job.EASINGS,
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
    return nil, { serr }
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
  local saved, err = pcall(function() sprite:saveAs(o.out) end)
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
