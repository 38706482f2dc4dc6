//! The properties checked by `tests/props.rs` and `tests/fuzz.rs`, one
//! function per input kind. Each runs the code under test inside
//! `catch_unwind` and returns a description of the first violated property
//! (with the seed or the input), so a failing case can be reproduced.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use crate::generate::{self, Kind, Rng};
use pixtween::error::ErrorKind;
use pixtween::lines::FeatureSet;
use pixtween::mesh::{Mesh, MeshParams};
use pixtween::pipeline::{IMPLEMENTED_METHODS, Method, TweenInput, no_progress, tween};
use pixtween::protocol::{Limits, aseprite, parse_request_str};
use pixtween::raster::Sprite;
use pixtween::raster::io::read_png;

fn ascii(s: &Sprite) -> String {
    let mut out = String::new();
    for y in 0..s.height() as i32 {
        for x in 0..s.width() as i32 {
            let c = s.get(pixtween::geom::Pixel::new(x, y));
            out.push(if c[3] == 0 {
                '.'
            } else if c[..3].iter().all(|&v| v <= 40) {
                '#'
            } else {
                'o'
            });
        }
        out.push('\n');
    }
    out
}

fn describe(input: &TweenInput) -> String {
    let keys: Vec<String> = input
        .keyframes
        .iter()
        .map(|k| format!("{}@{:?}:{:?}", k.frame, k.easing, k.pose))
        .collect();
    format!(
        "{}×{} canvas {:?} features {:?}\nanchors {:?}\nkeys {keys:?}\n{}",
        input.source.width(),
        input.source.height(),
        input.canvas,
        match &input.features {
            pixtween::lines::FeatureSource::Mask(_) => "mask".to_string(),
            f => format!("{f:?}"),
        },
        input.anchors,
        ascii(&input.source)
    )
}

/// Runs one random tween case through every stage and every method;
/// returns how many tweens succeeded, or a description of the first
/// violated property.
pub fn check_tween_case(
    seed: u64,
    kind: Kind,
    max_side: u32,
    max_gap: u32,
) -> Result<usize, String> {
    let mut r = Rng::new(seed);
    let source = generate::sprite(&mut r, kind, max_side);
    let Some(base) = generate::tween_input(&mut r, source, Method::Nearest, max_gap) else {
        return Ok(0); // nothing opaque: the loader refuses it before the engine
    };
    check_tween_input(&base, &format!("seed {seed} kind {kind:?}"))
}

/// [`check_tween_case`] on a given input (any method: every method of
/// [`IMPLEMENTED_METHODS`] is run); `what` names the case in a failure.
pub fn check_tween_input(base: &TweenInput, what: &str) -> Result<usize, String> {
    let ctx = || format!("{what}\n{}", describe(base));

    let features = catch_unwind(AssertUnwindSafe(|| {
        pixtween::lines::extract(&base.source, &base.features)
    }))
    .map_err(|_| format!("extract panicked; {}", ctx()))?;
    if let Ok(fs) = &features {
        check_features(fs).map_err(|e| format!("FeatureSet invariant: {e}; {}", ctx()))?;
    }
    let built = catch_unwind(AssertUnwindSafe(|| {
        pixtween::mesh::build(&base.source, &base.anchors, &MeshParams::default())
    }))
    .map_err(|_| format!("mesh::build panicked; {}", ctx()))?;
    if let Ok(b) = &built {
        check_mesh(&b.mesh, &base.source).map_err(|e| format!("Mesh invariant: {e}; {}", ctx()))?;
    }
    let mut succeeded = 0;
    for method in IMPLEMENTED_METHODS {
        let mut input = base.clone();
        input.method = method;
        let out = catch_unwind(AssertUnwindSafe(|| tween(&input, &no_progress)))
            .map_err(|_| format!("tween({method}) panicked; {}", ctx()))?;
        match out {
            Ok(t) => {
                t.check_invariants(&input)
                    .map_err(|e| format!("Tween invariant ({method}): {e}; {}", ctx()))?;
                let want = input.keyframes.last().unwrap().frame as usize + 1;
                if t.frames.len() != want {
                    return Err(format!(
                        "{method}: {} frames, expected {want}; {}",
                        t.frames.len(),
                        ctx()
                    ));
                }
                check_features(&t.features)
                    .map_err(|e| format!("tween FeatureSet ({method}): {e}; {}", ctx()))?;
                t.mesh
                    .check_invariants()
                    .map_err(|e| format!("tween Mesh ({method}): {e}; {}", ctx()))?;
                succeeded += 1;
            }
            Err(e) if e.kind() == ErrorKind::Internal => {
                return Err(format!("tween({method}) internal error: {e}; {}", ctx()));
            }
            Err(_) => {} // a refusal of this input (e.g. a disconnected sprite)
        }
    }
    Ok(succeeded)
}

