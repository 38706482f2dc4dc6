//! The Aseprite extension (lua/) under plain Lua 5.4 and a fake Aseprite.
//!
//! No Aseprite binary exists on CI, so the extension runs inside mlua against
//! `tests/lua_fake/app.lua`, a fake of the documented Lua API. The fake is held
//! to the real editor: every transcript in `../shared/aseprite/transcripts/`
//! must print exactly its `.expected` under the fake, and the fake's
//! `ExportSpriteSheet` must write the knight's sheet exactly as the real
//! export in `../shared/aseprite/keyed/` (tests that need `../shared` say so
//! and pass when it is absent). The pure modules (job, anchors, import, paths,
//! progress) are tested directly; the extension end to end is tested against a
//! fake daemon thread that follows the job-folder protocol (issue 4).

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test: unwrap is the assertion

use mlua::{Lua, Table};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use pixtween::cli::package;

#[path = "lua_fake/native.rs"]
mod native;
use native::{fake_lua, pure_lua};

fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn lua_dir() -> PathBuf {
    manifest_dir().join("lua")
}

/// `../shared/aseprite` beside the clone (CI), or beside a parent folder (a git
/// worktree one level deeper), or `$PIXTWEEN_SHARED/aseprite`.
fn shared_aseprite() -> Option<PathBuf> {
    if let Some(s) = std::env::var_os("PIXTWEEN_SHARED") {
        let p = PathBuf::from(s).join("aseprite");
        return p.is_dir().then_some(p);
    }
    manifest_dir()
        .ancestors()
        .skip(1)
        .take(3)
        .map(|a| a.join("shared/aseprite"))
        .find(|p| p.is_dir())
}

/// A fresh empty folder under the system temp dir.
fn temp_dir(tag: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let p = std::env::temp_dir().join(format!(
        "pixtween-lua-{}-{}-{}",
        tag,
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(&p).unwrap();
    p
}

// ---------------------------------------------------------------------------
// Native helpers the fake needs (PNG, JSON with float numbers, folders).

fn run(lua: &Lua, code: &str) {
    if let Err(e) = lua.load(code).exec() {
        panic!("Lua error: {e}");
    }
}

fn out_lines(lua: &Lua) -> Vec<String> {
    let fake: Table = lua.globals().get("fake").unwrap();
    let out: Vec<String> = fake.get("out").unwrap();
    out
}

// ---------------------------------------------------------------------------
// Conformance of the fake against the real editor.

#[test]
fn transcripts_print_what_real_aseprite_printed() {
    let Some(shared) = shared_aseprite() else {
        println!("skipped: ../shared/aseprite is absent, the transcripts cannot be checked");
        return;
    };
    let dir = shared.join("transcripts");
    let mut scripts: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "lua"))
        .collect();
    scripts.sort();
    assert!(
        scripts.len() >= 5,
        "expected the transcripts in {}",
        dir.display()
    );
    let mut failures = Vec::new();
    for script in &scripts {
        let expected = std::fs::read_to_string(script.with_extension("expected")).unwrap();
        let lua = fake_lua();
        let tmp = temp_dir("transcript");
        let app: Table = lua.globals().get("app").unwrap();
        let params: Table = app.get("params").unwrap();
        params
            .set("dir", tmp.to_string_lossy().to_string())
            .unwrap();
        let code = std::fs::read_to_string(script).unwrap();
        if let Err(e) = lua.load(code).set_name(script.to_string_lossy()).exec() {
            failures.push(format!("{}: Lua error {e}", script.display()));
            continue;
        }
        let got = out_lines(&lua);
        let want: Vec<&str> = expected.lines().collect();
        for (i, w) in want.iter().enumerate() {
            let g = got.get(i).map(String::as_str).unwrap_or("<missing>");
            if g != *w {
                failures.push(format!(
                    "{} line {}:\n  real: {w}\n  fake: {g}",
                    script.file_name().unwrap().to_string_lossy(),
                    i + 1
                ));
            }
        }
        if got.len() > want.len() {
            failures.push(format!(
                "{}: extra lines {:?}",
                script.display(),
                &got[want.len()..]
            ));
        }
        let _ = std::fs::remove_dir_all(&tmp);
    }
    assert!(
        failures.is_empty(),
        "fake differs from real Aseprite:\n{}",
        failures.join("\n")
    );
}

/// Builds the knight of `keyed/` in the fake: 7 frames of 0.1 s, layer `body`
/// with source.png as the one cel (frame 1), tag `turn`, slices a0..a2 keyed on frames 0 and 6.
fn build_knight(lua: &Lua, shared: &Path, mode: &str) {
    let src = shared.join("source.png");
    run(
        lua,
        &format!(
            r#"
        local src = Image{{ fromFile = {src:?} }}
        local spr = Sprite(src.width, src.height, ColorMode.{mode})
        local body = spr.layers[1]
        body.name = "body"
        if spr.colorMode == ColorMode.INDEXED then
          -- palette: transparent 0, then the source's colours in scan order
          local colors, seen = {{ {{0, 0, 0, 0}} }}, {{}}
          for y = 0, src.height - 1 do for x = 0, src.width - 1 do
            local v = src:getPixel(x, y)
            if app.pixelColor.rgbaA(v) > 0 and not seen[v] then
              seen[v] = true
              colors[#colors + 1] = {{ app.pixelColor.rgbaR(v), app.pixelColor.rgbaG(v), app.pixelColor.rgbaB(v), 255 }}
            end
          end end
          fake.set_palette(spr, colors)
        end
        for i = 2, 7 do spr:newEmptyFrame(i) end
        local img = Image(spr.spec)
        if spr.colorMode == ColorMode.INDEXED then
          -- RGB -> indexed by the sprite's own palette (drawImage would map
          -- through the palette last changed, which is not this one)
          local pal, index = spr.palettes[1], {{}}
          for i = 1, #pal - 1 do index[pal:getColor(i).rgbaPixel] = i end
          for y = 0, src.height - 1 do for x = 0, src.width - 1 do
            local v = src:getPixel(x, y)
            if app.pixelColor.rgbaA(v) > 0 then img:drawPixel(x, y, index[v]) end
          end end
        else
          img:drawImage(src)
        end
        spr:newCel(body, 1, img, Point(0, 0)) -- the real knight has its one cel on frame 1
        local tag = spr:newTag(1, 7)
        tag.name = "turn"
        local rest = {{ a2 = {{20, 21}}, a1 = {{13, 21}}, a0 = {{16, 13}} }}
        local turned = {{ a2 = {{18, 22}}, a1 = {{11, 19}}, a0 = {{18, 13}} }}
        for _, name in ipairs({{ "a2", "a1", "a0" }}) do
          local s = spr:newSlice(Rectangle(rest[name][1], rest[name][2], 1, 1))
          s.name = name
          fake.set_slice_key(s, 6, Rectangle(turned[name][1], turned[name][2], 1, 1))
        end
        knight = spr
        "#
        ),
    );
}

fn export_knight(lua: &Lua, out: &Path) {
    run(
        lua,
        &format!(
            r#"
        app.command.ExportSpriteSheet{{ ui=false, askOverwrite=false, type=SpriteSheetType.HORIZONTAL,
          dataFormat=SpriteSheetDataFormat.JSON_ARRAY, layer="body", textureFilename={png:?},
          dataFilename={json:?}, listSlices=true, listTags=true, listLayers=true, filenameFormat="{{frame}}" }}
        "#,
            png = out.join("sheet.png").to_string_lossy(),
            json = out.join("sheet.json").to_string_lossy(),
        ),
    );
}

fn same_shape(a: &serde_json::Value, b: &serde_json::Value, at: &str, errs: &mut Vec<String>) {
    use serde_json::Value as J;
    match (a, b) {
        (J::Object(x), J::Object(y)) => {
            let kx: Vec<&String> = x.keys().collect();
            let ky: Vec<&String> = y.keys().collect();
            if kx != ky {
                errs.push(format!("{at}: keys {kx:?} vs {ky:?}"));
            }
            for (k, v) in x {
                if let Some(w) = y.get(k) {
                    same_shape(v, w, &format!("{at}.{k}"), errs);
                }
            }
        }
        (J::Array(x), J::Array(y)) => {
            if x.len() != y.len() {
                errs.push(format!("{at}: {} vs {} elements", x.len(), y.len()));
            }
            for (i, (v, w)) in x.iter().zip(y).enumerate() {
                same_shape(v, w, &format!("{at}[{i}]"), errs);
            }
        }
        (x, y) => {
            if std::mem::discriminant(x) != std::mem::discriminant(y) {
                errs.push(format!("{at}: {x} vs {y}"));
            }
        }
    }
}

#[test]
fn fake_export_of_the_knight_matches_the_real_keyed_export() {
    let Some(shared) = shared_aseprite() else {
        println!("skipped: ../shared/aseprite is absent, the real export cannot be compared");
        return;
    };
    let lua = fake_lua();
    build_knight(&lua, &shared, "RGB");
    let out = temp_dir("knight");
    export_knight(&lua, &out);
    let real_text = std::fs::read_to_string(shared.join("keyed/sheet.json")).unwrap();
    let fake_text = std::fs::read_to_string(out.join("sheet.json")).unwrap();
    let real: serde_json::Value = serde_json::from_str(&real_text).unwrap();
    let fake: serde_json::Value = serde_json::from_str(&fake_text).unwrap();
    let mut errs = Vec::new();
    same_shape(&fake, &real, "$", &mut errs);
    assert!(errs.is_empty(), "shape differs: {errs:#?}");
    // Beyond the shape, every value is the real one (the fake reports the same version).
    assert_eq!(fake, real);
    assert_eq!(
        fake_text, real_text,
        "the fake writes the real file byte for byte"
    );
    let a = image::open(out.join("sheet.png")).unwrap().to_rgba8();
    let b = image::open(shared.join("keyed/sheet.png"))
        .unwrap()
        .to_rgba8();
    assert_eq!(a.dimensions(), b.dimensions());
    let diff: Vec<(u32, u32, [u8; 4], [u8; 4])> = a
        .enumerate_pixels()
        .filter(|(x, y, p)| {
            let q = b.get_pixel(*x, *y);
            // Fully transparent pixels are equal whatever their colour bytes.
            *p != q && !(p[3] == 0 && q[3] == 0)
        })
        .map(|(x, y, p)| (x, y, p.0, b.get_pixel(x, y).0))
        .take(5)
        .collect();
    assert!(
        diff.is_empty(),
        "sheet pixels differ (x, y, fake, real): {diff:?}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn fake_export_of_an_indexed_knight_is_marked_i8_with_the_same_pixels() {
    let Some(shared) = shared_aseprite() else {
        println!("skipped: ../shared/aseprite is absent");
        return;
    };
    let lua = fake_lua();
    build_knight(&lua, &shared, "INDEXED");
    let out = temp_dir("knight-i8");
    export_knight(&lua, &out);
    let real: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(shared.join("indexed/sheet.json")).unwrap())
            .unwrap();
    let fake: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sheet.json")).unwrap()).unwrap();
    assert_eq!(fake, real);
    let a = image::open(out.join("sheet.png")).unwrap().to_rgba8();
    let b = image::open(shared.join("indexed/sheet.png"))
        .unwrap()
        .to_rgba8();
    assert!(
        a.pixels()
            .zip(b.pixels())
            .all(|(p, q)| p == q || (p[3] == 0 && q[3] == 0))
    );
    let _ = std::fs::remove_dir_all(&out);
}

// ---------------------------------------------------------------------------
// Pure modules under plain Lua 5.4.

#[test]
fn job_module_builds_the_aseprite_job_with_integer_zero_based_frames() {
    let lua = pure_lua();
    run(
        &lua,
        r#"
        local job = require "pixtween.job"
        local paths = require "pixtween.paths"
        local j = assert(job.build{ layer = "body", source_frame = 1.0, from = 1, to = 7.0, frame_count = 7,
          method = "bresenham", easing = "linear", threshold = "40" })
        assert(j.format == "pixtween/1-aseprite" and j.sheet == "sheet.json" and j.layer == "body")
        assert(j.source_frame == 0 and math.type(j.source_frame) == "integer")
        assert(j.frames.from == 0 and j.frames.to == 6 and math.type(j.frames.to) == "integer")
        assert(j.method == "bresenham" and j.easing == "linear" and j.features.threshold == 40)
        assert(math.type(j.features.threshold) == "integer")
        local d = assert(job.build{ layer = "body", source_frame = 2, from = 2, to = 9, frame_count = 7 })
        assert(d.method == "optimized" and d.easing == "ease-in-out" and d.features.threshold == "auto")
        assert(d.frames.to == 8, "a range past the last frame is allowed: frames are added on import")
        local function fails(o, pat)
          local r, err = job.build(o)
          assert(r == nil and err:find(pat), "expected failure " .. pat .. ", got " .. tostring(err))
        end
        local base = { layer = "body", source_frame = 1, from = 1, to = 7, frame_count = 7 }
        local function with(k, v) local t = {} for a, b in pairs(base) do t[a] = b end t[k] = v return t end
        fails(with("threshold", "300"), "threshold")
        fails(with("threshold", "dark"), "threshold")
        fails(with("method", "rotsprite"), "unknown method")
        fails(with("easing", "bounce"), "unknown easing")
        fails(with("to", 1), "one frame")
        fails(with("from", 9), "range")
        fails(with("source_frame", 8), "source frame")
        fails(with("source_frame", 1.5), "source frame")
        fails(with("layer", ""), "name")
        for _, name in ipairs({ "body", "a very long layer name with spaces / and slashes ünïcode and more", "" }) do
          local id = job.new_id(name, 1700000000, 999999)
          assert(paths.valid_id(id), "invalid id " .. id)
        end
        assert(not paths.valid_id("../x") and not paths.valid_id(string.rep("a", 65)) and not paths.valid_id(""))
        "#,
    );
}

#[test]
fn paths_module_finds_the_daemons_default_root_and_job_folders() {
    let lua = pure_lua();
    run(
        &lua,
        r#"
        local paths = require "pixtween.paths"
        local function env(t) return function(k) return t[k] end end
        assert(paths.default_root(env{ PIXTWEEN_HOME = "/srv/pt", HOME = "/h" }, "Linux", "/") == "/srv/pt")
        assert(paths.default_root(env{ HOME = "/h" }, "Linux", "/") == "/h/.local/share/pixtween")
        assert(paths.default_root(env{ HOME = "/h", XDG_DATA_HOME = "/x/data" }, "Linux", "/") == "/x/data/pixtween")
        assert(paths.default_root(env{ HOME = "/h", XDG_DATA_HOME = "relative" }, "Linux", "/") == "/h/.local/share/pixtween")
        assert(paths.default_root(env{ HOME = "/Users/a" }, "macOS", "/") == "/Users/a/Library/Application Support/pixtween")
        assert(paths.default_root(env{ APPDATA = [[C:\Users\a\AppData\Roaming]] }, "Windows", "\\") == [[C:\Users\a\AppData\Roaming\pixtween]])
        assert(paths.default_root(env{}, "Linux", "/") == nil)
        local p = paths.job_paths("/r/", "ase-1", "/")
        assert(p.tmp == "/r/tmp/ase-1" and p.new == "/r/new/ase-1" and p.cur == "/r/cur/ase-1")
        assert(p.done == "/r/done/ase-1" and p.failed == "/r/failed/ase-1" and p.cancel == "/r/cancel/ase-1")
        assert(p.daemon == "/r/daemon.json")
        assert(not pcall(paths.job_paths, "/r", "a/b", "/"))
        assert(paths.is_plain_file_name("frame_0000.png") and not paths.is_plain_file_name("../x.png"))
        assert(not paths.is_plain_file_name("/etc/passwd") and not paths.is_plain_file_name([[a\b]]))
        "#,
    );
}

