//! Checking a claimed job folder and turning it into a request file.
//!
//! A job folder holds `job.json` and the files it names. The folder is
//! opened once ([`Folder`]) and every file is opened beneath that handle
//! ([`crate::protocol::sealed`]): no absolute paths, no `..` leaving the
//! folder, no symlink at all (refused by the kernel in the call that opens
//! the file, so swapping a name for a symlink between two calls gains
//! nothing), and no hard link (a regular file with more than one name could
//! be a second name of a file outside the folder; checked on the handle).
//! What is read is read from those handles; the engine opens the same
//! names beneath the same folder again when it runs. The whole folder
//! must also fit [`Limits::max_job_bytes`] and [`Limits::max_job_entries`]
//! (counted without following anything). A `pixtween/1` job is
//! run as it is; a `pixtween/1-aseprite` job is converted (see
//! [`super::aseprite`]) into a `pixtween/1` request written into the job's
//! private work folder. All of this happens before the engine runs, so these
//! failures are decided by the daemon alone. A job file that is missing or
//! unreadable is the request's fault ([`Error::io`], unless the OS reports a
//! disk error or a full disk); failing to write the work folder is the
//! machine's ([`Error::output`], kind `io`).

use std::io::Read;
use std::path::{Path, PathBuf};

use serde_json::Value;

use super::aseprite::{self, Resolved};
use crate::error::{Error, Result};
use crate::protocol::Limits;
use crate::protocol::sealed::{Folder, OpenError};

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

/// Opens `rel` beneath the job folder `root` (see the module doc): an
/// existing regular file of the job's own. `file` and `field` name the
/// place that mentions the path, for the error.
pub fn open_inside(root: &Folder, rel: &str, file: &Path, field: &str) -> Result<Resolved> {
    let bad = |msg: String| Error::request(file, Some(field.to_string()), msg);
    if rel.is_empty() {
        return Err(bad("empty path".into()));
    }
    let joined = root.path().join(rel);
    match root.open_own(Path::new(rel)) {
        Ok(f) => Ok(Resolved {
            file: f,
            path: joined,
        }),
        Err(OpenError::Refused(m)) => Err(bad(m)),
        Err(OpenError::Io(e)) if e.kind() == std::io::ErrorKind::NotFound => {
            let msg = format!("`{rel}` does not exist in the job folder ({e})");
            Err(if image_field(field) {
                Error::image(&joined, msg)
            } else {
                bad(msg)
            })
        }
        Err(OpenError::Io(e)) => Err(Error::io(&joined, e)),
    }
}

