//! Sprites on disk: safe PNG reading, atomic writing, GIF previews and
//! all-or-nothing output folders.
//!
//! * [`read_png`] checks the size in the PNG header (the IHDR chunk, which
//!   the PNG specification requires to come first) against [`Limits`]
//!   **before** any pixel buffer is allocated, so a "decompression bomb"
//!   (a tiny file claiming a huge image) is refused cheaply. Any PNG colour
//!   type (indexed, grey, 16-bit, RGB without alpha) becomes RGBA8; fully
//!   transparent pixels are normalized to [`TRANSPARENT`] since they carry
//!   no colour in pixel art.
//! * [`write_png_atomic`] / [`write_bytes_atomic`] write a hidden temporary
//!   file in the target's folder and rename it into place, so readers see
//!   the old file or the complete new one, never a half-written one. A
//!   failure to write (no space, quota, a disk error) is the machine's
//!   ([`Error::output`], kind `io`), unlike a missing or broken input.
//!   For tests, `PIXTWEEN_TEST_FAIL_WRITE=ERRNO@N` makes the N-th file this
//!   process writes here fail with OS error ERRNO halfway through (see
//!   [`write_bytes_atomic`]).
//! * [`encode_gif`] makes the looping, nearest-neighbour-scaled preview.
//! * [`StagedDir`] gives the same guarantee for a whole output folder.

use std::fs;
use std::io::{BufReader, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use image::codecs::gif::{GifEncoder, Repeat};
use image::codecs::png::{PngDecoder, PngEncoder};
use image::{Delay, DynamicImage, ExtendedColorType, Frame, ImageEncoder, RgbaImage};

use super::image::{Rgba, Sprite, TRANSPARENT};
use crate::error::{Error, Result};
use crate::protocol::Limits;
use crate::protocol::sealed::{Files, Folder};

/// The 8-byte signature every PNG file starts with.
pub const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];

/// Reads the width and height from a PNG's IHDR chunk (the first 33 bytes).
/// Errors are messages for [`Error::Image`].
fn png_header_size(head: &[u8]) -> std::result::Result<(u32, u32), String> {
    if head.len() < 8 || head[..8] != PNG_SIGNATURE {
        return Err("not a PNG file (the PNG signature is missing)".into());
    }
    if head.len() < 33 {
        return Err("truncated PNG: the file ends inside the header".into());
    }
    let be = |i: usize| u32::from_be_bytes([head[i], head[i + 1], head[i + 2], head[i + 3]]);
    if be(8) != 13 || &head[12..16] != b"IHDR" {
        return Err("corrupt PNG: the first chunk is not a 13-byte IHDR".into());
    }
    let (w, h) = (be(16), be(20));
    if w == 0 || h == 0 {
        return Err(format!("corrupt PNG: the header says {w}×{h} pixels"));
    }
    Ok((w, h))
}

/// True when a `width × height` image is within `limits`.
pub fn size_within(width: u32, height: u32, limits: &Limits) -> bool {
    width <= limits.max_side
        && height <= limits.max_side
        && u64::from(width) * u64::from(height) <= limits.max_pixels
}

/// Reads a PNG into an RGBA8 sprite, refusing images above `limits` before
/// decoding them ([`Error::TooLarge`]). A file that is not a PNG, or is
/// truncated or corrupt, is an [`Error::Image`] naming the file.
pub fn read_png(path: &Path, limits: &Limits) -> Result<Sprite> {
    read_png_in(Files::Ambient, path, limits)
}

/// [`read_png`] opening `path` through `files` (beneath a job folder's
/// handle for the daemon): the file is opened once and everything, the
/// header's size check included, is read from that handle.
pub fn read_png_in(files: Files<'_>, path: &Path, limits: &Limits) -> Result<Sprite> {
    let file = files.open(path).map_err(|e| e.into_error(path, None))?;
    read_png_file(file, path, limits)
}

