//! Checking a claimed job folder and turning it into a request file.
//!
//! A job folder holds `job.json` and the files it names. Every path named
//! in it must resolve inside the job folder: no absolute paths, no `..`, no
//! symlink leading out (checked on the canonical path), and no hard link (a
//! regular file with more than one name could be a second name of a file
//! outside the folder, which no path check can tell apart). The whole folder
//! must also fit [`Limits::max_job_bytes`] and [`Limits::max_job_entries`]
//! (counted without following anything). A `pixtween/1` job is
//! run as it is; a `pixtween/1-aseprite` job is converted (see
//! [`super::aseprite`]) into a `pixtween/1` request written into the job's
//! private work folder. All of this happens before the engine runs, so these
//! failures are decided by the daemon alone. A job file that is missing or
//! unreadable is the request's fault ([`Error::io`], unless the OS reports a
//! disk error or a full disk); failing to write the work folder is the
//! machine's ([`Error::output`], kind `io`).

use std::fs;
use std::os::unix::fs::MetadataExt;
use std::path::{Component, Path, PathBuf};

use serde_json::Value;

use super::aseprite;
use crate::error::{Error, Result};
use crate::protocol::Limits;

/// The job file's name.
pub const JOB_FILE: &str = "job.json";
/// The format of a plain request.
pub const REQUEST_FORMAT: &str = "pixtween/1";
/// The daemon's private folder inside a claimed job (`cur/<id>/.pixtween`).
pub const PRIVATE_DIR: &str = ".pixtween";
/// The sidecar an Aseprite job gets next to its results.
pub const SIDECAR_FILE: &str = "aseprite.json";

/// Names a job may not contain at its top level because the daemon writes
/// them (results, progress, error) — it never overwrites a user's file.
pub fn is_reserved(name: &str) -> bool {
    matches!(
        name,
        PRIVATE_DIR | "progress.json" | "error.json" | "result.json" | "preview.gif" | SIDECAR_FILE
    ) || (name.starts_with("frame_") && name.ends_with(".png"))
}

/// A job ready for the engine.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// The `pixtween/1` request file to run.
    pub request: PathBuf,
    /// For the log line: the method the request asks for.
    pub method: String,
    /// `aseprite.json` to publish with the results (Aseprite jobs).
    pub sidecar: Option<Value>,
}

fn image_field(field: &str) -> bool {
    matches!(field, "source" | "features.mask" | "meta.image")
        || (field.starts_with("layers[") && field.ends_with("].source"))
}

/// Resolves `rel` (relative to the job folder `root`, which must be
/// canonical) to an existing regular file inside it. `file` and `field`
/// name the place that mentions the path, for the error.
pub fn resolve_inside(root: &Path, rel: &str, file: &Path, field: &str) -> Result<PathBuf> {
    let bad = |msg: String| Error::request(file, Some(field.to_string()), msg);
    if rel.is_empty() {
        return Err(bad("empty path".into()));
    }
    let p = Path::new(rel);
    for c in p.components() {
        match c {
            Component::Normal(_) | Component::CurDir => {}
            Component::ParentDir => {
                return Err(bad(format!("`{rel}`: `..` may not leave the job folder")));
            }
            Component::RootDir | Component::Prefix(_) => {
                return Err(bad(format!(
                    "`{rel}`: absolute paths are refused; name a file inside the job folder"
                )));
            }
        }
    }
    let joined = root.join(p);
    let canon = match fs::canonicalize(&joined) {
        Ok(c) => c,
        Err(e) => {
            if fs::symlink_metadata(&joined).is_ok() {
                return Err(bad(format!("`{rel}` is a symlink that leads nowhere")));
            }
            let msg = format!("`{rel}` does not exist in the job folder ({e})");
            return Err(if image_field(field) {
                Error::image(&joined, msg)
            } else {
                bad(msg)
            });
        }
    };
    if !canon.starts_with(root) {
        return Err(bad(format!(
            "`{rel}` leads outside the job folder (symlink)"
        )));
    }
    match fs::metadata(&canon) {
        Ok(m) if m.is_file() && m.nlink() > 1 => Err(bad(format!(
            "`{rel}` is a hard link (the file has {} names); a job's files must be its own: copy it instead of linking it",
            m.nlink()
        ))),
        Ok(m) if m.is_file() => Ok(canon),
        _ => Err(bad(format!("`{rel}` is not a file"))),
    }
}

