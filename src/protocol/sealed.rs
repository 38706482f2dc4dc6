//! Sealed folders: every file of a job is opened through a handle on its
//! folder, never by path again.
//!
//! A daemon serving a shared job folder cannot trust a name inside a job:
//! a client can swap `s.png` for a symlink to a file outside the job at
//! any moment, so "check the path, then open it by name" (a
//! time-of-check-to-time-of-use race, CWE-367) lets the outside file
//! through. A [`Folder`] is an open file descriptor on a directory; names
//! are opened *relative to it* with `openat2(2)` and the resolve flags
//! `RESOLVE_BENEATH | RESOLVE_NO_SYMLINKS` (Linux ≥ 5.6): the kernel refuses
//! an absolute name, a `..` leaving the folder and any symlink on the way,
//! all in the one call that opens the file, so nothing can change between
//! the check and the use. Where `openat2` is missing or filtered (an old
//! kernel, a seccomp profile: `ENOSYS`, `EPERM`) the same rule is kept by
//! walking the name one component at a time with `openat(…, O_NOFOLLOW)`
//! from the folder's handle (`..` steps back to the handle it came from,
//! never above the folder). The opened file is then checked on its handle
//! (`fstat`): a regular file with one name only ([`Folder::open_own`]; a
//! hard link could be a second name of a file outside, which no name check
//! can tell apart). Limits on sizes are checked by the readers on the same
//! handle.
//!
//! Writes go the same way: [`Folder::create_new`] makes a file with
//! `O_CREAT | O_EXCL | O_NOFOLLOW` (never through a planted symlink),
//! [`Folder::rename_to`] is `renameat(2)` between two handles (with
//! `RENAME_NOREPLACE` where the file system has it), and
//! [`Folder::remove_tree`] removes a folder the daemon made without
//! following anything. [`Files`] is how the pipeline opens the files a
//! request names: by plain path for a request a user runs from the command
//! line ([`Files::Ambient`]: their own files, anywhere they like), beneath a
//! job folder's handle for the daemon ([`Files::Sealed`]).

use std::ffi::OsStr;
use std::fs::File;
use std::io;
use std::os::fd::{AsFd, OwnedFd};
use std::path::{Component, Path, PathBuf};

use rustix::fs::{AtFlags, FileType, Mode, OFlags, RenameFlags, ResolveFlags};
use rustix::io::Errno;

use crate::error::Error;

/// Why a name could not be opened beneath a folder.
#[derive(Debug)]
pub enum OpenError {
    /// The name leads out of the folder, is or passes a symlink, is a hard
    /// link, or is not a regular file: a refusal of the request, with the
    /// reason.
    Refused(String),
    /// The OS could not open it (missing, permission, disk error).
    Io(io::Error),
}

impl OpenError {
    /// As a pixtween error about the file `path` a request names (at
    /// `field`, when known): a refusal is the request's fault
    /// (`bad_request`), an OS error [`Error::io`] (the request's, unless
    /// the machine failed).
    pub fn into_error(self, path: &Path, field: Option<&str>) -> Error {
        match self {
            OpenError::Refused(m) => Error::request(path, field.map(str::to_string), m),
            OpenError::Io(e) => Error::io(path, e),
        }
    }

    /// As a failure of a folder the daemon made itself (the machine's
    /// fault, [`Error::output`]).
    pub fn into_output_error(self, path: &Path) -> Error {
        match self {
            OpenError::Refused(m) => Error::output(path, io::Error::other(m)),
            OpenError::Io(e) => Error::output(path, e),
        }
    }
}

impl std::fmt::Display for OpenError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OpenError::Refused(m) => f.write_str(m),
            OpenError::Io(e) => write!(f, "{e}"),
        }
    }
}

/// An open directory: names are resolved beneath it (see the module doc).
/// `path` is where it was opened, for messages only.
#[derive(Debug)]
pub struct Folder {
    fd: OwnedFd,
    path: PathBuf,
}

const READ: OFlags = OFlags::RDONLY.union(OFlags::CLOEXEC).union(OFlags::NOCTTY);
const DIR: OFlags = OFlags::RDONLY
    .union(OFlags::DIRECTORY)
    .union(OFlags::CLOEXEC);

fn errno_io(e: Errno) -> io::Error {
    io::Error::from_raw_os_error(e.raw_os_error())
}

/// Is `openat2` usable here? Decided by the first call (a kernel without
/// it, or a sandbox filtering it, answers `ENOSYS` / `EPERM`).
static NO_OPENAT2: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