/// [`read_png`] from an opened `file` (`path` names it in errors).
pub fn read_png_file(mut file: fs::File, path: &Path, limits: &Limits) -> Result<Sprite> {
    let mut head = Vec::with_capacity(33);
    Read::by_ref(&mut file)
        .take(33)
        .read_to_end(&mut head)
        .map_err(|e| Error::io(path, e))?;
    let (w, h) = png_header_size(&head).map_err(|m| Error::image(path, m))?;
    if !size_within(w, h, limits) {
        return Err(Error::too_large(
            path,
            None,
            format!(
                "the image is {w}×{h} pixels; at most {} per side and {} in total are accepted",
                limits.max_side, limits.max_pixels
            ),
        ));
    }
    file.seek(SeekFrom::Start(0))
        .map_err(|e| Error::io(path, e))?;

    // Defence in depth: the decoder re-checks the size itself.
    let mut image_limits = image::Limits::default();
    image_limits.max_image_width = Some(limits.max_side);
    image_limits.max_image_height = Some(limits.max_side);
    let decoder = PngDecoder::with_limits(BufReader::new(file), image_limits)
        .map_err(|e| Error::image(path, format!("cannot read PNG: {e}")))?;
    let image = DynamicImage::from_decoder(decoder)
        .map_err(|e| Error::image(path, format!("cannot decode PNG: {e}")))?;
    let rgba = image.into_rgba8();
    let (w, h) = rgba.dimensions();
    let pixels: Vec<Rgba> = rgba
        .pixels()
        .map(|p| if p.0[3] == 0 { TRANSPARENT } else { p.0 })
        .collect();
    Sprite::from_pixels(w, h, pixels)
        .ok_or_else(|| Error::Internal(format!("{}: decoded pixel count mismatch", path.display())))
}

/// The sprite as PNG bytes (RGBA8).
pub fn encode_png(sprite: &Sprite) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    PngEncoder::new(&mut out)
        .write_image(
            sprite.pixels().as_flattened(),
            sprite.width(),
            sprite.height(),
            ExtendedColorType::Rgba8,
        )
        .map_err(|e| Error::Internal(format!("PNG encoding failed: {e}")))?;
    Ok(out)
}

/// Writes the sprite as a PNG at `path`, atomically (see
/// [`write_bytes_atomic`]).
pub fn write_png_atomic(path: &Path, sprite: &Sprite) -> Result<()> {
    write_bytes_atomic(path, &encode_png(sprite)?)
}

/// Distinguishes temporary names made by this process.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// The environment variable of the write fault seam: `ERRNO@N`.
pub const FAIL_WRITE_ENV: &str = "PIXTWEEN_TEST_FAIL_WRITE";

/// The environment variable of the slow-write seam: milliseconds to wait
/// before every file written through [`write_bytes_in`] (a slow disk), so
/// that tests can hold a job running while they kill its daemon, whatever
/// the speed of the machine.
pub const SLOW_WRITE_ENV: &str = "PIXTWEEN_TEST_SLOW_WRITE_MS";

/// The slow-write seam's delay (read once per process; unset or malformed:
/// none).
fn write_delay() -> Option<std::time::Duration> {
    static DELAY: std::sync::OnceLock<Option<std::time::Duration>> = std::sync::OnceLock::new();
    *DELAY.get_or_init(|| {
        let ms: u64 = std::env::var(SLOW_WRITE_ENV).ok()?.trim().parse().ok()?;
        Some(std::time::Duration::from_millis(ms.min(10_000)))
    })
}

/// Files written through [`write_bytes_atomic`] by this process so far.
static WRITES: AtomicU64 = AtomicU64::new(0);

/// The fault seam: `Some((errno, n))` from [`FAIL_WRITE_ENV`] (read once per
/// process; an unset or malformed value means no fault).
fn write_fault() -> Option<(i32, u64)> {
    static FAULT: std::sync::OnceLock<Option<(i32, u64)>> = std::sync::OnceLock::new();
    *FAULT.get_or_init(|| {
        let v = std::env::var(FAIL_WRITE_ENV).ok()?;
        let (errno, n) = v.trim().split_once('@')?;
        Some((errno.parse().ok()?, n.parse().ok()?))
    })
}

/// Writes `bytes` to `path` atomically: a hidden temporary file in the
/// same folder is written, flushed to disk and renamed over `path`. On
/// failure the temporary file is removed and `path` is untouched; the
/// error is [`Error::output`] (the machine's fault, kind `io`). The folder
/// is opened once and the file written through its handle
/// ([`write_bytes_in`]).
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let name = path.file_name().and_then(|n| n.to_str()).ok_or_else(|| {
        Error::output(
            path,
            std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "the path has no UTF-8 file name",
            ),
        )
    })?;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let folder = Folder::open(dir).map_err(|e| Error::output(dir, e))?;
    write_bytes_in(&folder, name, bytes)
}

