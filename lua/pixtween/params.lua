-- params.lua: the options of a tween without a dialog, read from app.params.
--
-- In batch mode (`aseprite -b IN --script-param key=value --script batch.lua`,
-- or `app.command.PixtweenTween()` from any batch script) there is no dialog:
-- the options the dialog would ask for come from Aseprite's script
-- parameters. Each option NAME may be given as `NAME` or as `pixtween_NAME`
-- (the prefixed form wins; it cannot clash with another script's parameters).
-- Frame numbers are 1-based, as Aseprite shows them; job.lua converts them to
-- the daemon's 0-based numbers (the job is the paper's keyframe input, Kuo,
-- Yang, Chu 2016 §3). Pure: works on a plain table of strings.
local M = {}

M.PREFIX = "pixtween_"

-- Every option, with what it holds (shown in error messages).
M.OPTIONS = {
  { name = "root", what = "the job folder of a running `pixtween watch`" },
  { name = "layer", what = "the name of the layer to tween" },
  { name = "out", what = "the file to save the tweened sprite to, e.g. OUT.aseprite" },
  { name = "source", what = "the frame (from 1) whose image is animated", int = true },
  { name = "from", what = "the first frame (from 1) to fill", int = true },
  { name = "to", what = "the last frame (from 1) to fill", int = true },
  { name = "method", what = "optimized, bresenham or nearest" },
  { name = "easing", what = "linear, ease-in, ease-out or ease-in-out" },
  { name = "threshold", what = "the outline threshold: auto or 0..255" },
  { name = "deformation", what = "rigid, or stretch to let the anchors squash, stretch and scale the art" },
  { name = "target", what = "the name of the new layer (default: \"<layer> tween\")" },
  { name = "timeout", what = "seconds to wait for the daemon (default 300)", seconds = true },
  -- Where batch.lua lives, for an Aseprite whose Lua cannot say it.
  { name = "extension", what = "the folder of the pixtween extension" },
  -- Layered tweens (layers.lua) and hand edits (locks.lua).
  { name = "layers", what = "the layers to tween together, names separated by commas" },
  { name = "lines", what = "which of those layers is the line art, or none" },
  { name = "unlock", what = "frames (from 1, e.g. 3,7) edited by hand that pixtween may redo" },
}

local KNOWN = {}
for _, o in ipairs(M.OPTIONS) do
  KNOWN[o.name] = o
end

local function member(list, v)
  for _, x in ipairs(list or {}) do
    if x == v then
      return true
    end
  end
  return false
end

--- The raw text of option `name`, or nil when it is absent or empty.
function M.get(params, name)
  local v = params and (params[M.PREFIX .. name] or params[name])
  if v == nil then
    return nil
  end
  v = tostring(v)
  if v == "" then
    return nil
  end
  return v
end

-- A frame number from 1 ("3"; not "1.5", "0", "x"). Not math.tointeger,
-- which floors in Aseprite's Lua (math.tointeger(1.5) is 1 there).
local function frame_number(text)
  local v = tonumber(text:match("^%s*(.-)%s*$"))
  local n = (v and v == v and v ~= math.huge and v == math.floor(v)) and math.floor(v) or nil
  if n and n >= 1 then
    return n
  end
  return nil
end

--- Reads the options. `opts` = { strict = bool (unknown names are errors),
--- required = {names}, methods = {...}, easings = {...}, deformations = {...} }.
--- Returns a table { root, layer, out, source, from, to, method, easing,
--- threshold, target, timeout, extension, layers, lines, unlock } (absent
--- options are nil; frames and timeout
--- are numbers), or nil and a message naming the parameter.
function M.read(params, opts)
  opts = opts or {}
  params = params or {}
  if opts.strict then
    local unknown = {}
    for k in pairs(params) do
      local key = tostring(k)
      local base = key:sub(1, #M.PREFIX) == M.PREFIX and key:sub(#M.PREFIX + 1) or key
      if not KNOWN[base] then
        unknown[#unknown + 1] = key
      end
    end
    table.sort(unknown)
    if #unknown > 0 then
      local names = {}
      for _, o in ipairs(M.OPTIONS) do
        names[#names + 1] = o.name
      end
      return nil, "unknown parameter " .. unknown[1] .. " (the parameters are: " .. table.concat(names, ", ") .. ")"
    end
  end
  local o = {}
  for _, opt in ipairs(M.OPTIONS) do
    local v = M.get(params, opt.name)
    if v ~= nil and opt.int then
      local n = frame_number(v)
      if not n then
        return nil, "parameter " .. opt.name .. " must be a frame number from 1 (got \"" .. v .. "\")"
      end
      o[opt.name] = n
    elseif v ~= nil and opt.seconds then
      local s = tonumber(v)
      if not s or s ~= s or s <= 0 or s == math.huge then
        return nil, "parameter " .. opt.name .. " must be a number of seconds above 0 (got \"" .. v .. "\")"
      end
      o[opt.name] = s
    else
      o[opt.name] = v
    end
  end
  for _, name in ipairs(opts.required or {}) do
    if o[name] == nil then
      return nil, "missing parameter " .. name .. ": give --script-param " .. name .. "=... ("
        .. KNOWN[name].what .. ")"
    end
  end
  if o.method and opts.methods and not member(opts.methods, o.method) then
    return nil, "parameter method must be one of " .. table.concat(opts.methods, ", ")
      .. " (got \"" .. o.method .. "\")"
  end
  if o.easing and opts.easings and not member(opts.easings, o.easing) then
    return nil, "parameter easing must be one of " .. table.concat(opts.easings, ", ")
      .. " (got \"" .. o.easing .. "\")"
  end
  if o.deformation and opts.deformations and not member(opts.deformations, o.deformation) then
    return nil, "parameter deformation must be one of " .. table.concat(opts.deformations, ", ")
      .. " (got \"" .. o.deformation .. "\")"
  end
  if o.from and o.to and o.to <= o.from then
    return nil, "parameter to (" .. o.to .. ") must be after from (" .. o.from .. ")"
  end
  if o.out and not o.out:match("[^/\\]%.[%w]+$") then
    return nil, "parameter out must name a file with an extension Aseprite saves, e.g. OUT.aseprite (got \""
      .. o.out .. "\")"
  end
  -- The tween is a new layer: only Aseprite's own format keeps it. (Saved as
  -- X.png, a sprite of several frames becomes X1.png ... XN.png and no X.png.)
  local ext = o.out and o.out:match("%.([%w]+)$")
  if ext and ext:lower() ~= "aseprite" and ext:lower() ~= "ase" then
    return nil, "parameter out must be an .aseprite or .ase file, e.g. OUT.aseprite (got \"" .. o.out
      .. "\"): the tween is a new layer, which only Aseprite's own format keeps (export frames from it afterwards)"
  end
  return o
end

return M
