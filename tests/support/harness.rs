//! Driving the real `pixtween` binary for the fault-injection and load
//! tests (`tests/faults.rs`, `tests/load.rs`): a throw-away ROOT, a daemon
//! child process with its log, job folders written the way a client must
//! (complete under `tmp/`, then one rename into `new/`), and waits.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::thread;
use std::time::{Duration, Instant};

use serde_json::{Value, json};

pub const BIN: &str = env!("CARGO_BIN_EXE_pixtween");
pub const TIMEOUT: Duration = Duration::from_secs(60);

fn nanos() -> u128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos()
}

/// A fresh folder under the system temp dir, removed on drop.
pub struct Root(pub PathBuf);

impl Root {
    pub fn new(tag: &str) -> Root {
        let p = std::env::temp_dir().join(format!(
            "pixtween-hard-{tag}-{}-{}",
            std::process::id(),
            nanos()
        ));
        fs::create_dir_all(&p).unwrap();
        Root(fs::canonicalize(&p).unwrap())
    }
    pub fn p(&self, rel: &str) -> PathBuf {
        self.0.join(rel)
    }
}

impl Drop for Root {
    fn drop(&mut self) {
        // Undo what the tests did to make folders unusable.
        for d in ["done", "failed", "cur", "new"] {
            let p = self.0.join(d);
            let _ = set_mode(&p, 0o755);
        }
        let _ = fs::remove_dir_all(&self.0);
    }
}

pub fn set_mode(p: &Path, mode: u32) -> std::io::Result<()> {
    use std::os::unix::fs::PermissionsExt;
    fs::set_permissions(p, fs::Permissions::from_mode(mode))
}

pub fn wait_until(timeout: Duration, mut f: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if f() {
            return true;
        }
        thread::sleep(Duration::from_millis(5));
    }
    f()
}

/// A 16×16 sprite with a one-pixel dark outline.
pub fn sprite() -> image::RgbaImage {
    let mut img = image::RgbaImage::new(16, 16);
    for y in 2..14u32 {
        for x in 2..14u32 {
            let edge = x == 2 || x == 13 || y == 2 || y == 13;
            let corner = (x == 2 || x == 13) && (y == 2 || y == 13);
            if corner {
                continue;
            }
            let c = if edge {
                [0x14, 0x0c, 0x1c, 255]
            } else {
                [0x3c, 0xa0, 0x40, 255]
            };
            img.put_pixel(x, y, image::Rgba(c));
        }
    }
    img
}

pub fn png_bytes(img: &image::RgbaImage) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

/// The sprite of `fixtures/aseprite/sprite.txt` (12×10), only the pixels
/// whose letter is in `letters` (`k` outline, `g` flats, `y` shade); the
/// rest transparent.
pub fn aseprite_sprite(letters: &str) -> image::RgbaImage {
    let fx = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/aseprite/sprite.txt");
    let text = fs::read_to_string(fx).unwrap();
    let mut img = image::RgbaImage::new(12, 10);
    for (y, row) in text.lines().enumerate() {
        for (x, ch) in row.chars().enumerate() {
            let c = match ch {
                'k' => [0x14, 0x0c, 0x1c, 255],
                'g' => [0x3c, 0xa0, 0x40, 255],
                'y' => [0xf0, 0xd0, 0x40, 255],
                _ => continue,
            };
            if letters.contains(ch) {
                img.put_pixel(x as u32, y as u32, image::Rgba(c));
            }
        }
    }
    img
}

/// The fixtures' 4-frame sheet PNG (48×10): `frame0` on frame 0, frames
/// 1–3 empty.
pub fn aseprite_sheet(frame0: &image::RgbaImage) -> image::RgbaImage {
    let mut sheet = image::RgbaImage::new(48, 10);
    image::imageops::replace(&mut sheet, frame0, 0, 0);
    sheet
}

/// A valid `pixtween/1` request naming `sprite.png`, `last + 1` frames.
pub fn request(method: &str, last: u32) -> Value {
    json!({"format": "pixtween/1", "source": "sprite.png", "method": method,
        "anchors": {"l": {"x": 4, "y": 8}, "r": {"x": 11, "y": 8}},
        "keyframes": [{"frame": 0}, {"frame": last, "anchors": {"r": {"x": 11, "y": 6}}}]})
}

pub fn job_files(req: &Value) -> Vec<(String, Vec<u8>)> {
    vec![
        ("job.json".into(), req.to_string().into_bytes()),
        ("sprite.png".into(), png_bytes(&sprite())),
    ]
}

