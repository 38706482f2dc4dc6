//! Batch tweening through Aseprite itself (issue 9): `lua/batch.lua` and the
//! menu command's no-UI path, under mlua with the fake Aseprite
//! (`tests/lua_fake/app.lua`, `app.isUIAvailable = false`) against the real
//! daemon (`pixtween watch`, a child process); and `pixtween aseprite`
//! (`src/cli/aseprite.rs`), whose `run()` is driven with a fake `aseprite`
//! executable (a shell script: no Aseprite exists on CI, and the script cannot
//! run Lua, so it checks the command line, the daemon and the exit paths).

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test: unwrap is the assertion

#[path = "lua_fake/native.rs"]
mod native;

#[allow(dead_code)]
mod error {
    pub use pixtween::error::*;
}
#[allow(dead_code)]
mod daemon {
    pub use pixtween::daemon::*;
}
mod cli {
    pub use pixtween::cli::package;
}
#[allow(dead_code)]
#[path = "../src/cli/aseprite.rs"]
mod aseprite;

use mlua::{Lua, Table};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

const BIN: &str = env!("CARGO_BIN_EXE_pixtween");

fn lua_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("lua")
}

fn batch_lua() -> String {
    lua_dir().join("batch.lua").to_string_lossy().into_owned()
}

/// A fresh empty folder under the system temp dir (removed when dropped).
struct Tmp(PathBuf);