fn check_features(fs: &FeatureSet) -> Result<(), String> {
    fs.check_invariants()
}

fn check_mesh(mesh: &Mesh, sprite: &Sprite) -> Result<(), String> {
    mesh.check_invariants()?;
    if !pixtween::mesh::covers_all_opaque(mesh, sprite) {
        return Err("the mesh does not cover every opaque pixel".into());
    }
    Ok(())
}

/// Parses `text` as a request; a panic is reported with the input. A
/// request that parses must come back unchanged from its canonical JSON.
pub fn check_request_text(text: &str, limits: &Limits) -> Result<(), String> {
    let path = Path::new("/fuzz/job/request.json");
    let parsed =
        catch_unwind(AssertUnwindSafe(|| parse_request_str(text, path, limits))).map_err(|_| {
            format!(
                "parse_request_str panicked on {}",
                generate::show(text.as_bytes())
            )
        })?;
    if let Ok(req) = parsed {
        let canon = req.to_canonical_json();
        let again = catch_unwind(AssertUnwindSafe(|| parse_request_str(&canon, path, limits)))
            .map_err(|_| format!("re-parsing canonical JSON panicked: {canon}"))?;
        match again {
            Ok(r2) if r2 == req => {}
            Ok(_) => return Err(format!("canonical JSON parses differently: {canon}")),
            Err(e) => return Err(format!("canonical JSON refused ({e}): {canon}")),
        }
    }
    Ok(())
}

pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> TempDir {
        let p = std::env::temp_dir().join(format!("pixtween-props-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Reads `bytes` as a PNG file; a panic or an image over the limits is
/// reported.
pub fn check_png_bytes(dir: &Path, bytes: &[u8], limits: &Limits) -> Result<(), String> {
    let path = dir.join("x.png");
    std::fs::write(&path, bytes).unwrap();
    let res = catch_unwind(AssertUnwindSafe(|| read_png(&path, limits))).map_err(|_| {
        format!(
            "read_png panicked on {} bytes: {:02x?}",
            bytes.len(),
            &bytes[..bytes.len().min(64)]
        )
    })?;
    if let Ok(s) = res
        && !pixtween::raster::io::size_within(s.width(), s.height(), limits)
    {
        return Err(format!(
            "read_png accepted a {}×{} image",
            s.width(),
            s.height()
        ));
    }
    Ok(())
}

/// Valid PNGs of several colour types and sizes to damage.
pub fn seed_pngs() -> Vec<Vec<u8>> {
    let mut r = Rng::new(11);
    let mut out = vec![
        generate::png_of(&generate::sprite(&mut r, Kind::Outline, 12)),
        generate::png_of(&generate::sprite(&mut r, Kind::Noise, 9)),
    ];
    let encode = |img: image::DynamicImage| {
        let mut c = std::io::Cursor::new(Vec::new());
        img.write_to(&mut c, image::ImageFormat::Png).unwrap();
        c.into_inner()
    };
    out.push(encode(image::DynamicImage::ImageLuma8(
        image::GrayImage::from_fn(7, 5, |x, y| image::Luma([(x * 30 + y * 7) as u8])),
    )));
    out.push(encode(image::DynamicImage::ImageRgb16(
        image::ImageBuffer::from_fn(4, 6, |x, y| {
            image::Rgb([x as u16 * 9000, y as u16 * 7000, 300])
        }),
    )));
    out
}

/// Parses sheet text; a sheet that parses also goes through the anchor
/// timelines and the conversion into a request (with a matching image).
pub fn check_sheet_text(text: &str) -> Result<(), String> {
    let file = Path::new("/fuzz/job/sheet.json");
    let res = catch_unwind(AssertUnwindSafe(|| -> pixtween::error::Result<()> {
        let sheet = aseprite::parse_sheet(text, file)?;
        aseprite::anchor_timelines(&sheet, file)?;
        let job: aseprite::AsepriteJob = serde_json::from_str(
            r#"{"format": "pixtween/1-aseprite", "sheet": "sheet.json", "source_frame": 0}"#,
        )
        .unwrap();
        let image = image::RgbaImage::from_pixel(12, 3, image::Rgba([0x14, 0x0c, 0x1c, 255]));
        let limits = Limits {
            max_side: 512,
            max_pixels: 512 * 512,
            ..Limits::default()
        };
        aseprite::convert_limited(
            &job,
            Path::new("job.json"),
            &sheet,
            file,
            &image,
            None,
            &limits,
        )?;
        Ok(())
    }));
    res.map(|_| ()).map_err(|_| {
        format!(
            "the sheet parser panicked on {}",
            generate::show(text.as_bytes())
        )
    })
}
