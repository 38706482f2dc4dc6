//! `pixtween package-extension --out DIR`: writes `pixtween.aseprite-extension`.
//!
//! An Aseprite extension is a zip with `package.json` at its root (Aseprite's
//! plugin documentation); the user installs it by double-clicking it or with
//! Edit > Preferences > Extensions > Add Extension. The Lua files of `lua/` are
//! compiled into the binary, so an installed `pixtween` can write the
//! extension that matches its own version and job protocol.
//!
//! The zip is written by hand with the "stored" method (no compression): the
//! files are a few kilobytes, so deflate would save nothing worth a dependency,
//! and a fixed timestamp makes the archive byte-for-byte reproducible.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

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

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320) as zip requires.
pub fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            let mask = (crc & 1).wrapping_neg();
            crc = (crc >> 1) ^ (0xEDB8_8320 & mask);
        }
    }
    !crc
}

fn too_large(what: &str) -> Error {
    Error::Internal(format!("extension zip: {what} does not fit a plain zip"))
}

/// A zip archive of `files` with the stored method and a fixed 1980-01-01 date.
pub fn stored_zip(files: &[(&str, &[u8])]) -> Result<Vec<u8>> {
    const DOS_TIME: u16 = 0;
    const DOS_DATE: u16 = (1 << 5) | 1; // 1980-01-01
    let mut out = Vec::new();
    let mut central = Vec::new();
    for (name, data) in files {
        let offset = u32::try_from(out.len()).map_err(|_| too_large("offset"))?;
        let size = u32::try_from(data.len()).map_err(|_| too_large(name))?;
        let name_len = u16::try_from(name.len()).map_err(|_| too_large(name))?;
        let crc = crc32(data);
        // Local file header.
        out.extend_from_slice(&0x0403_4b50u32.to_le_bytes());
        out.extend_from_slice(&20u16.to_le_bytes()); // version needed
        out.extend_from_slice(&0u16.to_le_bytes()); // flags
        out.extend_from_slice(&0u16.to_le_bytes()); // method: stored
        out.extend_from_slice(&DOS_TIME.to_le_bytes());
        out.extend_from_slice(&DOS_DATE.to_le_bytes());
        out.extend_from_slice(&crc.to_le_bytes());
        out.extend_from_slice(&size.to_le_bytes());
        out.extend_from_slice(&size.to_le_bytes());
        out.extend_from_slice(&name_len.to_le_bytes());
        out.extend_from_slice(&0u16.to_le_bytes()); // extra length
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(data);
        // Central directory entry.
        central.extend_from_slice(&0x0201_4b50u32.to_le_bytes());
        central.extend_from_slice(&20u16.to_le_bytes()); // version made by
        central.extend_from_slice(&20u16.to_le_bytes()); // version needed
        central.extend_from_slice(&0u16.to_le_bytes());
        central.extend_from_slice(&0u16.to_le_bytes());
        central.extend_from_slice(&DOS_TIME.to_le_bytes());
        central.extend_from_slice(&DOS_DATE.to_le_bytes());
        central.extend_from_slice(&crc.to_le_bytes());
        central.extend_from_slice(&size.to_le_bytes());
        central.extend_from_slice(&size.to_le_bytes());
        central.extend_from_slice(&name_len.to_le_bytes());
        central.extend_from_slice(&0u16.to_le_bytes()); // extra
        central.extend_from_slice(&0u16.to_le_bytes()); // comment
        central.extend_from_slice(&0u16.to_le_bytes()); // disk
        central.extend_from_slice(&0u16.to_le_bytes()); // internal attributes
        central.extend_from_slice(&0u32.to_le_bytes()); // external attributes
        central.extend_from_slice(&offset.to_le_bytes());
        central.extend_from_slice(name.as_bytes());
    }
    let count = u16::try_from(files.len()).map_err(|_| too_large("file count"))?;
    let cd_offset = u32::try_from(out.len()).map_err(|_| too_large("offset"))?;
    let cd_size = u32::try_from(central.len()).map_err(|_| too_large("directory"))?;
    out.extend_from_slice(&central);
    out.extend_from_slice(&0x0605_4b50u32.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out.extend_from_slice(&count.to_le_bytes());
    out.extend_from_slice(&count.to_le_bytes());
    out.extend_from_slice(&cd_size.to_le_bytes());
    out.extend_from_slice(&cd_offset.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    Ok(out)
}