/// Writes `bytes` as the file `name` in the open folder `dir`, atomically
/// (a hidden temporary file made with `O_EXCL | O_NOFOLLOW`, flushed,
/// renamed over `name` within the folder's handle).
///
/// Fault seam for tests (no effect unless set): with
/// `PIXTWEEN_TEST_FAIL_WRITE=ERRNO@N` in the environment, the N-th call
/// (1-based) in this process writes half its bytes and then fails with the
/// raw OS error ERRNO (e.g. `28@3`: no space on the third file), exactly as
/// a full disk would; every other call is untouched. With
/// `PIXTWEEN_TEST_SLOW_WRITE_MS=N` every call first waits N ms.
pub fn write_bytes_in(dir: &Folder, name: &str, bytes: &[u8]) -> Result<()> {
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let temp = format!(".{name}.tmp-{}-{n}", std::process::id());
    let nth = WRITES.fetch_add(1, Ordering::Relaxed) + 1;
    if let Some(delay) = write_delay() {
        std::thread::sleep(delay);
    }
    let fault = write_fault()
        .filter(|&(_, n)| n == nth)
        .map(|(errno, _)| errno);
    let written = (|| {
        let mut f = dir.create_new(&temp)?;
        if let Some(errno) = fault {
            f.write_all(&bytes[..bytes.len() / 2])?;
            return Err(std::io::Error::from_raw_os_error(errno));
        }
        f.write_all(bytes)?;
        f.sync_all()
    })();
    if let Err(e) = written {
        let _ = dir.remove_file(&temp);
        return Err(Error::output(&dir.path().join(&temp), e));
    }
    dir.rename_to(&temp, dir, name, true).map_err(|e| {
        let _ = dir.remove_file(&temp);
        Error::output(&dir.path().join(name), e)
    })
}

/// Encodes frames as an animated GIF that loops forever, each frame shown
/// for `delay_ms` (GIF stores hundredths of a second), scaled up `scale`
/// times by nearest neighbour (0 counts as 1). Transparent pixels stay
/// transparent; each frame replaces the previous one. All frames must have
/// the same size, and the scaled size must fit GIF's 65535-pixel limit.
pub fn encode_gif(frames: &[Sprite], scale: u32, delay_ms: u32) -> Result<Vec<u8>> {
    let scale = scale.max(1);
    let first = frames
        .first()
        .ok_or_else(|| Error::Internal("encode_gif: no frames".into()))?;
    let (w, h) = (first.width(), first.height());
    if frames.iter().any(|f| (f.width(), f.height()) != (w, h)) {
        return Err(Error::Internal("encode_gif: frames differ in size".into()));
    }
    let (sw, sh) = (
        u64::from(w) * u64::from(scale),
        u64::from(h) * u64::from(scale),
    );
    if w == 0 || h == 0 || sw > 65_535 || sh > 65_535 {
        return Err(Error::Internal(format!(
            "encode_gif: {w}×{h} scaled {scale}× does not fit a GIF (1..=65535 per side)"
        )));
    }
    let mut out = Vec::new();
    {
        let mut encoder = GifEncoder::new_with_speed(&mut out, 10);
        encoder.set_repeat(Repeat::Infinite).map_err(gif_err)?;
        for sprite in frames {
            let scaled = sprite.scaled(scale);
            let buffer = RgbaImage::from_raw(
                scaled.width(),
                scaled.height(),
                scaled.pixels().as_flattened().to_vec(),
            )
            .ok_or_else(|| Error::Internal("encode_gif: buffer size mismatch".into()))?;
            let frame = Frame::from_parts(buffer, 0, 0, Delay::from_numer_denom_ms(delay_ms, 1));
            encoder.encode_frame(frame).map_err(gif_err)?;
        }
    }
    Ok(out)
}

fn gif_err(e: image::ImageError) -> Error {
    Error::Internal(format!("GIF encoding failed: {e}"))
}

/// An output folder that appears complete or not at all.
///
/// [`StagedDir::new`] creates a hidden temporary sibling
/// `.<name>.tmp-<pid>-<n>` of the final folder; write everything into
/// [`StagedDir::folder`] (its handle; [`StagedDir::path`] names it), then
/// [`StagedDir::commit`] renames it to the final name within the parent's
/// handle. Dropping it uncommitted (an error, a cancel) removes the
/// temporary folder (nothing followed). An existing final folder is never
/// replaced.
#[derive(Debug)]
pub struct StagedDir {
    parent: Folder,
    folder: Folder,
    temp: String,
    name: String,
    temp_path: PathBuf,
    final_dir: PathBuf,
    committed: bool,
}

fn already_exists(dir: &Path) -> Error {
    Error::io(
        dir,
        std::io::Error::new(
            std::io::ErrorKind::AlreadyExists,
            "the output folder already exists; pixtween does not overwrite it (choose a new name or remove it)",
        ),
    )
}

