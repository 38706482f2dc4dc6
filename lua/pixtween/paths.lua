-- paths.lua: where pixtween's job folder is and the names inside it.
--
-- The extension talks to the daemon (`pixtween watch ROOT`) only through files
-- under ROOT, Maildir-style: a job is written to tmp/<id>/, renamed to new/<id>/,
-- claimed into cur/<id>/ and ends in done/<id>/ or failed/<id>/; an empty file
-- cancel/<id> asks for cancellation and daemon.json is the daemon's heartbeat
-- (docs/protocol.md, issue 4). Pure: no Aseprite API, so it runs under plain Lua.
local M = {}

--- Job ids the daemon accepts: [A-Za-z0-9_-]{1,64}.
function M.valid_id(id)
  return type(id) == "string" and #id >= 1 and #id <= 64 and id:match("^[A-Za-z0-9_-]+$") ~= nil
end

--- Joins path parts with `sep`, skipping empty parts and doubled separators.
function M.join(sep, ...)
  local out = ""
  for _, part in ipairs({ ... }) do
    if part ~= nil and part ~= "" then
      if out == "" then
        out = part
      elseif out:sub(-1) == sep or out:sub(-1) == "/" then
        out = out .. part
      else
        out = out .. sep .. part
      end
    end
  end
  return out
end

local function nonempty(s)
  return type(s) == "string" and s ~= ""
end

--- The daemon's default ROOT: $PIXTWEEN_HOME, else the platform's user data
--- folder + "pixtween" (what the `directories` crate calls data_dir):
--- %APPDATA% on Windows, ~/Library/Application Support on macOS,
--- $XDG_DATA_HOME or ~/.local/share elsewhere.
--- `getenv` is os.getenv (injected for tests), `os_name` is app.os.name.
function M.default_root(getenv, os_name, sep)
  local home = getenv("PIXTWEEN_HOME")
  if nonempty(home) then
    return home
  end
  if os_name == "Windows" then
    local appdata = getenv("APPDATA")
    if nonempty(appdata) then
      return M.join(sep, appdata, "pixtween")
    end
    return nil
  end
  local user_home = getenv("HOME")
  if os_name == "macOS" then
    if nonempty(user_home) then
      return M.join(sep, user_home, "Library", "Application Support", "pixtween")
    end
    return nil
  end
  local xdg = getenv("XDG_DATA_HOME")
  if nonempty(xdg) and xdg:sub(1, 1) == "/" then
    return M.join(sep, xdg, "pixtween")
  end
  if nonempty(user_home) then
    return M.join(sep, user_home, ".local", "share", "pixtween")
  end
  return nil
end

--- Every path of one job under `root`.
function M.job_paths(root, id, sep)
  assert(M.valid_id(id), "invalid job id")
  return {
    root = root,
    tmp = M.join(sep, root, "tmp", id),
    new = M.join(sep, root, "new", id),
    cur = M.join(sep, root, "cur", id),
    done = M.join(sep, root, "done", id),
    failed = M.join(sep, root, "failed", id),
    cancel_dir = M.join(sep, root, "cancel"),
    cancel = M.join(sep, root, "cancel", id),
    daemon = M.join(sep, root, "daemon.json"),
  }
end

--- True when `name` is a plain file name inside a folder (no separators, no ..).
function M.is_plain_file_name(name)
  return type(name) == "string" and name ~= "" and name ~= "." and name ~= ".."
    and not name:find("[/\\:]") and name:sub(1, 1) ~= "."
end

return M
