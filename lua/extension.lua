-- pixtween for Aseprite: "Tween with pixtween…" in the Frame and cel menus.
--
-- Thin glue between the editor and the pixtween daemon (`pixtween watch ROOT`),
-- which tweens pixel art without breaking its outlines (Kuo, Yang, Chu 2016,
-- "Feature-Aware Pixel Art Animation"). The extension exports the active layer
-- with Aseprite's own sprite-sheet export (anchors are slices), drops a
-- `pixtween/1-aseprite` job into ROOT/new/<id>/, follows ROOT/cur/<id>/progress.json
-- and imports ROOT/done/<id>/ as a new layer in one undo step. The decisions
-- live in pure modules under pixtween/ (tested under plain Lua); this file only
-- calls the Aseprite API.

local P = {}        -- the pure modules
local plugin_ref    -- the Plugin object (preferences persist between sessions)
local active = {}   -- jobs in flight, by id: { ctx, timer }

local DEFAULTS = { method = "optimized", easing = "ease-in-out", threshold = "auto" }

local function join(...)
  return app.fs.joinPath(...)
end

local function sep()
  return app.fs.pathSeparator or "/"
end

local function prefs()
  return plugin_ref.preferences
end

local function pref(key)
  local v = prefs()[key]
  if v == nil or v == "" then
    return DEFAULTS[key]
  end
  return v
end

local function root()
  local r = app.params and app.params["pixtween_root"]
  if r and r ~= "" then
    return r
  end
  r = prefs().root
  if r and r ~= "" then
    return r
  end
  return P.paths.default_root(os.getenv, app.os and app.os.name, sep())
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

-- A message for the user: an alert in the editor, lines on stdout in batch mode.
local function tell(title, lines)
  if type(lines) == "string" then
    lines = { lines }
  end
  if app.isUIAvailable then
    app.alert { title = title, text = lines }
  else
    for _, l in ipairs(lines) do
      print("pixtween: " .. l)
    end
  end
end

local function no_daemon_lines(r)
  return {
    "No pixtween daemon is running on the job folder",
    r,
    "Start it in a terminal with:",
    '    pixtween watch "' .. r .. '"',
    "and leave it running, then tween again. (The folder is set in pixtween: Settings.)",
  }
end

local NO_ANCHORS = {
  "This sprite has no anchors. pixtween moves the sprite by a few anchor points:",
  "1. On the source frame, put anchors on the joints that should move",
  "   (Frame > pixtween: Add anchor, or slices drawn with the Slice tool).",
  "2. On a later frame, move them to the new pose (turn on Edit > Preferences >",
  '   Editor > "Prefer slice keyframes" first), or add a slice named NAME@F',
  "   to place anchor NAME on frame F.",
}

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

local function daemon_alive(r)
  return P.progress.daemon_alive(read_json(join(r, "daemon.json")), os.time())
end

---------------------------------------------------------------------------
-- Export and submit