impl StagedDir {
    /// Starts staging `final_dir`, which must not exist. Its parent folder
    /// is created if missing (a folder the user named on the command line).
    pub fn new(final_dir: &Path) -> Result<StagedDir> {
        if fs::symlink_metadata(final_dir).is_ok() {
            return Err(already_exists(final_dir));
        }
        let parent = final_dir
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        fs::create_dir_all(parent).map_err(|e| Error::output(parent, e))?;
        let name = final_dir
            .file_name()
            .and_then(|n| n.to_str())
            .ok_or_else(|| {
                Error::output(
                    final_dir,
                    std::io::Error::new(
                        std::io::ErrorKind::InvalidInput,
                        "the output folder needs a UTF-8 name",
                    ),
                )
            })?;
        let folder = Folder::open(parent).map_err(|e| Error::output(parent, e))?;
        StagedDir::new_in(folder, name)
    }

    /// Starts staging the folder `name` inside the open folder `parent`
    /// (nothing is created above it: the daemon stages inside a job folder
    /// it holds, and a job folder removed meanwhile is not made again).
    pub fn new_in(parent: Folder, name: &str) -> Result<StagedDir> {
        let final_dir = parent.path().join(name);
        if parent.exists(name) {
            return Err(already_exists(&final_dir));
        }
        let mut last_err = None;
        for _ in 0..16 {
            let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
            let temp = format!(".{name}.tmp-{}-{n}", std::process::id());
            let temp_path = parent.path().join(&temp);
            match parent.create_dir(&temp, 0o777) {
                Ok(()) => {
                    let folder = parent
                        .open_dir(Path::new(&temp))
                        .map_err(|e| e.into_output_error(&temp_path))?;
                    return Ok(StagedDir {
                        parent,
                        folder,
                        temp,
                        name: name.to_string(),
                        temp_path,
                        final_dir,
                        committed: false,
                    });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    last_err = Some((temp_path, e))
                }
                Err(e) => return Err(Error::output(&temp_path, e)),
            }
        }
        let (temp, e) =
            last_err.unwrap_or_else(|| (final_dir.clone(), std::io::Error::other("no name")));
        Err(Error::output(&temp, e))
    }

    /// The temporary folder's path (for messages and path-based readers).
    pub fn path(&self) -> &Path {
        &self.temp_path
    }

    /// The temporary folder's handle: write through it.
    pub fn folder(&self) -> &Folder {
        &self.folder
    }

    /// The folder that [`StagedDir::commit`] will create.
    pub fn final_path(&self) -> &Path {
        &self.final_dir
    }

    /// Renames the temporary folder to the final name. Fails (and cleans up)
    /// if the final folder appeared in the meantime.
    pub fn commit(mut self) -> Result<PathBuf> {
        // A plain rename onto an existing *empty* folder would succeed on
        // Unix; `rename_to` without replace refuses it.
        self.parent
            .rename_to(&self.temp, &self.parent, &self.name, false)
            .map_err(|e| match e.kind() {
                std::io::ErrorKind::AlreadyExists | std::io::ErrorKind::DirectoryNotEmpty => {
                    already_exists(&self.final_dir)
                }
                _ => Error::output(&self.final_dir, e),
            })?;
        self.committed = true;
        Ok(self.final_dir.clone())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = self.parent.remove_tree(&self.temp);
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn header_parsing() {
        assert!(
            png_header_size(b"GIF89a")
                .unwrap_err()
                .contains("not a PNG")
        );
        assert!(
            png_header_size(&PNG_SIGNATURE)
                .unwrap_err()
                .contains("truncated")
        );
        let mut head = PNG_SIGNATURE.to_vec();
        head.extend_from_slice(&13u32.to_be_bytes());
        head.extend_from_slice(b"IHDR");
        head.extend_from_slice(&7u32.to_be_bytes());
        head.extend_from_slice(&9u32.to_be_bytes());
        head.extend_from_slice(&[8, 6, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(png_header_size(&head), Ok((7, 9)));
        head[12] = b'X';
        assert!(png_header_size(&head).unwrap_err().contains("IHDR"));
    }

    #[test]
    fn limits_check() {
        let l = Limits::default();
        assert!(size_within(4096, 4096, &l));
        assert!(!size_within(4097, 1, &l));
        let tight = Limits {
            max_pixels: 100,
            ..l
        };
        assert!(!size_within(11, 10, &tight));
        assert!(size_within(10, 10, &tight));
    }
}
