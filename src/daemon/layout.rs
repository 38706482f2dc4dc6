//! The job folder layout (`ROOT/tmp,new,cur,done,failed,cancel`), job ids,
//! atomic writes and timestamps.
//!
//! ROOT and its six folders are created private (mode 0700 on Unix: the
//! owner only), since results in `done/` are unpublished art and anyone who
//! can write `new/` can run jobs; [`Layout::writable_by_others`] finds an
//! existing ROOT that is not (the daemon warns about it). Failing to create
//! these folders or to write a file in them is the machine's fault
//! ([`Error::output`], kind `io`), not the request's.
//!
//! Every file the daemon publishes is written Maildir-style: into a
//! temporary name starting with `.` in the same folder, then renamed over
//! the final name, so no reader ever sees half a file. Names starting with
//! `.` are never job ids (ids are `[A-Za-z0-9_-]{1,64}`), so temporary names
//! cannot collide with jobs.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use crate::error::{Error, Result};
use crate::protocol::sealed::Folder;

/// The version of the folder protocol, written into `daemon.json`.
pub const PROTOCOL: &str = "pixtween/1";

/// The six folders of a job root.
#[derive(Clone, Debug)]
pub struct Layout {
    pub root: PathBuf,
}

impl Layout {
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Layout { root: root.into() }
    }
    pub fn tmp(&self) -> PathBuf {
        self.root.join("tmp")
    }
    pub fn new_dir(&self) -> PathBuf {
        self.root.join("new")
    }
    pub fn cur(&self) -> PathBuf {
        self.root.join("cur")
    }
    pub fn done(&self) -> PathBuf {
        self.root.join("done")
    }
    pub fn failed(&self) -> PathBuf {
        self.root.join("failed")
    }
    pub fn cancel(&self) -> PathBuf {
        self.root.join("cancel")
    }
    pub fn daemon_json(&self) -> PathBuf {
        self.root.join("daemon.json")
    }
    /// The six folders, in protocol order.
    pub fn folders(&self) -> [PathBuf; 6] {
        [
            self.tmp(),
            self.new_dir(),
            self.cur(),
            self.done(),
            self.failed(),
            self.cancel(),
        ]
    }

    /// Each of the six folders must be a real folder, not a symlink (which
    /// could lead jobs or results out of ROOT) nor a file.
    pub fn check_real_dirs(&self) -> Result<()> {
        for d in self.folders() {
            check_real_dir(&d)?;
        }
        Ok(())
    }

    /// Creates ROOT and its folders, each private (0700 on Unix, see
    /// [`create_private_dir`]); ROOT's missing parents get the default mode.
    /// Existing folders are kept as they are (modes too).
    pub fn create(&self) -> Result<()> {
        if let Some(parent) = self.root.parent().filter(|p| !p.as_os_str().is_empty()) {
            fs::create_dir_all(parent).map_err(|e| Error::output(parent, e))?;
        }
        create_private_dir(&self.root)?;
        for d in self.folders() {
            create_private_dir(&d)?;
        }
        Ok(())
    }

    /// ROOT and those of its six folders that group or others may write
    /// (Unix mode bits `0o022`), with their modes (`0o777` bits), in
    /// protocol order after ROOT. Missing folders are skipped; always empty
    /// on platforms without Unix modes.
    pub fn writable_by_others(&self) -> Vec<(PathBuf, u32)> {
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::iter::once(self.root.clone())
                .chain(self.folders())
                .filter_map(|d| {
                    let mode = fs::symlink_metadata(&d).ok()?.permissions().mode() & 0o777;
                    (mode & 0o022 != 0).then_some((d, mode))
                })
                .collect()
        }
        #[cfg(not(unix))]
        {
            Vec::new()
        }
    }
}

/// Creates the folder `dir` (its parent must exist) for the owner only:
/// mode 0700 on Unix (less the umask), the platform's default elsewhere. An
/// existing folder is kept as it is.
pub fn create_private_dir(dir: &Path) -> Result<()> {
    let mut builder = fs::DirBuilder::new();
    #[cfg(unix)]
    {
        use std::os::unix::fs::DirBuilderExt;
        builder.mode(0o700);
    }
    match builder.create(dir) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && dir.is_dir() => Ok(()),
        Err(e) => Err(Error::output(dir, e)),
    }
}

/// `dir` is a folder itself (not a symlink to one, not a file); the
/// problem as an I/O error otherwise.
pub fn real_dir(dir: &Path) -> std::io::Result<()> {
    let meta = fs::symlink_metadata(dir)?;
    if meta.file_type().is_symlink() {
        return Err(std::io::Error::other(
            "is a symlink; the daemon never follows a symlink in ROOT (make it a real folder)",
        ));
    }
    if !meta.is_dir() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::NotADirectory,
            "is not a folder",
        ));
    }
    Ok(())
}

/// [`real_dir`] as a pixtween error: one of the daemon's own folders is
/// unusable, the machine's fault ([`Error::output`]).
pub fn check_real_dir(dir: &Path) -> Result<()> {
    real_dir(dir).map_err(|e| Error::output(dir, e))
}