impl Tmp {
    fn new(tag: &str) -> Tmp {
        static N: AtomicUsize = AtomicUsize::new(0);
        let p = std::env::temp_dir().join(format!(
            "pixtween-batch-{tag}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        ));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Tmp(p)
    }
    fn p(&self, rel: &str) -> PathBuf {
        self.0.join(rel)
    }
    fn s(&self, rel: &str) -> String {
        self.p(rel).to_string_lossy().into_owned()
    }
}

impl Drop for Tmp {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn wait_until(timeout: Duration, mut f: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    f()
}

/// The real daemon, `pixtween watch ROOT`, as a child process.
struct Watch(Child);

impl Watch {
    fn start(root: &Path) -> Watch {
        let child = Command::new(BIN)
            .arg("watch")
            .arg(root)
            .arg("--jobs")
            .arg("1")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let w = Watch(child);
        assert!(
            wait_until(Duration::from_secs(10), || root
                .join("daemon.json")
                .is_file()),
            "the daemon wrote no heartbeat"
        );
        w
    }
}

impl Drop for Watch {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn now_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_millis() as u64
}

/// A heartbeat as a live daemon writes it, with no daemon behind it.
fn fake_heartbeat(root: &Path) {
    for d in ["tmp", "new", "cur", "done", "failed", "cancel"] {
        std::fs::create_dir_all(root.join(d)).unwrap();
    }
    let beat = serde_json::json!({"format": "pixtween/1-daemon", "protocol": "pixtween/1",
        "pid": 1, "version": "0.1.0", "beat": now_ms(), "beat_unix_ms": now_ms()});
    std::fs::write(root.join("daemon.json"), beat.to_string()).unwrap();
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

// ---------------------------------------------------------------------------
// The fake editor with a sprite open, as `aseprite -b IN.aseprite` leaves it.

/// 12×12, layer `body` (an outlined box on frame 1) and layer `top` above it
/// (one cel), 3 frames (the last 0.25 s), anchors `a` and `b`, `b` posed on frame 3.
const SPRITE: &str = r#"
    local spr = Sprite(12, 12, ColorMode.RGB)
    local body = spr.layers[1]
    body.name = "body"
    local img = Image(spr.spec)
    local ink, fill = app.pixelColor.rgba(20, 12, 28, 255), app.pixelColor.rgba(60, 160, 64, 255)
    for y = 2, 9 do for x = 2, 9 do
      local edge = x == 2 or x == 9 or y == 2 or y == 9
      img:drawPixel(x, y, edge and ink or fill)
    end end
    spr:newCel(body, 1, img, Point(0, 0))
    spr:newEmptyFrame(2)
    spr:newEmptyFrame(3)
    spr.frames[3].duration = 0.25
    local top = spr:newLayer()
    top.name = "top"
    local dot = Image(spr.spec)
    dot:drawPixel(0, 0, ink)
    spr:newCel(top, 2, dot, Point(0, 0))
    app.layer = body
    app.frame = 1 -- newEmptyFrame made the last frame active; the artist is on frame 1
    local a = spr:newSlice(Rectangle(2, 5, 1, 1)); a.name = "a"
    local b = spr:newSlice(Rectangle(9, 5, 1, 1)); b.name = "b"
    fake.set_slice_key(b, 2, Rectangle(10, 4, 1, 1))
    sprite = spr
"#;

struct Editor {
    lua: Lua,
    dir: Tmp,
}

impl Editor {
    /// The fake editor with SPRITE open from `IN.aseprite` (a real file whose
    /// bytes must never change) and `params` as the --script-param values.
    fn open(params: &[(&str, &str)]) -> Editor {
        let dir = Tmp::new("editor");
        std::fs::write(dir.p("IN.aseprite"), b"the artist's file").unwrap();
        let lua = native::fake_lua();
        run(&lua, SPRITE);
        run(
            &lua,
            &format!("sprite.filename = {:?}", dir.s("IN.aseprite")),
        );
        let e = Editor { lua, dir };
        e.params(params);
        // What the sprite holds before, as saveAs would write it.
        let before = e.dir.s("before.json");
        run(
            &e.lua,
            &format!("fake.save_sprite(sprite, {before:?}); fake.saved = {{}}"),
        );
        e
    }

    fn params(&self, params: &[(&str, &str)]) {
        let app: Table = self.lua.globals().get("app").unwrap();
        let t = self.lua.create_table().unwrap();
        for (k, v) in params {
            t.set(*k, *v).unwrap();
        }
        app.set("params", t).unwrap();
    }

    /// Loads the extension and runs its menu command from a batch script
    /// (`app.command.PixtweenTween()`, the same path as batch.lua).
    fn run_menu_command(&self) {
        run(
            &self.lua,
            &format!(
                "fake.load_extension({:?}); app.command.PixtweenTween()",
                lua_dir().to_string_lossy()
            ),
        );
    }

    /// Runs batch.lua as `aseprite -b ... --script batch.lua`; its exit code
    /// (a script that ends with a Lua error makes `aseprite -b` exit non-zero).
    fn run_batch(&self) -> i64 {
        eval(
            &self.lua,
            &format!("return fake.run_script({:?})", batch_lua()),
        )
    }

    fn out(&self) -> Vec<String> {
        let fake: Table = self.lua.globals().get("fake").unwrap();
        fake.get("out").unwrap()
    }

    fn saved(&self) -> Vec<String> {
        let fake: Table = self.lua.globals().get("fake").unwrap();
        fake.get("saved").unwrap()
    }

    fn before(&self) -> Value {
        read_json(&self.dir.p("before.json"))
    }

    fn transactions(&self) -> i64 {
        eval(&self.lua, "return fake.transactions or 0")
    }

    fn layer_count(&self) -> i64 {
        eval(&self.lua, "return #sprite.layers")
    }

    /// Nothing happened to the sprite, nothing was saved, IN is intact.
    fn assert_untouched(&self) {
        assert_eq!(self.layer_count(), 2, "{:?}", self.out());
        assert_eq!(self.transactions(), 0);
        assert!(self.saved().is_empty(), "{:?}", self.saved());
        assert_eq!(
            std::fs::read(self.dir.p("IN.aseprite")).unwrap(),
            b"the artist's file"
        );
    }
}

fn run(lua: &Lua, code: &str) {
    if let Err(e) = lua.load(code).exec() {
        panic!("Lua error: {e}");
    }
}

fn eval<T: mlua::FromLua>(lua: &Lua, code: &str) -> T {
    match lua.load(code).eval::<T>() {
        Ok(v) => v,
        Err(e) => panic!("Lua error in {code}: {e}"),
    }
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn layer<'a>(doc: &'a Value, name: &str) -> &'a Value {
    doc["layers"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["name"] == name)
        .unwrap_or_else(|| panic!("no layer {name} in {}", doc["layers"]))
}

fn layer_names(doc: &Value) -> Vec<String> {
    doc["layers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["name"].as_str().unwrap().to_string())
        .collect()
}

/// The saved sprite: the new layer right above `body` with one cel per frame
/// 1..=3, and `body` and `top` exactly as they were.
fn assert_saved_tween(saved: &Value, before: &Value, target: &str) {
    assert_eq!(layer_names(saved), ["body", target, "top"]);
    assert_eq!(
        layer(saved, "body"),
        layer(before, "body"),
        "source layer untouched"
    );
    assert_eq!(
        layer(saved, "top"),
        layer(before, "top"),
        "other layer untouched"
    );
    let tween = layer(saved, target);
    assert_eq!(tween["tween_of"], "body");
    assert_eq!(tween["cel_count"], 3);
    let cels = tween["cels"].as_array().unwrap();
    let frames: Vec<i64> = cels.iter().map(|c| c["frame"].as_i64().unwrap()).collect();
    assert_eq!(frames, [1, 2, 3]);
    for c in cels {
        let px = c["px"].as_array().unwrap();
        let opaque = px.iter().filter(|v| v.as_i64().unwrap() >> 24 != 0).count();
        assert!(
            opaque > 20,
            "frame {} has {opaque} opaque pixels",
            c["frame"]
        );
    }
    assert_eq!(saved["frames"], before["frames"], "durations kept");
    assert_eq!(saved["slices"], before["slices"]);
}

/// The one job of a root's done/ folder: its job.json without nothing else.
fn done_job(root: &Path) -> Value {
    let done = dir_entries(&root.join("done"));
    assert_eq!(done.len(), 1, "{done:?}");
    read_json(&root.join("done").join(&done[0]).join("job.json"))
}

// ---------------------------------------------------------------------------
// batch.lua and app.command against the real daemon

#[test]
fn batch_lua_with_the_real_daemon_saves_a_new_layer_to_out_only() {
    let root = Tmp::new("real");
    let _daemon = Watch::start(&root.0);
    let out_dir = Tmp::new("out");
    let out = out_dir.s("OUT.aseprite");
    let e = Editor::open(&[
        ("root", &root.0.to_string_lossy()),
        ("layer", "body"),
        ("out", &out),
        ("method", "bresenham"),
        ("timeout", "30"),
    ]);
    let code = e.run_batch();
    let lines = e.out();
    assert_eq!(code, 0, "{lines:?}");
    assert_eq!(
        lines.last().unwrap(),
        &format!("pixtween: done 3 frames -> {out}")
    );
    assert!(!lines.iter().any(|l| l.contains("error")), "{lines:?}");
    assert_saved_tween(&read_json(Path::new(&out)), &e.before(), "body tween");
    // one transaction, one undo step; saved once, to out; IN untouched
    assert_eq!(e.transactions(), 1);
    assert_eq!(
        eval::<String>(&e.lua, "local l = fake.undo_labels(sprite); return l[#l]"),
        "pixtween: tween body"
    );
    assert_eq!(e.saved(), std::slice::from_ref(&out));
    assert_eq!(
        std::fs::read(e.dir.p("IN.aseprite")).unwrap(),
        b"the artist's file"
    );
    assert_eq!(dir_entries(&out_dir.0), ["OUT.aseprite"]);
    // the job the daemon ran: defaults as in the dialog (source frame 1 to the
    // last pose, frame 3), the method asked for
    assert_eq!(
        done_job(&root.0),
        serde_json::json!({"format": "pixtween/1-aseprite", "sheet": "sheet.json", "layer": "body",
            "source_frame": 0, "frames": {"from": 0, "to": 2}, "method": "bresenham",
            "easing": "ease-in-out", "features": {"threshold": "auto"}})
    );
    // a failed job: the daemon's message, exit 1, no output file
    run(
        &e.lua,
        "for _, s in ipairs(sprite.slices) do if s.name == 'a' then s.bounds = Rectangle(0, 0, 1, 1) end end",
    );
    let out2 = out_dir.s("OUT2.aseprite");
    e.params(&[
        ("root", &root.0.to_string_lossy()),
        ("layer", "body"),
        ("out", &out2),
        ("method", "bresenham"),
        ("timeout", "30"),
    ]);
    let n_before = e.out().len();
    assert_eq!(e.run_batch(), 1);
    let lines = e.out()[n_before..].to_vec();
    assert!(
        lines[0].starts_with("pixtween: error: the daemon could not tween layer body: ")
            && lines[0].contains("anchor at (0, 0) is outside the sprite"),
        "{lines:?}"
    );
    assert!(!Path::new(&out2).exists());
    assert_eq!(e.transactions(), 1, "nothing imported");
    assert_eq!(e.saved().len(), 1);
}

#[test]
fn app_command_from_a_batch_script_takes_the_same_path() {
    let root = Tmp::new("cmd");
    let _daemon = Watch::start(&root.0);
    let out = root.s("OUT.aseprite");
    // prefixed and plain parameter names both work; the prefixed one wins
    let e = Editor::open(&[
        ("pixtween_root", &root.0.to_string_lossy()),
        ("root", "/nonexistent/elsewhere"),
        ("out", &out),
        ("pixtween_method", "bresenham"),
        ("easing", "linear"),
        ("target", "body moved"),
    ]);
    e.run_menu_command();
    let lines = e.out();
    assert_eq!(
        lines.last().unwrap(),
        &format!("pixtween: done 3 frames -> {out}"),
        "{lines:?}"
    );
    assert_saved_tween(&read_json(Path::new(&out)), &e.before(), "body moved");
    assert_eq!(e.transactions(), 1);
    assert_eq!(e.saved(), std::slice::from_ref(&out));
    let job = done_job(&root.0);
    assert_eq!(job["method"], "bresenham");
    assert_eq!(job["easing"], "linear");
    assert_eq!(job["frames"], serde_json::json!({"from": 0, "to": 2}));
    // without `out` the command leaves the result in the open sprite for the
    // calling script, and saves nothing; running again replaces its own layer
    e.params(&[
        ("pixtween_root", &root.0.to_string_lossy()),
        ("pixtween_method", "bresenham"),
        ("target", "body moved"),
    ]);
    run(&e.lua, "app.command.PixtweenTween()");
    assert_eq!(
        e.out().last().unwrap(),
        "pixtween: done 3 frames -> layer \"body moved\" (not saved: no out parameter)"
    );
    assert_eq!(e.saved().len(), 1);
    assert_eq!(e.layer_count(), 3);
    assert_eq!(e.transactions(), 2);
    assert_eq!(
        std::fs::read(e.dir.p("IN.aseprite")).unwrap(),
        b"the artist's file"
    );
    // IN is written only when out names it explicitly
    let input = e.dir.s("IN.aseprite");
    e.params(&[
        ("pixtween_root", &root.0.to_string_lossy()),
        ("pixtween_method", "bresenham"),
        ("pixtween_out", &input),
    ]);
    run(&e.lua, "app.command.PixtweenTween()");
    assert_eq!(
        e.out().last().unwrap(),
        &format!("pixtween: done 3 frames -> {input}")
    );
    let saved = read_json(Path::new(&input));
    assert_eq!(
        layer_names(&saved),
        ["body", "body tween", "body moved", "top"]
    );
}

// ---------------------------------------------------------------------------
// Every failure: one `pixtween: error:` line first, exit 1, nothing written

#[test]
fn bad_parameters_are_refused_before_anything_is_exported() {
    let root = Tmp::new("params");
    fake_heartbeat(&root.0);
    let r = root.0.to_string_lossy().into_owned();
    let out = root.s("OUT.aseprite");
    let anim = root.s("anim.png");
    let cases: Vec<(Vec<(&str, &str)>, &str)> = vec![
        (
            vec![("root", &r), ("layer", "body")],
            "missing parameter out",
        ),
        (
            vec![
                ("root", &r),
                ("layer", "body"),
                ("out", &out),
                ("from", "one"),
            ],
            "parameter from must be a frame number from 1 (got \"one\")",
        ),
        (
            vec![("root", &r), ("layer", "body"), ("out", &out), ("to", "0")],
            "parameter to must be a frame number",
        ),
        (
            vec![
                ("root", &r),
                ("layer", "body"),
                ("out", &out),
                ("from", "3"),
                ("to", "2"),
            ],
            "parameter to (2) must be after from (3)",
        ),
        (
            vec![
                ("root", &r),
                ("layer", "body"),
                ("out", &out),
                ("method", "rotsprite"),
            ],
            "parameter method must be one of optimized, bresenham, nearest",
        ),
        (
            vec![
                ("root", &r),
                ("layer", "body"),
                ("out", &out),
                ("easing", "bounce"),
            ],
            "parameter easing must be one of",
        ),
        (
            vec![
                ("root", &r),
                ("layer", "body"),
                ("out", &out),
                ("timeout", "soon"),
            ],
            "parameter timeout must be a number of seconds",
        ),
        (
            vec![
                ("root", &r),
                ("layer", "body"),
                ("out", &out),
                ("threshold", "300"),
            ],
            "parameter threshold: outline threshold must be",
        ),
        (
            vec![
                ("root", &r),
                ("layer", "body"),
                ("out", &out),
                ("methd", "nearest"),
            ],
            "unknown parameter methd",
        ),
        (
            vec![("root", &r), ("layer", "legs"), ("out", &out)],
            "the sprite has no layer \"legs\" (its layers: \"body\", \"top\")",
        ),
        (
            vec![("root", &r), ("out", &out)],
            "missing parameter layer: the sprite has 2 layers",
        ),
        (
            vec![
                ("root", &r),
                ("layer", "body"),
                ("out", "/nonexistent-pixtween/OUT.aseprite"),
            ],
            "parameter out: the folder /nonexistent-pixtween does not exist",
        ),
        (
            vec![("root", &r), ("layer", "body"), ("out", "OUT")],
            "parameter out must name a file with an extension",
        ),
        // Aseprite's Lua floors with math.tointeger (transcript 13): 1.5 is
        // no frame number, not frame 1
        (
            vec![
                ("root", &r),
                ("layer", "body"),
                ("out", &out),
                ("from", "1.5"),
            ],
            "parameter from must be a frame number from 1 (got \"1.5\")",
        ),
        (
            vec![
                ("root", &r),
                ("layer", "body"),
                ("out", &out),
                ("unlock", "2.5"),
            ],
            "parameter unlock must list frame numbers from 1",
        ),
        // saved as .png a sprite of 3 frames is anim1.png..anim3.png and no
        // anim.png (transcript 14), and the tween layer would be flattened
        (
            vec![("root", &r), ("layer", "body"), ("out", &anim)],
            "parameter out must be an .aseprite or .ase file, e.g. OUT.aseprite (got",
        ),
    ];
    for (params, want) in &cases {
        let e = Editor::open(params);
        assert_eq!(e.run_batch(), 1, "{params:?}: {:?}", e.out());
        // it ended with error(msg, 0), not with os.exit (which Aseprite removes)
        let errors: Vec<String> = eval(&e.lua, "return fake.errors");
        assert_eq!(
            errors,
            ["pixtween: the tween failed (see the error above)"],
            "{params:?}"
        );
        let lines = e.out();
        assert!(
            lines[0].starts_with("pixtween: error: ") && lines[0].contains(want),
            "{params:?}: want {want:?}, got {lines:?}"
        );
        e.assert_untouched();
        assert!(!Path::new(&out).exists());
    }
    assert!(
        !dir_entries(&root.0).iter().any(|f| f.starts_with("anim")),
        "{:?}",
        dir_entries(&root.0)
    );
    assert!(dir_entries(&root.p("tmp")).is_empty());
    assert!(
        dir_entries(&root.p("new")).is_empty(),
        "no job was submitted"
    );
}

#[test]
fn no_daemon_no_anchors_no_pose_and_a_daemon_that_never_answers() {
    let root = Tmp::new("errors");
    let r = root.0.to_string_lossy().into_owned();
    let out = root.s("OUT.aseprite");
    let base = [
        ("root", r.as_str()),
        ("layer", "body"),
        ("out", out.as_str()),
    ];

    // no daemon.json: how to start one, on which folder
    let e = Editor::open(&base);
    assert_eq!(e.run_batch(), 1);
    let lines = e.out();
    assert_eq!(
        lines[0],
        format!("pixtween: error: No pixtween daemon is running on the job folder {r}")
    );
    assert!(
        lines
            .iter()
            .any(|l| l.contains(&format!("pixtween watch \"{r}\""))),
        "{lines:?}"
    );
    e.assert_untouched();

    // a fresh heartbeat from a daemon that never answers
    fake_heartbeat(&root.0);
    let e = Editor::open(&base);
    run(
        &e.lua,
        "for _, s in ipairs(sprite.slices) do sprite:deleteSlice(s) end",
    );
    assert_eq!(e.run_batch(), 1);
    let lines = e.out();
    assert!(
        lines[0]
            == "pixtween: error: this sprite has no anchors: pixtween moves the sprite by a few anchor points"
            && lines.iter().any(|l| l.contains("NAME@F")),
        "{lines:?}"
    );
    e.assert_untouched();

    let e = Editor::open(&[base[0], base[1], base[2], ("from", "3")]);
    assert_eq!(e.run_batch(), 1);
    assert!(
        e.out()[0].starts_with("pixtween: error: no anchor has a pose after frame 3")
            && e.out()[0].ends_with("(or give --script-param to=FRAME)"),
        "{:?}",
        e.out()
    );
    e.assert_untouched();
    assert!(
        dir_entries(&root.p("tmp")).is_empty(),
        "the exports were removed"
    );
    assert!(dir_entries(&root.p("new")).is_empty());

    let e = Editor::open(&[base[0], base[1], base[2], ("timeout", "1")]);
    let t0 = Instant::now();
    assert_eq!(e.run_batch(), 1);
    let waited = t0.elapsed();
    assert_eq!(
        e.out()[0],
        "pixtween: error: no result from the daemon after 1 s: the job was cancelled"
    );
    assert!(waited >= Duration::from_secs(1), "{waited:?}");
    e.assert_untouched();
    // the job stays queued for a daemon, with a cancel file next to it
    let queued = dir_entries(&root.p("new"));
    assert_eq!(queued.len(), 1);
    assert_eq!(dir_entries(&root.p("cancel")), queued);
    assert!(!Path::new(&out).exists());
}

#[test]
fn batch_lua_finds_its_modules_from_its_own_path() {
    // Run from another working directory and through a relative-free path:
    // debug.getinfo gives batch.lua's folder; without it, the `extension` parameter.
    let root = Tmp::new("here");
    let e = Editor::open(&[("root", &root.0.to_string_lossy()), ("layer", "body")]);
    run(
        &e.lua,
        &format!(
            "local f = assert(io.open({:?})); code = f:read('a'); f:close()",
            batch_lua()
        ),
    );
    // a chunk without a file name: the folder comes from the parameter
    e.params(&[
        ("root", &root.0.to_string_lossy()),
        ("layer", "body"),
        ("extension", &lua_dir().to_string_lossy()),
    ]);
    let code: i64 = eval(
        &e.lua,
        "local ok, err = pcall(load(code, '=batch')); return ok and 0 or 1",
    );
    assert_eq!(code, 1);
    assert_eq!(
        e.out()[0],
        "pixtween: error: missing parameter out: give --script-param out=... (the file to save the tweened sprite to, e.g. OUT.aseprite)"
    );
    e.params(&[("root", &root.0.to_string_lossy()), ("layer", "body")]);
    run(&e.lua, "fake.out = {}; pcall(load(code, '=batch'))");
    assert_eq!(
        e.out()[0],
        "pixtween: error: cannot tell where batch.lua is: give --script-param extension=FOLDER"
    );
}

// ---------------------------------------------------------------------------
// `pixtween aseprite`: run() with a fake `aseprite` executable

/// A fake `aseprite`: records its arguments, the heartbeat of the job folder
/// it was given and the extension folder's files, then acts out `mode`:
/// `done` (saves and says so), `error` (says why, exit 1), `silent` (exit 0,
/// says nothing), `liar` (says done, saves nothing).
fn fake_aseprite(dir: &Path, mode: &str) -> PathBuf {
    let script = format!(
        r#"#!/bin/sh
rec="{rec}"
: > "$rec/args"
for a in "$@"; do printf '%s\n' "$a" >> "$rec/args"; done
out=""; root=""; script=""; prev=""
for a in "$@"; do
  case "$prev" in
    --script-param) case "$a" in out=*) out="${{a#out=}}";; root=*) root="${{a#root=}}";; esac;;
    --script) script="$a";;
  esac
  prev="$a"
done
cat "$root/daemon.json" > "$rec/daemon.json" 2>/dev/null
ext="$(dirname "$script")"
(cd "$ext" && find . -type f | LC_ALL=C sort) > "$rec/files"
case "{mode}" in
  done) printf 'tweened\n' > "$out"; echo "some Aseprite noise"; echo "pixtween: done 3 frames -> $out";;
  error) echo "pixtween: error: this sprite has no anchors: pixtween moves the sprite"; echo "pixtween: 1. On the source frame"; exit 1;;
  silent) exit 0;;
  liar) echo "pixtween: done 3 frames -> $out";;