/// Writes `ROOT/tmp/<id>/` completely, then renames it into `new/`.
pub fn drop_job(root: &Root, id: &str, files: &[(String, Vec<u8>)]) {
    let tmp = root.p("tmp").join(id);
    fs::create_dir_all(&tmp).unwrap();
    fs::create_dir_all(root.p("new")).unwrap();
    for (name, bytes) in files {
        let p = tmp.join(name);
        fs::create_dir_all(p.parent().unwrap()).unwrap();
        fs::write(p, bytes).unwrap();
    }
    fs::rename(&tmp, root.p("new").join(id)).unwrap();
}

/// Names in a folder, hidden ones too, sorted.
pub fn all_names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// Waits for `done/<id>` or `failed/<id>`; returns which and the folder.
pub fn wait_terminal(root: &Root, id: &str, timeout: Duration) -> Option<(&'static str, PathBuf)> {
    let (d, f) = (root.p("done").join(id), root.p("failed").join(id));
    if !wait_until(timeout, || d.is_dir() || f.is_dir()) {
        return None;
    }
    Some(if d.is_dir() {
        ("done", d)
    } else {
        ("failed", f)
    })
}

/// Asserts that a job ended in `done/` (`state` from [`wait_terminal`]),
/// and shows its `error.json` when it did not.
#[track_caller]
pub fn assert_done(state: &str, dir: &Path, what: &str) {
    if state != "done" {
        let error = fs::read_to_string(dir.join("error.json"))
            .unwrap_or_else(|e| format!("(no error.json: {e})"));
        panic!("{what}: the job ended in {state}/, not done/: {error}");
    }
}

pub fn error_of(dir: &Path) -> Value {
    serde_json::from_str(&fs::read_to_string(dir.join("error.json")).unwrap()).unwrap()
}

pub fn frame_files(dir: &Path) -> usize {
    all_names(dir)
        .iter()
        .filter(|n| n.starts_with("frame_") && n.ends_with(".png"))
        .count()
}

/// A `pixtween watch ROOT` child process; killed on drop.
pub struct Proc {
    pub child: Child,
    pub log: PathBuf,
}

impl Proc {
    /// Starts the daemon and waits until its `daemon.json` names it.
    pub fn start(root: &Root, args: &[&str]) -> Proc {
        Proc::start_env(root, args, &[])
    }

    /// [`Proc::start`] with extra environment variables for the daemon.
    pub fn start_env(root: &Root, args: &[&str], envs: &[(&str, &str)]) -> Proc {
        let p = Proc::spawn_env(root, args, envs);
        let pid = p.child.id();
        let dj = root.p("daemon.json");
        assert!(
            wait_until(TIMEOUT, || fs::read_to_string(&dj)
                .ok()
                .and_then(|t| serde_json::from_str::<Value>(&t).ok())
                .is_some_and(|v| v["pid"] == json!(pid))),
            "daemon did not start: {}",
            p.log_text()
        );
        p
    }

    /// Starts the daemon without waiting for it.
    pub fn spawn(root: &Root, args: &[&str]) -> Proc {
        Proc::spawn_env(root, args, &[])
    }

    /// [`Proc::spawn`] with extra environment variables for the daemon.
    pub fn spawn_env(root: &Root, args: &[&str], envs: &[(&str, &str)]) -> Proc {
        let log = std::env::temp_dir().join(format!(
            "pixtween-hard-log-{}-{}.txt",
            std::process::id(),
            nanos()
        ));
        let child = Command::new(BIN)
            .arg("watch")
            .arg(&root.0)
            .args(["--rescan", "0.25"])
            .args(args)
            .envs(envs.iter().copied())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(fs::File::create(&log).unwrap())
            .spawn()
            .unwrap();
        Proc { child, log }
    }

    pub fn log_text(&self) -> String {
        fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Sends `sig` (e.g. `-TERM`) with kill(1).
    pub fn signal(&self, sig: &str) {
        let ok = Command::new("kill")
            .args([sig, &self.child.id().to_string()])
            .status()
            .unwrap()
            .success();
        assert!(ok);
    }

    pub fn kill9(&mut self) {
        self.child.kill().unwrap(); // SIGKILL
        self.child.wait().unwrap();
    }

    /// Waits for exit; `None` on timeout.
    pub fn wait_exit(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if let Some(s) = self.child.try_wait().unwrap() {
                return Some(s);
            }
            thread::sleep(Duration::from_millis(10));
        }
        None
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = fs::remove_file(&self.log);
    }
}

/// True when this process runs as root (where file modes do not stop
/// writes, so tests must block renames another way).
pub fn is_root() -> bool {
    fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .map(|l| l.split_whitespace().nth(2) == Some("0"))
        })
        .unwrap_or(false)
}
