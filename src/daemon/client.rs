//! The reference client of the folder protocol (`pixtween submit`).
//!
//! It does what every client must: build the job folder completely under
//! `ROOT/tmp/<id>/`, rename it to `ROOT/new/<id>/` (one atomic step), then
//! watch for `done/<id>/` or `failed/<id>/`. A client that finds
//! `daemon.json`'s beat older than 5 s knows no daemon is running.

use std::fs;
use std::path::{Component, Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

use serde_json::Value;

use super::aseprite;
use super::job::{JOB_FILE, REQUEST_FORMAT};
use super::layout::{self, Layout};
use crate::error::{Error, Result};

/// A daemon whose beat is older than this is not running.
pub const STALE_AFTER: Duration = Duration::from_secs(5);

/// Is a daemon serving `root` (a fresh `daemon.json` beat)?
pub fn daemon_alive(root: &Path) -> bool {
    let Ok(text) = fs::read_to_string(Layout::new(root).daemon_json()) else {
        return false;
    };
    let Ok(v) = serde_json::from_str::<Value>(&text) else {
        return false;
    };
    let Some(beat) = v.get("beat_unix_ms").and_then(Value::as_u64) else {
        return false;
    };
    let now = layout::unix_ms(SystemTime::now());
    now.saturating_sub(beat) <= STALE_AFTER.as_millis() as u64
}

/// A fresh id from a file stem: `[A-Za-z0-9_-]`, at most 64 characters.
pub fn make_id(stem: &str) -> String {
    let clean: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .take(32)
        .collect();
    let clean = if clean.is_empty() {
        "job".to_string()
    } else {
        clean
    };
    format!(
        "{clean}-{}-{}",
        layout::unix_ms(SystemTime::now()),
        std::process::id()
    )
}

/// Copies a job folder. Nothing is followed: a symlink is copied as a
/// symlink (the daemon decides whether it may be used: only if it stays
/// inside the job folder), so a link to `.` cannot make the copy endless.
fn copy_tree(from: &Path, to: &Path) -> Result<()> {
    fs::create_dir_all(to).map_err(|e| Error::output(to, e))?;
    let rd = fs::read_dir(from).map_err(|e| Error::io(from, e))?;
    for entry in rd {
        let entry = entry.map_err(|e| Error::io(from, e))?;
        let src = entry.path();
        let dst = to.join(entry.file_name());
        let meta = fs::symlink_metadata(&src).map_err(|e| Error::io(&src, e))?;
        if meta.file_type().is_symlink() {
            let target = fs::read_link(&src).map_err(|e| Error::io(&src, e))?;
            std::os::unix::fs::symlink(&target, &dst).map_err(|e| Error::output(&dst, e))?;
        } else if meta.is_dir() {
            copy_tree(&src, &dst)?;
        } else {
            fs::copy(&src, &dst).map_err(|e| Error::io(&src, e))?;
        }
    }
    Ok(())
}

fn copy_named(base: &Path, rel: &str, to: &Path, file: &Path, field: &str) -> Result<()> {
    let p = Path::new(rel);
    if p.components()
        .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(Error::request(
            file,
            Some(field.to_string()),
            format!(
                "`{rel}`: submit copies files next to the request only (no absolute paths, no `..`)"
            ),
        ));
    }
    let dst = to.join(p);
    if let Some(parent) = dst.parent() {
        fs::create_dir_all(parent).map_err(|e| Error::output(parent, e))?;
    }
    let src = base.join(p);
    fs::copy(&src, &dst).map_err(|e| Error::io(&src, e))?;
    Ok(())
}

/// The `layers` array of a request or job (empty when there is none).
fn layers_of(v: &Value) -> &[Value] {
    v.get("layers")
        .and_then(Value::as_array)
        .map_or(&[], Vec::as_slice)
}

/// Copies an Aseprite sheet JSON `rel` and the PNG it names.
fn copy_sheet(base: &Path, rel: &str, to: &Path, file: &Path, field: &str) -> Result<()> {
    copy_named(base, rel, to, file, field)?;
    let sheet_file = base.join(rel);
    let sheet_text = fs::read_to_string(&sheet_file).map_err(|e| Error::io(&sheet_file, e))?;
    let sheet = aseprite::parse_sheet(&sheet_text, &sheet_file)?;
    let image = Path::new(rel)
        .parent()
        .unwrap_or(Path::new(""))
        .join(aseprite::sheet_image_name(&sheet, rel));
    copy_named(
        base,
        &image.to_string_lossy(),
        to,
        &sheet_file,
        "meta.image",
    )
}