esac
"#,
        rec = dir.display()
    );
    let src = dir.join("aseprite.sh");
    std::fs::write(&src, script).unwrap();
    // Installed by a child process: an executable this process had open for
    // writing could be "busy" when another test thread forks (ETXTBSY).
    let exe = dir.join("aseprite");
    let ok = Command::new("install")
        .arg("-m")
        .arg("755")
        .arg(&src)
        .arg(&exe)
        .status()
        .unwrap();
    assert!(ok.success());
    exe
}

fn cli_args(input: &Path, out: &Path, exe: &Path) -> aseprite::AsepriteArgs {
    aseprite::AsepriteArgs {
        input: input.to_path_buf(),
        out: out.to_path_buf(),
        aseprite: Some(exe.to_path_buf()),
        extension: None,
        root: None,
        layer: None,
        source: None,
        from: None,
        to: None,
        method: None,
        easing: None,
        threshold: None,
        deformation: None,
        target: None,
        timeout: None,
    }
}

fn lines(p: &Path) -> Vec<String> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect()
}

#[test]
fn pixtween_aseprite_runs_a_daemon_for_the_run_and_the_right_command_line() {
    let t = Tmp::new("cli");
    let exe = fake_aseprite(&t.0, "done");
    std::fs::write(t.p("IN.aseprite"), b"in").unwrap();
    let root = t.p("root");
    let mut args = cli_args(&t.p("IN.aseprite"), &t.p("OUT.aseprite"), &exe);
    args.root = Some(root.clone());
    args.extension = Some(lua_dir());
    args.layer = Some("body".into());
    args.from = Some(2);
    args.to = Some(7);
    args.method = Some("bresenham".into());
    args.easing = Some("linear".into());
    args.timeout = Some(12.5);
    let started = now_ms();
    assert_eq!(aseprite::run(args).unwrap(), 0);
    let r = root.display().to_string();
    let out = t.s("OUT.aseprite");
    let ext = lua_dir().display().to_string();
    assert_eq!(
        lines(&t.p("args")),
        [
            "-b".to_string(),
            t.s("IN.aseprite"),
            "--script-param".into(),
            format!("root={r}"),
            "--script-param".into(),
            format!("out={out}"),
            "--script-param".into(),
            "layer=body".into(),
            "--script-param".into(),
            "from=2".into(),
            "--script-param".into(),
            "to=7".into(),
            "--script-param".into(),
            "method=bresenham".into(),
            "--script-param".into(),
            "easing=linear".into(),
            "--script-param".into(),
            "timeout=12.5".into(),
            "--script-param".into(),
            format!("extension={ext}"),
            "--script".into(),
            format!("{ext}/batch.lua"),
        ]
    );
    // while Aseprite ran, a daemon of this process served ROOT; it is gone now
    let beat = read_json(&t.p("daemon.json"));
    assert_eq!(beat["pid"], std::process::id());
    assert!(beat["beat_unix_ms"].as_u64().unwrap() + 1000 >= started);
    assert!(!root.join("daemon.json").exists(), "the daemon was stopped");
    assert!(root.join("new").is_dir(), "a given ROOT is kept");
    assert_eq!(std::fs::read(t.p("OUT.aseprite")).unwrap(), b"tweened\n");
    assert_eq!(std::fs::read(t.p("IN.aseprite")).unwrap(), b"in");
}