impl Folder {
    /// Opens the folder at `path` (the last component is not followed if
    /// it is a symlink).
    pub fn open(path: &Path) -> io::Result<Folder> {
        let fd = rustix::fs::open(path, DIR | OFlags::NOFOLLOW, Mode::empty()).map_err(|e| {
            if e == Errno::LOOP || e == Errno::NOTDIR {
                io::Error::new(
                    io::ErrorKind::NotADirectory,
                    "is not a folder (or is a symlink, which is never followed)",
                )
            } else {
                errno_io(e)
            }
        })?;
        Ok(Folder {
            fd,
            path: path.to_path_buf(),
        })
    }

    /// Where this folder was opened (for messages).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Another handle on the same folder.
    pub fn try_clone(&self) -> io::Result<Folder> {
        Ok(Folder {
            fd: self.fd.try_clone()?,
            path: self.path.clone(),
        })
    }

    /// Opens `rel` beneath this folder with `flags`; see the module doc.
    fn open_beneath(&self, rel: &Path, flags: OFlags) -> Result<OwnedFd, OpenError> {
        let refused = |why: &str| OpenError::Refused(format!("`{}` {why}", rel.display()));
        if rel.as_os_str().is_empty() {
            return Err(OpenError::Refused("empty file name".into()));
        }
        if rel.is_absolute() {
            return Err(refused(
                "is an absolute path; name a file inside the job folder",
            ));
        }
        if !NO_OPENAT2.load(std::sync::atomic::Ordering::Relaxed) {
            for _ in 0..8 {
                match rustix::fs::openat2(
                    &self.fd,
                    rel,
                    flags | OFlags::NOFOLLOW,
                    Mode::empty(),
                    ResolveFlags::BENEATH | ResolveFlags::NO_SYMLINKS | ResolveFlags::NO_MAGICLINKS,
                ) {
                    Ok(fd) => return Ok(fd),
                    // A rename raced a `..` lookup: the kernel asks to retry.
                    Err(Errno::AGAIN) => continue,
                    Err(Errno::XDEV) => return Err(refused("leads outside the job folder")),
                    Err(Errno::LOOP) => {
                        return Err(refused(
                            "is or passes through a symlink; the daemon never follows a symlink in a job (copy the file in instead)",
                        ));
                    }
                    Err(Errno::NOSYS) | Err(Errno::PERM) | Err(Errno::TOOBIG) => {
                        NO_OPENAT2.store(true, std::sync::atomic::Ordering::Relaxed);
                        break;
                    }
                    Err(e) => return Err(OpenError::Io(errno_io(e))),
                }
            }
            if !NO_OPENAT2.load(std::sync::atomic::Ordering::Relaxed) {
                return Err(OpenError::Io(errno_io(Errno::AGAIN)));
            }
        }
        self.walk(rel, flags)
    }

    /// The `openat2`-less way: one component at a time from this folder's
    /// handle, each opened with `O_NOFOLLOW`.
    fn walk(&self, rel: &Path, flags: OFlags) -> Result<OwnedFd, OpenError> {
        let refused = |why: &str| OpenError::Refused(format!("`{}` {why}", rel.display()));
        let symlink = || {
            refused(
                "is or passes through a symlink; the daemon never follows a symlink in a job (copy the file in instead)",
            )
        };
        let parts: Vec<Component<'_>> = rel
            .components()
            .filter(|c| !matches!(c, Component::CurDir))
            .collect();
        // Handles of the folders walked into; empty = this folder.
        let mut stack: Vec<OwnedFd> = Vec::new();
        for (i, part) in parts.iter().enumerate() {
            let last = i + 1 == parts.len();
            let name: &OsStr = match part {
                Component::Normal(n) => n,
                Component::ParentDir => {
                    if stack.pop().is_none() {
                        return Err(refused("leads outside the job folder"));
                    }
                    if last {
                        return Err(refused("is not a file"));
                    }
                    continue;
                }
                _ => {
                    return Err(refused(
                        "is an absolute path; name a file inside the job folder",
                    ));
                }
            };
            let at = stack.last().map_or(self.fd.as_fd(), |f| f.as_fd());
            let open_flags = if last { flags } else { DIR } | OFlags::NOFOLLOW;
            match rustix::fs::openat(at, name, open_flags, Mode::empty()) {
                Ok(fd) => {
                    if last {
                        return Ok(fd);
                    }
                    stack.push(fd);
                }
                Err(e) => {
                    let is_link = rustix::fs::statat(at, name, AtFlags::SYMLINK_NOFOLLOW)
                        .is_ok_and(|s| FileType::from_raw_mode(s.st_mode) == FileType::Symlink);
                    if e == Errno::LOOP || is_link {
                        return Err(symlink());
                    }
                    return Err(OpenError::Io(errno_io(e)));
                }
            }
        }
        Err(refused("is not a file"))
    }