#[test]
fn anchors_module_reads_keys_and_name_at_frame_slices() {
    let lua = pure_lua();
    // A sheet authored here, as Aseprite writes it (slices newest first, numbers as floats).
    run(
        &lua,
        r#"
        local anchors = require "pixtween.anchors"
        local sheet = { meta = { slices = {
          { name = "tail@3", keys = { { frame = 0.0, bounds = { x = -2.0, y = 5.0, w = 4.0, h = 3.0 }, pivot = { x = 1.0, y = 2.0 } } } },
          { name = "head", keys = { { frame = 0.0, bounds = { x = 4.0, y = 3.0, w = 1.0, h = 1.0 } },
                                    { frame = 5.0, bounds = { x = 6.0, y = 2.0, w = 3.0, h = 3.0 } } } },
          { name = "tail", keys = { { frame = 0.0, bounds = { x = 0.0, y = 0.0, w = 2.0, h = 2.0 } } } },
        } } }
        local info = anchors.from_sheet(sheet)
        assert(#info.names == 2 and info.names[1] == "head" and info.names[2] == "tail")
        assert(info.poses.head[0].x == 4 and info.poses.head[0].y == 3)
        assert(info.poses.head[5].x == 7 and info.poses.head[5].y == 3, "centre of a 3x3 key")
        assert(info.poses.tail[0].x == 0.5 and info.poses.tail[0].y == 0.5, "centre of a 2x2 slice")
        assert(info.poses.tail[2].x == -1 and info.poses.tail[2].y == 7, "pivot relative to the bounds")
        assert(table.concat(info.pose_frames, ",") == "0,2,5")
        local from, to = anchors.default_range(info, 1)
        assert(from == 1 and to == 6)
        from, to = anchors.default_range(info, 4)
        assert(from == 4 and to == 6)
        local none, err = anchors.default_range(info, 6)
        assert(none == nil and err:find("NAME@F"))
        assert(#anchors.from_sheet({ meta = {} }).names == 0)
        local b, f = anchors.parse_name("a0@7"); assert(b == "a0" and f == 7)
        b, f = anchors.parse_name("a0@0"); assert(b == "a0@0" and f == nil)
        b, f = anchors.parse_name("@3"); assert(b == "@3" and f == nil)
        assert(anchors.next_name({}) == "anchor1")
        assert(anchors.next_name({ "anchor1", "anchor3@5", "x", "anchorX" }) == "anchor4")
        local cx, cy = anchors.center(10, 4, 5, 2); assert(cx == 12 and cy == 4)
        "#,
    );
}

#[test]
fn anchors_module_agrees_on_the_real_keyed_named_and_probe_exports() {
    let Some(shared) = shared_aseprite() else {
        println!("skipped: ../shared/aseprite is absent");
        return;
    };
    let lua = pure_lua();
    native::install_native(&lua).unwrap();
    let dir = shared.to_string_lossy().to_string();
    lua.globals().set("SHARED", dir).unwrap();
    run(
        &lua,
        r#"
        local anchors = require "pixtween.anchors"
        local function load(name)
          local f = assert(io.open(SHARED .. "/" .. name .. "/sheet.json")); local s = f:read("a"); f:close()
          return anchors.from_sheet(__native.json_decode(s))
        end
        local twin_rest = { a0 = { 16, 13 }, a1 = { 13, 21 }, a2 = { 20, 21 } }
        local twin_pose = { a0 = { 18, 13 }, a1 = { 11, 19 }, a2 = { 18, 22 } }
        for _, which in ipairs({ "keyed", "indexed", "named" }) do
          local info = load(which)
          assert(table.concat(info.names, ",") == "a0,a1,a2", which)
          assert(table.concat(info.pose_frames, ",") == "0,6", which)
          for name, p in pairs(twin_rest) do
            assert(info.poses[name][0].x == p[1] and info.poses[name][0].y == p[2], which .. " rest " .. name)
            local q = twin_pose[name]
            assert(info.poses[name][6].x == q[1] and info.poses[name][6].y == q[2], which .. " pose " .. name)
          end
          local from, to = anchors.default_range(info, 1)
          assert(from == 1 and to == 7, which)
        end
        local probe = load("probe")
        assert(probe.poses.tail[2].x == -1 and probe.poses.tail[2].y == 7)
        assert(probe.poses.head[0].x == 4 and probe.poses.head[0].y == 3)
        "#,
    );
}

#[test]
fn progress_module_reads_heartbeats_and_job_states() {
    let lua = pure_lua();
    run(
        &lua,
        r#"
        local progress = require "pixtween.progress"
        assert(progress.parse_rfc3339("1970-01-01T00:00:00Z") == 0)
        assert(progress.parse_rfc3339("2000-03-01T00:00:00+01:00") == 951865200)
        assert(progress.parse_rfc3339("2024-02-29T12:30:15.250Z") == 1709209815.25)
        assert(progress.parse_rfc3339("yesterday") == nil)
        local now = 1709209820
        assert(progress.daemon_alive({ beat = "2024-02-29T12:30:15Z" }, now) == true)
        local ok, why = progress.daemon_alive({ beat = "2024-02-29T12:30:10Z" }, now + 1)
        assert(ok == false and why == "stale")
        assert(progress.daemon_alive({ beat = now - 2 }, now) == true)
        assert(progress.daemon_alive({ beat = (now - 2) * 1000 }, now) == true, "milliseconds")
        assert(select(2, progress.daemon_alive(nil, now)) == "absent")
        assert(select(2, progress.daemon_alive({ pid = 1 }, now)) == "unreadable")
        local dirs, files = {}, {}
        local io_ = { is_dir = function(p) return dirs[p] end, read_json = function(p) return files[p] end,
                      join = function(a, b) return a .. "/" .. b end }
        local p = { new = "R/new/j", cur = "R/cur/j", done = "R/done/j", failed = "R/failed/j" }
        assert(progress.job_state(io_, p).state == "missing")
        dirs["R/new/j"] = true
        assert(progress.job_state(io_, p).state == "queued")
        dirs["R/new/j"] = nil; dirs["R/cur/j"] = true
        files["R/cur/j/progress.json"] = { state = "running", stage = "optimize", frames_done = 3.0, frames_total = 12.0 }
        local st = progress.job_state(io_, p)
        assert(st.state == "running" and progress.describe(st) == "optimize: 3/12 frames")
        dirs["R/cur/j"] = nil; dirs["R/failed/j"] = true
        files["R/failed/j/error.json"] = { format = "pixtween/1-error", kind = "bad_request", message = "no anchors", field = "keyframes[2].frame" }
        st = progress.job_state(io_, p)
        assert(st.state == "failed" and st.kind == "bad_request" and st.message == "no anchors" and st.field == "keyframes[2].frame")
        assert(st.retry == false)
        files["R/failed/j/error.json"] = { format = "pixtween/1-error", kind = "io", message = "no space", retry = true }
        st = progress.job_state(io_, p)
        assert(st.state == "failed" and st.kind == "io" and st.retry == true, "the machine's fault: retry")
        dirs["R/done/j"] = true
        assert(progress.job_state(io_, p).state == "done")
        "#,
    );
}

#[test]
fn import_module_plans_cels_frames_and_which_layer_to_replace() {
    let lua = pure_lua();
    run(
        &lua,
        r#"
        local import = require "pixtween.import"
        local result = { format = "pixtween/1-result", method = "optimized", frames = {
          { frame = 4.0, file = "frame_0002.png" }, { frame = 2.0, file = "frame_0000.png", keyframe = true },
          { frame = 3.0, file = "frame_0001.png" } } }
        local plan = assert(import.plan(result, { frame_count = 3, last_duration = 0.25 }))
        assert(plan.add_frames == 2 and plan.new_duration == 0.25)
        assert(#plan.cels == 3 and plan.cels[1].frame == 3 and plan.cels[1].file == "frame_0000.png")
        assert(plan.cels[3].frame == 5 and plan.cels[3].x == 0 and plan.cels[3].y == 0)
        assert(math.type(plan.cels[1].frame) == "integer")
        assert(assert(import.plan(result, { frame_count = 9, last_duration = 0.1 })).add_frames == 0)
        local function bad(r, pat)
          local p, err = import.plan(r, { frame_count = 3 })
          assert(p == nil and err:find(pat), tostring(err))
        end
        bad(nil, "result.json")
        bad({ format = "pixtween/1", frames = {} }, "pixtween/1%-result")
        bad({ format = "pixtween/1-result", frames = {} }, "no frames")
        bad({ format = "pixtween/1-result", frames = { { frame = 0, file = "../x.png" } } }, "file")
        bad({ format = "pixtween/1-result", frames = { { frame = 0, file = "/abs.png" } } }, "file")
        bad({ format = "pixtween/1-result", frames = { { frame = -1, file = "a.png" } } }, "frame number")
        bad({ format = "pixtween/1-result", frames = { { frame = 0, file = "a.png" }, { frame = 0, file = "b.png" } } }, "twice")
        local c = import.choose_layer({ { name = "body" } }, "body tween")
        assert(c.action == "create" and c.name == "body tween")
        c = import.choose_layer({ { name = "body" }, { name = "body tween", ours = true } }, "body tween")
        assert(c.action == "replace" and c.index == 2)
        c = import.choose_layer({ { name = "body" }, { name = "body tween" }, { name = "body tween 2" } }, "body tween")
        assert(c.action == "create" and c.name == "body tween 3" and c.clash == 2, "never the artist's layer")
        assert(import.default_layer_name("body") == "body tween")
        "#,
    );
}

#[test]
fn layers_module_picks_the_line_art_layer_and_names_the_job_layers() {
    let lua = pure_lua();
    run(
        &lua,
        r#"
        local L = require "pixtween.layers"
        assert(L.default_lines({ "flats", "Line Art", "ink" }) == 2, "the first match, any case")
        assert(L.default_lines({ "flats", "OUTLINE" }) == 2)
        assert(L.default_lines({ "flats", "Inking pass" }) == 2)
        assert(L.default_lines({ "flats", "shade", "arm" }) == nil)
        assert(L.default_lines({}) == nil)
        local opts, d = L.options({ "flats", "my lines" })
        assert(table.concat(opts, "|") == "flats|my lines|none" and d == "my lines")
        opts, d = L.options({ "flats", "shade" })
        assert(d == "none")
        assert(L.lines_index({ "a", "b" }, "b") == 2)
        assert(L.lines_index({ "a", "b" }, "none") == nil and L.lines_index({ "a", "b" }, nil) == nil)
        local bad, err = L.lines_index({ "a", "b" }, "c")
        assert(bad == false and err:find('"c" is not one of the selected layers'), err)
        assert(L.check({ "a", "b" }) == true)
        local ok, e2 = L.check({ "a b", "x", "a b" })
        assert(ok == nil and e2:find('two selected layers are named "a b"'), e2)
        assert(select(2, L.check({})):find("select"))
        local es = L.entries(3, 2)
        assert(#es == 3 and es[1].name == "layer_1" and es[1].sheet == "layer_1.json" and es[1].role == "fill")
        assert(es[2].role == "lines" and es[3].role == "fill" and es[3].name == "layer_3")
        for _, e in ipairs(L.entries(2, nil)) do assert(e.role == "fill") end
        local j, p = L.sheet_files(2); assert(j == "layer_2.json" and p == "layer_2.png")
        assert(table.concat(L.split(" lines , flats,,shade "), "|") == "lines|flats|shade")
        "#,
    );
}

#[test]
fn job_module_builds_layered_and_locked_jobs() {
    let lua = pure_lua();
    run(
        &lua,
        r#"
        local job = require "pixtween.job"
        local base = { source_frame = 1, from = 1, to = 5, frame_count = 5, threshold = "auto",
          layers = (require "pixtween.layers").entries(3, 3) }
        local j = assert(job.build(base))
        assert(j.sheet == nil and j.layer == nil and j.features == nil, "a lines layer gives the features")
        assert(#j.layers == 3 and j.layers[3].role == "lines" and j.layers[1].sheet == "layer_1.json")
        assert(j.locked == nil)
        base.layers = (require "pixtween.layers").entries(2, nil)
        j = assert(job.build(base))
        assert(j.features.threshold == "auto", "no lines layer: the threshold goes along")
        base.locked = { { frame = 2, file = "locked_layer_1_0001.png", layer = "layer_1" },
                        { frame = 5.0, file = "locked_layer_2_0004.png", layer = "layer_2" } }
        j = assert(job.build(base))
        assert(#j.locked == 2 and j.locked[1].frame == 1 and math.type(j.locked[2].frame) == "integer")
        assert(j.locked[2].frame == 4 and j.locked[2].layer == "layer_2" and j.locked[1].file == "locked_layer_1_0001.png")
        local function fails(o, pat)
          local r, err = job.build(o)
          assert(r == nil and err:find(pat), "expected " .. pat .. ", got " .. tostring(err))
        end
        fails({ source_frame = 1, from = 1, to = 5, frame_count = 5, layers = { { name = "a", sheet = "a.json", role = "ink" } } }, "role")
        fails({ source_frame = 1, from = 1, to = 5, frame_count = 5,
          layers = { { name = "a", sheet = "a.json", role = "lines" }, { name = "b", sheet = "b.json", role = "lines" } } }, "only one")
        fails({ source_frame = 1, from = 2, to = 5, frame_count = 5, layers = (require "pixtween.layers").entries(2, 1),
          locked = { { frame = 1, file = "x.png", layer = "layer_1" } } }, "outside")
        fails({ source_frame = 1, from = 1, to = 5, frame_count = 5, layers = (require "pixtween.layers").entries(2, 1),
          locked = { { frame = 2, file = "x.png" } } }, "names its layer")
        -- single layer: locked entries without a layer
        j = assert(job.build({ layer = "body", source_frame = 1, from = 1, to = 5, frame_count = 5,
          locked = { { frame = 4, file = "locked_0003.png" } } }))
        assert(j.sheet == "sheet.json" and j.layer == "body" and j.locked[1].frame == 3 and j.locked[1].layer == nil)
        fails({ layer = "body", source_frame = 1, from = 1, to = 5, frame_count = 5,
          locked = { { frame = 4, file = "x.png", layer = "layer_1" } } }, "names its layer")
        "#,
    );
}

#[test]
fn import_module_plans_each_layers_cels() {
    let lua = pure_lua();
    run(
        &lua,
        r#"
        local import = require "pixtween.import"
        local result = { format = "pixtween/1-result", frames = {
          { frame = 0.0, file = "frame_0000.png" }, { frame = 2.0, file = "frame_0002.png" }, { frame = 1.0, file = "frame_0001.png" } },
          layers = { { name = "layer_2", role = "lines", files = { "layer_2/frame_0000.png", "layer_2/frame_0002.png", "layer_2/frame_0001.png" } } } }
        local plan = assert(import.plan_layers(result, { frame_count = 2, last_duration = 0.1 }, { "layer_1", "layer_2" }))
        assert(plan.add_frames == 1 and #plan.cels == 3)
        local l1, l2 = plan.layers.layer_1, plan.layers.layer_2
        assert(#l1 == 3 and l1[1].frame == 1 and l1[1].file == "layer_1/frame_0000.png", "unlisted: <name>/<file>")
        assert(l1[3].frame == 3 and l1[3].file == "layer_1/frame_0002.png")
        assert(l2[2].frame == 2 and l2[2].file == "layer_2/frame_0001.png", "listed files pair with frames[i]")
        local function bad(r, pat)
          local p, err = import.plan_layers(r, { frame_count = 2 }, { "layer_1" })
          assert(p == nil and err:find(pat), tostring(err))
        end
        bad({ format = "pixtween/1-result", frames = { { frame = 0, file = "frame_0000.png" } },
          layers = { { name = "layer_1", files = { "a.png", "b.png" } } } }, "lists 2 files for 1 frames")
        bad({ format = "pixtween/1-result", frames = { { frame = 0, file = "frame_0000.png" } },
          layers = { { name = "layer_1", files = { "../x/frame_0000.png" } } } }, "not a file in the job folder")
        bad({ format = "pixtween/1-result", frames = { { frame = 0, file = "frame_0000.png" } },
          layers = { { name = "layer_1", files = { "frame_0000.png" } } } }, "not a file in the job folder")
        "#,
    );
}

#[test]
fn locks_module_hashes_canvases_finds_edits_and_words_the_note() {
    let lua = pure_lua();
    run(
        &lua,
        r#"
        local K = require "pixtween.locks"
        -- the published FNV-1a 32 test vectors
        assert(K.fnv1a("") == 0x811c9dc5 and K.fnv1a("a") == 0xe40c292c and K.fnv1a("foobar") == 0xbf9cf968)
        -- the hash is FNV-1a over the documented byte string
        local function le(v) return string.char(v & 255, (v >> 8) & 255, (v >> 16) & 255, (v >> 24) & 255) end
        local px = { [0] = { [0] = 0x11223344 } } -- 2x1 canvas: (0,0) opaque, (1,0) transparent
        local bytes = le(2) .. le(1) .. "\1" .. le(0x11223344) .. "\0"
        local h = K.hash(2, 1, function(x, y) return px[y][x] end)
        assert(h == string.format("fnv1a32:%08x", K.fnv1a(bytes)), h)
        -- a 4x3 canvas with a 2x2 image at (1, 1)
        local rgb = K.normalizer("rgb")
        local img = { [0] = { [0] = 0xff0000ff, 0x00ffffff }, { [0] = 0xff00ff00, 0xff000000 } } -- (1,0) transparent
        local function get(x, y) return img[y][x] end
        local a = K.hash(4, 3, K.canvas_getter(get, 2, 2, 1, 1, rgb))
        assert(a:match("^fnv1a32:%x%x%x%x%x%x%x%x$"), a)
        -- the same pixels on a full-canvas image: same hash (the cel bounds do not matter)
        local full = function(x, y)
          if x >= 1 and x <= 2 and y >= 1 and y <= 2 then return get(x - 1, y - 1) end
          return 0x00abcdef -- transparent, whatever its colour bytes
        end
        assert(K.hash(4, 3, K.canvas_getter(full, 4, 3, 0, 0, rgb)) == a)
        -- one pixel changed, or the image moved: another hash
        img[1][1] = 0xff000001
        assert(K.hash(4, 3, K.canvas_getter(get, 2, 2, 1, 1, rgb)) ~= a)
        img[1][1] = 0xff000000
        assert(K.hash(4, 3, K.canvas_getter(get, 2, 2, 2, 1, rgb)) ~= a)
        assert(K.hash(4, 3, K.canvas_getter(get, 2, 2, 1, 1, rgb)) == a, "deterministic")
        -- transparency per colour mode
        local ix = K.normalizer("indexed", 5)
        assert(ix(5) == nil and ix(0) == 0 and ix(7) == 7)
        local gr = K.normalizer("gray")
        assert(gr(0x00ff) == nil and gr(0xff10) == 0xff10)
        assert(rgb(0x00ffffff) == nil and rgb(0x01000000) == 0x01000000)
        -- edits: a changed hash or no marker at all
        local ed = K.edited({ { frame = 4, stored = "x", current = "y" }, { frame = 1, stored = "z", current = "z" },
          { frame = 2, stored = nil, current = "w" } })
        assert(table.concat(ed, ",") == "2,4")
        assert(K.note({}) == nil)
        assert(K.note({ 3 }) == "Frame 3 was edited by hand and stays as it is")
        assert(K.note({ 3, 7 }) == "Frames 3 and 7 were edited by hand and stay as they are")
        assert(K.note({ 2, 3, 7 }, "body tween") == "Frames 2, 3 and 7 in body tween were edited by hand and stay as they are")
        assert(table.concat(K.kept({ 2, 3, 7 }, { [3] = true }), ",") == "2,7")
        local inside, outside = K.in_range({ 2, 3, 7 }, 3, 6)
        assert(table.concat(inside, ",") == "3" and table.concat(outside, ",") == "2,7")
        assert(K.file_name(4) == "locked_0003.png" and K.file_name(1, "layer_2") == "locked_layer_2_0000.png")
        local set = assert(K.parse_frames(" 3, 7"))
        assert(set[3] and set[7] and not set[1])
        assert(next(K.parse_frames("")) == nil)
        local none, perr = K.parse_frames("3,x")
        assert(none == nil and perr:find("parameter unlock"))
        "#,
    );
}

// ---------------------------------------------------------------------------
// End to end: the extension in the fake editor, a fake daemon thread that
// follows the job-folder protocol of issue 4 (new -> cur -> done/failed,
// progress.json, daemon.json heartbeat, cancel/<id>).

/// The Aseprite job as the daemon parses it: unknown fields and non-integer
/// frame numbers are refused, as serde refuses them in the real daemon.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct AseJob {
    format: String,
    /// Exactly one of `sheet` (with `layer`) and `layers` (protocol additions A).
    sheet: Option<String>,
    layer: Option<String>,
    layers: Option<Vec<AseLayer>>,
    source_frame: u32,
    frames: AseFrames,
    method: String,
    easing: String,
    /// `"stretch"` when the dialog's "Allow squash and stretch" is ticked
    /// (issue 17); absent for the default, rigid.
    deformation: Option<String>,
    features: Option<serde_json::Value>,
    locked: Option<Vec<AseLocked>>,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct AseLayer {
    name: String,
    sheet: String,
    role: String,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct AseLocked {
    frame: u32,
    file: String,
    layer: Option<String>,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct AseFrames {
    from: u32,
    to: u32,
}

fn rfc3339_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs() as i64;
    let (days, rem) = (secs.div_euclid(86400), secs.rem_euclid(86400));
    // civil_from_days (H. Hinnant)
    let z = days + 719468;
    let era = z.div_euclid(146097);
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

struct FakeDaemon {
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<Vec<String>>>,
}

impl FakeDaemon {
    /// Serves ROOT until stopped; returns what it saw (one line per job).
    fn start(root: &Path, hold: Duration) -> FakeDaemon {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let root_for_wait = root.to_path_buf();
        let root = root.to_path_buf();
        let handle = std::thread::spawn(move || {
            let mut seen = Vec::new();
            for d in ["tmp", "new", "cur", "done", "failed", "cancel"] {
                std::fs::create_dir_all(root.join(d)).unwrap();
            }
            while !flag.load(Ordering::SeqCst) {
                let beat = serde_json::json!({"pid": std::process::id(), "version": "0.1.0",
                    "started": rfc3339_now(), "beat": rfc3339_now()});
                std::fs::write(root.join("daemon.json.tmp"), beat.to_string()).unwrap();
                std::fs::rename(root.join("daemon.json.tmp"), root.join("daemon.json")).unwrap();
                let mut ids: Vec<String> = std::fs::read_dir(root.join("new"))
                    .unwrap()
                    .filter_map(|e| e.ok())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect();
                ids.sort();
                for id in ids {
                    let cur = root.join("cur").join(&id);
                    std::fs::rename(root.join("new").join(&id), &cur).unwrap();
                    seen.push(serve_job(&root, &id, &cur, hold));
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            seen
        });
        let beat = root_for_wait.join("daemon.json");
        for _ in 0..500 {
            if beat.is_file() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        FakeDaemon {
            stop,
            handle: Some(handle),
        }
    }

    fn stop(mut self) -> Vec<String> {
        self.stop.store(true, Ordering::SeqCst);
        self.handle.take().unwrap().join().unwrap()
    }
}

/// One job: frames from..=to, each the sheet's source frame moved right by
/// (frame - from) pixels, so the test can tell the frames apart. A layered
/// job gets that per layer in `<name>/` (and the first layer as the
/// composite); a locked frame is written back exactly as given.
fn serve_job(root: &Path, id: &str, cur: &Path, hold: Duration) -> String {
    let fail = |kind: &str, message: &str| {
        let err =
            serde_json::json!({"format": "pixtween/1-error", "kind": kind, "message": message});
        std::fs::write(cur.join("error.json"), err.to_string()).unwrap();
        std::fs::rename(cur, root.join("failed").join(id)).unwrap();
        format!("{id} failed {kind}")
    };
    let text = std::fs::read_to_string(cur.join("job.json")).unwrap();
    let job: AseJob = match serde_json::from_str(&text) {
        Ok(j) => j,
        Err(e) => return fail("bad_request", &format!("job.json: {e}")),
    };
    if job.format != "pixtween/1-aseprite" {
        return fail("bad_request", "wrong format");
    }
    // (output folder name, role, sheet file) per layer; "" is the single layer
    let layers: Vec<(String, String, String)> = match (&job.sheet, &job.layer, &job.layers) {
        (Some(sheet), Some(_), None) if sheet == "sheet.json" => {
            vec![(String::new(), "fill".into(), sheet.clone())]
        }
        (None, None, Some(ls)) if !ls.is_empty() => {
            if ls.iter().any(|l| l.role != "lines" && l.role != "fill")
                || ls.iter().filter(|l| l.role == "lines").count() > 1
                || (ls.iter().any(|l| l.role == "lines") && job.features.is_some())
            {
                return fail("bad_request", "bad layers");
            }
            ls.iter()
                .map(|l| (l.name.clone(), l.role.clone(), l.sheet.clone()))
                .collect()
        }
        _ => return fail("bad_request", "give sheet+layer or layers"),
    };
    if job.method == "nearest" {
        return fail(
            "bad_request",
            "anchor a9 is outside the sprite (fake daemon)",
        );
    }
    let locked = job.locked.unwrap_or_default();
    for l in &locked {
        let layered = job.layers.is_some();
        if l.frame < job.frames.from
            || l.frame > job.frames.to
            || l.layer.is_some() != layered
            || !cur.join(&l.file).is_file()
        {
            return fail("bad_request", "bad locked entry");
        }
    }
    let mut sources = Vec::new();
    for (_, _, sheet_file) in &layers {
        let sheet: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(cur.join(sheet_file)).unwrap()).unwrap();
        let png = image::open(cur.join(sheet["meta"]["image"].as_str().unwrap()))
            .unwrap()
            .to_rgba8();
        let fr = &sheet["frames"][job.source_frame as usize]["frame"];
        let (fx, fw, fh) = (
            fr["x"].as_u64().unwrap() as u32,
            fr["w"].as_u64().unwrap() as u32,
            fr["h"].as_u64().unwrap() as u32,
        );
        sources.push((png, fx, fw, fh));
    }
    let total = job.frames.to - job.frames.from + 1;
    let out = root.join("tmp").join(format!("daemon-{id}"));
    std::fs::create_dir_all(&out).unwrap();
    let mut frames = Vec::new();
    let mut files: Vec<Vec<String>> = vec![Vec::new(); layers.len()];
    for (i, f) in (job.frames.from..=job.frames.to).enumerate() {
        if root.join("cancel").join(id).exists() {
            let _ = std::fs::remove_dir_all(&out);
            return fail("cancelled", "cancelled by the user");
        }
        let prog = serde_json::json!({"state": "running", "stage": "optimize", "frames_done": i,
            "frames_total": total, "updated": rfc3339_now()});
        std::fs::write(cur.join("progress.json.tmp"), prog.to_string()).unwrap();
        std::fs::rename(cur.join("progress.json.tmp"), cur.join("progress.json")).unwrap();
        std::thread::sleep(hold);
        let shift = f - job.frames.from;
        let name = format!("frame_{i:04}.png");
        for (k, (dir, _, _)) in layers.iter().enumerate() {
            let (png, fx, fw, fh) = &sources[k];
            let lock = locked
                .iter()
                .find(|l| l.frame == f && l.layer.as_deref().unwrap_or("") == dir.as_str());
            let img = match lock {
                Some(l) => image::open(cur.join(&l.file)).unwrap().to_rgba8(),
                None => image::RgbaImage::from_fn(*fw, *fh, |x, y| {
                    if x >= shift {
                        *png.get_pixel(fx + x - shift, y)
                    } else {
                        image::Rgba([0, 0, 0, 0])
                    }
                }),
            };
            if dir.is_empty() {
                img.save(out.join(&name)).unwrap();
            } else {
                std::fs::create_dir_all(out.join(dir)).unwrap();
                img.save(out.join(dir).join(&name)).unwrap();
                files[k].push(format!("{dir}/{name}"));
                if k == 0 {
                    img.save(out.join(&name)).unwrap();
                }
            }
        }
        frames
            .push(serde_json::json!({"frame": f, "file": name, "keyframe": f == job.frames.from}));
    }
    let mut result =
        serde_json::json!({"format": "pixtween/1-result", "method": job.method, "frames": frames});
    if job.layers.is_some() {
        result["layers"] = layers
            .iter()
            .zip(&files)
            .map(|((name, role, _), files)| serde_json::json!({"name": name, "role": role, "files": files}))
            .collect();
    }
    std::fs::write(out.join("result.json"), result.to_string()).unwrap();
    for e in std::fs::read_dir(cur).unwrap().filter_map(|e| e.ok()) {
        std::fs::copy(e.path(), out.join(e.file_name())).unwrap();
    }
    std::fs::rename(&out, root.join("done").join(id)).unwrap();
    std::fs::remove_dir_all(cur).unwrap();
    format!(
        "{id} done {} frames {}..{} {}{}",
        total,
        job.frames.from,
        job.frames.to,
        job.method,
        if locked.is_empty() {
            String::new()
        } else {
            format!(" locked {}", locked.len())
        }
    )
}

/// A small sprite drawn in code: layer "body" with a 3-pixel bar on frame 1,
/// 3 frames (the last 0.25 s), anchor slices `a` and `b` with a pose on frame 3.
const SMALL_SPRITE: &str = r#"
    local spr = Sprite(8, 6, ColorMode.MODE)
    spr.layers[1].name = "body"
    if spr.colorMode == ColorMode.INDEXED then
      fake.set_palette(spr, { {0, 0, 0, 0}, {20, 12, 28, 255}, {200, 80, 40, 255} })
    end
    local img = Image(spr.spec)
    local ink = spr.colorMode == ColorMode.INDEXED and 1 or app.pixelColor.rgba(20, 12, 28, 255)
    for x = 1, 3 do img:drawPixel(x, 2, ink) end
    spr:newCel(spr.layers[1], 1, img, Point(0, 0))
    spr:newEmptyFrame(2)
    spr:newEmptyFrame(3)
    spr.frames[3].duration = 0.25
    local a = spr:newSlice(Rectangle(1, 2, 1, 1)); a.name = "a"
    local b = spr:newSlice(Rectangle(3, 2, 1, 1)); b.name = "b"
    fake.set_slice_key(b, 2, Rectangle(3, 4, 1, 1))
    body_image = img
    sprite = spr
    app.frame = 1 -- newEmptyFrame made the last frame active; the artist is on frame 1
"#;

fn setup_extension(root: &Path, mode: &str, ui: bool) -> Lua {
    let lua = fake_lua();
    run(&lua, &SMALL_SPRITE.replace("MODE", mode));
    run(
        &lua,
        &format!(
            "app.params.pixtween_root = {:?}; app.isUIAvailable = {ui}; fake.load_extension({:?})",
            root.to_string_lossy(),
            lua_dir().to_string_lossy()
        ),
    );
    lua
}

fn eval<T: mlua::FromLua>(lua: &Lua, code: &str) -> T {
    match lua.load(code).eval::<T>() {
        Ok(v) => v,
        Err(e) => panic!("Lua error in {code}: {e}"),
    }
}

fn dir_entries(p: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(p)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// What the import must have done to SMALL_SPRITE for a job over frames 1..=to.
fn assert_imported(lua: &Lua, to: i64, layer_name: &str) {
    assert_eq!(
        eval::<i64>(lua, "return #sprite.layers"),
        2,
        "printed: {:?}",
        out_lines(lua)
    );
    assert_eq!(eval::<String>(lua, "return sprite.layers[1].name"), "body");
    assert_eq!(
        eval::<String>(lua, "return sprite.layers[2].name"),
        layer_name
    );
    assert_eq!(eval::<i64>(lua, "return #sprite.frames"), to.max(3));
    assert_eq!(eval::<i64>(lua, "return #sprite.layers[2].cels"), to);
    // frame k holds the bar moved right by k-1 pixels, at the canvas origin
    for k in 1..=to {
        let code = format!(
            "local c = sprite.layers[2]:cel({k}); return c.position.x .. ',' .. c.position.y .. ',' .. \
             (c.image:getPixel({x}, 2) ~= 0 and 'ink' or 'empty') .. ',' .. (c.image:getPixel({x0}, 2) ~= 0 and 'ink' or 'empty')",
            x = k,
            x0 = k - 1 + 3 + 1
        );
        assert_eq!(eval::<String>(lua, &code), "0,0,ink,empty", "frame {k}");
    }
    // the source layer is untouched: one cel with the same pixels (newCel
    // copied body_image into it, so compare contents, not objects)
    assert_eq!(eval::<i64>(lua, "return #sprite.layers[1].cels"), 1);
    assert!(eval::<bool>(
        lua,
        "return sprite.layers[1]:cel(1).image:isEqual(body_image)"
    ));
    assert!(eval::<bool>(
        lua,
        "return body_image:getPixel(1, 2) ~= 0 and body_image:getPixel(4, 2) == 0"
    ));
    // durations kept; added frames take the last one's
    assert_eq!(
        eval::<String>(
            lua,
            "local t = {} for i, f in ipairs(sprite.frames) do t[i] = f.duration end return table.concat(t, ',')"
        ),
        ["0.1", "0.1", "0.25", "0.25", "0.25", "0.25"][..(to.max(3) as usize)].join(",")
    );
    // the new layer is marked as pixtween's
    assert_eq!(
        eval::<String>(
            lua,
            "return sprite.layers[2].properties('pixtween/pixtween').tween_of"
        ),
        "body"
    );
}

#[test]
fn batch_tween_exports_submits_and_imports_in_one_undo_step() {
    let root = temp_dir("e2e");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(5));
    let lua = setup_extension(&root, "RGB", false);
    let undo_before: i64 = eval(&lua, "return fake.undo_depth(sprite)");
    run(&lua, "app.command.PixtweenTween()");
    let seen = daemon.stop();
    assert_eq!(seen.len(), 1, "{seen:?}");
    assert!(
        seen[0].ends_with("done 3 frames 0..2 optimized"),
        "{seen:?}"
    );
    assert_imported(&lua, 3, "body tween");
    // exactly one transaction, one undo step, and one undo reverts it all
    assert_eq!(eval::<i64>(&lua, "return fake.transactions"), 1);
    assert_eq!(
        eval::<i64>(&lua, "return fake.undo_depth(sprite)"),
        undo_before + 1
    );
    assert_eq!(
        eval::<String>(&lua, "local l = fake.undo_labels(sprite); return l[#l]"),
        "pixtween: tween body"
    );
    run(&lua, "app.undo()");
    assert_eq!(eval::<i64>(&lua, "return #sprite.layers"), 1);
    assert_eq!(eval::<i64>(&lua, "return #sprite.cels"), 1);
    // the job folder went tmp -> new -> cur -> done; the exported sheet has the layer only
    assert!(dir_entries(&root.join("new")).is_empty() && dir_entries(&root.join("cur")).is_empty());
    let done = dir_entries(&root.join("done"));
    assert_eq!(done.len(), 1);
    let job_dir = root.join("done").join(&done[0]);
    let files = dir_entries(&job_dir);
    for f in [
        "job.json",
        "sheet.json",
        "sheet.png",
        "result.json",
        "frame_0000.png",
    ] {
        assert!(files.contains(&f.to_string()), "{f} in {files:?}");
    }
    let job: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(job_dir.join("job.json")).unwrap()).unwrap();
    assert_eq!(
        job,
        serde_json::json!({"format": "pixtween/1-aseprite", "sheet": "sheet.json", "layer": "body",
            "source_frame": 0, "frames": {"from": 0, "to": 2}, "method": "optimized",
            "easing": "ease-in-out", "features": {"threshold": "auto"}})
    );
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn batch_tween_adds_frames_replaces_only_its_own_layer_and_keeps_indexed_mode() {
    let root = temp_dir("e2e-indexed");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    let lua = setup_extension(&root, "INDEXED", false);
    run(
        &lua,
        "app.params.pixtween_to = '5'; app.command.PixtweenTween()",
    );
    assert_imported(&lua, 5, "body tween");
    assert!(eval::<bool>(
        &lua,
        "return sprite.layers[2]:cel(2).image.colorMode == ColorMode.INDEXED"
    ));
    assert_eq!(
        eval::<i64>(&lua, "return sprite.layers[2]:cel(1).image:getPixel(1, 2)"),
        1,
        "palette index back"
    );
    // again: the layer pixtween made is replaced, not duplicated
    run(&lua, "app.command.PixtweenTween()");
    assert_imported(&lua, 5, "body tween");
    // a layer the artist made with that name is never replaced
    run(
        &lua,
        "sprite.layers[2].properties('pixtween/pixtween').tween_of = nil; app.command.PixtweenTween()",
    );
    assert_eq!(eval::<i64>(&lua, "return #sprite.layers"), 3);
    assert_eq!(
        eval::<String>(&lua, "return sprite.layers[2].name"),
        "body tween 2"
    );
    assert_eq!(
        eval::<String>(&lua, "return sprite.layers[3].name"),
        "body tween"
    );
    assert_eq!(
        eval::<i64>(&lua, "return #sprite.layers[3].cels"),
        5,
        "the artist's layer kept its cels"
    );
    let seen = daemon.stop();
    assert_eq!(seen.len(), 3, "{seen:?}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn errors_a_user_understands_no_daemon_no_anchors_failed_job() {
    // no daemon: nothing is exported, the message says how to start it
    let root = temp_dir("e2e-errors");
    let lua = setup_extension(&root, "RGB", false);
    run(&lua, "app.command.PixtweenTween()");
    let out = out_lines(&lua).join("\n");
    assert!(
        out.contains("No pixtween daemon is running") && out.contains("pixtween watch"),
        "{out}"
    );
    assert!(
        out.contains(&root.to_string_lossy().to_string()),
        "shows the folder: {out}"
    );
    assert!(dir_entries(&root.join("tmp")).is_empty());
    assert_eq!(eval::<i64>(&lua, "return #sprite.layers"), 1);

    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    // a failed job: the daemon's message, the sprite untouched
    let lua = setup_extension(&root, "RGB", false);
    run(
        &lua,
        "app.params.pixtween_method = 'nearest'; app.command.PixtweenTween()",
    );
    let out = out_lines(&lua).join("\n");
    assert!(
        out.contains("anchor a9 is outside the sprite (fake daemon)"),
        "{out}"
    );
    assert_eq!(eval::<i64>(&lua, "return #sprite.layers"), 1);
    // no anchors: how to add them; the temporary export is removed
    let lua = setup_extension(&root, "RGB", false);
    run(
        &lua,
        "for _, s in ipairs(sprite.slices) do sprite:deleteSlice(s) end app.command.PixtweenTween()",
    );
    let out = out_lines(&lua).join("\n");
    assert!(
        out.contains("no anchors") && out.contains("Add anchor") && out.contains("NAME@F"),
        "{out}"
    );
    // no pose after the source frame
    let lua = setup_extension(&root, "RGB", false);
    run(&lua, "app.frame = 3; app.command.PixtweenTween()");
    let out = out_lines(&lua).join("\n");
    assert!(
        out.contains("one frame") || out.contains("no anchor has a pose"),
        "{out}"
    );
    let seen = daemon.stop();
    assert_eq!(
        seen.len(),
        1,
        "only the failing job reached the daemon: {seen:?}"
    );
    assert!(
        dir_entries(&root.join("tmp")).is_empty(),
        "{:?}",
        dir_entries(&root.join("tmp"))
    );
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn add_anchor_names_slices_anchor1_anchor2_at_the_selection_centre() {
    let lua = fake_lua();
    run(&lua, "sprite = Sprite(10, 8)");
    run(
        &lua,
        &format!("fake.load_extension({:?})", lua_dir().to_string_lossy()),
    );
    run(&lua, "app.command.PixtweenAddAnchor()");
    run(
        &lua,
        "sprite.selection:select(Rectangle(2, 2, 3, 3)); app.command.PixtweenAddAnchor()",
    );
    let got: String = eval(
        &lua,
        "local t = {} for _, s in ipairs(sprite.slices) do t[#t+1] = s.name .. '@' .. s.bounds.x .. ',' .. s.bounds.y .. 'x' .. s.bounds.width end return table.concat(t, ' ')",
    );
    assert_eq!(got, "anchor2@3,3x1 anchor1@4,3x1");
    assert_eq!(eval::<i64>(&lua, "return fake.transactions"), 2);
}

/// The editor path: dialog, OK, a Timer polling progress, import; Cancel; closing the sprite.
#[test]
fn dialog_submits_polls_with_a_timer_and_cancels() {
    let root = temp_dir("e2e-ui");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(100));
    let lua = setup_extension(&root, "RGB", true);
    run(
        &lua,
        "app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]",
    );
    assert_eq!(
        eval::<String>(
            &lua,
            "return dlg.data.from .. '-' .. dlg.data.to .. ' ' .. dlg.data.target"
        ),
        "1-3 body tween"
    );
    assert_eq!(eval::<String>(&lua, "return dlg:text('anchors')"), "a, b");
    run(&lua, "dlg:press('ok')");
    let mut statuses = Vec::new();
    for _ in 0..400 {
        run(&lua, "fake.tick()");
        statuses.push(eval::<String>(&lua, "return dlg:text('status')"));
        if eval::<i64>(&lua, "return fake.running_timers()") == 0 {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(
        eval::<i64>(&lua, "return fake.running_timers()"),
        0,
        "the job finished"
    );
    // the Timer follows the job by its folders only (no file opened at a
    // tick, so Aseprite asks nothing): queued, then working, then done
    assert!(
        statuses
            .iter()
            .any(|s| s.starts_with("The daemon is tweening… (")),
        "{statuses:?}"
    );
    assert!(
        !eval::<bool>(&lua, "return rawget(dlg, '_shown')"),
        "dialog closed"
    );
    assert_imported(&lua, 3, "body tween");
    assert_eq!(eval::<i64>(&lua, "return fake.transactions"), 1);

    // Cancel while the daemon works writes cancel/<id>; nothing is imported.
    run(
        &lua,
        "app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]; dlg:press('ok')",
    );
    std::thread::sleep(Duration::from_millis(40));
    run(&lua, "fake.tick(); dlg:press('cancel')");
    assert_eq!(dir_entries(&root.join("cancel")).len(), 1);
    assert_eq!(eval::<i64>(&lua, "return fake.running_timers()"), 0);
    // Closing the sprite while a job runs cancels it, and nothing crashes.
    run(
        &lua,
        "app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]; dlg:press('ok')",
    );
    run(&lua, "sprite:close(); fake.tick(); fake.tick()");
    assert_eq!(dir_entries(&root.join("cancel")).len(), 2);
    assert_eq!(eval::<i64>(&lua, "return fake.running_timers()"), 0);
    assert_eq!(
        eval::<i64>(&lua, "return fake.transactions"),
        1,
        "no import after cancel or close"
    );
    run(&lua, "fake.unload_extension()");
    for _ in 0..300 {
        if dir_entries(&root.join("failed")).len() == 2 {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let seen = daemon.stop();
    assert_eq!(seen.len(), 3, "{seen:?}");
    assert!(
        seen[1].ends_with("failed cancelled") && seen[2].ends_with("failed cancelled"),
        "{seen:?}"
    );
    let _ = std::fs::remove_dir_all(&root);
}

/// A layered sprite drawn in code, 8x6, 3 frames (the last 0.25 s), anchors
/// `a` and `b` posed on frame 3, layers bottom to top: "flats" (a bar at
/// y = 3), "shade" (one pixel at 2,4), "Line art" (a dark bar at y = 2).
/// Each layer's only cel is on frame 1; `src[name]` keeps its image.
const LAYERED_SPRITE: &str = r#"
    local spr = Sprite(8, 6, ColorMode.RGB)
    local flats = spr.layers[1]
    flats.name = "flats"
    local shade = spr:newLayer(); shade.name = "shade"
    local ink = spr:newLayer(); ink.name = "Line art"
    src = {}
    local function paint(layer, pixels, color)
      local img = Image(spr.spec)
      for _, p in ipairs(pixels) do img:drawPixel(p[1], p[2], color) end
      spr:newCel(layer, 1, img, Point(0, 0))
      src[layer.name] = img
    end
    paint(flats, { {1, 3}, {2, 3}, {3, 3} }, app.pixelColor.rgba(200, 80, 40, 255))
    paint(shade, { {2, 4} }, app.pixelColor.rgba(120, 40, 20, 255))
    paint(ink, { {1, 2}, {2, 2}, {3, 2} }, app.pixelColor.rgba(20, 12, 28, 255))
    spr:newEmptyFrame(2)
    spr:newEmptyFrame(3)
    spr.frames[3].duration = 0.25
    local a = spr:newSlice(Rectangle(1, 2, 1, 1)); a.name = "a"
    local b = spr:newSlice(Rectangle(3, 2, 1, 1)); b.name = "b"
    fake.set_slice_key(b, 2, Rectangle(3, 4, 1, 1))
    app.layer = flats
    app.frame = 1 -- newEmptyFrame made the last frame active; the artist is on frame 1
    sprite = spr
"#;

fn setup_layered(root: &Path, ui: bool) -> Lua {
    let lua = fake_lua();
    run(&lua, LAYERED_SPRITE);
    run(
        &lua,
        &format!(
            "app.params.pixtween_root = {:?}; app.isUIAvailable = {ui}; fake.load_extension({:?})",
            root.to_string_lossy(),
            lua_dir().to_string_lossy()
        ),
    );
    lua
}

fn layer_names(lua: &Lua) -> String {
    eval(
        lua,
        "local t = {} for i, l in ipairs(sprite.layers) do t[i] = l.name end return table.concat(t, '|')",
    )
}

/// Where frame `k` (1-based) of layer `name` is opaque: "x,y x,y ...".
fn opaque_pixels(lua: &Lua, name: &str, k: i64) -> String {
    eval(
        lua,
        &format!(
            r#"
        for _, l in ipairs(sprite.layers) do
          if l.name == {name:?} then
            local c = l:cel({k})
            if not c then return "no cel" end
            local t = {{}}
            for y = 0, c.image.height - 1 do for x = 0, c.image.width - 1 do
              if app.pixelColor.rgbaA(c.image:getPixel(x, y)) > 0 then t[#t + 1] = (x + c.position.x) .. "," .. (y + c.position.y) end
            end end
            return table.concat(t, " ")
          end
        end
        return "no layer""#
        ),
    )
}

/// The three layers of LAYERED_SPRITE are untouched: one cel each, with the same pixels
/// (newCel copied the image, so contents are compared, not objects).
fn assert_layered_sources_untouched(lua: &Lua) {
    for (name, px) in [
        ("flats", "1,3 2,3 3,3"),
        ("shade", "2,4"),
        ("Line art", "1,2 2,2 3,2"),
    ] {
        assert!(
            eval::<bool>(
                lua,
                &format!(
                    "for _, l in ipairs(sprite.layers) do if l.name == {name:?} then \
                     return #l.cels == 1 and l:cel(1).image:isEqual(src[l.name]) end end return false"
                )
            ),
            "{name} untouched"
        );
        assert_eq!(opaque_pixels(lua, name, 1), px, "{name} pixels");
    }
}

#[test]
fn three_selected_layers_become_three_new_layers_in_one_transaction() {
    let root = temp_dir("e2e-layers");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    let lua = setup_layered(&root, false);
    run(
        &lua,
        "local l = sprite.layers; fake.select_layers({ l[3], l[1], l[2] }); app.command.PixtweenTween()",
    );
    let seen = daemon.stop();
    assert_eq!(seen.len(), 1, "{seen:?} {:?}", out_lines(&lua));
    assert!(
        seen[0].ends_with("done 3 frames 0..2 optimized"),
        "{seen:?}"
    );
    assert_eq!(
        out_lines(&lua).last().unwrap(),
        "pixtween: done 3 frames -> layers \"Line art tween\", \"shade tween\", \"flats tween\" (not saved: no out parameter)"
    );
    // each result right above its source; sources untouched
    assert_eq!(
        layer_names(&lua),
        "flats|flats tween|shade|shade tween|Line art|Line art tween"
    );
    assert_layered_sources_untouched(&lua);
    assert_eq!(eval::<i64>(&lua, "return #sprite.frames"), 3);
    for (name, row) in [
        ("flats tween", vec![(1, 3), (2, 3), (3, 3)]),
        ("shade tween", vec![(2, 4)]),
        ("Line art tween", vec![(1, 2), (2, 2), (3, 2)]),
    ] {
        assert_eq!(
            eval::<i64>(
                &lua,
                &format!(
                    "for _, l in ipairs(sprite.layers) do if l.name == {name:?} then return #l.cels end end"
                )
            ),
            3,
            "{name}"
        );
        for k in 1..=3i64 {
            let want: Vec<String> = row
                .iter()
                .map(|(x, y)| format!("{},{y}", x + k - 1))
                .collect();
            assert_eq!(
                opaque_pixels(&lua, name, k),
                want.join(" "),
                "{name} frame {k}"
            );
        }
        assert_eq!(
            eval::<String>(
                &lua,
                &format!(
                    "for _, l in ipairs(sprite.layers) do if l.name == {name:?} then return l.properties('pixtween/pixtween').tween_of end end"
                )
            ),
            name.trim_end_matches(" tween")
        );
    }
    // one transaction, one undo step that removes all three
    assert_eq!(eval::<i64>(&lua, "return fake.transactions"), 1);
    assert_eq!(
        eval::<String>(&lua, "local l = fake.undo_labels(sprite); return l[#l]"),
        "pixtween: tween 3 layers"
    );
    run(&lua, "app.undo()");
    assert_eq!(layer_names(&lua), "flats|shade|Line art");
    // the job: one sheet per layer, top first, safe names, "Line art" is the line art, no features
    let done = dir_entries(&root.join("done"));
    let job_dir = root.join("done").join(&done[0]);
    let job: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(job_dir.join("job.json")).unwrap()).unwrap();
    assert_eq!(
        job,
        serde_json::json!({"format": "pixtween/1-aseprite", "source_frame": 0, "frames": {"from": 0, "to": 2},
            "method": "optimized", "easing": "ease-in-out",
            "layers": [{"name": "layer_1", "sheet": "layer_1.json", "role": "lines"},
                       {"name": "layer_2", "sheet": "layer_2.json", "role": "fill"},
                       {"name": "layer_3", "sheet": "layer_3.json", "role": "fill"}]})
    );
    for (i, name) in ["Line art", "shade", "flats"].iter().enumerate() {
        let sheet: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(job_dir.join(format!("layer_{}.json", i + 1))).unwrap(),
        )
        .unwrap();
        assert_eq!(
            sheet["meta"]["layers"][0]["name"], *name,
            "one layer per sheet"
        );
        assert_eq!(sheet["meta"]["image"], format!("layer_{}.png", i + 1));
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn batch_parameters_layers_and_lines_choose_the_layers_and_the_line_art() {
    let root = temp_dir("e2e-layers-params");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    // refused before anything is exported
    for (params, want) in [
        (
            "pixtween_layers = 'flats, Line art'; app.params.pixtween_lines = 'shade'",
            "parameter lines: the line-art layer \"shade\" is not one of the selected layers",
        ),
        (
            "pixtween_layers = 'flats,ghost'",
            "parameter layers: the sprite has no layer \"ghost\"",
        ),
        (
            "pixtween_layers = 'flats,flats'",
            "two selected layers are named \"flats\"",
        ),
        (
            "pixtween_layers = 'flats,shade'; app.params.pixtween_unlock = 'two'",
            "parameter unlock must list frame numbers",
        ),
    ] {
        let lua = setup_layered(&root, false);
        run(
            &lua,
            &format!("app.params.{params}; app.command.PixtweenTween()"),
        );
        let out = out_lines(&lua).join("\n");
        assert!(out.contains(want), "{params}: {out}");
        assert_eq!(layer_names(&lua), "flats|shade|Line art");
    }
    assert!(dir_entries(&root.join("tmp")).is_empty());
    // two layers by name, no line art: both fill, the threshold goes along
    let lua = setup_layered(&root, false);
    run(
        &lua,
        "app.params.pixtween_layers = 'flats, Line art'; app.params.pixtween_lines = 'none'; app.command.PixtweenTween()",
    );
    assert_eq!(
        layer_names(&lua),
        "flats|flats tween|shade|Line art|Line art tween"
    );
    let seen = daemon.stop();
    assert_eq!(seen.len(), 1, "{seen:?}");
    let job = job_of(&root, &seen[0]);
    assert_eq!(
        job["layers"],
        serde_json::json!([{"name": "layer_1", "sheet": "layer_1.json", "role": "fill"},
                           {"name": "layer_2", "sheet": "layer_2.json", "role": "fill"}])
    );
    assert_eq!(job["features"], serde_json::json!({"threshold": "auto"}));
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn dialog_offers_the_line_art_layer_and_none_and_one_layer_stays_single() {
    let root = temp_dir("e2e-layers-ui");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    let lua = setup_layered(&root, true);
    // two layers selected (listed top first), none named like line art: "none" by default; pick "shade"
    run(
        &lua,
        "local l = sprite.layers; fake.select_layers({ l[1], l[2] }); app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]",
    );
    assert_eq!(
        eval::<String>(&lua, "return dlg:text('layers')"),
        "shade, flats"
    );
    assert_eq!(eval::<String>(&lua, "return dlg.data.lines"), "none");
    assert_eq!(
        eval::<String>(
            &lua,
            "return table.concat(rawget(dlg, '_widgets').lines.t.options, '|')"
        ),
        "shade|flats|none"
    );
    assert!(
        eval::<bool>(&lua, "return dlg.data.target == nil"),
        "one name per layer: no target entry"
    );
    run(&lua, "dlg:set('lines', 'shade'); dlg:press('ok')");
    tick_until_done(&lua);
    assert_eq!(
        layer_names(&lua),
        "flats|flats tween|shade|shade tween|Line art"
    );
    // a range of frames spans every layer: the active layer only
    run(
        &lua,
        "local l = sprite.layers; fake.select_layers({ l[1], l[3] }); fake.range_type = RangeType.FRAMES; \
         app.layer = sprite.layers[5]; app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]",
    );
    assert!(eval::<bool>(
        &lua,
        "return dlg.data.lines == nil and dlg.data.target == 'Line art tween'"
    ));
    run(&lua, "dlg:press('cancel'); fake.range_type = nil");
    // the active layer alone (no range): the single-layer job, as before
    run(
        &lua,
        "fake.select_layers(nil); app.layer = sprite.layers[5]; app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]",
    );
    assert!(eval::<bool>(
        &lua,
        "return dlg.data.lines == nil and dlg.data.target == 'Line art tween'"
    ));
    run(&lua, "dlg:press('ok')");
    tick_until_done(&lua);
    assert_eq!(
        layer_names(&lua),
        "flats|flats tween|shade|shade tween|Line art|Line art tween"
    );
    let seen = daemon.stop();
    assert_eq!(seen.len(), 2, "{seen:?}");
    let mut jobs: Vec<serde_json::Value> = dir_entries(&root.join("done"))
        .iter()
        .map(|d| {
            serde_json::from_str(
                &std::fs::read_to_string(root.join("done").join(d).join("job.json")).unwrap(),
            )
            .unwrap()
        })
        .collect();
    jobs.sort_by_key(|j| j.get("layers").is_none());
    assert_eq!(jobs[0]["layers"][0]["role"], "lines");
    assert_eq!(jobs[0]["layers"][1]["role"], "fill");
    assert!(jobs[0].get("features").is_none());
    assert_eq!(jobs[1]["layer"], "Line art");
    assert_eq!(jobs[1]["sheet"], "sheet.json");
    let _ = std::fs::remove_dir_all(&root);
}

/// Ticks the fake editor's timers until no job is followed any more.
fn tick_until_done(lua: &Lua) {
    for _ in 0..2000 {
        run(lua, "fake.tick()");
        if eval::<i64>(lua, "return fake.running_timers()") == 0 {
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("the job did not finish: {:?}", out_lines(lua));
}

/// The artist's touch-ups on pixtween's layer (layer 2): a red pixel at
/// (0, 0) of frame 2 and a green one at (7, 5) of frame `second`, each as one
/// undoable image change; `before[k]` keeps the cels as they were.
fn hand_edit(lua: &Lua, second: i64) {
    run(
        lua,
        &format!(
            r#"
        before = {{}}
        for k, c in ipairs(sprite.layers[2].cels) do before[c.frameNumber] = c end
        local function touch(f, x, y, color)
          local c = sprite.layers[2]:cel(f)
          local img = c.image:clone()
          img:drawPixel(x, y, color)
          c.image = img
        end
        touch(2, 0, 0, app.pixelColor.rgba(255, 0, 0, 255))
        touch({second}, 7, 5, app.pixelColor.rgba(0, 255, 0, 255))
        "#
        ),
    );
}

fn px(lua: &Lua, frame: i64, x: i64, y: i64) -> String {
    eval(
        lua,
        &format!(
            "local v = sprite.layers[2]:cel({frame}).image:getPixel({x}, {y}); local pc = app.pixelColor \
             return pc.rgbaR(v) .. ',' .. pc.rgbaG(v) .. ',' .. pc.rgbaB(v) .. ',' .. pc.rgbaA(v)"
        ),
    )
}

/// The job.json of the last job that reached done/ (by the daemon's order).
fn job_of(root: &Path, id_line: &str) -> serde_json::Value {
    let id = id_line.split(' ').next().unwrap();
    serde_json::from_str(
        &std::fs::read_to_string(root.join("done").join(id).join("job.json")).unwrap(),
    )
    .unwrap()
}

#[test]
fn rerun_keeps_the_cels_edited_by_hand_and_regenerates_the_others() {
    let root = temp_dir("e2e-locks");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    let lua = setup_extension(&root, "RGB", false);
    run(
        &lua,
        "app.params.pixtween_to = '5'; app.command.PixtweenTween()",
    );
    assert_imported(&lua, 5, "body tween");
    // every imported cel carries the hash of what was written
    let dir = lua_dir().to_string_lossy().to_string();
    assert!(eval::<bool>(
        &lua,
        &format!(
            "local G = dofile({dir:?} .. '/pixtween/load.lua')({dir:?}).glue \
             for _, c in ipairs(sprite.layers[2].cels) do \
               local h = c.properties('pixtween/pixtween').hash \
               if not h or h ~= G.canvas_hash(sprite, c.image, c.position) then return false end \
             end return #sprite.layers[2].cels == 5"
        )
    ));
    hand_edit(&lua, 4);
    let tx = eval::<i64>(&lua, "return fake.transactions");
    run(&lua, "app.command.PixtweenTween()");
    assert_eq!(
        eval::<i64>(&lua, "return fake.transactions"),
        tx + 1,
        "{:?}",
        out_lines(&lua)
    );
    // the same layer, replaced in place; edited cels are the very same cels
    assert_eq!(eval::<i64>(&lua, "return #sprite.layers"), 2);
    assert_eq!(
        eval::<String>(&lua, "return sprite.layers[2].name"),
        "body tween"
    );
    assert_eq!(eval::<i64>(&lua, "return #sprite.layers[2].cels"), 5);
    assert!(eval::<bool>(
        &lua,
        "return sprite.layers[2]:cel(2) == before[2] and sprite.layers[2]:cel(4) == before[4]"
    ));
    assert_eq!(px(&lua, 2, 0, 0), "255,0,0,255");
    assert_eq!(px(&lua, 4, 7, 5), "0,255,0,255");
    assert_eq!(
        px(&lua, 2, 2, 2),
        "20,12,28,255",
        "the rest of the edited cel too"
    );
    // the others are new cels with the daemon's frames
    for k in [1, 3, 5] {
        assert!(eval::<bool>(
            &lua,
            &format!("return sprite.layers[2]:cel({k}) ~= before[{k}]")
        ));
        assert_eq!(px(&lua, k, k, 2), "20,12,28,255", "frame {k}");
        assert_eq!(px(&lua, k, 0, 0), "0,0,0,0");
        assert_eq!(px(&lua, k, 7, 5), "0,0,0,0");
    }
    let seen = daemon.stop();
    assert_eq!(seen.len(), 2, "{seen:?}");
    assert!(seen[1].ends_with("locked 2"), "{seen:?}");
    let job = job_of(&root, &seen[1]);
    assert_eq!(
        job["locked"],
        serde_json::json!([{"frame": 1, "file": "locked_0001.png"}, {"frame": 3, "file": "locked_0003.png"}])
    );
    // the locked PNG is the edited cel on the whole canvas
    let id = seen[1].split(' ').next().unwrap();
    let png = image::open(root.join("done").join(id).join("locked_0001.png"))
        .unwrap()
        .to_rgba8();
    assert_eq!(png.dimensions(), (8, 6));
    assert_eq!(png.get_pixel(0, 0).0, [255, 0, 0, 255]);
    assert_eq!(png.get_pixel(2, 2).0, [20, 12, 28, 255]);
    assert_eq!(
        png.get_pixel(1, 2).0[3],
        0,
        "frame 2 has the bar moved by one"
    );
    // one undo brings back the edited layer as it was
    run(&lua, "app.undo()");
    assert!(eval::<bool>(
        &lua,
        "return sprite.layers[2]:cel(1) == before[1] and sprite.layers[2]:cel(2) == before[2]"
    ));
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn unlock_parameter_and_unticked_frames_are_regenerated() {
    let root = temp_dir("e2e-unlock");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    // batch: --script-param unlock=4 redoes frame 4, frame 2 stays
    let lua = setup_extension(&root, "RGB", false);
    run(
        &lua,
        "app.params.pixtween_to = '5'; app.command.PixtweenTween()",
    );
    hand_edit(&lua, 4);
    run(
        &lua,
        "app.params.pixtween_unlock = '4'; app.command.PixtweenTween()",
    );
    assert_eq!(px(&lua, 2, 0, 0), "255,0,0,255");
    assert_eq!(px(&lua, 4, 7, 5), "0,0,0,0", "frame 4 regenerated");
    assert_eq!(px(&lua, 4, 4, 2), "20,12,28,255");
    // the dialog: both edits listed and ticked; untick frame 3
    let ui = setup_extension(&root, "RGB", true);
    run(
        &ui,
        "app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]; dlg:press('ok')",
    );
    tick_until_done(&ui);
    hand_edit(&ui, 3);
    run(
        &ui,
        "app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]",
    );
    assert_eq!(
        eval::<String>(&ui, "return dlg:text('edits_1')"),
        "Frames 2 and 3 were edited by hand and stay as they are"
    );
    assert!(eval::<bool>(
        &ui,
        "return dlg.data.keep_1_2 == true and dlg.data.keep_1_3 == true"
    ));
    assert_eq!(
        eval::<String>(&ui, "return rawget(dlg, '_widgets').keep_1_3.t.text"),
        "Keep frame 3"
    );
    run(&ui, "dlg:set('keep_1_3', false); dlg:press('ok')");
    tick_until_done(&ui);
    assert!(
        ui.load("return fake.alerts[#fake.alerts]")
            .eval::<String>()
            .unwrap()
            .contains("Replace the layer \"body tween\"")
    );
    assert!(eval::<bool>(
        &ui,
        "return sprite.layers[2]:cel(2) == before[2]"
    ));
    assert_eq!(px(&ui, 2, 0, 0), "255,0,0,255");
    assert!(eval::<bool>(
        &ui,
        "return sprite.layers[2]:cel(3) ~= before[3]"
    ));
    assert_eq!(px(&ui, 3, 7, 5), "0,0,0,0", "unticked: regenerated");
    assert_eq!(px(&ui, 3, 3, 2), "20,12,28,255");
    let seen = daemon.stop();
    assert_eq!(seen.len(), 4, "{seen:?}");
    assert_eq!(
        job_of(&root, &seen[1])["locked"],
        serde_json::json!([{"frame": 1, "file": "locked_0001.png"}])
    );
    assert_eq!(
        job_of(&root, &seen[3])["locked"],
        serde_json::json!([{"frame": 1, "file": "locked_0001.png"}])
    );
    let _ = std::fs::remove_dir_all(&root);
}

/// Hand edits on two of three tween layers: each locked frame names its job
/// layer (`layer_1` is the top one), the edited cels survive, the rest is redone.
fn layered_rerun_keeps_edits(root: &Path, lua: &Lua) -> serde_json::Value {
    run(
        lua,
        "app.params.pixtween_timeout = '60'; local l = sprite.layers; fake.select_layers({ l[1], l[2], l[3] }); app.command.PixtweenTween()",
    );
    assert_eq!(
        layer_names(lua),
        "flats|flats tween|shade|shade tween|Line art|Line art tween",
        "{:?}",
        out_lines(lua)
    );
    // touch up frame 2 of "Line art tween" (layer 6) and frame 3 of "flats tween" (layer 2)
    run(
        lua,
        r#"
        kept = {}
        for _, e in ipairs({ { 6, 2 }, { 2, 3 } }) do
          local c = sprite.layers[e[1]]:cel(e[2])
          local img = c.image:clone()
          img:drawPixel(0, 5, app.pixelColor.rgba(255, 0, 255, 255))
          c.image = img
          kept[#kept + 1] = c
        end
        old = {}
        for _, li in ipairs({ 2, 4, 6 }) do
          for _, c in ipairs(sprite.layers[li].cels) do old[li * 10 + c.frameNumber] = c end
        end
        "#,
    );
    let before = dir_entries(&root.join("done"));
    run(lua, "app.command.PixtweenTween()");
    assert_eq!(
        layer_names(lua),
        "flats|flats tween|shade|shade tween|Line art|Line art tween",
        "{:?}",
        out_lines(lua)
    );
    assert_layered_sources_untouched(lua);
    assert!(eval::<bool>(
        lua,
        "return sprite.layers[6]:cel(2) == kept[1] and sprite.layers[2]:cel(3) == kept[2]"
    ));
    for (li, k) in [(6, 2), (2, 3)] {
        assert_eq!(
            eval::<String>(
                lua,
                &format!(
                    "local v = sprite.layers[{li}]:cel({k}).image:getPixel(0, 5) return app.pixelColor.rgbaR(v) .. ',' .. app.pixelColor.rgbaA(v)"
                )
            ),
            "255,255"
        );
    }
    for (li, k) in [(6, 1), (6, 3), (4, 2), (2, 1), (2, 2)] {
        assert!(
            eval::<bool>(
                lua,
                &format!(
                    "return sprite.layers[{li}]:cel({k}) ~= old[{}]",
                    li * 10 + k
                )
            ),
            "layer {li} frame {k} regenerated"
        );
    }
    let new: Vec<String> = dir_entries(&root.join("done"))
        .into_iter()
        .filter(|d| !before.contains(d))
        .collect();
    assert_eq!(new.len(), 1);
    serde_json::from_str(
        &std::fs::read_to_string(root.join("done").join(&new[0]).join("job.json")).unwrap(),
    )
    .unwrap()
}

#[test]
fn layered_rerun_keeps_the_hand_edits_of_each_tween_layer() {
    let root = temp_dir("e2e-layers-locks");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    let lua = setup_layered(&root, false);
    let job = layered_rerun_keeps_edits(&root, &lua);
    assert_eq!(
        job["locked"],
        serde_json::json!([{"frame": 1, "file": "locked_layer_1_0001.png", "layer": "layer_1"},
                           {"frame": 2, "file": "locked_layer_3_0002.png", "layer": "layer_3"}])
    );
    let seen = daemon.stop();
    assert!(seen[1].ends_with("locked 2"), "{seen:?}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn layered_rerun_keeps_the_hand_edits_with_the_real_daemon() {
    let root = temp_dir("e2e-real-layers-locks");
    let _daemon = RealDaemon::start(&root);
    let lua = setup_layered(&root, false);
    let job = layered_rerun_keeps_edits(&root, &lua);
    assert_eq!(job["locked"].as_array().unwrap().len(), 2);
    let _ = std::fs::remove_dir_all(&root);
}

/// Against the real `pixtween watch` once the daemon lands (issue 4).
#[test]
fn batch_tween_with_the_real_daemon() {
    let root = temp_dir("e2e-real");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_pixtween"))
        .arg("watch")
        .arg(&root)
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let lua = setup_extension(&root, "RGB", false);
    run(
        &lua,
        "app.params.pixtween_timeout = '60'; app.command.PixtweenTween()",
    );
    let _ = child.kill();
    let _ = child.wait();
    assert_eq!(
        eval::<i64>(&lua, "return #sprite.layers"),
        2,
        "{:?}",
        out_lines(&lua)
    );
    assert_eq!(eval::<i64>(&lua, "return #sprite.layers[2].cels"), 3);
    assert_eq!(eval::<i64>(&lua, "return #sprite.layers[1].cels"), 1);
    assert_eq!(eval::<i64>(&lua, "return fake.transactions"), 1);
    let _ = std::fs::remove_dir_all(&root);
}

/// `pixtween watch ROOT` for one test (killed when dropped).
struct RealDaemon(std::process::Child);

impl RealDaemon {
    fn start(root: &Path) -> RealDaemon {
        let child = std::process::Command::new(env!("CARGO_BIN_EXE_pixtween"))
            .arg("watch")
            .arg(root)
            .spawn()
            .unwrap();
        let beat = root.join("daemon.json");
        for _ in 0..300 {
            if beat.is_file() {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        std::thread::sleep(Duration::from_millis(200));
        RealDaemon(child)
    }
}

impl Drop for RealDaemon {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// True when cel `k` of the layer at stack index `li` holds exactly the
/// pixels of `png` (canvas-sized, at the origin).
fn cel_equals_png(lua: &Lua, li: usize, k: i64, png: &Path) -> bool {
    let img = image::open(png).unwrap().to_rgba8();
    let (w, h) = img.dimensions();
    let got: String = eval(
        lua,
        &format!(
            "local c = sprite.layers[{li}]:cel({k}); if not c then return '' end local t = {{}} local pc = app.pixelColor \
             for y = 0, {h} - 1 do for x = 0, {w} - 1 do \
               local v = c.image:getPixel(x - c.position.x, y - c.position.y) \
               if x < c.position.x or y < c.position.y or x - c.position.x >= c.image.width or y - c.position.y >= c.image.height then v = 0 end \
               t[#t + 1] = pc.rgbaA(v) == 0 and '0' or (pc.rgbaR(v) .. '.' .. pc.rgbaG(v) .. '.' .. pc.rgbaB(v) .. '.' .. pc.rgbaA(v)) \
             end end return table.concat(t, ' ')"
        ),
    );
    let want: Vec<String> = img
        .pixels()
        .map(|p| {
            if p[3] == 0 {
                "0".to_string()
            } else {
                format!("{}.{}.{}.{}", p[0], p[1], p[2], p[3])
            }
        })
        .collect();
    got == want.join(" ")
}

/// Issue 8: three selected layers against the real daemon.
#[test]
fn layered_tween_with_the_real_daemon() {
    let root = temp_dir("e2e-real-layers");
    let daemon = RealDaemon::start(&root);
    let lua = setup_layered(&root, false);
    run(
        &lua,
        "app.params.pixtween_timeout = '60'; local l = sprite.layers; fake.select_layers({ l[1], l[2], l[3] }); app.command.PixtweenTween()",
    );
    drop(daemon);
    assert_eq!(
        layer_names(&lua),
        "flats|flats tween|shade|shade tween|Line art|Line art tween",
        "{:?}",
        out_lines(&lua)
    );
    assert_layered_sources_untouched(&lua);
    assert_eq!(eval::<i64>(&lua, "return fake.transactions"), 1);
    assert_eq!(eval::<i64>(&lua, "return #sprite.frames"), 3);
    let done = dir_entries(&root.join("done"));
    assert_eq!(done.len(), 1);
    let dir = root.join("done").join(&done[0]);
    // layer_1 is the top layer (Line art), layer_3 the bottom one (flats)
    for (li, safe) in [(6, "layer_1"), (4, "layer_2"), (2, "layer_3")] {
        assert_eq!(
            eval::<i64>(&lua, &format!("return #sprite.layers[{li}].cels")),
            3
        );
        for k in 1..=3i64 {
            let png = dir.join(safe).join(format!("frame_{:04}.png", k - 1));
            assert!(
                cel_equals_png(&lua, li, k, &png),
                "layer {li} frame {k} is {}",
                png.display()
            );
        }
    }
    let _ = std::fs::remove_dir_all(&root);
}

/// Issue 7: hand edits survive a re-run against the real daemon; an unticked one is redone.
#[test]
fn hand_edits_survive_a_rerun_with_the_real_daemon() {
    let root = temp_dir("e2e-real-locks");
    let _daemon = RealDaemon::start(&root);
    let lua = setup_extension(&root, "RGB", true);
    let go = |lua: &Lua, untick: &str| {
        let before = dir_entries(&root.join("done"));
        run(
            lua,
            &format!(
                "app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]; dlg:set('to', 5); {untick} dlg:press('ok')"
            ),
        );
        tick_until_done(lua);
        let new: Vec<String> = dir_entries(&root.join("done"))
            .into_iter()
            .filter(|d| !before.contains(d))
            .collect();
        let alerts: Vec<String> = lua.load("return fake.alerts").eval().unwrap();
        assert_eq!(new.len(), 1, "alerts: {alerts:?}");
        root.join("done").join(&new[0])
    };
    go(&lua, "");
    assert_eq!(
        eval::<i64>(&lua, "return #sprite.layers[2].cels"),
        5,
        "{:?}",
        out_lines(&lua)
    );
    hand_edit(&lua, 4);
    let second = go(&lua, "");
    let job: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(second.join("job.json")).unwrap()).unwrap();
    assert_eq!(
        job["locked"],
        serde_json::json!([{"frame": 1, "file": "locked_0001.png"}, {"frame": 3, "file": "locked_0003.png"}])
    );
    // edits survive (the very cels), the others are the daemon's new frames
    assert!(eval::<bool>(
        &lua,
        "return sprite.layers[2]:cel(2) == before[2] and sprite.layers[2]:cel(4) == before[4]"
    ));
    assert_eq!(px(&lua, 2, 0, 0), "255,0,0,255");
    assert_eq!(px(&lua, 4, 7, 5), "0,255,0,255");
    for k in [1i64, 3, 5] {
        assert!(eval::<bool>(
            &lua,
            &format!("return sprite.layers[2]:cel({k}) ~= before[{k}]")
        ));
        assert!(
            cel_equals_png(&lua, 2, k, &second.join(format!("frame_{:04}.png", k - 1))),
            "frame {k}"
        );
    }
    // the daemon gave the locked frames back exactly
    for k in [2i64, 4] {
        assert!(
            cel_equals_png(&lua, 2, k, &second.join(format!("frame_{:04}.png", k - 1))),
            "locked frame {k}"
        );
    }
    // untick frame 4: it is regenerated, frame 2 stays
    let third = go(&lua, "dlg:set('keep_1_4', false);");
    let job: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(third.join("job.json")).unwrap()).unwrap();
    assert_eq!(
        job["locked"],
        serde_json::json!([{"frame": 1, "file": "locked_0001.png"}])
    );
    assert!(eval::<bool>(
        &lua,
        "return sprite.layers[2]:cel(2) == before[2] and sprite.layers[2]:cel(4) ~= before[4]"
    ));
    assert_eq!(px(&lua, 4, 7, 5), "0,0,0,0");
    assert!(cel_equals_png(&lua, 2, 4, &third.join("frame_0003.png")));
    let _ = std::fs::remove_dir_all(&root);
}

// ---------------------------------------------------------------------------
// Packaging.

/// Reads a stored zip back: (name, data) per entry, checking each CRC.
/// The entries of an extension archive, read back with the `zip` crate
/// (which checks each entry's CRC-32 as it reads); every entry stored.
fn read_stored_zip(bytes: &[u8]) -> Vec<(String, Vec<u8>)> {
    use std::io::Read;
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
    let mut out = Vec::new();
    for i in 0..zip.len() {
        let mut f = zip.by_index(i).unwrap();
        let name = f.name().unwrap().to_string();
        assert_eq!(f.compression(), zip::CompressionMethod::Stored, "{name}");
        let mut data = Vec::new();
        f.read_to_end(&mut data).unwrap();
        out.push((name, data));
    }
    out
}

#[test]
fn package_extension_writes_a_zip_with_package_json_at_its_root_and_the_crates_version() {
    assert_eq!(
        package::crc32(b"123456789"),
        0xCBF4_3926,
        "the CRC-32 check value"
    );
    let out = temp_dir("package");
    let path = package::package_extension(&out.join("sub")).unwrap();
    assert_eq!(path.file_name().unwrap(), "pixtween.aseprite-extension");
    let bytes = std::fs::read(&path).unwrap();
    let entries = read_stored_zip(&bytes);
    let names: Vec<&str> = entries.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names[0], "package.json");
    // every file of lua/ is in the zip, byte for byte
    let mut on_disk = Vec::new();
    for dir in ["", "pixtween"] {
        for e in std::fs::read_dir(lua_dir().join(dir))
            .unwrap()
            .filter_map(|e| e.ok())
        {
            if e.path().is_file() && !e.file_name().to_string_lossy().starts_with('.') {
                let rel = if dir.is_empty() {
                    e.file_name().to_string_lossy().into_owned()
                } else {
                    format!("{dir}/{}", e.file_name().to_string_lossy())
                };
                on_disk.push(rel);
            }
        }
    }
    on_disk.sort();
    let mut zipped: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    zipped.sort();
    assert_eq!(zipped, on_disk);
    for (name, data) in &entries {
        assert_eq!(
            data,
            &std::fs::read(lua_dir().join(name)).unwrap(),
            "{name}"
        );
    }
    let manifest: serde_json::Value = serde_json::from_slice(&entries[0].1).unwrap();
    assert_eq!(manifest["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(manifest["name"], "pixtween");
    assert_eq!(
        manifest["contributes"]["scripts"][0]["path"],
        "./extension.lua"
    );
    // reproducible, and readable by the system's unzip where there is one
    let again = package::package_extension(&out.join("again")).unwrap();
    assert_eq!(std::fs::read(again).unwrap(), bytes);
    if let Ok(o) = std::process::Command::new("unzip")
        .arg("-t")
        .arg(&path)
        .output()
    {
        assert!(
            o.status.success(),
            "unzip -t: {}",
            String::from_utf8_lossy(&o.stdout)
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn lua_package_json_version_equals_cargo_toml_version() {
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(lua_dir().join("package.json")).unwrap())
            .unwrap();
    let cargo = std::fs::read_to_string(manifest_dir().join("Cargo.toml")).unwrap();
    let version = cargo
        .lines()
        .find_map(|l| l.strip_prefix("version = \""))
        .and_then(|v| v.strip_suffix('"'))
        .unwrap();
    assert_eq!(manifest["version"], version);
    assert_eq!(version, env!("CARGO_PKG_VERSION"));
}

// ---------------------------------------------------------------------------
// The real editor's rules (issue 14): each test below failed under the
// corrected fake with the extension as it was before the fix it names.

/// The pure modules under Aseprite's Lua number rules (the fake's
/// `math.tointeger` floors, transcript 13): a fraction is no frame number.
#[test]
fn pure_modules_refuse_fractions_under_the_editors_number_rules() {
    let lua = fake_lua();
    let path = format!("{}/?.lua", lua_dir().display());
    run(
        &lua,
        &format!(
            r#"
        package.path = {path:?} .. ';' .. package.path
        assert(math.tointeger(1.5) == 1, "the fake floors as the editor does")
        local params = require "pixtween.params"
        local locks = require "pixtween.locks"
        local import = require "pixtween.import"
        local progress = require "pixtween.progress"
        local o, err = params.read({{ from = "1.5" }}, {{}})
        assert(o == nil and err:find("parameter from must be a frame number from 1 (got \"1.5\")", 1, true), tostring(err))
        local s, uerr = locks.parse_frames("3,2.5")
        assert(s == nil and uerr:find("parameter unlock must list frame numbers", 1, true), tostring(uerr))
        assert(params.read({{ from = "2", to = "3.0" }}, {{}}).to == 3, "3.0 is a whole number")
        local plan, perr = import.plan({{ format = "pixtween/1-result",
          frames = {{ {{ frame = 0.5, file = "frame_0000.png" }} }} }}, {{ frame_count = 3 }})
        assert(plan == nil and perr:find("frames[0].frame is not a frame number", 1, true), tostring(perr))
        local bad_off = import.plan({{ format = "pixtween/1-result", offset = {{ x = 1.5, y = 0 }},
          frames = {{ {{ frame = 0, file = "frame_0000.png" }} }} }}, {{ frame_count = 3 }})
        assert(bad_off == nil, "a fractional offset is refused, not floored")
        assert(progress.describe({{ state = "running", stage = "mesh", frames_done = 2.0, frames_total = 6.0 }})
          == "mesh: 2/6 frames")
        assert(progress.describe({{ state = "running", elapsed = 12 }}) == "The daemon is tweening… (12 s)")
    "#
        ),
    );
}

/// `result.json` decoded by the real json.decode is userdata: its `offset`
/// must still place every cel (it was dropped by a `type(v) == "table"` test).
#[test]
fn the_import_reads_result_json_through_the_userdata_json_decode() {
    let root = temp_dir("offset");
    let lua = setup_extension(&root, "RGB", false);
    let done = root.join("done/job-offset");
    std::fs::create_dir_all(&done).unwrap();
    let mut frames = Vec::new();
    for i in 0..3u32 {
        let img = image::RgbaImage::from_fn(10, 8, |x, y| {
            if (x, y) == (3 + i, 3) {
                image::Rgba([20, 12, 28, 255])
            } else {
                image::Rgba([0, 0, 0, 0])
            }
        });
        let name = format!("frame_{i:04}.png");
        img.save(done.join(&name)).unwrap();
        frames.push(serde_json::json!({"frame": i, "file": name, "keyframe": i == 0}));
    }
    let result = serde_json::json!({"format": "pixtween/1-result", "frames": frames,
        "offset": {"x": 2, "y": 1}});
    std::fs::write(done.join("result.json"), result.to_string()).unwrap();
    run(
        &lua,
        &format!(
            r#"
        assert(type(json.decode('{{"a": 1}}')) == "userdata", "the fake decodes to userdata")
        local P = dofile({dir:?} .. "/pixtween/load.lua")({dir:?})
        local body = sprite.layers[1]
        local ctx = {{ sprite = sprite, layer = body, sources = {{ body }}, layered = false, id = "job-offset",
          root = {root:?}, paths = P.paths.job_paths({root:?}, "job-offset", "/"), o = {{ target = "body tween" }} }}
        local n, lines = P.glue.import_result(ctx)
        assert(n == 3, table.concat(lines or {{}}, " / "))
    "#,
            dir = lua_dir().to_string_lossy(),
            root = root.to_string_lossy()
        ),
    );
    // the frame's pixel (3 + k, 3) drawn 2 left and 1 up of the canvas origin
    for k in 1..=3i64 {
        assert_eq!(
            eval::<String>(
                &lua,
                &format!(
                    "local c = sprite.layers[2]:cel({k}); return c.position.x .. ',' .. c.position.y"
                )
            ),
            "-2,-1",
            "frame {k}"
        );
        assert_eq!(opaque_pixels(&lua, "body tween", k), format!("{},2", k));
    }
    let _ = std::fs::remove_dir_all(&root);
}

/// Layers are sorted by their place in the stack, not through a table keyed
/// by layer (API objects are fresh userdata, transcript 07), and
/// `app.range.layers` comes in creation order (08): the job still lists its
/// layers top first when the stack order is not the creation order.
#[test]
fn a_layered_job_goes_top_first_when_the_stack_is_not_the_creation_order() {
    let root = temp_dir("e2e-order");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    let lua = setup_layered(&root, false);
    // flats (created first) moved to the top: shade | Line art | flats;
    // shade and Line art selected, the range lists them shade first
    run(&lua, "sprite.layers[1].stackIndex = 3");
    assert_eq!(layer_names(&lua), "shade|Line art|flats");
    run(
        &lua,
        "local l = sprite.layers; fake.select_layers({ l[2], l[1] }); app.command.PixtweenTween()",
    );
    let seen = daemon.stop();
    assert_eq!(seen.len(), 1, "{seen:?} {:?}", out_lines(&lua));
    assert_eq!(
        out_lines(&lua).last().unwrap(),
        "pixtween: done 3 frames -> layers \"Line art tween\", \"shade tween\" (not saved: no out parameter)"
    );
    assert_eq!(
        layer_names(&lua),
        "shade|shade tween|Line art|Line art tween|flats"
    );
    let done = dir_entries(&root.join("done"));
    let job_dir = root.join("done").join(&done[0]);
    for (i, name) in ["Line art", "shade"].iter().enumerate() {
        let sheet: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(job_dir.join(format!("layer_{}.json", i + 1))).unwrap(),
        )
        .unwrap();
        assert_eq!(sheet["meta"]["layers"][0]["name"], *name, "layer_{}", i + 1);
    }
    let _ = std::fs::remove_dir_all(&root);
}

/// SMALL_SPRITE's `body` inside a group `grp`, under a layer `arm` of the
/// same group, with a layer `top` at the root (transcript 11's calls).
const GROUPED: &str = r#"
    local g = sprite:newGroup()
    g.name = "grp"
    local body = sprite.layers[1]
    body.parent = g
    local arm = sprite:newLayer()
    arm.name = "arm"
    arm.parent = g
    local top = sprite:newLayer()
    top.name = "top"
    app.layer = body
    function tree(layers)
      local t = {}
      for i, l in ipairs(layers or sprite.layers) do
        t[i] = l.name .. (l.isGroup and ("[" .. tree(l.layers) .. "]") or "")
      end
      return table.concat(t, "|")
    end
"#;

/// A layer inside a group: its tween layer goes right above it inside the
/// group, and a second run replaces that layer (the layers pixtween looks at
/// are the whole tree, not the root's).
#[test]
fn a_layer_in_a_group_gets_one_tween_layer_beside_it_replaced_on_a_rerun() {
    let root = temp_dir("e2e-group");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    let lua = setup_extension(&root, "RGB", false);
    run(&lua, GROUPED);
    assert_eq!(eval::<String>(&lua, "return tree()"), "grp[body|arm]|top");
    run(&lua, "app.command.PixtweenTween()");
    assert_eq!(
        out_lines(&lua).last().unwrap(),
        "pixtween: done 3 frames -> layer \"body tween\" (not saved: no out parameter)"
    );
    assert_eq!(
        eval::<String>(&lua, "return tree()"),
        "grp[body|body tween|arm]|top"
    );
    run(
        &lua,
        "app.params.pixtween_to = '4'; app.command.PixtweenTween()",
    );
    let seen = daemon.stop();
    assert_eq!(seen.len(), 2, "{seen:?} {:?}", out_lines(&lua));
    assert_eq!(
        eval::<String>(&lua, "return tree()"),
        "grp[body|body tween|arm]|top",
        "{:?}",
        out_lines(&lua)
    );
    assert_eq!(
        eval::<i64>(&lua, "return #sprite.layers[1].layers[2].cels"),
        4,
        "the second run's frames"
    );
    let _ = std::fs::remove_dir_all(&root);
}

/// An indexed sprite whose transparent index is not 0, with another sprite's
/// palette changed last (drawImage RGB -> indexed would map through that one,
/// transcript 12): the tween layer holds only palette entries the source
/// layer uses, and the sprite's transparent index everywhere else.
#[test]
fn an_indexed_tween_uses_only_the_source_layers_palette_entries() {
    let root = temp_dir("e2e-indexed");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    let lua = fake_lua();
    run(
        &lua,
        r#"
        local spr = Sprite(8, 6, ColorMode.INDEXED)
        spr.layers[1].name = "body"
        local pal = spr.palettes[1]
        pal:resize(6)
        pal:setColor(0, Color(90, 90, 90, 255))   -- opaque: index 0 is not transparent here
        pal:setColor(1, Color(20, 12, 28, 255))   -- the body's ink
        pal:setColor(2, Color(200, 80, 40, 255))
        pal:setColor(3, Color(0, 0, 0, 0))        -- the transparent index
        pal:setColor(4, Color(20, 12, 28, 255))   -- the ink again: unused by the body
        pal:setColor(5, Color(21, 12, 28, 255))
        spr.transparentColor = 3
        local img = Image(spr.spec)
        for y = 0, 5 do for x = 0, 7 do img:drawPixel(x, y, 3) end end
        for x = 1, 3 do img:drawPixel(x, 2, 1) end
        spr:newCel(spr.layers[1], 1, img, Point(0, 0))
        spr:newEmptyFrame(2)
        spr:newEmptyFrame(3)
        local a = spr:newSlice(Rectangle(1, 2, 1, 1)); a.name = "a"
        local b = spr:newSlice(Rectangle(3, 2, 1, 1)); b.name = "b"
        fake.set_slice_key(b, 2, Rectangle(3, 4, 1, 1))
        -- another sprite's palette, changed last: its index 2 is the ink
        local other = Sprite(2, 2, ColorMode.INDEXED)
        local op = other.palettes[1]
        op:resize(3)
        op:setColor(0, Color(0, 0, 0, 0))
        op:setColor(1, Color(255, 255, 255, 255))
        op:setColor(2, Color(20, 12, 28, 255))
        app.sprite = spr
        app.layer = spr.layers[1]
        app.frame = 1
        sprite = spr
    "#,
    );
    run(
        &lua,
        &format!(
            "app.params.pixtween_root = {:?}; fake.load_extension({:?}); app.command.PixtweenTween()",
            root.to_string_lossy(),
            lua_dir().to_string_lossy()
        ),
    );
    let seen = daemon.stop();
    assert_eq!(seen.len(), 1, "{seen:?} {:?}", out_lines(&lua));
    for k in 1..=3i64 {
        let got: String = eval(
            &lua,
            &format!(
                r#"
            local c = sprite.layers[2]:cel({k})
            assert(c.image.colorMode == ColorMode.INDEXED)
            local t = {{}}
            for y = 0, 5 do for x = 0, 7 do
              local v = c.image:getPixel(x - c.position.x, y - c.position.y)
              if x - c.position.x < 0 or y - c.position.y < 0 or x - c.position.x >= c.image.width
                or y - c.position.y >= c.image.height then v = 3 end
              if v ~= 3 then t[#t + 1] = x .. "," .. y .. "=" .. v end
            end end
            return table.concat(t, " ")
        "#
            ),
        );
        let want: Vec<String> = (1..=3).map(|x| format!("{},2=1", x + k - 1)).collect();
        assert_eq!(
            got,
            want.join(" "),
            "frame {k}: only index 1 (the body's ink), 3 elsewhere"
        );
    }
    let _ = std::fs::remove_dir_all(&root);
}

/// A command whose onenabled is false does not run at all when called as
/// app.command.X() (it returns false): with no sprite open the command says
/// nothing; batch.lua does not go through it and says why.
#[test]
fn the_tween_command_without_a_sprite_does_not_run() {
    let root = temp_dir("nosprite");
    let lua = fake_lua();
    run(
        &lua,
        &format!(
            "app.params.pixtween_root = {:?}; fake.load_extension({:?}); ran = app.command.PixtweenTween()",
            root.to_string_lossy(),
            lua_dir().to_string_lossy()
        ),
    );
    assert!(!eval::<bool>(&lua, "return ran"));
    assert!(out_lines(&lua).is_empty(), "{:?}", out_lines(&lua));
    run(
        &lua,
        &format!(
            "app.params = {{ root = {:?}, layer = 'body', out = {:?} }}; code = fake.run_script({:?})",
            root.to_string_lossy(),
            root.join("OUT.aseprite").to_string_lossy(),
            lua_dir().join("batch.lua").to_string_lossy()
        ),
    );
    assert_eq!(eval::<i64>(&lua, "return code"), 1);
    assert!(
        out_lines(&lua)[0].starts_with("pixtween: error: no sprite is open"),
        "{:?}",
        out_lines(&lua)
    );
    let _ = std::fs::remove_dir_all(&root);
}

// ---------------------------------------------------------------------------
// Permissions in the editor (GUI mode): the fake asks `fake.on_permission`
// per Lua file and per mode, as security.cpp does.

/// The prompts shown so far: "mode script path" per prompt, with the
/// script's last two path parts, the path's last one (a job folder as `<job>`).
fn prompts(lua: &Lua) -> Vec<String> {
    eval(
        lua,
        r#"local t = {} for i, p in ipairs(fake.prompts) do
             local name = p.path:match("[^/\\]+$"):gsub("^ase%-.*", "<job>")
             t[i] = p.mode .. " " .. p.script:match("[^/\\]+/[^/\\]+$") .. " " .. name
           end return t"#,
    )
}

/// The GUI tween of SMALL_SPRITE through the dialog, answering every
/// permission prompt with `answer` (see the fake): the prompts shown before
/// the dialog, when Tween is pressed, while the Timer follows the job, and
/// when the frames come back.
fn gui_tween_prompts(lua: &Lua, answer: &str) -> [Vec<String>; 4] {
    run(
        lua,
        &format!(
            "fake.prompts = {{}}; fake.on_permission = function() return {answer:?} end
             app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]"
        ),
    );
    let before = prompts(lua);
    run(lua, "dlg:press('ok')");
    let submit = prompts(lua)[before.len()..].to_vec();
    let mut ticking = Vec::new();
    for _ in 0..2000 {
        let n = prompts(lua).len();
        run(lua, "fake.tick()");
        let now = prompts(lua);
        if eval::<i64>(lua, "return fake.running_timers()") == 0 {
            return [before, submit, ticking, now[n..].to_vec()];
        }
        ticking.extend_from_slice(&now[n..]);
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("the job did not finish: {ticking:?}");
}

#[test]
fn a_user_who_allows_each_call_sees_nine_prompts_all_for_glue_lua_none_while_waiting() {
    let root = temp_dir("perm-allow");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(20));
    let lua = setup_extension(&root, "RGB", true);
    let [before, submit, ticking, finish] = gui_tween_prompts(&lua, "allow");
    // before the first prompt, a notice of what Aseprite will ask
    let log: Vec<String> = eval(&lua, "return fake.log");
    let notice = log.iter().position(|l| l.starts_with("alert")).unwrap();
    let first = log
        .iter()
        .position(|l| l.starts_with("permission prompt"))
        .unwrap();
    assert!(notice < first, "the notice comes first");
    let alert: String = eval(&lua, "return fake.alerts[1]");
    for w in [
        "read files there",
        "write files there",
        "renaming",
        "Don't show this again",
        "Give full trust",
    ] {
        assert!(alert.contains(w), "{w:?} in {alert}");
    }
    // the daemon's heartbeat, making tmp/<id>/, the exported sheet
    assert_eq!(
        before,
        [
            "read pixtween/glue.lua daemon.json",
            "write pixtween/glue.lua <job>",
            "read pixtween/glue.lua sheet.json"
        ]
    );
    // job.json, renaming tmp/<id> into new/<id> (new/ exists: no question)
    assert_eq!(
        submit,
        [
            "write pixtween/glue.lua job.json",
            "write pixtween/glue.lua <job>"
        ]
    );
    assert!(
        ticking.is_empty(),
        "no prompt while the Timer polls: {ticking:?}"
    );
    assert_eq!(
        finish,
        [
            "read pixtween/glue.lua result.json",
            "read pixtween/glue.lua frame_0000.png",
            "read pixtween/glue.lua frame_0001.png",
            "read pixtween/glue.lua frame_0002.png"
        ]
    );
    assert_imported(&lua, 3, "body tween");
    // the notice is not shown again once a tween has come back
    let alerts = eval::<i64>(&lua, "return #fake.alerts");
    let [b2, s2, t2, f2] = gui_tween_prompts(&lua, "allow");
    assert_eq!(b2.len() + s2.len() + t2.len() + f2.len(), 9);
    assert!(t2.is_empty());
    let alerts2: Vec<String> = eval(&lua, "return fake.alerts");
    assert!(
        alerts2[alerts as usize..]
            .iter()
            .all(|a| !a.contains("Don't show this again")),
        "{alerts2:?}"
    );
    daemon.stop();
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn dont_show_again_means_one_read_and_one_write_question_and_full_trust_one() {
    let root = temp_dir("perm-always");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(5));
    let lua = setup_extension(&root, "RGB", true);
    let all = gui_tween_prompts(&lua, "always").concat();
    assert_eq!(
        all.iter()
            .map(|p| p.split(' ').take(2).collect::<Vec<_>>().join(" "))
            .collect::<Vec<_>>(),
        ["read pixtween/glue.lua", "write pixtween/glue.lua"],
        "{all:?}"
    );
    assert_imported(&lua, 3, "body tween");
    // remembered: the next tween asks nothing
    assert!(gui_tween_prompts(&lua, "always").concat().is_empty());
    let lua = setup_extension(&root, "RGB", true);
    let all = gui_tween_prompts(&lua, "trust").concat();
    assert_eq!(all.len(), 1, "{all:?}");
    assert_imported(&lua, 3, "body tween");
    daemon.stop();
    let _ = std::fs::remove_dir_all(&root);
}

/// A refusal: a clear message naming the permission and why, no Lua error,
/// the sprite untouched and nothing left in the job folder.
#[test]
fn a_refusal_says_which_permission_and_why_and_leaves_the_job_folder_clean() {
    let root = temp_dir("perm-deny");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(5));
    for (rule, want) in [
        ("return 'deny'", "Aseprite did not let pixtween read "),
        (
            "return p.mode == 'read' and 'always' or 'deny'",
            "Aseprite did not let pixtween write ",
        ),
        (
            "return p.path:match('job%.json$') and 'deny' or 'allow'",
            "Aseprite did not let pixtween write ",
        ),
    ] {
        let lua = setup_extension(&root, "RGB", true);
        run(
            &lua,
            &format!(
                "fake.on_permission = function(p) {rule} end
                 app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]
                 if dlg and rawget(dlg, '_shown') then dlg:press('ok') end"
            ),
        );
        let alerts: Vec<String> = eval(&lua, "return fake.alerts");
        let last = alerts.last().unwrap();
        assert!(last.starts_with(want), "{rule}: {alerts:?}");
        for w in ["job folder", "Give full trust", "Don't show this again"] {
            assert!(last.contains(w), "{w:?} in {last}");
        }
        assert!(
            !last.contains("traceback") && !last.contains(".lua:"),
            "no Lua error shown: {last}"
        );
        assert_eq!(eval::<i64>(&lua, "return #sprite.layers"), 1, "{rule}");
        assert_eq!(eval::<i64>(&lua, "return fake.running_timers()"), 0);
        assert!(
            dir_entries(&root.join("tmp")).is_empty(),
            "{rule}: {:?}",
            dir_entries(&root.join("tmp"))
        );
        assert!(dir_entries(&root.join("new")).is_empty(), "{rule}");
    }
    let seen = daemon.stop();
    assert!(seen.is_empty(), "no job reached the daemon: {seen:?}");
    let _ = std::fs::remove_dir_all(&root);
}

/// A job nobody picks up: the quiet Timer reads the heartbeat once, after
/// the job has waited 10 s in new/ (QUIET_DAEMON_CHECK), says that no daemon
/// runs, and asks nothing more while it keeps waiting; once more after 30 s
/// in cur/ (a daemon that claimed the job and died).
#[test]
fn a_job_nobody_picks_up_costs_one_heartbeat_read_and_says_so() {
    let root = temp_dir("perm-nodaemon");
    for d in ["tmp", "new", "cur", "done", "failed", "cancel"] {
        std::fs::create_dir_all(root.join(d)).unwrap();
    }
    let beat = serde_json::json!({"pid": 1, "version": "0.1.0", "started": rfc3339_now(), "beat": rfc3339_now()});
    std::fs::write(root.join("daemon.json"), beat.to_string()).unwrap();
    let lua = setup_extension(&root, "RGB", true);
    run(
        &lua,
        "fake.on_permission = function() return 'allow' end
         app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]; dlg:press('ok')
         fake.tick(); fake.tick()",
    );
    assert_eq!(dir_entries(&root.join("new")).len(), 1, "submitted");
    let asked = prompts(&lua).len();
    assert_eq!(
        eval::<String>(&lua, "return dlg:text('status')"),
        "Waiting for the daemon to pick up the job…"
    );
    // eleven seconds later (the heartbeat is then stale too)
    run(
        &lua,
        "local real = os.time; os.time = function(t) return t and real(t) or real() + 11 end
         for _ = 1, 5 do fake.tick() end",
    );
    let later = prompts(&lua)[asked..].to_vec();
    assert_eq!(later, ["read pixtween/glue.lua daemon.json"]);
    assert_eq!(
        eval::<String>(&lua, "return dlg:text('status')"),
        format!(
            "No daemon is running: start pixtween watch \"{}\"",
            root.to_string_lossy()
        )
    );
    assert_eq!(
        eval::<i64>(&lua, "return fake.running_timers()"),
        1,
        "still waiting"
    );
    // a daemon claims the job and dies: one more read, 30 s into cur/
    let id = dir_entries(&root.join("new")).remove(0);
    std::fs::rename(root.join("new").join(&id), root.join("cur").join(&id)).unwrap();
    run(&lua, "fake.tick()");
    let status: String = eval(&lua, "return dlg:text('status')");
    assert!(status.starts_with("The daemon is tweening… ("), "{status}");
    let asked = prompts(&lua).len();
    run(
        &lua,
        "local t = os.time; os.time = function(x) return x and t(x) or t() + 31 end
         for _ = 1, 5 do fake.tick() end",
    );
    assert_eq!(
        prompts(&lua)[asked..].to_vec(),
        ["read pixtween/glue.lua daemon.json"]
    );
    assert_eq!(
        eval::<String>(&lua, "return dlg:text('status')"),
        format!(
            "No daemon is running: start pixtween watch \"{}\"",
            root.to_string_lossy()
        )
    );
    run(&lua, "dlg:press('cancel')");
    assert_eq!(eval::<i64>(&lua, "return fake.running_timers()"), 0);
    assert_eq!(dir_entries(&root.join("cancel")).len(), 1);
    let _ = std::fs::remove_dir_all(&root);
}

/// Aseprite's sheet export finds a layer by its name, nested or not (11), and
/// exports every visible layer for a name it does not find: two layers of one
/// name anywhere in the tree are refused before anything is exported.
#[test]
fn two_layers_of_one_name_in_the_tree_are_refused_before_the_export() {
    let root = temp_dir("dupname");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    let lua = setup_extension(&root, "RGB", false);
    run(
        &lua,
        "local g = sprite:newGroup(); g.name = 'grp'
         local other = sprite:newLayer(); other.name = 'body'; other.parent = g
         app.layer = sprite.layers[1]
         app.command.PixtweenTween()",
    );
    let seen = daemon.stop();
    assert!(seen.is_empty(), "{seen:?}");
    assert_eq!(
        out_lines(&lua)[0],
        "pixtween: error: the sprite has 2 layers named \"body\": rename one of them (Aseprite's sheet export finds a layer by its name)"
    );
    assert!(dir_entries(&root.join("tmp")).is_empty());
    let _ = std::fs::remove_dir_all(&root);
}

/// The check the real editor will be held to, with the real daemon: the
/// knight of `../shared/aseprite/` in indexed colour, its layer `body` inside
/// a group, tweened twice by `app.command.PixtweenTween()` in batch mode. One
/// "body tween" layer, inside the group right above `body`, replaced by the
/// second run; every frame is the frame of the equivalent `twin.json`
/// request, drawn only with palette entries `body` uses (and the sprite's
/// transparent index, here not 0).
#[test]
fn the_indexed_knight_in_a_group_tweened_twice_gives_the_twin_requests_frames() {
    let Some(shared) = shared_aseprite() else {
        println!("skipped: ../shared/aseprite is absent");
        return;
    };
    let twin = temp_dir("twin").join("frames");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_pixtween"))
        .arg("tween")
        .arg(shared.join("twin.json"))
        .arg("--out")
        .arg(&twin)
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let root = temp_dir("e2e-knight-group");
    let _daemon = RealDaemon::start(&root);
    let lua = fake_lua();
    build_knight(&lua, &shared, "INDEXED");
    run(
        &lua,
        &format!(
            r#"
        sprite = knight
        -- index 0 is a colour here: the transparent index is the last one
        local pal = sprite.palettes[1]
        local n = #pal
        pal:resize(n + 1)
        pal:setColor(n, Color(0, 0, 0, 0))
        pal:setColor(0, Color(255, 0, 255, 255))
        local body = sprite.layers[1]
        local img = body:cel(1).image
        for y = 0, img.height - 1 do for x = 0, img.width - 1 do
          if img:getPixel(x, y) == 0 then img:drawPixel(x, y, n) end
        end end
        sprite.transparentColor = n
        sprite:newCel(body, 1, img, Point(0, 0))
        local g = sprite:newGroup()
        g.name = "grp"
        body.parent = g
        app.layer = body
        app.frame = 1
        app.params = {{ pixtween_root = {root:?}, pixtween_easing = "linear", pixtween_timeout = "120" }}
        fake.load_extension({dir:?})
        app.command.PixtweenTween()
        app.command.PixtweenTween()
        function tree(layers)
          local t = {{}}
          for i, l in ipairs(layers or sprite.layers) do
            t[i] = l.name .. (l.isGroup and ("[" .. tree(l.layers) .. "]") or "")
          end
          return table.concat(t, "|")
        end
        "#,
            root = root.to_string_lossy(),
            dir = lua_dir().to_string_lossy()
        ),
    );
    let out = out_lines(&lua);
    assert_eq!(out.len(), 2, "{out:?}");
    assert!(
        out.iter().all(|l| l
            == "pixtween: done 7 frames -> layer \"body tween\" (not saved: no out parameter)"),
        "{out:?}"
    );
    assert_eq!(
        eval::<String>(&lua, "return tree()"),
        "grp[body|body tween]"
    );
    // the palette entries body uses, and the transparent index
    let used: Vec<i64> = eval(
        &lua,
        r#"local seen, t = {}, {}
           local img = sprite.layers[1].layers[1]:cel(1).image
           for y = 0, img.height - 1 do for x = 0, img.width - 1 do
             local v = img:getPixel(x, y)
             if not seen[v] then seen[v] = true; t[#t + 1] = v end
           end end
           return t"#,
    );
    let transparent: i64 = eval(&lua, "return sprite.transparentColor");
    assert!(transparent != 0 && used.contains(&transparent));
    for k in 0..7i64 {
        let want = image::open(twin.join(format!("frame_{k:04}.png")))
            .unwrap()
            .to_rgba8();
        // the cel on the canvas, each pixel as index and its palette colour
        let got: Vec<(i64, i64, i64, i64, i64)> = eval::<Vec<Vec<i64>>>(
            &lua,
            &format!(
                r#"local layer = sprite.layers[1].layers[2]
                   local c = layer:cel({f})
                   local pal, t, out = sprite.palettes[1], sprite.transparentColor, {{}}
                   for y = 0, sprite.height - 1 do for x = 0, sprite.width - 1 do
                     local ix, iy = x - c.position.x, y - c.position.y
                     local v = t
                     if ix >= 0 and iy >= 0 and ix < c.image.width and iy < c.image.height then
                       v = c.image:getPixel(ix, iy)
                     end
                     local col = pal:getColor(v)
                     out[#out + 1] = {{ v, col.red, col.green, col.blue, v == t and 0 or col.alpha }}
                   end end
                   return out"#,
                f = k + 1
            ),
        )
        .into_iter()
        .map(|p| (p[0], p[1], p[2], p[3], p[4]))
        .collect();
        assert_eq!(got.len() as u32, want.width() * want.height());
        for (i, (v, r, g, b, a)) in got.iter().enumerate() {
            let (x, y) = (i as u32 % want.width(), i as u32 / want.width());
            let w = want.get_pixel(x, y).0;
            assert!(
                used.contains(v),
                "frame {k} ({x}, {y}): index {v} is not one body uses"
            );
            if w[3] == 0 {
                assert_eq!(*a, 0, "frame {k} ({x}, {y}) must be transparent");
            } else {
                assert_eq!(
                    [*r, *g, *b, *a],
                    [w[0] as i64, w[1] as i64, w[2] as i64, w[3] as i64],
                    "frame {k} ({x}, {y})"
                );
            }
        }
    }
    let _ = std::fs::remove_dir_all(&root);
    let _ = std::fs::remove_dir_all(twin.parent().unwrap());
}

/// A sprite without any slice is told so before any file is touched: no
/// permission question for a tween that cannot run.
#[test]
fn no_anchors_is_said_before_any_permission_question() {
    let root = temp_dir("perm-noanchors");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    let lua = setup_extension(&root, "RGB", true);
    run(
        &lua,
        "for _, s in ipairs(sprite.slices) do sprite:deleteSlice(s) end
         fake.on_permission = function() return 'allow' end
         app.command.PixtweenTween()",
    );
    assert!(prompts(&lua).is_empty(), "{:?}", prompts(&lua));
    assert_eq!(
        eval::<i64>(&lua, "return #fake.alerts"),
        1,
        "no notice either"
    );
    let alert: String = eval(&lua, "return fake.alerts[#fake.alerts]");
    assert!(alert.starts_with("this sprite has no anchors"), "{alert}");
    assert!(dir_entries(&root.join("tmp")).is_empty());
    daemon.stop();
    let _ = std::fs::remove_dir_all(&root);
}

/// A layered tween asks about one sheet only (the anchors are in the first;
/// the others are checked with app.fs.isFile, which asks nothing), then the
/// job, the rename, result.json and each layer's frames.
#[test]
fn a_layered_tween_reads_one_sheet_and_each_layers_frames() {
    let root = temp_dir("perm-layers");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    let lua = setup_layered(&root, true);
    run(
        &lua,
        "fake.on_permission = function() return 'allow' end
         local l = sprite.layers; fake.select_layers({ l[1], l[3] })
         app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]; dlg:press('ok')",
    );
    tick_until_done(&lua);
    daemon.stop();
    let asked = prompts(&lua);
    let count = |w: &str| asked.iter().filter(|p| p.starts_with(w)).count();
    assert_eq!(count("read pixtween/glue.lua layer_"), 1, "{asked:?}");
    assert_eq!(count("read pixtween/glue.lua frame_"), 6, "{asked:?}");
    assert_eq!(asked.len(), 3 + 2 + 1 + 6, "{asked:?}");
    assert_eq!(
        layer_names(&lua),
        "flats|flats tween|shade|Line art|Line art tween"
    );
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn job_module_carries_squash_and_stretch_only_when_asked() {
    let lua = pure_lua();
    run(
        &lua,
        r#"
        local job = require "pixtween.job"
        local base = { layer = "body", source_frame = 1, from = 1, to = 7, frame_count = 7 }
        local function with(k, v) local t = {} for a, b in pairs(base) do t[a] = b end t[k] = v return t end
        assert(assert(job.build(base)).deformation == nil, "rigid is the daemon's default: left out")
        assert(assert(job.build(with("deformation", "rigid"))).deformation == nil)
        assert(assert(job.build(with("deformation", "stretch"))).deformation == "stretch")
        local r, err = job.build(with("deformation", "squash"))
        assert(r == nil and err:find("unknown deformation squash", 1, true), tostring(err))
        "#,
    );
}

#[test]
fn dialog_check_allow_squash_and_stretch_goes_into_the_job() {
    let root = temp_dir("e2e-stretch-ui");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    let lua = setup_extension(&root, "RGB", true);
    run(
        &lua,
        "app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]",
    );
    assert!(
        !eval::<bool>(&lua, "return dlg.data.stretch"),
        "off by default: rigid"
    );
    run(&lua, "dlg:set('stretch', true); dlg:press('ok')");
    tick_until_done(&lua);
    let seen = daemon.stop();
    assert_eq!(seen.len(), 1, "{seen:?}");
    let done = dir_entries(&root.join("done"));
    let job: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("done").join(&done[0]).join("job.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(job["deformation"], "stretch");
    let _ = std::fs::remove_dir_all(&root);
}

/// The Settings dialog's "Allow squash and stretch" is the tween dialog's
/// default from then on, and it is kept in `plugin.preferences` (a table
/// that persists between sessions: aseprite-facts.md), so an editor started
/// later with those preferences ticks it too.
#[test]
fn settings_remember_squash_and_stretch_for_the_tween_dialog() {
    let root = temp_dir("e2e-stretch-settings");
    let daemon = FakeDaemon::start(&root, Duration::from_millis(1));
    let lua = setup_extension(&root, "RGB", true);
    run(
        &lua,
        "app.command.PixtweenSettings(); s = fake.dialogs[#fake.dialogs]",
    );
    assert!(
        !eval::<bool>(&lua, "return s.data.stretch"),
        "rigid by default"
    );
    run(&lua, "s:set('stretch', true); s:press('ok')");
    let kept: String = eval(&lua, "return fake.plugin.preferences.deformation");
    assert_eq!(kept, "stretch");
    run(
        &lua,
        "app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]",
    );
    assert!(eval::<bool>(&lua, "return dlg.data.stretch"));

    // A later session: the editor hands the stored preferences back.
    let later = fake_lua();
    run(&later, &SMALL_SPRITE.replace("MODE", "RGB"));
    run(
        &later,
        &format!(
            "app.params.pixtween_root = {:?}; app.isUIAvailable = true;
             fake.load_extension({:?}, {{ deformation = 'stretch' }})
             app.command.PixtweenTween(); dlg = fake.dialogs[#fake.dialogs]",
            root.to_string_lossy(),
            lua_dir().to_string_lossy()
        ),
    );
    assert!(eval::<bool>(&later, "return dlg.data.stretch"));
    run(
        &later,
        "app.command.PixtweenSettings(); s = fake.dialogs[#fake.dialogs]
         s:set('stretch', false); s:press('ok')",
    );
    let kept: String = eval(&later, "return fake.plugin.preferences.deformation");
    assert_eq!(kept, "rigid");
    daemon.stop();
    let _ = std::fs::remove_dir_all(&root);
}