#[test]
fn pixtween_aseprite_uses_a_running_daemon_and_the_embedded_extension() {
    let t = Tmp::new("cli-embedded");
    let exe = fake_aseprite(&t.0, "done");
    std::fs::write(t.p("IN.aseprite"), b"in").unwrap();
    let root = t.p("root");
    fake_heartbeat(&root);
    let mut args = cli_args(&t.p("IN.aseprite"), &t.p("OUT.aseprite"), &exe);
    args.root = Some(root.clone());
    assert_eq!(aseprite::run(args).unwrap(), 0);
    // the live daemon was used, not replaced, and is left running
    assert_eq!(read_json(&t.p("daemon.json"))["pid"], 1);
    assert_eq!(read_json(&root.join("daemon.json"))["pid"], 1);
    // the extension built into pixtween, in a temporary folder, removed afterwards
    let argv = lines(&t.p("args"));
    let script = PathBuf::from(argv.last().unwrap());
    assert_eq!(script.file_name().unwrap(), "batch.lua");
    let ext = script.parent().unwrap();
    assert!(ext.starts_with(std::env::temp_dir()), "{}", ext.display());
    assert!(!ext.exists(), "the extracted extension was removed");
    let mut want: Vec<String> = cli::package::FILES
        .iter()
        .map(|(n, _)| format!("./{n}"))
        .collect();
    want.sort();
    assert_eq!(lines(&t.p("files")), want);
    assert!(want.contains(&"./batch.lua".to_string()));
    assert!(want.contains(&"./pixtween/glue.lua".to_string()));
}