    /// Opens the file `rel` beneath this folder for reading.
    pub fn open_file(&self, rel: &Path) -> Result<File, OpenError> {
        self.open_beneath(rel, READ).map(File::from)
    }

    /// [`Folder::open_file`], and the file must be the job's own: a regular
    /// file (not a folder, device or FIFO) with one name only (a hard link
    /// may be a second name of a file outside). Checked on the handle.
    pub fn open_own(&self, rel: &Path) -> Result<File, OpenError> {
        // O_NONBLOCK: opening a FIFO must not hang; it is refused below.
        Self::own(rel, self.open_beneath(rel, READ | OFlags::NONBLOCK)?)
    }

    /// The checks of [`Folder::open_own`] on an opened `fd`.
    fn own(rel: &Path, fd: OwnedFd) -> Result<File, OpenError> {
        let st = rustix::fs::fstat(&fd).map_err(|e| OpenError::Io(errno_io(e)))?;
        if FileType::from_raw_mode(st.st_mode) != FileType::RegularFile {
            return Err(OpenError::Refused(format!(
                "`{}` is not a file",
                rel.display()
            )));
        }
        if st.st_nlink > 1 {
            return Err(OpenError::Refused(format!(
                "`{}` is a hard link (the file has {} names); a job's files must be its own: copy it instead of linking it",
                rel.display(),
                st.st_nlink
            )));
        }
        // Back to blocking reads.
        rustix::fs::fcntl_setfl(&fd, OFlags::empty()).map_err(|e| OpenError::Io(errno_io(e)))?;
        Ok(File::from(fd))
    }

    /// Opens the folder `rel` beneath this one.
    pub fn open_dir(&self, rel: &Path) -> Result<Folder, OpenError> {
        let fd = self.open_beneath(rel, DIR)?;
        Ok(Folder {
            fd,
            path: self.path.join(rel),
        })
    }