/// The default ROOT: `$PIXTWEEN_HOME`, else the platform's user data folder
/// + `pixtween` (e.g. `~/.local/share/pixtween` on Linux).
pub fn default_root() -> Option<PathBuf> {
    if let Some(h) = std::env::var_os("PIXTWEEN_HOME").filter(|h| !h.is_empty()) {
        return Some(PathBuf::from(h));
    }
    directories::BaseDirs::new().map(|b| b.data_dir().join("pixtween"))
}

/// True for a valid job id: `[A-Za-z0-9_-]{1,64}`.
pub fn valid_id(id: &str) -> bool {
    (1..=64).contains(&id.len())
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A fresh temporary name (starting with `.`) for use inside one folder.
pub fn temp_name(hint: &str) -> String {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    format!(".{hint}.{}.{n}.tmp", std::process::id())
}

/// Writes `bytes` to `path` atomically: the folder is opened without
/// following a symlink in its last name, then a temporary file in it
/// (created exclusively, so never through a planted symlink) is renamed
/// over the name, all through the folder's handle
/// ([`Folder::write_atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8], sync: bool) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    Folder::open(dir)
        .and_then(|f| f.write_atomic(name, bytes, sync))
        .map_err(|e| Error::output(path, e))
}

/// Writes pretty JSON atomically.
pub fn write_json(path: &Path, value: &serde_json::Value, sync: bool) -> Result<()> {
    let mut text =
        serde_json::to_vec_pretty(value).map_err(|e| Error::Internal(format!("json: {e}")))?;
    text.push(b'\n');
    write_atomic(path, &text, sync)
}

/// Milliseconds since the Unix epoch.
pub fn unix_ms(t: SystemTime) -> u64 {
    t.duration_since(UNIX_EPOCH)
        .unwrap_or(Duration::ZERO)
        .as_millis() as u64
}

/// RFC 3339 UTC timestamp with milliseconds, e.g. `2025-01-31T23:59:07.250Z`.
pub fn rfc3339(t: SystemTime) -> String {
    let ms = unix_ms(t);
    let secs = ms / 1000;
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{:03}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60,
        ms % 1000
    )
}

/// Days since 1970-01-01 → (year, month, day) in the proleptic Gregorian
/// calendar (H. Hinnant's `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

/// Names in a folder (non-UTF-8 names are skipped), sorted by modification
/// time then name: the arrival order of a scan.
pub fn list_by_age(dir: &Path) -> Vec<String> {
    let Ok(rd) = fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<(SystemTime, String)> = rd
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let t = e
                .metadata()
                .and_then(|m| m.modified())
                .unwrap_or(UNIX_EPOCH);
            Some((t, name))
        })
        .collect();
    v.sort();
    v.into_iter().map(|(_, n)| n).collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn ids() {
        assert!(valid_id("a"));
        assert!(valid_id("Job_01-x"));
        assert!(valid_id(&"x".repeat(64)));
        assert!(!valid_id(&"x".repeat(65)));
        for bad in ["", ".", "..", "a.b", "a/b", "a b", ".hidden", "é"] {
            assert!(!valid_id(bad), "{bad}");
        }
    }

    #[test]
    fn timestamps() {
        assert_eq!(rfc3339(UNIX_EPOCH), "1970-01-01T00:00:00.000Z");
        let t = UNIX_EPOCH + Duration::from_millis(951_782_400_123); // 2000-02-29
        assert_eq!(rfc3339(t), "2000-02-29T00:00:00.123Z");
        let t = UNIX_EPOCH + Duration::from_secs(1_735_689_599); // last second of 2024
        assert_eq!(rfc3339(t), "2024-12-31T23:59:59.000Z");
    }

    fn scratch(tag: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("pixtween-layout-{tag}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    #[cfg(unix)]
    #[test]
    fn a_fresh_root_and_its_folders_are_private() {
        use std::os::unix::fs::PermissionsExt;
        let dir = scratch("fresh");
        let layout = Layout::new(dir.join("parent/root"));
        layout.create().unwrap();
        for d in std::iter::once(layout.root.clone()).chain(layout.folders()) {
            let mode = fs::metadata(&d).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o700, "{}", d.display());
        }
        assert!(layout.writable_by_others().is_empty());
        // Created again: kept, still private.
        layout.create().unwrap();
        fs::set_permissions(layout.done(), fs::Permissions::from_mode(0o775)).unwrap();
        fs::set_permissions(&layout.root, fs::Permissions::from_mode(0o777)).unwrap();
        assert_eq!(
            layout.writable_by_others(),
            vec![(layout.root.clone(), 0o777), (layout.done(), 0o775)]
        );
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_unusable_folder_is_the_machines_fault() {
        let dir = scratch("unusable");
        fs::create_dir_all(&dir).unwrap();
        let file = dir.join("done");
        fs::write(&file, b"not a folder").unwrap();
        let e = check_real_dir(&file).unwrap_err();
        assert_eq!((e.kind().as_str(), e.retry()), ("io", false), "{e}");
        let e = Layout::new(dir.join("done/root")).create().unwrap_err();
        assert_eq!(e.kind().as_str(), "io", "{e}");
        let _ = fs::remove_dir_all(&dir);
    }
}