#[test]
fn pixtween_aseprite_without_root_runs_a_daemon_on_a_temporary_root() {
    let t = Tmp::new("cli-temp");
    let exe = fake_aseprite(&t.0, "done");
    std::fs::write(t.p("IN.aseprite"), b"in").unwrap();
    let args = cli_args(&t.p("IN.aseprite"), &t.p("OUT.aseprite"), &exe);
    assert_eq!(aseprite::run(args).unwrap(), 0);
    let argv = lines(&t.p("args"));
    let root = PathBuf::from(argv[3].strip_prefix("root=").unwrap());
    if Some(&root) == pixtween::daemon::default_root().as_ref() {
        println!("a daemon serves the default ROOT here: it was used");
        return;
    }
    assert!(root.starts_with(std::env::temp_dir()), "{}", root.display());
    assert_eq!(read_json(&t.p("daemon.json"))["pid"], std::process::id());
    assert!(!root.exists(), "the temporary ROOT was removed");
}

#[test]
fn pixtween_aseprite_fails_with_exit_1_and_no_output_when_the_tween_fails() {
    for mode in ["error", "silent", "liar"] {
        let t = Tmp::new("cli-fail");
        let exe = fake_aseprite(&t.0, mode);
        std::fs::write(t.p("IN.aseprite"), b"in").unwrap();
        let root = t.p("root");
        let mut args = cli_args(&t.p("IN.aseprite"), &t.p("OUT.aseprite"), &exe);
        args.root = Some(root.clone());
        args.extension = Some(lua_dir());
        assert_eq!(aseprite::run(args).unwrap(), 1, "{mode}");
        assert!(!t.p("OUT.aseprite").exists(), "{mode}");
        assert!(
            t.p("daemon.json").is_file(),
            "{mode}: Aseprite ran with a daemon"
        );
        assert!(
            !root.join("daemon.json").exists(),
            "{mode}: the daemon was stopped"
        );
    }
}

