-- progress.lua: what the daemon says about a job, read from the job folder.
--
-- The daemon (issue 4) moves a job new/<id> -> cur/<id> -> done/<id> or
-- failed/<id>, keeps cur/<id>/progress.json up to date
-- ({"state","stage","frames_done","frames_total","updated"}), writes
-- failed/<id>/error.json ({"format":"pixtween/1-error","kind","message","field"?,"retry"})
-- and rewrites ROOT/daemon.json every second; a `beat` older than 5 s means no
-- daemon is running. Pure: file access comes in as functions.
local M = {}

M.STALE_AFTER = 5

-- A whole number (a float from json.decode or tonumber included) as an
-- integer, else nil. Not math.tointeger: Aseprite's Lua floors with it
-- (math.tointeger(1.5) is 1 there), so 1.5 would pass as 1.
local function whole(v)
  if type(v) ~= "number" or v ~= v or v == math.huge or v == -math.huge or v ~= math.floor(v) then
    return nil
  end
  return math.floor(v)
end


local function days_from_civil(y, m, d)
  y = (m <= 2) and (y - 1) or y
  local era = (y >= 0 and y or y - 399) // 400
  local yoe = y - era * 400
  local mp = (m + 9) % 12
  local doy = (153 * mp + 2) // 5 + d - 1
  local doe = yoe * 365 + yoe // 4 - yoe // 100 + doy
  return era * 146097 + doe - 719468
end

--- Seconds since the Unix epoch of an RFC 3339 time ("2025-01-02T03:04:05.5Z",
--- "...+02:00"), or nil.
function M.parse_rfc3339(s)
  if type(s) ~= "string" then
    return nil
  end
  local y, mo, d, h, mi, sec, rest = s:match("^(%d%d%d%d)-(%d%d)-(%d%d)[Tt ](%d%d):(%d%d):(%d%d)(.*)$")
  if not y then
    return nil
  end
  local frac = 0
  local f = rest:match("^(%.%d+)")
  if f then
    frac = tonumber("0" .. f)
    rest = rest:sub(#f + 1)
  end
  local offset = 0
  if rest == "Z" or rest == "z" then
    offset = 0
  else
    local sign, oh, om = rest:match("^([+-])(%d%d):?(%d%d)$")
    if not sign then
      return nil
    end
    offset = (tonumber(oh) * 3600 + tonumber(om) * 60) * (sign == "+" and 1 or -1)
  end
  local days = days_from_civil(tonumber(y), tonumber(mo), tonumber(d))
  return days * 86400 + tonumber(h) * 3600 + tonumber(mi) * 60 + tonumber(sec) + frac - offset
end

--- A heartbeat as epoch seconds: RFC 3339 text, or a number of seconds
--- (milliseconds when it is too large to be seconds).
function M.beat_seconds(v)
  if type(v) == "number" then
    return v > 1e11 and v / 1000 or v
  end
  if type(v) == "string" then
    local n = tonumber(v)
    if n then
      return M.beat_seconds(n)
    end
    return M.parse_rfc3339(v)
  end
  return nil
end

--- Is a daemon alive? `doc` is daemon.json decoded (or nil), `now` epoch seconds.
--- Returns true, or false and why.
function M.daemon_alive(doc, now)
  if type(doc) ~= "table" then
    return false, "absent"
  end
  local beat = M.beat_seconds(doc.beat)
  if not beat then
    return false, "unreadable"
  end
  if now - beat > M.STALE_AFTER then
    return false, "stale"
  end
  return true
end

--- Where the job is. `io` = { is_dir = fn(path), read_json = fn(path) -> table|nil,
--- join = fn(a, b) }, `p` = paths.job_paths(...).
--- Returns { state = "done"|"failed"|"running"|"queued"|"missing", ... }.
function M.job_state(io, p)
  if io.is_dir(p.done) then
    return { state = "done", dir = p.done }
  end
  if io.is_dir(p.failed) then
    local err = io.read_json(io.join(p.failed, "error.json")) or {}
    return {
      state = "failed",
      dir = p.failed,
      kind = err.kind or "internal",
      message = err.message or "the job failed and the daemon wrote no error.json",
      field = err.field,
      -- the machine failed (no space, quota...), not the request: a retry may work
      retry = err.retry == true,
    }
  end
  if io.is_dir(p.cur) then
    local prog = io.read_json(io.join(p.cur, "progress.json")) or {}
    return {
      state = "running",
      stage = prog.stage,
      frames_done = prog.frames_done,
      frames_total = prog.frames_total,
    }
  end
  if io.is_dir(p.new) then
    return { state = "queued" }
  end
  return { state = "missing" }
end

--- One line for the progress label.
function M.describe(st)
  if st.state == "queued" then
    return "Waiting for the daemon to pick up the job…"
  elseif st.state == "running" then
    local done, total = whole(st.frames_done), whole(st.frames_total)
    local stage = st.stage or "working"
    if done and total and total > 0 then
      return string.format("%s: %d/%d frames", stage, done, total)
    end
    local secs = whole(st.elapsed)
    if not st.stage and secs then
      return "The daemon is tweening… (" .. secs .. " s)"
    end
    return stage .. "…"
  elseif st.state == "done" then
    return "Done."
  elseif st.state == "failed" then
    return "Failed: " .. tostring(st.message)
  end
  return "The job folder disappeared."
end

return M
