-- pixtween for Aseprite: "Tween with pixtween…" in the Frame and cel menus.
--
-- Thin glue between the editor and the pixtween daemon (`pixtween watch ROOT`),
-- which tweens pixel art without breaking its outlines (Kuo, Yang, Chu 2016,
-- "Feature-Aware Pixel Art Animation"). The extension exports the active layer
-- with Aseprite's own sprite-sheet export (anchors are slices), drops a
-- `pixtween/1-aseprite` job into ROOT/new/<id>/, follows it from folder to folder
-- and imports ROOT/done/<id>/ as a new layer in one undo step. Those steps are
-- pixtween/glue.lua, shared with batch.lua; the decisions live in pure modules
-- under pixtween/ (tested under plain Lua). This file holds the commands and
-- dialogs. Without a UI (aseprite -b) the tween command takes batch.lua's path.

local P = {}        -- the modules (pixtween/load.lua): pure decisions + glue
local G             -- P.glue: export, submit, follow, import (shared with batch.lua)
local plugin_ref    -- the Plugin object (preferences persist between sessions)

local function prefs()
  return plugin_ref.preferences
end

local function pref(key)
  local v = prefs()[key]
  if v == nil or v == "" then
    return G.DEFAULTS[key]
  end
  return v
end

-- The job folder: the batch parameter, else the Settings, else the daemon's default.
local function root()
  local r = P.params.get(app.params, "root")
  if r then
    return r
  end
  return G.root(prefs().root)
end

-- A message for the user: an alert in the editor, lines on stdout in batch mode.
local function tell(title, lines)
  if type(lines) == "string" then
    lines = { lines }
  end
  if app.isUIAvailable then
    app.alert { title = title, text = lines }
  else
    G.report(false, lines)
  end
end

---------------------------------------------------------------------------
-- The dialog (editor only)

-- Before the first tween (until one has come back), what Aseprite is about
-- to ask: its permission questions for the file accesses of
-- pixtween/glue.lua, the only file of the extension that touches files.
-- Returns true to go on.
local function explain_permissions(r)
  if prefs().permissions_seen then
    return true
  end
  local answer = app.alert {
    title = "pixtween: Aseprite will ask for permission",
    text = {
      "pixtween works through files in its job folder, " .. r .. ",",
      "and Aseprite asks before a script uses files. It will ask whether pixtween/glue.lua may:",
      "  - read files there (the daemon's heartbeat, the sprite sheet Aseprite exports, the frames",
      "    the daemon sends back), and",
      "  - write files there (the job, the frames you edited by hand, and renaming the job's",
      "    folder to hand it to the daemon).",
      "Tick \"Don't show this again\" (or \"Give full trust\") before Allow: otherwise Aseprite",
      "asks again at every file. Your sprite is not touched until the frames come back.",
    },
    buttons = { "Continue", "Cancel" },
  }
  return answer == 1
end

-- The dialog's check boxes of hand-edited frames: id "keep_<source>_<frame>".
local function keep_id(source, frame)
  return "keep_" .. source .. "_" .. frame
end