    /// One plain name (no `/`, not `.` or `..`), or an error.
    fn one_name(name: &str) -> io::Result<&str> {
        if name.is_empty() || name == "." || name == ".." || name.contains('/') {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("`{name}` is not a plain file name"),
            ));
        }
        Ok(name)
    }

    /// Creates the folder `name` here with `mode` (less the umask).
    pub fn create_dir(&self, name: &str, mode: u32) -> io::Result<()> {
        rustix::fs::mkdirat(&self.fd, Self::one_name(name)?, Mode::from_raw_mode(mode))
            .map_err(errno_io)
    }

    /// Creates the new file `name` here for writing (`O_EXCL`: never an
    /// existing file, never through a symlink).
    pub fn create_new(&self, name: &str) -> io::Result<File> {
        let flags =
            OFlags::WRONLY | OFlags::CREATE | OFlags::EXCL | OFlags::NOFOLLOW | OFlags::CLOEXEC;
        rustix::fs::openat(
            &self.fd,
            Self::one_name(name)?,
            flags,
            Mode::from_raw_mode(0o666),
        )
        .map(File::from)
        .map_err(errno_io)
    }

    /// Renames `from` (here) to `to` in `dest`, replacing an existing file
    /// `to` only when `replace`. Without `replace`, `RENAME_NOREPLACE` is
    /// used where the file system has it (else a check, then the rename).
    pub fn rename_to(&self, from: &str, dest: &Folder, to: &str, replace: bool) -> io::Result<()> {
        let (from, to) = (Self::one_name(from)?, Self::one_name(to)?);
        if replace {
            return rustix::fs::renameat(&self.fd, from, &dest.fd, to).map_err(errno_io);
        }
        match rustix::fs::renameat_with(&self.fd, from, &dest.fd, to, RenameFlags::NOREPLACE) {
            Ok(()) => Ok(()),
            Err(Errno::INVAL) | Err(Errno::NOSYS) => {
                if dest.exists(to) {
                    return Err(errno_io(Errno::EXIST));
                }
                rustix::fs::renameat(&self.fd, from, &dest.fd, to).map_err(errno_io)
            }
            Err(e) => Err(errno_io(e)),
        }
    }

    /// Writes `bytes` as the file `name` here atomically: a hidden
    /// temporary file (`O_EXCL`, never through a symlink) renamed over
    /// `name` within this handle; flushed to disk first when `sync`.
    pub fn write_atomic(&self, name: &str, bytes: &[u8], sync: bool) -> io::Result<()> {
        use std::io::Write;
        use std::sync::atomic::{AtomicU64, Ordering};
        static N: AtomicU64 = AtomicU64::new(0);
        let temp = format!(
            ".{}.{}.{}.tmp",
            Self::one_name(name)?,
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        );
        let res = (|| {
            let mut f = self.create_new(&temp)?;
            f.write_all(bytes)?;
            if sync {
                f.sync_all()?;
            }
            drop(f);
            self.rename_to(&temp, self, name, true)
        })();
        if res.is_err() {
            let _ = self.remove_file(&temp);
        }
        res
    }

    /// Does `name` exist here (as anything; nothing is followed)?
    pub fn exists(&self, name: &str) -> bool {
        Self::one_name(name).is_ok()
            && rustix::fs::statat(&self.fd, name, AtFlags::SYMLINK_NOFOLLOW).is_ok()
    }

    /// Whether `name` here is a folder (nothing followed), and its size.
    pub fn entry(&self, name: &str) -> io::Result<(bool, u64)> {
        let st = rustix::fs::statat(&self.fd, Self::one_name(name)?, AtFlags::SYMLINK_NOFOLLOW)
            .map_err(errno_io)?;
        Ok((
            FileType::from_raw_mode(st.st_mode) == FileType::Directory,
            u64::try_from(st.st_size).unwrap_or(0),
        ))
    }

    /// Removes the file (or symlink) `name` here.
    pub fn remove_file(&self, name: &str) -> io::Result<()> {
        rustix::fs::unlinkat(&self.fd, Self::one_name(name)?, AtFlags::empty()).map_err(errno_io)
    }

    /// The names in this folder (without `.` and `..`; non-UTF-8 names are
    /// skipped), sorted.
    pub fn names(&self) -> io::Result<Vec<String>> {
        let fd = rustix::fs::openat(&self.fd, ".", DIR, Mode::empty()).map_err(errno_io)?;
        let mut dir = rustix::fs::Dir::read_from(&fd).map_err(errno_io)?;
        let mut out = Vec::new();
        while let Some(entry) = dir.read() {
            let entry = entry.map_err(errno_io)?;
            let name = entry.file_name().to_bytes();
            if name == b"." || name == b".." {
                continue;
            }
            if let Ok(s) = std::str::from_utf8(name) {
                out.push(s.to_string());
            }
        }
        out.sort();
        Ok(out)
    }

    /// Removes `name` here and, if it is a folder, everything in it,
    /// without following any symlink (a symlink is removed as itself).
    /// A missing `name` is not an error.
    pub fn remove_tree(&self, name: &str) -> io::Result<()> {
        let name = Self::one_name(name)?;
        let st = match rustix::fs::statat(&self.fd, name, AtFlags::SYMLINK_NOFOLLOW) {
            Ok(st) => st,
            Err(Errno::NOENT) => return Ok(()),
            Err(e) => return Err(errno_io(e)),
        };
        if FileType::from_raw_mode(st.st_mode) != FileType::Directory {
            return rustix::fs::unlinkat(&self.fd, name, AtFlags::empty()).map_err(errno_io);
        }
        let sub = rustix::fs::openat(&self.fd, name, DIR | OFlags::NOFOLLOW, Mode::empty())
            .map_err(errno_io)?;
        let sub = Folder {
            fd: sub,
            path: self.path.join(name),
        };
        for n in sub.names()? {
            sub.remove_tree(&n)?;
        }
        match rustix::fs::unlinkat(&self.fd, name, AtFlags::REMOVEDIR) {
            Ok(()) | Err(Errno::NOENT) => Ok(()),
            Err(e) => Err(errno_io(e)),
        }
    }

    /// Is `other` a handle on the same folder (device and inode)?
    pub fn same_as(&self, other: &Folder) -> bool {
        match (rustix::fs::fstat(&self.fd), rustix::fs::fstat(&other.fd)) {
            (Ok(a), Ok(b)) => (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino),
            _ => false,
        }
    }

    /// Flushes this folder's entries to disk (after renames into it).
    pub fn sync(&self) -> io::Result<()> {
        rustix::fs::fsync(&self.fd).map_err(errno_io)
    }
}

/// Where the files a request names are opened: the pipeline's one door
/// to its inputs (see the module doc).
#[derive(Clone, Copy, Debug)]
pub enum Files<'a> {
    /// By path, as the user named them (the command line).
    Ambient,
    /// Beneath a job folder's handle; paths must lie under the folder's
    /// [`Folder::path`] (the request parser joins the request's folder with
    /// each name, so a job's names arrive as `<folder>/<name>`).
    Sealed(&'a Folder),
}

