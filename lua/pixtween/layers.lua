-- layers.lua: which layers a tween takes, and which one is the line art.
--
-- A layered sprite (line art on its own layer over flat colours, shading, an
-- arm...) is tweened as one: the daemon builds one mesh over all the layers and
-- deforms every layer with it (issue 8; the paper's deformation, Kuo, Yang, Chu
-- 2016 §3, shared by the layers). The menu command takes the layers selected in
-- the timeline (app.range.layers), or the active layer. The user picks which
-- one is the line art: by default the first whose name contains "line",
-- "outline" or "ink" (any case), else none (then the daemon finds the outlines
-- in the composite, as for one layer). Aseprite layer names may hold spaces and
-- any character, the job's layer names may not (`[A-Za-z0-9_-]{1,64}`), so the
-- job names the layers `layer_1`, `layer_2`, ... in selection order and the
-- extension keeps the map. Pure: works on plain names.

local M = {}

M.NONE = "none" -- the dialog's choice "no line-art layer"
M.LINE_WORDS = { "line", "outline", "ink" }

--- Index of the default line-art layer among `names`, or nil.
function M.default_lines(names)
  for i, n in ipairs(names) do
    local low = tostring(n):lower()
    for _, w in ipairs(M.LINE_WORDS) do
      if low:find(w, 1, true) then
        return i
      end
    end
  end
  return nil
end

--- The job's name of the i-th selected layer.
function M.safe_name(i)
  return "layer_" .. i
end

--- The sheet files of the i-th layer inside the job folder.
function M.sheet_files(i)
  return M.safe_name(i) .. ".json", M.safe_name(i) .. ".png"
end

--- Checks a selection (`names` in selection order). Returns true, or nil
--- and a message (the export names layers, so two with one name cannot be told apart).
function M.check(names)
  if #names == 0 then
    return nil, "select the image layers to animate"
  end
  local seen = {}
  for _, n in ipairs(names) do
    if seen[n] then
      return nil, "two selected layers are named \"" .. n .. "\": rename one of them (Layer Properties)"
    end
    seen[n] = true
  end
  return true
end

--- The line-art choice (a layer name or M.NONE) as an index into `names`
--- (nil for none). Returns index_or_nil, or false and a message.
function M.lines_index(names, choice)
  if choice == nil or choice == "" or choice == M.NONE then
    return nil
  end
  for i, n in ipairs(names) do
    if n == choice then
      return i
    end
  end
  return false, "the line-art layer \"" .. tostring(choice) .. "\" is not one of the selected layers ("
    .. table.concat(names, ", ") .. ")"
end

--- The combobox options: every layer name, then M.NONE; and the default.
function M.options(names)
  local opts = {}
  for i, n in ipairs(names) do
    opts[i] = n
  end
  opts[#opts + 1] = M.NONE
  local d = M.default_lines(names)
  return opts, d and names[d] or M.NONE
end

--- The job's `layers` array: {name, sheet, role} per selected layer.
function M.entries(count, lines_index)
  local out = {}
  for i = 1, count do
    out[i] = { name = M.safe_name(i), sheet = (M.sheet_files(i)), role = (i == lines_index) and "lines" or "fill" }
  end
  return out
end

--- Splits the batch parameter `layers` ("lines,flats") into names.
function M.split(text)
  local out = {}
  for part in tostring(text or ""):gmatch("[^,]+") do
    local n = part:match("^%s*(.-)%s*$")
    if n ~= "" then
      out[#out + 1] = n
    end
  end
  return out
end

return M