#[test]
fn pixtween_aseprite_refuses_bad_input_before_starting_anything() {
    let t = Tmp::new("cli-bad");
    let exe = fake_aseprite(&t.0, "done");
    std::fs::write(t.p("IN.aseprite"), b"in").unwrap();
    let root = t.p("root");
    let with = |f: &dyn Fn(&mut aseprite::AsepriteArgs)| {
        let mut a = cli_args(&t.p("IN.aseprite"), &t.p("OUT.aseprite"), &exe);
        a.root = Some(root.clone());
        a.extension = Some(lua_dir());
        f(&mut a);
        aseprite::run(a).unwrap_err().to_string()
    };
    let e = with(&|a| a.input = t.p("missing.aseprite"));
    assert!(e.contains("missing.aseprite"), "{e}");
    let e = with(&|a| a.out = t.p("no/such/dir/OUT.aseprite"));
    assert!(e.contains("does not exist") && e.contains("--out"), "{e}");
    let e = with(&|a| a.timeout = Some(0.0));
    assert!(e.contains("timeout"), "{e}");
    let e = with(&|a| a.extension = Some(t.0.clone()));
    assert!(e.contains("no batch.lua"), "{e}");
    assert!(!root.exists(), "nothing was started: {e}");
    // no Aseprite at that path: says how to give it; the daemon started for it is stopped
    let e = with(&|a| a.aseprite = Some(t.p("no-aseprite-here")));
    assert!(
        e.contains("cannot run Aseprite") && e.contains("--aseprite"),
        "{e}"
    );
    assert!(!root.join("daemon.json").exists());
    assert!(!t.p("OUT.aseprite").exists());
}