impl Files<'_> {
    /// Opens `path` for reading. For [`Files::Sealed`] the part after the
    /// folder's path is opened with [`Folder::open_own`]; a path not under
    /// the folder (an absolute name in the request) is refused.
    pub fn open(&self, path: &Path) -> Result<File, OpenError> {
        match self {
            Files::Ambient => File::open(path).map_err(OpenError::Io),
            Files::Sealed(folder) => match path.strip_prefix(folder.path()) {
                Ok(rel) => folder.open_own(rel),
                Err(_) => Err(OpenError::Refused(format!(
                    "`{}` is outside the job folder; name a file inside it",
                    path.display()
                ))),
            },
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use std::io::{Read, Write};

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("pixtween-sealed-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("job/sub")).unwrap();
        std::fs::write(d.join("job/a.png"), b"inside").unwrap();
        std::fs::write(d.join("job/sub/b.png"), b"sub").unwrap();
        std::fs::write(d.join("outside.png"), b"outside").unwrap();
        std::os::unix::fs::symlink(d.join("outside.png"), d.join("job/out.png")).unwrap();
        std::os::unix::fs::symlink("a.png", d.join("job/inner.png")).unwrap();
        std::os::unix::fs::symlink(&d, d.join("job/up")).unwrap();
        std::fs::hard_link(d.join("outside.png"), d.join("job/hard.png")).unwrap();
        d
    }

    fn read(f: Result<File, OpenError>) -> Result<String, String> {
        let mut s = String::new();
        f.map_err(|e| match e {
            OpenError::Refused(m) => format!("refused: {m}"),
            OpenError::Io(e) => format!("io: {:?}", e.kind()),
        })?
        .read_to_string(&mut s)
        .unwrap();
        Ok(s)
    }

    fn check_rules(tag: &str, walk: bool) {
        let d = scratch(tag);
        let f = Folder::open(&d.join("job")).unwrap();
        let open = |p: &str| {
            let p = Path::new(p);
            read(if walk {
                f.walk(p, READ | OFlags::NONBLOCK)
                    .and_then(|fd| Folder::own(p, fd))
            } else {
                f.open_own(p)
            })
        };
        assert_eq!(open("a.png").unwrap(), "inside");
        assert_eq!(open("./sub/b.png").unwrap(), "sub");
        assert_eq!(open("sub/../a.png").unwrap(), "inside");
        for bad in [
            "../outside.png",
            "sub/../../outside.png",
            "out.png",
            "inner.png",
            "up/outside.png",
        ] {
            let e = open(bad).unwrap_err();
            assert!(e.starts_with("refused"), "{bad}: {e}");
        }
        let abs = d.join("outside.png");
        assert!(
            open(abs.to_str().unwrap())
                .unwrap_err()
                .contains("absolute")
        );
        assert!(open("hard.png").unwrap_err().contains("hard link"));
        assert!(open("sub").unwrap_err().contains("not a file"));
        assert_eq!(open("missing.png").unwrap_err(), "io: NotFound");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn names_stay_inside_with_openat2() {
        check_rules("openat2", false);
    }

    #[test]
    fn names_stay_inside_without_openat2() {
        check_rules("walk", true);
    }

    #[test]
    fn writes_go_through_the_handle() {
        let d = scratch("write");
        let f = Folder::open(&d.join("job")).unwrap();
        // A planted symlink is never written through.
        assert!(f.create_new("out.png").is_err());
        f.create_new("new.txt").unwrap().write_all(b"x").unwrap();
        assert!(f.create_new("new.txt").is_err(), "O_EXCL");
        f.create_dir("made", 0o700).unwrap();
        let made = f.open_dir(Path::new("made")).unwrap();
        f.rename_to("new.txt", &made, "moved.txt", false).unwrap();
        assert_eq!(std::fs::read(d.join("job/made/moved.txt")).unwrap(), b"x");
        std::fs::write(d.join("job/other.txt"), b"y").unwrap();
        assert!(f.rename_to("other.txt", &made, "moved.txt", false).is_err());
        assert_eq!(made.names().unwrap(), vec!["moved.txt"]);
        // remove_tree removes a symlink as itself, never what it points to.
        std::os::unix::fs::symlink(&d, d.join("job/made/escape")).unwrap();
        f.remove_tree("made").unwrap();
        assert!(!f.exists("made"));
        assert_eq!(std::fs::read(d.join("outside.png")).unwrap(), b"outside");
        // A symlinked folder is not opened as a folder.
        assert!(Folder::open(&d.join("job/up")).is_err());
        let _ = std::fs::remove_dir_all(&d);
    }
}