-- Aseprite's own sheet export of one layer: the sheet JSON is the only place
-- where per-frame slice keys (the anchors' poses) can be read.
local function export_layer(layer, dir)
  app.command.ExportSpriteSheet {
    ui = false,
    askOverwrite = false,
    recent = false,
    type = SpriteSheetType.HORIZONTAL,
    dataFormat = SpriteSheetDataFormat.JSON_ARRAY,
    layer = layer.name,
    textureFilename = join(dir, P.job.SHEET_PNG),
    dataFilename = join(dir, P.job.SHEET_JSON),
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

-- Writes job.json into tmp/<id>/ and renames the folder into new/<id>/.
local function submit(ctx, o)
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
  active[ctx.id] = active[ctx.id] or { ctx = ctx }
  return true
end

local function cancel(ctx)
  if ctx.submitted and not ctx.finished then
    app.fs.makeAllDirectories(ctx.paths.cancel_dir)
    write_file(ctx.paths.cancel, "")
  elseif not ctx.submitted then
    remove_tree(ctx.paths.tmp)
  end
  ctx.finished = true
  local a = active[ctx.id]
  if a and a.timer then
    a.timer:stop()
  end
  active[ctx.id] = nil
end

---------------------------------------------------------------------------
-- Import

local function is_ours(layer)
  local ok, v = pcall(function()
    return layer.properties(P.import.PROPERTY_KEY).tween_of
  end)
  return ok and v ~= nil
end

local function import_result(ctx)
  local sprite, source = ctx.sprite, ctx.layer
  local frames = sprite.frames
  local plan, err = P.import.plan(read_json(join(ctx.paths.done, "result.json")), {
    frame_count = #frames,
    last_duration = frames[#frames].duration,
  })
  if not plan then
    tell("pixtween", err)
    return false
  end
  -- Read every frame first, so a bad file leaves the sprite untouched.
  local images = {}
  for i, c in ipairs(plan.cels) do
    local img = Image { fromFile = join(ctx.paths.done, c.file) }
    if not img then
      tell("pixtween", "could not read " .. join(ctx.paths.done, c.file))
      return false
    end
    if img.colorMode ~= sprite.colorMode then
      -- back to the sprite's colour mode (indexed or grayscale)
      local conv = Image(img.width, img.height, sprite.colorMode)
      conv:drawImage(img)
      img = conv
    end
    images[i] = img
  end
  local layers, names = {}, {}
  for i, l in ipairs(sprite.layers) do
    layers[i] = { name = l.name, ours = is_ours(l), layer = l }
    names[i] = l.name
  end
  local choice = P.import.choose_layer(layers, ctx.o.target or P.import.default_layer_name(source.name))
  if choice.action == "replace" and app.isUIAvailable then
    local answer = app.alert {
      title = "pixtween",
      text = { 'Replace the layer "' .. choice.name .. '" that pixtween made last time?' },
      buttons = { "Replace", "Keep both" },
    }
    if answer ~= 1 then
      choice = { action = "create", name = P.import.unique_name(names, choice.name) }
    end
  end
  if app.sprite ~= sprite then
    pcall(function() app.sprite = sprite end)
  end
  app.transaction("pixtween: tween " .. source.name, function()
    if choice.action == "replace" then
      sprite:deleteLayer(layers[choice.index].layer)
    end
    local layer = sprite:newLayer()
    layer.name = choice.name
    local props = layer.properties(P.import.PROPERTY_KEY)
    props.tween_of = source.name
    props.job = ctx.id
    if source.parent ~= sprite then
      layer.parent = source.parent
    end
    layer.stackIndex = source.stackIndex + 1
    for _ = 1, plan.add_frames do
      local f = sprite:newEmptyFrame(#sprite.frames + 1)
      f.duration = plan.new_duration
    end
    for i, c in ipairs(plan.cels) do
      sprite:newCel(layer, c.frame, images[i], Point(c.x, c.y))
    end
  end)
  -- keep the artist on the layer they tweened, so running again replaces the tween
  pcall(function() app.layer = source end)
  return true
end

---------------------------------------------------------------------------
-- Following a job

local function poll(ctx)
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
    local alive = daemon_alive(ctx.root)
    if not alive then
      st.daemon_gone = true
    end
  end
  return st
end

local TERMINAL = { done = true, failed = true, missing = true, closed = true }

local function finish(ctx, st)
  if st.state == "closed" then
    cancel(ctx) -- the sprite is gone: stop the daemon's work, import nothing
    return false
  end
  ctx.finished = true
  active[ctx.id] = nil
  if st.state == "done" then
    return import_result(ctx)
  elseif st.state == "failed" then
    local lines = { "pixtween could not tween this layer:", tostring(st.message) }
    if st.field then
      lines[#lines + 1] = "(in " .. tostring(st.field) .. ")"
    end
    tell("pixtween", lines)
  else
    tell("pixtween", "The job folder " .. ctx.paths.new .. " disappeared.")
  end
  return false
end

-- Batch mode has no event loop for a Timer: poll synchronously.
local function wait_batch(ctx)
  local timeout = tonumber(app.params["pixtween_timeout"]) or 300
  local start = os.time()
  while true do
    local st = poll(ctx)
    if TERMINAL[st.state] then
      return finish(ctx, st)
    end
    if st.daemon_gone then
      cancel(ctx)
      tell("pixtween", no_daemon_lines(ctx.root))
      return false
    end
    if os.time() - start > timeout then
      cancel(ctx)
      tell("pixtween", "No result after " .. timeout .. " s: the job was cancelled.")
      return false
    end
    sleep(0.05)
  end
end

---------------------------------------------------------------------------
-- The dialog (editor only)

local function show_tween_dialog(ctx, o, info, note)
  local dlg
  local timer
  local function on_close()
    if not ctx.finished then
      cancel(ctx)
    end
  end
  dlg = Dialog { title = "Tween with pixtween", onclose = on_close }
  dlg:label { id = "anchors", label = "Anchors:", text = table.concat(info.names, ", ") }
  dlg:number { id = "source", label = "Source frame:", text = tostring(o.source_frame), decimals = 0 }
  dlg:number { id = "from", label = "Fill frames from:", text = tostring(o.from), decimals = 0 }
  dlg:number { id = "to", label = "to:", text = tostring(o.to), decimals = 0 }
  dlg:combobox { id = "method", label = "Method:", option = o.method, options = P.job.METHODS }
  dlg:combobox { id = "easing", label = "Easing:", option = o.easing, options = P.job.EASINGS }
  dlg:entry { id = "threshold", label = "Outline threshold:", text = tostring(o.threshold) }
  dlg:entry { id = "target", label = "New layer:", text = o.target }
  dlg:label { id = "status", label = "Status:", text = note or ("Job folder: " .. ctx.root) }
  dlg:button {
    id = "ok",
    text = "Tween",
    focus = true,
    onclick = function()
      local d = dlg.data
      o.source_frame, o.from, o.to = d.source, d.from, d.to
      o.method, o.easing, o.threshold, o.target = d.method, d.easing, d.threshold, d.target
      local ok, err = submit(ctx, o)
      if not ok then
        dlg:modify { id = "status", text = err }
        return
      end
      dlg:modify { id = "ok", enabled = false }
      dlg:modify { id = "status", text = P.progress.describe({ state = "queued" }) }
      timer = Timer {
        interval = 0.25,
        ontick = function()
          local st = poll(ctx)
          if TERMINAL[st.state] then
            timer:stop()
            finish(ctx, st)
            if st.state ~= "closed" then
              dlg:close()
            end
            return
          end
          if st.daemon_gone then
            dlg:modify { id = "status", text = "No daemon is running: start pixtween watch \"" .. ctx.root .. "\"" }
          else
            dlg:modify { id = "status", text = P.progress.describe(st) }
          end
        end,
      }
      active[ctx.id].timer = timer
      timer:start()
    end,
  }
  dlg:button {
    id = "cancel",
    text = "Cancel",
    onclick = function()
      cancel(ctx)
      dlg:close()
    end,
  }
  dlg:show { wait = false }
  return dlg
end

---------------------------------------------------------------------------
-- Commands

local function tween_command()
  local sprite, layer, frame = app.sprite, app.layer, app.frame
  if not sprite then
    return tell("pixtween", "Open a sprite first.")
  end
  if not layer or layer.isGroup or not layer.isImage then
    return tell("pixtween", "Select the image layer to animate.")
  end
  local r = root()
  if not r then
    return tell("pixtween", "Set the job folder in pixtween: Settings.")
  end
  if not daemon_alive(r) then
    return tell("pixtween: no daemon", no_daemon_lines(r))
  end
  local id = P.job.new_id(layer.name, os.time(), math.random(0, 999999))
  local ctx = { sprite = sprite, layer = layer, id = id, root = r, paths = P.paths.job_paths(r, id, sep()) }
  app.fs.makeAllDirectories(ctx.paths.tmp)
  export_layer(layer, ctx.paths.tmp)
  local sheet = read_json(join(ctx.paths.tmp, P.job.SHEET_JSON))
  if not sheet then
    remove_tree(ctx.paths.tmp)
    return tell("pixtween", "Aseprite did not write the sprite sheet into " .. ctx.paths.tmp)
  end
  local info = P.anchors.from_sheet(sheet)
  if #info.names == 0 then
    remove_tree(ctx.paths.tmp)
    return tell("pixtween: no anchors", NO_ANCHORS)
  end
  local src = frame and frame.frameNumber or 1
  local from, to_or_err = P.anchors.default_range(info, src)
  local o = {
    layer = layer.name,
    source_frame = src,
    from = from or src,
    to = from and to_or_err or src,
    frame_count = #sprite.frames,
    method = pref("method"),
    easing = pref("easing"),
    threshold = pref("threshold"),
    target = P.import.default_layer_name(layer.name),
  }
  if app.isUIAvailable then
    active[id] = { ctx = ctx }
    return show_tween_dialog(ctx, o, info, from == nil and to_or_err or nil)
  end
  -- Batch mode: options come from --script-param pixtween_<name>=value.
  local p = app.params
  o.source_frame = tonumber(p["pixtween_source"]) or o.source_frame
  o.from = tonumber(p["pixtween_from"]) or o.from
  o.to = tonumber(p["pixtween_to"]) or o.to
  o.method = p["pixtween_method"] or o.method
  o.easing = p["pixtween_easing"] or o.easing
  o.threshold = p["pixtween_threshold"] or o.threshold
  o.target = p["pixtween_layer"] or o.target
  local ok, err = submit(ctx, o)
  if not ok then
    remove_tree(ctx.paths.tmp)
    return tell("pixtween", err)
  end
  return wait_batch(ctx)
end

local function add_anchor_command()
  local sprite = app.sprite
  if not sprite then
    return tell("pixtween", "Open a sprite first.")
  end
  local names = {}
  for _, s in ipairs(sprite.slices) do
    names[#names + 1] = s.name
  end
  local name = P.anchors.next_name(names)
  local x, y
  local sel = sprite.selection
  if sel and not sel.isEmpty then
    local b = sel.bounds
    x, y = P.anchors.center(b.x, b.y, b.width, b.height)
  elseif app.editor and app.editor.spritePos then
    local m = app.editor.spritePos
    x, y = m.x, m.y
  end
  if not x or x < 0 or y < 0 or x >= sprite.width or y >= sprite.height then
    x, y = P.anchors.center(0, 0, sprite.width, sprite.height)
  end
  app.transaction("pixtween: Add anchor", function()
    local s = sprite:newSlice(Rectangle(x, y, 1, 1))
    s.name = name
  end)
  if not app.isUIAvailable then
    print("pixtween: added " .. name .. " at " .. x .. "," .. y)
  end
end

local function settings_command()
  local r = root() or ""
  if not app.isUIAvailable then
    print("pixtween: job folder " .. r)
    return
  end
  local dlg = Dialog { title = "pixtween: Settings" }
  dlg:entry { id = "root", label = "Job folder:", text = r }
  dlg:label { label = "Start the daemon on it:", text = 'pixtween watch "' .. r .. '"' }
  dlg:combobox { id = "method", label = "Method:", option = pref("method"), options = P.job.METHODS }
  dlg:combobox { id = "easing", label = "Easing:", option = pref("easing"), options = P.job.EASINGS }
  dlg:entry { id = "threshold", label = "Outline threshold:", text = tostring(pref("threshold")) }
  dlg:label { id = "status", text = "" }
  dlg:button {
    id = "ok",
    text = "OK",
    onclick = function()
      local d = dlg.data
      local t, err = P.job.parse_threshold(d.threshold)
      if t == nil then
        dlg:modify { id = "status", text = err }
        return
      end
      prefs().root = d.root
      prefs().method = d.method
      prefs().easing = d.easing
      prefs().threshold = t
      dlg:close()
    end,
  }
  dlg:button { id = "cancel", text = "Cancel" }
  dlg:show { wait = false }
end

function init(plugin)
  plugin_ref = plugin
  local function load(name)
    return dofile(app.fs.joinPath(plugin.path, "pixtween", name .. ".lua"))
  end
  P.paths, P.job, P.anchors = load("paths"), load("job"), load("anchors")
  P.import, P.progress = load("import"), load("progress")
  local has_sprite = function()
    return app.sprite ~= nil
  end
  local tween = { title = "Tween with pixtween…", onclick = tween_command, onenabled = has_sprite }
  for id, group in pairs({ PixtweenTween = "cel_animation", PixtweenTweenFrame = "frame_popup_new",
    PixtweenTweenCel = "cel_popup_new" }) do
    plugin:newCommand { id = id, title = tween.title, group = group, onclick = tween.onclick, onenabled = has_sprite }
  end
  plugin:newCommand { id = "PixtweenAddAnchor", title = "pixtween: Add anchor", group = "cel_animation",
    onclick = add_anchor_command, onenabled = has_sprite }
  plugin:newCommand { id = "PixtweenSettings", title = "pixtween: Settings", group = "cel_animation",
    onclick = settings_command }
end

function exit(plugin)
  for _, a in pairs(active) do
    cancel(a.ctx)
  end
end
