//! `pixtween aseprite IN.aseprite --out OUT.aseprite`: tween an `.aseprite`
//! file through Aseprite itself, for pipelines.
//!
//! A convenience around the batch form of the extension,
//! `aseprite -b IN --script-param ... --script batch.lua` (see
//! `docs/pipeline.md`): it finds `batch.lua` (`--extension DIR`, else the
//! extension unpacked next to this binary, else the copy compiled into it,
//! written to a temporary folder), makes sure a daemon serves the job folder
//! (when none does, it runs one inside this process on `--root` or on a
//! temporary ROOT, and stops it at the end), runs Aseprite in batch mode and
//! passes its output through. Nothing is installed: Aseprite's own extension
//! list and preferences are not touched. The tween itself is the paper's
//! method (Kuo, Yang, Chu 2016) run by the daemon; the Lua side is the menu
//! command's code (`lua/pixtween/glue.lua`).
//!
//! Exit code 0 when Aseprite printed `pixtween: done` and `--out` exists;
//! 1 when the tween failed (Aseprite's `pixtween: error:` line says why, and
//! `--out` is not written).

use std::fs;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::cli::package;
use crate::daemon::{self, Config, Daemon, PipelineRunner, client};
use crate::error::{Error, Result};

/// Arguments of `pixtween aseprite`.
#[derive(Debug, Clone, clap::Args)]
pub struct AsepriteArgs {
    /// The .aseprite file to tween (only read, unless --out names it too).
    pub input: PathBuf,
    /// Where Aseprite saves the tweened sprite, e.g. OUT.aseprite.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// The Aseprite executable (default: $ASEPRITE, else `aseprite` on the PATH).
    #[arg(long, value_name = "PATH")]
    pub aseprite: Option<PathBuf>,
    /// The unpacked extension holding batch.lua (default: next to this binary,
    /// else the copy built into pixtween).
    #[arg(long, value_name = "DIR")]
    pub extension: Option<PathBuf>,
    /// Job folder (default: the daemon's default ROOT when a daemon serves it;
    /// else a daemon is run for this command on a temporary ROOT).
    #[arg(long, value_name = "ROOT")]
    pub root: Option<PathBuf>,
    /// The layer to tween (default: the sprite's only image layer).
    #[arg(long, value_name = "NAME")]
    pub layer: Option<String>,
    /// The frame whose image is animated, from 1 (default: --from, else 1).
    #[arg(long, value_name = "N")]
    pub source: Option<u32>,
    /// First frame to fill, from 1 (default: the source frame).
    #[arg(long, value_name = "N")]
    pub from: Option<u32>,
    /// Last frame to fill (default: the last frame where an anchor has a pose).
    #[arg(long, value_name = "N")]
    pub to: Option<u32>,
    /// optimized, bresenham or nearest (default: optimized).
    #[arg(long)]
    pub method: Option<String>,
    /// linear, ease-in, ease-out or ease-in-out (default: ease-in-out).
    #[arg(long)]
    pub easing: Option<String>,
    /// Outline threshold: auto or 0..255 (default: auto).
    #[arg(long)]
    pub threshold: Option<String>,
    /// rigid or stretch (squash, stretch and scale; default: rigid).
    #[arg(long)]
    pub deformation: Option<String>,
    /// Name of the new layer (default: the source layer's name and " tween").
    #[arg(long, value_name = "NAME")]
    pub target: Option<String>,
    /// Seconds to wait for the daemon's result (default: 300).
    #[arg(long, value_name = "S")]
    pub timeout: Option<f64>,
}

/// Which job folder a run uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RootPlan {
    /// A daemon already serves it.
    Use(PathBuf),
    /// No daemon serves it: run one there for this command (`temporary`:
    /// a fresh folder, removed at the end).
    Start { root: PathBuf, temporary: bool },
}

