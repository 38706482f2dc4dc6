//! `pixtween package-extension --out DIR`: writes `pixtween.aseprite-extension`.
//!
//! An Aseprite extension is a zip with `package.json` at its root (Aseprite's
//! plugin documentation); the user installs it by double-clicking it or with
//! Edit > Preferences > Extensions > Add Extension. The Lua files of `lua/` are
//! compiled into the binary, so an installed `pixtween` can write the
//! extension that matches its own version and job protocol.
//!
//! The zip is written by the `zip` crate with the "stored" method (no
//! compression: the files are a few kilobytes, and any reader, Aseprite's
//! included, takes stored entries), in the order of [`FILES`], every entry
//! dated 1980-01-01 00:00 (the earliest zip date) with fixed permissions,
//! so the archive is byte-for-byte reproducible.

use std::io::{Cursor, Write};
use std::path::{Path, PathBuf};

use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, DateTime, ZipWriter};

use crate::error::{Error, Result};

/// File name of the packaged extension.
pub const EXTENSION_FILE: &str = "pixtween.aseprite-extension";

/// The files of the extension: path inside the zip, contents.
pub const FILES: &[(&str, &[u8])] = &[
    ("package.json", include_bytes!("../../lua/package.json")),
    ("extension.lua", include_bytes!("../../lua/extension.lua")),
    ("batch.lua", include_bytes!("../../lua/batch.lua")),
    ("README.md", include_bytes!("../../lua/README.md")),
    (
        "pixtween/anchors.lua",
        include_bytes!("../../lua/pixtween/anchors.lua"),
    ),
    (
        "pixtween/glue.lua",
        include_bytes!("../../lua/pixtween/glue.lua"),
    ),
    (
        "pixtween/import.lua",
        include_bytes!("../../lua/pixtween/import.lua"),
    ),
    (
        "pixtween/job.lua",
        include_bytes!("../../lua/pixtween/job.lua"),
    ),
    (
        "pixtween/layers.lua",
        include_bytes!("../../lua/pixtween/layers.lua"),
    ),
    (
        "pixtween/load.lua",
        include_bytes!("../../lua/pixtween/load.lua"),
    ),
    (
        "pixtween/locks.lua",
        include_bytes!("../../lua/pixtween/locks.lua"),
    ),
    (
        "pixtween/params.lua",
        include_bytes!("../../lua/pixtween/params.lua"),
    ),
    (
        "pixtween/paths.lua",
        include_bytes!("../../lua/pixtween/paths.lua"),
    ),
    (
        "pixtween/progress.lua",
        include_bytes!("../../lua/pixtween/progress.lua"),
    ),
];

/// Arguments of `pixtween package-extension`.
#[derive(Debug, clap::Args)]
pub struct PackageArgs {
    /// Folder to write `pixtween.aseprite-extension` into (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Runs `pixtween package-extension`: prints the written file, exit code 0.
pub fn run(args: PackageArgs) -> Result<i32> {
    let path = package_extension(&args.out)?;
    outln!("{}", path.display());
    Ok(0)
}

/// Writes `out_dir/pixtween.aseprite-extension` and returns its path.
pub fn package_extension(out_dir: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(out_dir).map_err(|source| Error::Output {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let path = out_dir.join(EXTENSION_FILE);
    let bytes = stored_zip(FILES)?;
    // Write next to the target and rename, so the file appears complete or not at all.
    let tmp = out_dir.join(format!(".{EXTENSION_FILE}.tmp"));
    std::fs::write(&tmp, &bytes).map_err(|source| Error::Output {
        path: tmp.clone(),
        source,
    })?;
    std::fs::rename(&tmp, &path).map_err(|source| Error::Output {
        path: path.clone(),
        source,
    })?;
    Ok(path)
}

/// CRC-32 (IEEE 802.3) as zip requires (the `crc32fast` crate that `zip`
/// uses).
pub fn crc32(data: &[u8]) -> u32 {
    crc32fast::hash(data)
}

fn zip_error(e: impl std::fmt::Display) -> Error {
    Error::Internal(format!("extension zip: {e}"))
}

/// A zip archive of `files`, in this order, with the stored method, a fixed
/// 1980-01-01 date and mode 0644 on every entry: the same files give the
/// same bytes.
pub fn stored_zip(files: &[(&str, &[u8])]) -> Result<Vec<u8>> {
    let options = SimpleFileOptions::default()
        .compression_method(CompressionMethod::Stored)
        .last_modified_time(DateTime::default())
        .unix_permissions(0o644);
    let mut zip = ZipWriter::new(Cursor::new(Vec::new()));
    for (name, data) in files {
        zip.start_file(*name, options).map_err(zip_error)?;
        zip.write_all(data).map_err(zip_error)?;
    }
    Ok(zip.finish().map_err(zip_error)?.into_inner())
}