/// Fills `to` with a job built from a request or Aseprite job file and
/// the files it names.
fn build_from_file(file: &Path, to: &Path) -> Result<()> {
    let base = file.parent().unwrap_or(Path::new("."));
    let text = fs::read_to_string(file).map_err(|e| Error::io(file, e))?;
    let v: Value = serde_json::from_str(&text)
        .map_err(|e| Error::request(file, None, format!("not valid JSON: {e}")))?;
    fs::create_dir_all(to).map_err(|e| Error::output(to, e))?;
    fs::write(to.join(JOB_FILE), &text).map_err(|e| Error::output(to, e))?;
    let mask = v
        .get("features")
        .and_then(|f| f.get("mask"))
        .and_then(Value::as_str);
    match v.get("format").and_then(Value::as_str) {
        Some(REQUEST_FORMAT) => {
            if let Some(s) = v.get("source").and_then(Value::as_str) {
                copy_named(base, s, to, file, "source")?;
            }
            // A layered request: every layer's image.
            for (i, layer) in layers_of(&v).iter().enumerate() {
                if let Some(s) = layer.get("source").and_then(Value::as_str) {
                    copy_named(base, s, to, file, &format!("layers[{i}].source"))?;
                }
            }
        }
        Some(aseprite::JOB_FORMAT) => {
            if let Some(s) = v.get("sheet").and_then(Value::as_str) {
                copy_sheet(base, s, to, file, "sheet")?;
            }
            // A layered job: every layer's sheet and its PNG.
            for (i, layer) in layers_of(&v).iter().enumerate() {
                if let Some(s) = layer.get("sheet").and_then(Value::as_str) {
                    copy_sheet(base, s, to, file, &format!("layers[{i}].sheet"))?;
                }
            }
        }
        _ => {} // the daemon will say what is wrong
    }
    if let Some(m) = mask {
        copy_named(base, m, to, file, "features.mask")?;
    }
    Ok(())
}

/// Writes the job under `tmp/<id>/` and renames it into `new/<id>/`.
/// `input` is a job folder (copied as is) or a request / Aseprite job file
/// (copied with the files it names). Returns the id.
pub fn submit(input: &Path, root: &Path, id: Option<&str>) -> Result<String> {
    let layout = Layout::new(root);
    layout.create()?;
    let stem = input.file_stem().and_then(|s| s.to_str()).unwrap_or("job");
    let id = match id {
        Some(i) if layout::valid_id(i) => i.to_string(),
        Some(i) => {
            return Err(Error::request(
                Path::new(i),
                Some("id".into()),
                "job ids are 1 to 64 characters from A-Z a-z 0-9 _ -",
            ));
        }
        None => make_id(stem),
    };
    for d in [
        layout.tmp(),
        layout.new_dir(),
        layout.cur(),
        layout.done(),
        layout.failed(),
    ] {
        if fs::symlink_metadata(d.join(&id)).is_ok() {
            return Err(Error::request(
                Path::new(&id),
                Some("id".into()),
                format!("already used in {}", d.display()),
            ));
        }
    }
    let tmp = layout.tmp().join(&id);
    fs::create_dir(&tmp).map_err(|e| Error::output(&tmp, e))?;
    let built = if input.is_dir() {
        if !input.join(JOB_FILE).is_file() {
            Err(Error::request(
                input,
                None,
                "a job folder must hold job.json",
            ))
        } else {
            copy_tree(input, &tmp)
        }
    } else {
        build_from_file(input, &tmp)
    };
    if let Err(e) = built {
        let _ = fs::remove_dir_all(&tmp);
        return Err(e);
    }
    let new = layout.new_dir().join(&id);
    fs::rename(&tmp, &new).map_err(|e| Error::output(&new, e))?;
    Ok(id)
}

/// How a submitted job ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    Done(PathBuf),
    /// The folder and its `error.json`.
    Failed(PathBuf, Value),
    TimedOut,
}

/// Polls until `done/<id>` or `failed/<id>` appears. `on_stale` is called
/// once if no daemon is serving `root`.
pub fn wait(
    root: &Path,
    id: &str,
    timeout: Option<Duration>,
    mut on_stale: impl FnMut(),
) -> Outcome {
    let layout = Layout::new(root);
    let t0 = Instant::now();
    let mut warned = false;
    let mut next_check = t0 + Duration::from_secs(1);
    loop {
        let done = layout.done().join(id);
        if done.is_dir() {
            return Outcome::Done(done);
        }
        let failed = layout.failed().join(id);
        if failed.is_dir() {
            let err = fs::read_to_string(failed.join("error.json"))
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok())
                .unwrap_or(Value::Null);
            return Outcome::Failed(failed, err);
        }
        if timeout.is_some_and(|t| t0.elapsed() >= t) {
            return Outcome::TimedOut;
        }
        if !warned && Instant::now() >= next_check {
            next_check = Instant::now() + Duration::from_secs(1);
            if !daemon_alive(root) {
                warned = true;
                on_stale();
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}