local function show_tween_dialog(ctx, o, info, note, edits)
  local dlg
  local timer
  local function on_close()
    if not ctx.finished then
      G.cancel(ctx)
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
  dlg:check { id = "stretch", text = "Allow squash and stretch", selected = o.deformation == "stretch" }
  if ctx.layered then
    local names = {}
    for i, l in ipairs(ctx.sources) do
      names[i] = l.name
    end
    local options, default = P.layers.options(names)
    dlg:label { id = "layers", label = "Layers:", text = table.concat(names, ", ") }
    dlg:combobox { id = "lines", label = "Line art:", option = default, options = options }
  else
    dlg:entry { id = "target", label = "New layer:", text = o.target }
  end
  -- Frames edited by hand since the last tween: kept unless unticked.
  for k, line in ipairs(G.edits_note(ctx, edits)) do
    dlg:label { id = "edits_" .. k, label = (k == 1) and "Kept:" or "", text = line }
  end
  for _, e in ipairs(edits) do
    for _, f in ipairs(e.frames) do
      local what = "Keep frame " .. f .. (ctx.layered and (" of " .. e.name) or "")
      dlg:check { id = keep_id(e.source, f), text = what, selected = true }
    end
  end
  dlg:label { id = "status", label = "Status:", text = note or ("Job folder: " .. ctx.root) }
  dlg:button {
    id = "ok",
    text = "Tween",
    focus = true,
    onclick = function()
      local d = dlg.data
      o.source_frame, o.from, o.to = d.source, d.from, d.to
      o.method, o.easing, o.threshold = d.method, d.easing, d.threshold
      o.deformation = d.stretch and "stretch" or "rigid"
      if ctx.layered then
        o.lines = d.lines
      else
        o.target = d.target
      end
      o.unticked = {}
      for _, e in ipairs(edits) do
        o.unticked[e.source] = {}
        for _, f in ipairs(e.frames) do
          if d[keep_id(e.source, f)] == false then
            o.unticked[e.source][f] = true
          end
        end
      end
      local ok, err = G.submit(ctx, o)
      if not ok then
        if #err > 1 then
          -- a file step failed (Aseprite refused a write): close the dialog,
          -- which removes what this tween wrote, and say why
          dlg:close()
          tell("pixtween", err)
        else
          dlg:modify { id = "status", text = err[1] }
        end
        return
      end
      dlg:modify { id = "ok", enabled = false }
      dlg:modify { id = "status", text = P.progress.describe({ state = "queued" }) }
      -- The Timer looks at the job folder quietly (folders only: no file is
      -- opened, so Aseprite asks nothing at a tick), and never runs twice at
      -- once (a question Aseprite shows while a tick reads a file lets the
      -- next tick run inside it).
      local busy = false
      local function tick()
        local st = G.poll(ctx, true)
        if G.TERMINAL[st.state] then
          timer:stop()
          local n, lines = G.finish(ctx, st)
          if n then
            prefs().permissions_seen = true
          elseif lines then
            tell("pixtween", lines)
          end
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
      end
      timer = Timer {
        interval = 0.25,
        ontick = function()
          if busy then
            return
          end
          busy = true
          local ok, err = pcall(tick)
          busy = false
          if not ok then
            timer:stop()
            G.cancel(ctx)
            pcall(function() dlg:close() end)
            tell("pixtween", { "pixtween stopped following the job: " .. tostring(err), "(please report it)" })
          end
        end,
      }
      G.active[ctx.id].timer = timer
      timer:start()
    end,
  }
  dlg:button {
    id = "cancel",
    text = "Cancel",
    onclick = function()
      local _, lines = G.cancel(ctx)
      dlg:close()
      if lines then
        tell("pixtween", lines)
      end
    end,
  }
  dlg:show { wait = false }
  return dlg
end

---------------------------------------------------------------------------
-- Commands

-- "Tween with pixtween…" on the layers selected in the timeline (one or
-- several: a layered job, the line art picked in the dialog), re-running over
-- pixtween's own layers keeps the cels edited by hand (locks.lua).
-- Aseprite calls onclick with no parameters, also
-- from a batch script (`app.command.PixtweenTween()`): without a UI it takes
-- batch.lua's path, with its options from app.params (pixtween/params.lua).
local function tween_command()
  if not app.isUIAvailable then
    local ok, res = G.batch(app.params, {
      layer_from_ui = true,
      defaults = { root = prefs().root, method = pref("method"), easing = pref("easing"),
        threshold = pref("threshold"), deformation = pref("deformation") },
    })
    G.report(ok, res)
    return ok
  end
  local sprite, frame = app.sprite, app.frame
  if not sprite then
    return tell("pixtween", "Open a sprite first.")
  end
  -- the layers selected in the timeline, else the active one
  local sources = G.selected_layers()
  local layer = sources[1]
  if not layer or layer.isGroup or not layer.isImage then
    return tell("pixtween", "Select the image layer to animate.")
  end
  local r = root()
  if not r then
    return tell("pixtween", "Set the job folder in pixtween: Settings.")
  end
  if #sprite.slices == 0 then
    return tell("pixtween", G.NO_ANCHORS)
  end
  if not explain_permissions(r) then
    return
  end
  local ctx, info = G.prepare(sprite, sources, r)
  if not ctx then
    return tell("pixtween", info)
  end
  local src = frame and frame.frameNumber or 1
  local o, no_range = G.job_options(sprite, ctx.layer, info, src, {}, {
    method = pref("method"), easing = pref("easing"), threshold = pref("threshold"),
    deformation = pref("deformation"),
  })
  o.to = o.to or src
  G.active[ctx.id] = { ctx = ctx }
  return show_tween_dialog(ctx, o, info, no_range, G.find_edits(ctx, o))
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
  dlg:check { id = "stretch", text = "Allow squash and stretch", selected = pref("deformation") == "stretch" }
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
      prefs().deformation = d.stretch and "stretch" or "rigid"
      dlg:close()
    end,
  }
  dlg:button { id = "cancel", text = "Cancel" }
  dlg:show { wait = false }
end

function init(plugin)
  plugin_ref = plugin
  P = dofile(app.fs.joinPath(plugin.path, "pixtween", "load.lua"))(plugin.path)
  G = P.glue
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
  for _, a in pairs(G.active) do
    G.cancel(a.ctx)
  end
end