#[test]
fn plan_root_starts_a_daemon_only_where_none_is_alive() {
    let t = Tmp::new("plan");
    let live = t.p("live");
    fake_heartbeat(&live);
    let stale = t.p("stale");
    fake_heartbeat(&stale);
    let old = serde_json::json!({"beat": now_ms() - 60_000, "beat_unix_ms": now_ms() - 60_000});
    std::fs::write(stale.join("daemon.json"), old.to_string()).unwrap();
    use aseprite::{RootPlan, plan_root};
    assert_eq!(plan_root(Some(&live), None), RootPlan::Use(live.clone()));
    assert_eq!(
        plan_root(Some(&stale), Some(&live)),
        RootPlan::Start {
            root: stale.clone(),
            temporary: false
        }
    );
    assert_eq!(plan_root(None, Some(&live)), RootPlan::Use(live.clone()));
    for default in [Some(stale.as_path()), None] {
        match plan_root(None, default) {
            RootPlan::Start {
                root,
                temporary: true,
            } => {
                assert!(root.starts_with(std::env::temp_dir()) && !root.exists());
            }
            other => panic!("{other:?}"),
        }
    }
    let exe = Path::new("/opt/pixtween/bin/pixtween");
    assert_eq!(
        aseprite::extension_candidates(exe),
        [
            PathBuf::from("/opt/pixtween/bin/pixtween-extension"),
            PathBuf::from("/opt/pixtween/bin/../share/pixtween/extension")
        ]
    );
}