/// `--root` when given (a daemon is started on it when none serves it), else
/// the default ROOT when a daemon serves it, else a temporary folder.
pub fn plan_root(given: Option<&Path>, default: Option<&Path>) -> RootPlan {
    if let Some(r) = given {
        if client::daemon_alive(r) {
            return RootPlan::Use(r.to_path_buf());
        }
        return RootPlan::Start {
            root: r.to_path_buf(),
            temporary: false,
        };
    }
    if let Some(d) = default
        && client::daemon_alive(d)
    {
        return RootPlan::Use(d.to_path_buf());
    }
    RootPlan::Start {
        root: fresh_temp_dir("pixtween-aseprite-root"),
        temporary: true,
    }
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// A path under the system temp folder that no one uses yet (not created).
fn fresh_temp_dir(tag: &str) -> PathBuf {
    let ms = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or(Duration::ZERO)
        .as_millis();
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    std::env::temp_dir().join(format!("{tag}-{}-{ms}-{n}", std::process::id()))
}

/// A folder this command made; removed when dropped.
#[derive(Debug)]
struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

/// Where an unpacked extension may sit next to the binary `exe`.
pub fn extension_candidates(exe: &Path) -> Vec<PathBuf> {
    let Some(dir) = exe.parent() else {
        return Vec::new();
    };
    vec![
        dir.join("pixtween-extension"),
        dir.join("..")
            .join("share")
            .join("pixtween")
            .join("extension"),
    ]
}

/// The `version` of DIR/package.json, if it has one.
fn extension_version(dir: &Path) -> Option<String> {
    let text = fs::read_to_string(dir.join("package.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v.get("version")?.as_str().map(str::to_string)
}

/// Writes the extension compiled into the binary into a fresh temporary folder.
fn extract_embedded() -> Result<TempDir> {
    let dir = TempDir(fresh_temp_dir("pixtween-extension"));
    for (name, bytes) in package::FILES {
        let path = dir.0.join(name);
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).map_err(|e| Error::output(parent, e))?;
        }
        fs::write(&path, bytes).map_err(|e| Error::output(&path, e))?;
    }
    Ok(dir)
}

/// The extension folder to run batch.lua from, and the temporary copy to
/// remove afterwards (when it is the embedded one).
fn find_extension(given: Option<&Path>) -> Result<(PathBuf, Option<TempDir>)> {
    let version = env!("CARGO_PKG_VERSION");
    if let Some(dir) = given {
        if !dir.join("batch.lua").is_file() {
            return Err(Error::request(
                dir,
                Some("--extension".into()),
                "no batch.lua in this folder: give the unpacked pixtween extension (pixtween package-extension writes it)",
            ));
        }
        if let Some(v) = extension_version(dir).filter(|v| v != version) {
            eprintln!(
                "pixtween aseprite: warning: the extension in {} is version {v}, this pixtween is {version}",
                dir.display()
            );
        }
        return Ok((dir.to_path_buf(), None));
    }
    if let Ok(exe) = std::env::current_exe() {
        for dir in extension_candidates(&exe) {
            // Only an extension of this very version: an old copy may speak an older protocol.
            if dir.join("batch.lua").is_file()
                && extension_version(&dir).as_deref() == Some(version)
            {
                return Ok((dir, None));
            }
        }
    }
    let tmp = extract_embedded()?;
    Ok((tmp.0.clone(), Some(tmp)))
}

/// A daemon run inside this process for the duration of one command.
#[derive(Debug)]
struct OwnDaemon {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<Result<()>>>,
    root: PathBuf,
    temporary: bool,
}

impl OwnDaemon {
    /// Starts the daemon on `root` and waits for its first heartbeat.
    fn start(root: &Path, temporary: bool) -> Result<OwnDaemon> {
        let d = Daemon::new(
            Config::new(root),
            Arc::new(PipelineRunner {
                limits: Default::default(),
            }),
        );
        let stop = d.stop_flag();
        let handle = std::thread::Builder::new()
            .name("pixtween-daemon".into())
            .spawn(move || d.run())
            .map_err(|e| Error::Internal(format!("cannot start the daemon thread: {e}")))?;
        let mut own = OwnDaemon {
            stop,
            handle: Some(handle),
            root: root.to_path_buf(),
            temporary,
        };
        let t0 = Instant::now();
        while !client::daemon_alive(root) {
            if own.handle.as_ref().is_some_and(|h| h.is_finished()) {
                let outcome = own.handle.take().map(|h| h.join());
                return Err(match outcome {
                    Some(Ok(Err(e))) => e,
                    _ => Error::Internal("the daemon stopped as soon as it started".into()),
                });
            }
            if t0.elapsed() > Duration::from_secs(10) {
                return Err(Error::Internal(format!(
                    "the daemon on {} wrote no heartbeat within 10 s",
                    root.display()
                )));
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        Ok(own)
    }
}

impl Drop for OwnDaemon {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
        if self.temporary {
            let _ = fs::remove_dir_all(&self.root);
        }
    }
}

/// The `--script-param key=value` pairs for batch.lua (see lua/pixtween/params.lua).
pub fn script_params(args: &AsepriteArgs, root: &Path, out: &Path) -> Vec<(String, String)> {
    let mut p = vec![
        ("root".to_string(), root.display().to_string()),
        ("out".to_string(), out.display().to_string()),
    ];
    let mut opt = |k: &str, v: Option<String>| {
        if let Some(v) = v {
            p.push((k.to_string(), v));
        }
    };
    opt("layer", args.layer.clone());
    opt("source", args.source.map(|n| n.to_string()));
    opt("from", args.from.map(|n| n.to_string()));
    opt("to", args.to.map(|n| n.to_string()));
    opt("method", args.method.clone());
    opt("easing", args.easing.clone());
    opt("threshold", args.threshold.clone());
    opt("deformation", args.deformation.clone());
    opt("target", args.target.clone());
    opt("timeout", args.timeout.map(|t| t.to_string()));
    p
}

/// The whole Aseprite command line: `-b IN --script-param k=v ... --script DIR/batch.lua`
/// (parameters must come before the script they are for).
pub fn aseprite_command_args(
    input: &Path,
    params: &[(String, String)],
    extension: &Path,
) -> Vec<std::ffi::OsString> {
    let mut v: Vec<std::ffi::OsString> = vec!["-b".into(), input.as_os_str().to_owned()];
    for (k, val) in params {
        v.push("--script-param".into());
        v.push(format!("{k}={val}").into());
    }
    // For an Aseprite whose Lua cannot tell a script where it is.
    v.push("--script-param".into());
    v.push(format!("extension={}", extension.display()).into());
    v.push("--script".into());
    v.push(extension.join("batch.lua").into_os_string());
    v
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).map_err(|e| Error::io(p, e))
}

/// The Aseprite executable: `--aseprite`, else `$ASEPRITE`, else `aseprite`.
fn aseprite_exe(given: Option<&Path>) -> PathBuf {
    if let Some(p) = given {
        return p.to_path_buf();
    }
    match std::env::var_os("ASEPRITE") {
        Some(p) if !p.is_empty() => PathBuf::from(p),
        _ => PathBuf::from("aseprite"),
    }
}

/// What Aseprite's batch run said about the tween.
#[derive(Debug, Default)]
struct Said {
    done: Option<String>,
    error: Option<String>,
}

/// Runs `pixtween aseprite`; returns the exit code (see the module doc).
pub fn run(args: AsepriteArgs) -> Result<i32> {
    // Check what can be checked before starting anything.
    let input = absolute(&args.input)?;
    let meta = fs::metadata(&input).map_err(|e| Error::io(&input, e))?;
    if !meta.is_file() {
        return Err(Error::request(&input, None, "not a file"));
    }
    let out = absolute(&args.out)?;
    let out_dir = out.parent().unwrap_or(Path::new("/"));
    if !out_dir.is_dir() {
        return Err(Error::request(
            &out,
            Some("--out".into()),
            format!("the folder {} does not exist", out_dir.display()),
        ));
    }
    if let Some(t) = args.timeout
        && !(t.is_finite() && t > 0.0)
    {
        return Err(Error::request(
            Path::new("--timeout"),
            None,
            "the timeout must be a number of seconds above 0",
        ));
    }
    let exe = aseprite_exe(args.aseprite.as_deref());
    let (ext_dir, _ext_tmp) = find_extension(args.extension.as_deref())?;

    let default = daemon::default_root();
    let (root, own_daemon) = match plan_root(args.root.as_deref(), default.as_deref()) {
        RootPlan::Use(r) => (r, None),
        RootPlan::Start { root, temporary } => {
            eprintln!(
                "pixtween aseprite: no daemon serves {}: running one for this command",
                root.display()
            );
            let d = OwnDaemon::start(&root, temporary)?;
            (root, Some(d))
        }
    };
    let root = absolute(&root)?;

    let params = script_params(&args, &root, &out);
    let mut child = Command::new(&exe)
        .args(aseprite_command_args(&input, &params, &ext_dir))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(|e| {
            Error::io(
                &exe,
                std::io::Error::new(
                    e.kind(),
                    format!(
                        "cannot run Aseprite ({e}): give its path with --aseprite PATH or set $ASEPRITE"
                    ),
                ),
            )
        })?;
    let mut said = Said::default();
    if let Some(stdout) = child.stdout.take() {
        let mut reader = BufReader::new(stdout);
        let mut buf = Vec::new();
        let mut echo = std::io::stdout().lock();
        loop {
            buf.clear();
            match reader.read_until(b'\n', &mut buf) {
                Ok(0) | Err(_) => break,
                Ok(_) => {}
            }
            let line = String::from_utf8_lossy(&buf);
            let line = line.trim_end_matches(['\n', '\r']);
            let _ = writeln!(echo, "{line}");
            let _ = echo.flush();
            if let Some(rest) = line.strip_prefix("pixtween: error: ") {
                said.error.get_or_insert_with(|| rest.to_string());
            } else if line.starts_with("pixtween: done ") {
                said.done = Some(line.to_string());
            }
        }
    }
    let status = child.wait().map_err(|e| Error::io(&exe, e))?;
    // Stop the daemon we ran (and remove its temporary ROOT) before reporting.
    drop(own_daemon);

    if status.success() && said.done.is_some() && said.error.is_none() && out.is_file() {
        return Ok(0);
    }
    let why = match (&said.error, status.success()) {
        (Some(e), _) => e.clone(),
        (None, false) => format!("Aseprite ended with {status}"),
        (None, true) if said.done.is_some() => format!("{} was not written", out.display()),
        (None, true) => {
            "Aseprite ended without a `pixtween: done` line (is --aseprite a real Aseprite, and --extension this pixtween's?)"
                .to_string()
        }
    };
    eprintln!("pixtween aseprite: failed: {why}");
    Ok(1)
}