/// Checks that the folder `root` holds at most `limits.max_job_entries`
/// entries of at most `limits.max_job_bytes` in all. Nothing is followed
/// (a symlink counts as itself; folders are walked through handles); the
/// walk stops as soon as a limit is passed, so a huge folder costs little.
pub fn check_folder_size(root: &Folder, limits: &Limits) -> Result<()> {
    let mut stack = vec![root.try_clone().map_err(|e| Error::io(root.path(), e))?];
    let (mut bytes, mut entries) = (0u64, 0usize);
    while let Some(dir) = stack.pop() {
        let names = dir.names().map_err(|e| Error::io(dir.path(), e))?;
        for name in names {
            entries += 1;
            if entries > limits.max_job_entries {
                return Err(Error::too_large(
                    root.path(),
                    None,
                    format!(
                        "the job folder holds more than {} files and folders",
                        limits.max_job_entries
                    ),
                ));
            }
            let (is_dir, len) = dir
                .entry(&name)
                .map_err(|e| Error::io(&dir.path().join(&name), e))?;
            if is_dir {
                let sub = dir
                    .open_dir(Path::new(&name))
                    .map_err(|e| e.into_error(&dir.path().join(&name), None))?;
                stack.push(sub);
            } else {
                bytes = bytes.saturating_add(len);
                if bytes > limits.max_job_bytes {
                    return Err(Error::too_large(
                        root.path(),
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
    root: &Folder,
    job_path: &Path,
    names: impl IntoIterator<Item = (usize, &'a str)>,
) -> Result<()> {
    for (i, name) in names {
        // A name breaking the layer-name rule is the parser's to report.
        let safe = !name.is_empty()
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if safe && root.exists(name) {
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
fn write_layer_sources(work: &Folder, layers: &[(String, image::RgbaImage)]) -> Result<()> {
    let dir = sub_folder(work, "layers")?;
    for (name, img) in layers {
        save_png(img, &dir, &format!("{name}.png"))?;
    }
    Ok(())
}

/// The folder `name` in `parent`, made if missing (the machine's fault if
/// that fails).
fn sub_folder(parent: &Folder, name: &str) -> Result<Folder> {
    let path = parent.path().join(name);
    match parent.create_dir(name, 0o700) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(Error::output(&path, e)),
    }
    parent
        .open_dir(Path::new(name))
        .map_err(|e| e.into_output_error(&path))
}

/// Saves a converted image into the job's work folder: a failure to write
/// is the machine's ([`Error::output`]), an encoding failure a bug.
fn save_png(img: &image::RgbaImage, dir: &Folder, name: &str) -> Result<()> {
    use image::ImageEncoder;
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(
            img.as_raw(),
            img.width(),
            img.height(),
            image::ExtendedColorType::Rgba8,
        )
        .map_err(|e| Error::Internal(format!("{}: {e}", dir.path().join(name).display())))?;
    dir.write_atomic(name, &bytes, false)
        .map_err(|e| Error::output(&dir.path().join(name), e))
}

/// Validates the job in `job_dir` and returns the request to run; an
/// Aseprite job's request is written into `work_dir` (inside `job_dir`,
/// created here). Uses the default [`Limits`].
pub fn prepare(job_dir: &Path, work_dir: &Path) -> Result<Prepared> {
    prepare_limited(job_dir, work_dir, &Limits::default())
}

/// [`prepare`] with explicit [`Limits`]: folder size, JSON sizes, sheet
/// and frame sizes.
pub fn prepare_limited(job_dir: &Path, work_dir: &Path, limits: &Limits) -> Result<Prepared> {
    let root = Folder::open(job_dir).map_err(|e| Error::io(job_dir, e))?;
    let work = work_dir.strip_prefix(job_dir).map_err(|_| {
        Error::Internal(format!(
            "the work folder {} is not inside the job folder {}",
            work_dir.display(),
            job_dir.display()
        ))
    })?;
    prepare_in(&root, work, limits)
}

/// [`prepare_limited`] for the job folder open as `root`; `work` (relative
/// to it; its parent must exist) is the daemon's private work folder.
/// Every file is opened beneath `root`.
pub fn prepare_in(root: &Folder, work: &Path, limits: &Limits) -> Result<Prepared> {
    check_folder_size(root, limits)?;
    let job_path = root.path().join(JOB_FILE);
    if !root.exists(JOB_FILE) {
        return Err(Error::request(
            &job_path,
            None,
            "the job folder has no job.json",
        ));
    }
    let job = open_inside(root, JOB_FILE, &job_path, "job.json")?;
    let text = aseprite::read_text_file(job.file, &job_path, limits.max_json_bytes)?;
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
                    open_inside(root, s, &job_path, "source")?;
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
                            root,
                            &job_path,
                            layers.iter().enumerate().filter_map(|(i, l)| {
                                l.get("name").and_then(Value::as_str).map(|n| (i, n))
                            }),
                        )?;
                        for (i, layer) in layers.iter().enumerate() {
                            let field = format!("layers[{i}].source");
                            match layer.get("source") {
                                Some(Value::String(s)) => {
                                    open_inside(root, s, &job_path, &field)?;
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
                        open_inside(root, s, &job_path, "features.mask")?;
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
            check_locked_files(root, obj.get("locked"), &job_path)?;
            let method = obj
                .get("method")
                .and_then(Value::as_str)
                .unwrap_or("default")
                .to_string();
            Ok(Prepared {
                request: job_path,
                method,
                sidecar: None,
            })
        }
        aseprite::JOB_FORMAT => {
            let resolve = |rel: &str, file: &Path, field: &str| open_inside(root, rel, file, field);
            let conv = aseprite::convert_job_limited(&job_path, &text, &resolve, limits)?;
            let work_path = root.path().join(work);
            let work_dir = match (work.parent(), work.file_name().and_then(|n| n.to_str())) {
                (Some(parent), Some(name)) => {
                    let parent = if parent.as_os_str().is_empty() {
                        root.try_clone()
                            .map_err(|e| Error::output(root.path(), e))?
                    } else {
                        root.open_dir(parent)
                            .map_err(|e| e.into_output_error(&root.path().join(parent)))?
                    };
                    sub_folder(&parent, name)?
                }
                _ => {
                    return Err(Error::Internal(format!(
                        "bad work folder {}",
                        work.display()
                    )));
                }
            };
            if conv.layers.is_empty() {
                save_png(&conv.source, &work_dir, "source.png")?;
            } else {
                check_layer_dirs_free(
                    root,
                    &job_path,
                    conv.layers.iter().map(|(n, _)| n.as_str()).enumerate(),
                )?;
                write_layer_sources(&work_dir, &conv.layers)?;
            }
            if let Some(mask) = &conv.mask {
                // Copied from the handle it was checked on, within the
                // folder's byte limit.
                let rel = mask.strip_prefix(root.path()).unwrap_or(mask);
                let mut bytes = Vec::new();
                open_inside(root, &rel.to_string_lossy(), &job_path, "features.mask")?
                    .file
                    .take(limits.max_job_bytes)
                    .read_to_end(&mut bytes)
                    .map_err(|e| Error::io(mask, e))?;
                work_dir
                    .write_atomic("mask.png", &bytes, false)
                    .map_err(|e| Error::output(&work_path.join("mask.png"), e))?;
            }
            let request = work_path.join("request.json");
            let mut text = serde_json::to_vec_pretty(&conv.request)
                .map_err(|e| Error::Internal(format!("json: {e}")))?;
            text.push(b'\n');
            work_dir
                .write_atomic("request.json", &text, false)
                .map_err(|e| Error::output(&request, e))?;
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
fn check_locked_files(root: &Folder, locked: Option<&Value>, job_path: &Path) -> Result<()> {
    let Some(Value::Array(items)) = locked else {
        return Ok(());
    };
    for (i, item) in items.iter().enumerate() {
        if let Some(Value::String(file)) = item.get("file") {
            open_inside(root, file, job_path, &format!("locked[{i}].file"))?;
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
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("job/sub")).unwrap();
        std::fs::write(dir.join("job/a.png"), b"x").unwrap();
        std::fs::write(dir.join("job/sub/b.png"), b"x").unwrap();
        std::fs::write(dir.join("outside.png"), b"x").unwrap();
        let root = Folder::open(&dir.join("job")).unwrap();
        let f = Path::new("job.json");
        let kind = |rel: &str| {
            open_inside(&root, rel, f, "source")
                .map(|_| ())
                .map_err(|e| (e.kind().as_str(), e.field().map(str::to_string)))
        };
        assert!(kind("a.png").is_ok());
        assert!(kind("./sub/b.png").is_ok());
        let src = Some("source".to_string());
        assert_eq!(kind("../outside.png"), Err(("bad_request", src.clone())));
        let abs = dir.join("outside.png");
        assert_eq!(
            kind(abs.to_str().unwrap()),
            Err(("bad_request", src.clone()))
        );
        assert_eq!(kind("missing.png").unwrap_err().0, "bad_image");
        assert_eq!(kind("sub").unwrap_err().0, "bad_request");
        std::os::unix::fs::symlink(dir.join("outside.png"), dir.join("job/link.png")).unwrap();
        std::os::unix::fs::symlink(dir.join("job/a.png"), dir.join("job/inner.png")).unwrap();
        assert_eq!(kind("link.png"), Err(("bad_request", src.clone())));
        // No symlink is followed, even one that stays inside.
        assert_eq!(kind("inner.png"), Err(("bad_request", src)));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