// ---------------------------------------------------------------------------
// params.lua under plain Lua 5.4

#[test]
fn params_module_reads_plain_and_prefixed_names_and_names_the_bad_one() {
    let lua = native::pure_lua();
    run(
        &lua,
        r#"
        local params = require "pixtween.params"
        local o = assert(params.read({ layer = "body", pixtween_layer = "legs", from = " 2 ", to = "7",
          timeout = "0.5", out = "a/b.aseprite", method = "nearest", extension = "/x" },
          { strict = true, required = { "out" }, methods = { "nearest" } }))
        assert(o.layer == "legs", "the prefixed name wins")
        assert(o.from == 2 and math.type(o.from) == "integer" and o.to == 7 and o.timeout == 0.5)
        assert(o.out == "a/b.aseprite" and o.method == "nearest" and o.root == nil)
        assert(params.read({ colour = "red" }) ~= nil, "not strict: other scripts' parameters are ignored")
        local function bad(p, opts, want)
          local r, err = params.read(p, opts)
          assert(r == nil and err:find(want, 1, true), "want " .. want .. ", got " .. tostring(err))
        end
        bad({ colour = "red" }, { strict = true }, "unknown parameter colour (the parameters are: root, layer, out,")
        bad({ pixtween_colour = "red" }, { strict = true }, "unknown parameter pixtween_colour")
        bad({}, { required = { "layer" } }, "missing parameter layer: give --script-param layer=...")
        bad({ layer = "" }, { required = { "layer" } }, "missing parameter layer")
        bad({ from = "1.5" }, {}, "parameter from must be a frame number from 1 (got \"1.5\")")
        bad({ source = "-1" }, {}, "parameter source must be a frame number")
        bad({ timeout = "0" }, {}, "parameter timeout must be a number of seconds above 0")
        bad({ timeout = "inf" }, {}, "parameter timeout")
        bad({ from = "4", to = "4" }, {}, "parameter to (4) must be after from (4)")
        bad({ easing = "bounce" }, { easings = { "linear" } }, "parameter easing must be one of linear (got \"bounce\")")
        bad({ out = "dir.d/OUT" }, {}, "parameter out must name a file with an extension")
        "#,
    );
}

#[test]
fn params_module_reads_the_deformation() {
    let lua = native::pure_lua();
    run(
        &lua,
        r#"
        local params = require "pixtween.params"
        local opts = { strict = true, deformations = { "rigid", "stretch" } }
        assert(params.read({ deformation = "stretch" }, opts).deformation == "stretch")
        assert(params.read({ pixtween_deformation = "rigid" }, opts).deformation == "rigid")
        assert(params.read({}, opts).deformation == nil)
        local r, err = params.read({ deformation = "squash" }, opts)
        assert(r == nil and err:find("parameter deformation must be one of rigid, stretch (got \"squash\")", 1, true), tostring(err))
        "#,
    );
}

#[test]
fn batch_deformation_stretch_is_carried_in_the_job() {
    let root = Tmp::new("stretch");
    let _daemon = Watch::start(&root.0);
    let out = root.s("OUT.aseprite");
    let e = Editor::open(&[
        ("root", &root.0.to_string_lossy()),
        ("out", &out),
        ("method", "bresenham"),
        ("deformation", "stretch"),
    ]);
    e.run_menu_command();
    let lines = e.out();
    assert_eq!(
        lines.last().unwrap(),
        &format!("pixtween: done 3 frames -> {out}"),
        "{lines:?}"
    );
    let job = done_job(&root.0);
    assert_eq!(job["deformation"], "stretch");
}
