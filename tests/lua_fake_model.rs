//! The fake Aseprite's permission model, where no transcript can pin it: the
//! transcripts run in batch mode, and batch mode never asks.
//!
//! What the fake follows (Aseprite's `src/app/script/security.cpp`, summarised
//! in `../shared/notes/aseprite-facts.md`, "Permissions"): in the GUI every
//! guarded call asks the user, per **Lua file that makes the call** and per
//! mode (read, write, execute); "allow" lets one call through and asks again
//! at the next; "Don't show this again" remembers that mode for that file;
//! "Give full trust" remembers every mode; a refusal is a Lua error from
//! `io.open`, `Image{fromFile=}`, `Image:saveAs`, `app.fs.make*`, and
//! `nil, message, EACCES` from `os.rename`/`os.remove`. Calls that only look
//! (`app.fs.isFile`, `isDirectory`, `listFiles`) and making a folder that
//! exists ask nothing.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test: unwrap is the assertion

use mlua::Lua;
use std::path::Path;

#[path = "lua_fake/native.rs"]
mod native;
use native::{eval, exec, fake_lua, temp_dir};

/// A Lua file in `dir` whose code makes the guarded calls (the prompts name it).
fn script(dir: &Path, name: &str, code: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, code).unwrap();
    p.to_string_lossy().into_owned()
}

/// The fake in GUI mode with `answer` given to every prompt; `data.txt` exists in `dir`.
fn gui(dir: &Path, answer: &str) -> Lua {
    std::fs::write(dir.join("data.txt"), "x").unwrap();
    let lua = fake_lua();
    exec(
        &lua,
        &format!(
            "app.isUIAvailable = true; DIR = {:?}; fake.on_permission = function() return {answer:?} end",
            dir.to_string_lossy()
        ),
    );
    lua
}

/// `mode:script-file-name` of every prompt shown so far.
fn prompts(lua: &Lua) -> Vec<String> {
    eval(
        lua,
        "local t = {} for i, p in ipairs(fake.prompts) do t[i] = p.mode .. ':' .. p.script:match('[^/]*$') end return t",
    )
}

const READ_TWICE: &str = r#"
  local a = io.open(DIR .. "/data.txt", "rb") a:close()
  local b = io.open(DIR .. "/data.txt", "rb") b:close()
"#;

#[test]
fn allow_alone_asks_again_at_every_call() {
    let dir = temp_dir("allow");
    let lua = gui(&dir, "allow");
    let a = script(&dir, "a.lua", READ_TWICE);
    exec(&lua, &format!("dofile({a:?})"));
    assert_eq!(prompts(&lua), ["read:a.lua", "read:a.lua"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn dont_show_again_remembers_one_mode_for_one_file() {
    let dir = temp_dir("always");
    let lua = gui(&dir, "always");
    let a = script(
        &dir,
        "a.lua",
        &format!(
            "{READ_TWICE}\nlocal w = io.open(DIR .. '/out.txt', 'wb') w:close() os.remove(DIR .. '/out.txt')"
        ),
    );
    let b = script(&dir, "b.lua", READ_TWICE);
    exec(&lua, &format!("dofile({a:?}); dofile({b:?})"));
    // a.lua: one read question, one write question (io.open "wb" and os.remove
    // are both writes); b.lua is another file and is asked again.
    assert_eq!(prompts(&lua), ["read:a.lua", "write:a.lua", "read:b.lua"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn full_trust_stops_every_question_from_that_file() {
    let dir = temp_dir("trust");
    let lua = gui(&dir, "trust");
    let a = script(
        &dir,
        "a.lua",
        &format!(
            "{READ_TWICE}\napp.fs.makeAllDirectories(DIR .. '/sub/dir')\nos.rename(DIR .. '/sub', DIR .. '/sub2')\nos.execute('true')"
        ),
    );
    exec(&lua, &format!("dofile({a:?})"));
    assert_eq!(prompts(&lua), ["read:a.lua"]);
    assert!(dir.join("sub2/dir").is_dir());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_refusal_is_an_error_or_eacces_and_looking_asks_nothing() {
    let dir = temp_dir("deny");
    let lua = gui(&dir, "deny");
    let a = script(
        &dir,
        "a.lua",
        r#"
  local out = {}
  out[#out + 1] = tostring(app.fs.isFile(DIR .. "/data.txt")) .. "," .. #app.fs.listFiles(DIR)
  out[#out + 1] = tostring(app.fs.makeAllDirectories(DIR))
  local ok, err = pcall(io.open, DIR .. "/data.txt", "rb")
  out[#out + 1] = tostring(ok) .. ":" .. tostring(err:find("doesn't have access", 1, true) ~= nil)
  ok = pcall(function() return Image{ fromFile = DIR .. "/data.txt" } end)
  out[#out + 1] = tostring(ok)
  ok = pcall(app.fs.makeAllDirectories, DIR .. "/new")
  out[#out + 1] = tostring(ok) .. ":" .. tostring(app.fs.isDirectory(DIR .. "/new"))
  local r, msg, code = os.rename(DIR .. "/data.txt", DIR .. "/moved.txt")
  out[#out + 1] = tostring(r) .. ":" .. tostring(code) .. ":" .. tostring(app.fs.isFile(DIR .. "/data.txt"))
  r, msg, code = os.remove(DIR .. "/data.txt")
  out[#out + 1] = tostring(r) .. ":" .. tostring(code)
  return table.concat(out, " ")
"#,
    );
    let got: String = eval(&lua, &format!("return dofile({a:?})"));
    assert_eq!(
        got,
        "true,2 true false:true false false:false nil:13:true nil:13"
    );
    assert_eq!(
        prompts(&lua),
        [
            "read:a.lua",
            "read:a.lua",
            "write:a.lua",
            "write:a.lua",
            "write:a.lua"
        ]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn batch_mode_never_asks() {
    let dir = temp_dir("batch");
    let lua = gui(&dir, "deny");
    exec(&lua, "app.isUIAvailable = false");
    let a = script(&dir, "a.lua", READ_TWICE);
    exec(&lua, &format!("dofile({a:?})"));
    assert!(prompts(&lua).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn decoded_json_cannot_be_assigned_into_and_saving_unknown_formats_is_refused() {
    let lua = fake_lua();
    let ok: bool = eval(
        &lua,
        "return (pcall(function() local v = json.decode('{\"a\": 1}'); v.a = 2 end))",
    );
    assert!(
        !ok,
        "assigning into decoded JSON is not pinned: the fake refuses it"
    );
    let dir = temp_dir("save");
    let ok: bool = eval(
        &lua,
        &format!(
            "local s = Sprite(2, 2); return (pcall(function() s:saveAs({:?}) end))",
            dir.join("x.bmp").to_string_lossy()
        ),
    );
    assert!(!ok);
    let _ = std::fs::remove_dir_all(&dir);
}
