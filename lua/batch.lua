-- batch.lua: tween an .aseprite file from the command line, through Aseprite itself.
--
--   aseprite -b IN.aseprite --script-param layer=body --script-param out=OUT.aseprite \
--     [--script-param root=ROOT --script-param from=1 --script-param to=7 \
--      --script-param method=optimized --script-param easing=linear \
--      --script-param deformation=stretch \
--      --script-param timeout=120] --script PATH/TO/EXTENSION/batch.lua
--
-- The same tween as the menu command "Tween with pixtween…" (Kuo, Yang, Chu
-- 2016, "Feature-Aware Pixel Art Animation", run by `pixtween watch ROOT`):
-- it calls the same modules (pixtween/glue.lua: export, job, wait, import),
-- only without a dialog. Frames are 1-based as Aseprite shows them; from/to
-- default as in the dialog (the source frame to the last frame where an
-- anchor has a pose). The result is a new layer "<layer> tween" above the
-- layer, made in one transaction, saved to `out` (never over IN unless out
-- is IN). It prints `pixtween: done <n> frames -> OUT`, or
-- `pixtween: error: <message>` and ends with a Lua error (so `aseprite -b`
-- exits with a non-zero status) without writing `out`.
-- `--script-param layers=lines,flats` tweens several layers together (one
-- new layer above each, `lines=NAME|none` picks the line art); a re-run keeps
-- the cels edited by hand on pixtween's layer unless `unlock=3,7` lets it redo
-- them. The parameters are described in pixtween/params.lua.

-- This file's folder: where Aseprite found it (Lua's debug info), else the
-- `extension` parameter.
local function here()
  local ok, info = pcall(function()
    return debug.getinfo(1, "S")
  end)
  local src = ok and info and info.source or ""
  if src:sub(1, 1) == "@" then
    local dir = src:sub(2):match("^(.*)[/\\][^/\\]*$")
    if dir then
      return dir
    end
    return "."
  end
  local p = app.params and (app.params["pixtween_extension"] or app.params["extension"])
  if p and p ~= "" then
    return p
  end
  return nil
end

-- Prints the error and stops the script with a Lua error: Aseprite removes
-- os.exit (it raises "unsupported function 'exit'"), and an error at the top
-- of the script is what makes `aseprite -b` exit with a non-zero status.
local function fail(message, printed)
  if not printed then
    print("pixtween: error: " .. message)
  end
  error("pixtween: the tween failed (see the error above)", 0)
end

local dir = here()
if not dir then
  fail("cannot tell where batch.lua is: give --script-param extension=FOLDER")
end
local loaded, P = pcall(function()
  return dofile(dir .. "/pixtween/load.lua")(dir)
end)
if not loaded then
  fail("cannot load the pixtween modules from " .. dir .. ": " .. tostring(P))
end

local called, ok, res = pcall(P.glue.batch, app.params, { strict = true, required = { "out" } })
if not called then
  fail("unexpected Lua error (please report it): " .. tostring(ok))
end
P.glue.report(ok, res)
if not ok then
  fail(nil, true)
end
