-- load.lua: loads the extension's modules from its folder.
--
-- Aseprite runs extension.lua (the menu commands) and batch.lua (the batch
-- script) as plain files, so neither can rely on `require` finding
-- pixtween/*.lua. Both call this loader with the extension's folder and get
-- the same modules: the pure ones (paths, job, anchors, import, progress,
-- params, layers, locks: the decisions) and glue.lua (the Aseprite calls of
-- one tween).
-- Usage: local P = dofile(DIR .. "/pixtween/load.lua")(DIR)
return function(dir)
  local sep = (app and app.fs and app.fs.pathSeparator) or "/"
  local function path(name)
    return dir .. sep .. "pixtween" .. sep .. name .. ".lua"
  end
  local P = {}
  for _, name in ipairs({ "paths", "job", "anchors", "import", "progress", "params", "layers", "locks" }) do
    P[name] = dofile(path(name))
  end
  P.glue = assert(loadfile(path("glue")))(P)
  return P
end