/// Checks that the folder `root` holds at most `limits.max_job_entries`
/// entries of at most `limits.max_job_bytes` in all. Nothing is followed
/// (a symlink counts as itself); the walk stops as soon as a limit is
/// passed, so a huge folder costs little.
pub fn check_folder_size(root: &Path, limits: &Limits) -> Result<()> {
    let mut stack = vec![root.to_path_buf()];
    let (mut bytes, mut entries) = (0u64, 0usize);
    while let Some(dir) = stack.pop() {
        let rd = fs::read_dir(&dir).map_err(|e| Error::io(&dir, e))?;
        for entry in rd {
            let entry = entry.map_err(|e| Error::io(&dir, e))?;
            entries += 1;
            if entries > limits.max_job_entries {
                return Err(Error::too_large(
                    root,
                    None,
                    format!(
                        "the job folder holds more than {} files and folders",
                        limits.max_job_entries
                    ),
                ));
            }
            let meta =
                fs::symlink_metadata(entry.path()).map_err(|e| Error::io(&entry.path(), e))?;
            if meta.is_dir() {
                stack.push(entry.path());
            } else {
                bytes = bytes.saturating_add(meta.len());
                if bytes > limits.max_job_bytes {
                    return Err(Error::too_large(
                        root,
                        None,
                        format!(
                            "the job folder holds more than {} bytes",
                            limits.max_job_bytes
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// A layered job's results include one folder per layer (`<name>/`): a
/// job whose own top-level files hold such a name would collide with its
/// results, so it is refused before it runs (`bad_request`,
/// `layers[i].name`).
fn check_layer_dirs_free<'a>(
    root: &Path,
    job_path: &Path,
    names: impl IntoIterator<Item = (usize, &'a str)>,
) -> Result<()> {
    for (i, name) in names {
        // A name breaking the layer-name rule is the parser's to report.
        let safe = !name.is_empty()
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if safe && fs::symlink_metadata(root.join(name)).is_ok() {
            return Err(Error::request(
                job_path,
                Some(format!("layers[{i}].name")),
                format!(
                    "the job folder holds `{name}`, the name of this layer's result folder; rename the layer or the file"
                ),
            ));
        }
    }
    Ok(())
}

/// Writes a layered Aseprite job's layer images next to the request
/// (`layers/<name>.png`, see [`aseprite::layer_source_file`]).
fn write_layer_sources(work_dir: &Path, layers: &[(String, image::RgbaImage)]) -> Result<()> {
    for (name, img) in layers {
        let path = work_dir.join(aseprite::layer_source_file(name));
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).map_err(|e| Error::output(parent, e))?;
        }
        save_png(img, &path)?;
    }
    Ok(())
}

/// Saves a converted image into the job's work folder: a failure to write
/// is the machine's ([`Error::output`]), an encoding failure a bug.
fn save_png(img: &image::RgbaImage, path: &Path) -> Result<()> {
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|e| match e {
            image::ImageError::IoError(io) => Error::output(path, io),
            e => Error::Internal(format!("{}: {e}", path.display())),
        })
}

/// Validates the job in `job_dir` and returns the request to run; an
/// Aseprite job's request is written into `work_dir` (created here).
/// Uses the default [`Limits`].
pub fn prepare(job_dir: &Path, work_dir: &Path) -> Result<Prepared> {
    prepare_limited(job_dir, work_dir, &Limits::default())
}

/// [`prepare`] with explicit [`Limits`]: folder size, JSON sizes, sheet
/// and frame sizes.
pub fn prepare_limited(job_dir: &Path, work_dir: &Path, limits: &Limits) -> Result<Prepared> {
    let root = fs::canonicalize(job_dir).map_err(|e| Error::io(job_dir, e))?;
    check_folder_size(&root, limits)?;
    let job_path = root.join(JOB_FILE);
    if fs::symlink_metadata(&job_path).is_err() {
        return Err(Error::request(
            &job_path,
            None,
            "the job folder has no job.json",
        ));
    }
    let job_file = resolve_inside(&root, JOB_FILE, &job_path, "job.json")?;
    let text = aseprite::read_text_limited(&job_file, limits.max_json_bytes)?;
    let value: Value = serde_json::from_str(&text)
        .map_err(|e| Error::request(&job_path, None, format!("not valid JSON: {e}")))?;
    let Some(obj) = value.as_object() else {
        return Err(Error::request(&job_path, None, "must be a JSON object"));
    };
    let format = match obj.get("format") {
        Some(Value::String(s)) => s.as_str(),
        Some(_) => {
            return Err(Error::request(
                &job_path,
                Some("format".into()),
                "must be a string",
            ));
        }
        None => return Err(Error::request(&job_path, Some("format".into()), "missing")),
    };
    match format {
        REQUEST_FORMAT => {
            match obj.get("source") {
                Some(Value::String(s)) => {
                    resolve_inside(&root, s, &job_path, "source")?;
                }
                Some(_) => {
                    return Err(Error::request(
                        &job_path,
                        Some("source".into()),
                        "must be a file name",
                    ));
                }
                None => match obj.get("layers") {
                    // A layered request: every layer's image is checked.
                    Some(Value::Array(layers)) => {
                        check_layer_dirs_free(
                            &root,
                            &job_path,
                            layers.iter().enumerate().filter_map(|(i, l)| {
                                l.get("name").and_then(Value::as_str).map(|n| (i, n))
                            }),
                        )?;
                        for (i, layer) in layers.iter().enumerate() {
                            let field = format!("layers[{i}].source");
                            match layer.get("source") {
                                Some(Value::String(s)) => {
                                    resolve_inside(&root, s, &job_path, &field)?;
                                }
                                _ => {
                                    return Err(Error::request(
                                        &job_path,
                                        Some(field),
                                        "must be a file name",
                                    ));
                                }
                            }
                        }
                    }
                    _ => return Err(Error::request(&job_path, Some("source".into()), "missing")),
                },
            }
            if let Some(m) = obj.get("features").and_then(|f| f.get("mask")) {
                match m {
                    Value::String(s) => {
                        resolve_inside(&root, s, &job_path, "features.mask")?;
                    }
                    _ => {
                        return Err(Error::request(
                            &job_path,
                            Some("features.mask".into()),
                            "must be a file name",
                        ));
                    }
                }
            }
            check_locked_files(&root, obj.get("locked"), &job_path)?;
            let method = obj
                .get("method")
                .and_then(Value::as_str)
                .unwrap_or("default")
                .to_string();
            Ok(Prepared {
                request: job_file,
                method,
                sidecar: None,
            })
        }
        aseprite::JOB_FORMAT => {
            let resolve =
                |rel: &str, file: &Path, field: &str| resolve_inside(&root, rel, file, field);
            let conv = aseprite::convert_job_limited(&job_path, &text, &resolve, limits)?;
            fs::create_dir_all(work_dir).map_err(|e| Error::output(work_dir, e))?;
            if conv.layers.is_empty() {
                save_png(&conv.source, &work_dir.join("source.png"))?;
            } else {
                check_layer_dirs_free(
                    &root,
                    &job_path,
                    conv.layers.iter().map(|(n, _)| n.as_str()).enumerate(),
                )?;
                write_layer_sources(work_dir, &conv.layers)?;
            }
            if let Some(mask) = &conv.mask {
                let to = work_dir.join("mask.png");
                fs::copy(mask, &to).map_err(|e| Error::output(&to, e))?;
            }
            let request = work_dir.join("request.json");
            super::layout::write_json(&request, &conv.request, false)?;
            let method = conv
                .request
                .get("method")
                .and_then(Value::as_str)
                .unwrap_or("default")
                .to_string();
            Ok(Prepared {
                request,
                method,
                sidecar: Some(conv.sidecar),
            })
        }
        other => Err(Error::request(
            &job_path,
            Some("format".into()),
            format!(
                "unknown format `{other}`; expected `{REQUEST_FORMAT}` or `{}`",
                aseprite::JOB_FORMAT
            ),
        )),
    }
}

/// Every `locked[i].file` of a `pixtween/1` job must be a file inside the
/// job folder (same rules as `source`); other mistakes in `locked` are
/// left to the request parser, which names them.
fn check_locked_files(root: &Path, locked: Option<&Value>, job_path: &Path) -> Result<()> {
    let Some(Value::Array(items)) = locked else {
        return Ok(());
    };
    for (i, item) in items.iter().enumerate() {
        if let Some(Value::String(file)) = item.get("file") {
            resolve_inside(root, file, job_path, &format!("locked[{i}].file"))?;
        }
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn reserved_names() {
        for n in [
            "result.json",
            "preview.gif",
            "frame_0000.png",
            "error.json",
            "progress.json",
            ".pixtween",
        ] {
            assert!(is_reserved(n), "{n}");
        }
        for n in ["job.json", "sprite.png", "frame.png", "sheet.json"] {
            assert!(!is_reserved(n), "{n}");
        }
    }

    #[test]
    fn paths_must_stay_inside() {
        let dir = std::env::temp_dir().join(format!("pixtween-resolve-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(dir.join("job/sub")).unwrap();
        fs::write(dir.join("job/a.png"), b"x").unwrap();
        fs::write(dir.join("job/sub/b.png"), b"x").unwrap();
        fs::write(dir.join("outside.png"), b"x").unwrap();
        let root = fs::canonicalize(dir.join("job")).unwrap();
        let f = Path::new("job.json");
        assert!(resolve_inside(&root, "a.png", f, "source").is_ok());
        assert!(resolve_inside(&root, "./sub/b.png", f, "source").is_ok());
        let e = resolve_inside(&root, "../outside.png", f, "source").unwrap_err();
        assert_eq!(
            (e.kind().as_str(), e.field()),
            ("bad_request", Some("source"))
        );
        let abs = dir.join("outside.png");
        let e = resolve_inside(&root, abs.to_str().unwrap(), f, "source").unwrap_err();
        assert_eq!(e.kind().as_str(), "bad_request");
        let e = resolve_inside(&root, "missing.png", f, "source").unwrap_err();
        assert_eq!(e.kind().as_str(), "bad_image");
        assert_eq!(
            resolve_inside(&root, "sub", f, "source")
                .unwrap_err()
                .kind()
                .as_str(),
            "bad_request"
        );
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(dir.join("outside.png"), dir.join("job/link.png")).unwrap();
            std::os::unix::fs::symlink(dir.join("job/a.png"), dir.join("job/inner.png")).unwrap();
            let e = resolve_inside(&root, "link.png", f, "source").unwrap_err();
            assert_eq!(e.kind().as_str(), "bad_request");
            assert!(resolve_inside(&root, "inner.png", f, "source").is_ok());
        }
        let _ = fs::remove_dir_all(&dir);
    }
}
