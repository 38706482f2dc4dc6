//! The whole pipeline: a validated tween description in, frames out.
//!
//! [`tween`] (and [`tween_locked`], and the layered run of [`layers`]) runs
//! paper §3 as six named stages, the functions of the private `stages`
//! module (`src/pipeline/stages.rs`), in this order:
//!
//! 1. **Prepare features and mesh** (`stages::prepare`): the feature lines
//!    are extracted once ([`crate::lines`]), the sprite is embedded in a
//!    mesh with the anchors as vertices ([`crate::mesh`]), and every line
//!    point, junction and attachment gets its barycentric coordinates.
//! 2. **Solve motion** (`stages::motion`): each keyframe pose by
//!    as-rigid-as-possible deformation, the frames between keyframes by
//!    as-rigid-as-possible interpolation ([`crate::arap`]); then
//!    `stages::match_locked` matches the lines of the frames fixed by hand
//!    to the source's ([`locked`]).
//! 3. **Rasterize** (`stages::rasterize`): every frame by the chosen
//!    method ([`crate::raster`]): whole frames for `nearest` and
//!    `rotsprite`, the feature lines for `bresenham`, `optimized` and
//!    `downsample`.
//! 4. **Optimize** (`stages::optimize`): method `optimized` refines the
//!    lines ([`crate::optimize`], §4), the locked frames' lines fixed.
//! 5. **Fill** (`stages::fill`): the colours between the lines, one call of
//!    the fill stage per frame ([`crate::fill`]).
//! 6. **Assemble and lock** (`stages::assemble`): the frames in order, the
//!    locked frames' lines put back; [`tween_locked`] then puts back their
//!    images.
//!
//! Progress ([`ProgressReport`]) is reported between stages and frames.
//! Below the tween: reading requests ([`load_request`]) and writing the
//! frames, `result.json` and the preview ([`write_tween`]).

use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

pub use crate::arap::Deformation;
use crate::arap::Easing;
use crate::error::{Error, Result};
use crate::geom::Point;
use crate::lines::{FeatureSet, FeatureSource};
use crate::mesh::Mesh;
use crate::protocol::sealed::{Files, Folder};
use crate::protocol::{
    FeatureSpec, FeatureStats, Limits, Request, ResultFile, ResultFrame, ResultLayer, ResultLocked,
    Timings as ProtocolTimings, frame_file_name,
};
use crate::raster::io::{StagedDir, encode_gif, encode_png, read_png_in, write_bytes_in};
use crate::raster::warp::Canvas;
use crate::raster::{LineSequence, Sprite};

pub mod layers;
pub mod locked;
mod stages;

pub use locked::{LockReport, LockedFrame};

pub use crate::optimize::Weights;
pub use crate::protocol::Method;

/// One keyframe: its frame number, the full pose of every anchor, and the
/// easing of the segment that ends here.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyPose {
    pub frame: u32,
    pub pose: Vec<Point>,
    pub easing: Easing,
}

/// A validated tween: what the pipeline needs, nothing about files.
#[derive(Clone, Debug)]
pub struct TweenInput {
    pub source: Sprite,
    /// Rest positions of the anchors, in source pixel coordinates.
    pub anchors: Vec<Point>,
    /// At least one; frames strictly increasing; each pose has one point per
    /// anchor.
    pub keyframes: Vec<KeyPose>,
    pub method: Method,
    pub features: FeatureSource,
    pub canvas: Canvas,
    /// Weights of the optimizer's objective (eq. 6), used by
    /// [`Method::Optimized`].
    pub weights: Weights,
    /// How keyframes may deform the sprite: as rigid as possible (the
    /// default), or with the scale, squash and stretch the anchors ask for
    /// ([`crate::arap::stretch`]).
    pub deformation: Deformation,
}

/// One produced frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub frame: u32,
    pub keyframe: bool,
    pub image: Sprite,
}

/// Milliseconds spent in each stage.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timings {
    pub extract: f64,
    pub mesh: f64,
    pub deform: f64,
    pub raster: f64,
    /// Feature-aware optimization (method `optimized` only; part of
    /// `raster`).
    pub optimize: f64,
    pub total: f64,
}

/// The result of a tween.
#[derive(Clone, Debug)]
pub struct Tween {
    pub frames: Vec<Frame>,
    pub features: FeatureSet,
    pub mesh: Mesh,
    pub timings: Timings,
    /// The feature lines drawn into the frames (methods `bresenham` and
    /// `optimized`).
    pub lines: Option<LineSequence>,
    /// What the optimizer did (method `optimized`).
    pub optimize_trace: Option<crate::optimize::Trace>,
    /// The deformed vertex positions of `mesh` in each frame (source
    /// coordinates), in frame order: the motion every layer shares.
    pub shapes: Vec<Vec<Point>>,
    /// The locked frames (issue 7), in the order they were given: each is
    /// written as given, and these lines of it could not be matched.
    pub locked: Vec<LockReport>,
}

impl Tween {
    /// Checks what every tween must satisfy: one frame per frame number from
    /// the first keyframe to the last, keyframes flagged, every frame of the
    /// canvas size, and no colour that the source lacks (except in locked
    /// frames, whose colours are the artist's).
    pub fn check_invariants(&self, input: &TweenInput) -> std::result::Result<(), String> {
        let (Some(first), Some(last)) = (input.keyframes.first(), input.keyframes.last()) else {
            return Err("no keyframes".into());
        };
        let expected: Vec<u32> = (first.frame..=last.frame).collect();
        let got: Vec<u32> = self.frames.iter().map(|f| f.frame).collect();
        if got != expected {
            return Err(format!("frame numbers {got:?}, expected {expected:?}"));
        }
        let palette = input.source.palette();
        for f in &self.frames {
            let locked = self.locked.iter().any(|l| l.frame == f.frame);
            let is_key = input.keyframes.iter().any(|k| k.frame == f.frame);
            if f.keyframe != is_key {
                return Err(format!("frame {} keyframe flag is {}", f.frame, f.keyframe));
            }
            if (f.image.width(), f.image.height()) != (input.canvas.width, input.canvas.height) {
                return Err(format!(
                    "frame {} is {}×{}, not the canvas size",
                    f.frame,
                    f.image.width(),
                    f.image.height()
                ));
            }
            if let Some(c) = f.image.pixels().iter().find(|c| {
                !locked && crate::raster::is_opaque(**c) && palette.binary_search(c).is_err()
            }) {
                return Err(format!(
                    "frame {} has colour {c:?}, which the source lacks",
                    f.frame
                ));
            }
        }
        Ok(())
    }
}

/// Where a running job is, reported to a [`Progress`] callback.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ProgressReport {
    /// `"extract"`, `"mesh"`, `"deform"`, `"raster"`, `"optimize"`, `"write"`.
    pub stage: &'static str,
    pub frames_done: usize,
    pub frames_total: usize,
}

/// Called between stages and frames. Returning `false` cancels the run,
/// which then ends with [`Error::Cancelled`] and writes nothing.
pub type Progress<'a> = &'a (dyn Fn(&ProgressReport) -> bool + Sync);

/// A progress callback that never cancels.
pub fn no_progress(_: &ProgressReport) -> bool {
    true
}

/// Runs a validated tween.
pub fn tween(input: &TweenInput, progress: Progress<'_>) -> Result<Tween> {
    tween_guided(input, &[], progress, None)
}

/// Runs a validated tween with some frames fixed by hand ([`locked`]):
/// each locked frame comes out exactly as given, and with method
/// `optimized` the frames next to it are optimized against its feature
/// lines. Each frame must lie within the animation and have the canvas
/// size, at most once.
pub fn tween_locked(
    input: &TweenInput,
    locks: &[LockedFrame],
    progress: Progress<'_>,
) -> Result<Tween> {
    let guides: Vec<Guide<'_>> = locks
        .iter()
        .map(|l| Guide {
            frame: l.frame,
            image: &l.image,
            features: None,
            layer: None,
        })
        .collect();
    let mut t = tween_guided(input, &guides, progress, None)?;
    for l in locks {
        if let Some(f) = t.frames.iter_mut().find(|f| f.frame == l.frame) {
            f.image = l.image.clone();
        }
    }
    Ok(t)
}

/// A locked frame's pixels as the optimizer's fixed neighbour: its
/// feature lines are extracted by `features` (`None`: the source's rule,
/// [`locked::locked_feature_source`]).
pub(crate) struct Guide<'a> {
    pub frame: u32,
    pub image: &'a Sprite,
    pub features: Option<FeatureSource>,
    pub layer: Option<String>,
}

/// Checks the locked frame numbers and sizes (the boundary checks them
/// too, with file names).
fn check_guides(input: &TweenInput, guides: &[Guide<'_>], first: u32, last: u32) -> Result<()> {
    for (i, g) in guides.iter().enumerate() {
        let field = Some(format!("locked[{i}]"));
        if g.frame < first || g.frame > last {
            return Err(Error::request(
                Path::new(""),
                field,
                format!(
                    "frame {} is outside the animation ({first}..={last})",
                    g.frame
                ),
            ));
        }
        if (g.image.width(), g.image.height()) != (input.canvas.width, input.canvas.height) {
            return Err(Error::request(
                Path::new(""),
                field,
                format!(
                    "the locked frame is {}×{} but the frames are {}×{}",
                    g.image.width(),
                    g.image.height(),
                    input.canvas.width,
                    input.canvas.height
                ),
            ));
        }
        if guides[..i]
            .iter()
            .any(|h| h.frame == g.frame && h.layer == g.layer)
        {
            return Err(Error::request(
                Path::new(""),
                field,
                format!("frame {} is locked twice", g.frame),
            ));
        }
    }
    Ok(())
}

/// [`tween`] with `guides`: the locked frames' lines are matched (reported
/// in [`Tween::locked`]) and, for `optimized`, fixed in the optimizer. The
/// frame images are not replaced here. The stages (module doc) are the
/// functions of [`stages`], called in order.
pub(crate) fn tween_guided(
    input: &TweenInput,
    guides: &[Guide<'_>],
    progress: Progress<'_>,
    colours: Option<&Sprite>,
) -> Result<Tween> {
    let t_total = Instant::now();
    let mut timings = Timings::default();
    let (first_frame, frames_total) = match (input.keyframes.first(), input.keyframes.last()) {
        (Some(a), Some(b)) => {
            check_guides(input, guides, a.frame, b.frame)?;
            (a.frame, (b.frame - a.frame) as usize + 1)
        }
        _ => return Err(Error::Internal("tween without keyframes".into())),
    };
    let report = stages::Reporter {
        progress,
        frames_total,
    };
    let prepared = stages::prepare(input, &report, &mut timings)?;
    let motion = stages::motion(
        &prepared,
        &input.keyframes,
        input.deformation,
        &report,
        &mut timings,
    )?;
    let (fixed, locked) = stages::match_locked(input, &prepared, &motion, guides, first_frame)?;
    let t = Instant::now();
    let maps = stages::inverse_maps(&prepared.mesh, &motion, input);
    let rasterized = stages::rasterize(input, &prepared, &motion, &maps, &report)?;
    let rasterized = stages::optimize(input, &prepared, rasterized, &fixed, &report, &mut timings)?;
    let filled = stages::fill(
        input,
        &prepared,
        (&motion, &maps),
        rasterized,
        &fixed,
        colours,
    );
    timings.raster = stages::ms(t);
    timings.total = stages::ms(t_total);
    Ok(stages::assemble(
        prepared, motion, filled, fixed, locked, timings,
    ))
}

/// What a finished run wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    /// Number of frames written.
    pub frames: usize,
    /// The method that produced them.
    pub method: Method,
}

/// Methods this build can run.
pub const IMPLEMENTED_METHODS: [Method; 6] = [
    Method::Nearest,
    Method::Bresenham,
    Method::Downsample,
    Method::Rotsprite,
    Method::Cleanedge,
    Method::Optimized,
];

/// Loads and validates everything a request names, giving the engine's
/// input. Every refusal names the file and the field.
pub fn load_request(
    request_path: &Path,
    method: Option<&str>,
    limits: &Limits,
) -> Result<(Request, TweenInput)> {
    let req = crate::protocol::parse_request(request_path, limits)?;
    let input = load_parsed(request_path, &req, method, limits)?;
    Ok((req, input))
}

/// Where [`write_output`] puts its folder.
#[derive(Clone, Copy, Debug)]
pub enum Out<'a> {
    /// A path the user named (its missing parents are created).
    Path(&'a Path),
    /// The folder `name` inside an open folder (nothing is created above).
    In(&'a Folder, &'a str),
}

/// [`load_request`] for a request already parsed from `request_path`.
pub fn load_parsed(
    request_path: &Path,
    req: &Request,
    method: Option<&str>,
    limits: &Limits,
) -> Result<TweenInput> {
    load_parsed_in(Files::Ambient, request_path, req, method, limits)
}

/// [`load_parsed`] reading the request's files through `files`.
pub fn load_parsed_in(
    files: Files<'_>,
    request_path: &Path,
    req: &Request,
    method: Option<&str>,
    limits: &Limits,
) -> Result<TweenInput> {
    if !req.layers.is_empty() {
        return Err(Error::request(
            request_path,
            Some("layers".to_string()),
            "this command takes a request with one `source`, not `layers`",
        ));
    }
    let method = request_method(request_path, req, method)?;
    let source = read_png_in(files, &req.source, limits)?;
    input_for_source(
        files,
        request_path,
        req,
        method,
        source,
        &req.source,
        limits,
    )
}

/// The method to run: `method` (a command-line override) or the request's,
/// refused when this build cannot run it.
pub(crate) fn request_method(
    request_path: &Path,
    req: &Request,
    method: Option<&str>,
) -> Result<Method> {
    let method = match method {
        None => req.method,
        Some(name) => Method::parse(name).ok_or_else(|| {
            let names: Vec<&str> = Method::ALL.iter().map(|m| m.as_str()).collect();
            Error::request(
                request_path,
                Some("--method".to_string()),
                format!(
                    "unknown method `{name}`; expected one of {}",
                    names.join(", ")
                ),
            )
        })?,
    };
    if !IMPLEMENTED_METHODS.contains(&method) {
        let names: Vec<&str> = IMPLEMENTED_METHODS.iter().map(|m| m.as_str()).collect();
        return Err(Error::request(
            request_path,
            Some("method".to_string()),
            format!(
                "method `{method}` is not available in this build; available: {}",
                names.join(", ")
            ),
        ));
    }
    Ok(method)
}

/// The engine's input for `req` with its sprite `source` (read from
/// `source_path`, named in errors) already loaded: anchors checked against
/// the sprite, the mask read, the canvas and output size checked.
pub(crate) fn input_for_source(
    files: Files<'_>,
    request_path: &Path,
    req: &Request,
    method: Method,
    source: Sprite,
    source_path: &Path,
    limits: &Limits,
) -> Result<TweenInput> {
    if source.opaque_count() == 0 {
        return Err(Error::image(
            source_path,
            "the sprite is fully transparent: there is nothing to animate",
        ));
    }
    for (name, p) in &req.anchors {
        let px = p.to_pixel();
        let near_opaque = std::iter::once(px)
            .chain(px.neighbours8())
            .any(|q| source.is_opaque_at(q));
        if !source.contains(px) || !near_opaque {
            return Err(Error::request(
                request_path,
                Some(format!("anchors.{name}")),
                format!(
                    "anchor at ({}, {}) is outside the sprite: an anchor must lie on an opaque pixel of the {}×{} source (or next to one)",
                    p.x,
                    p.y,
                    source.width(),
                    source.height()
                ),
            ));
        }
    }
    let features = match &req.features {
        FeatureSpec::Auto => FeatureSource::Auto,
        FeatureSpec::Threshold(t) => FeatureSource::Threshold(*t),
        FeatureSpec::Mask(path) => {
            let mask = read_png_in(files, path, limits)?;
            if (mask.width(), mask.height()) != (source.width(), source.height()) {
                return Err(Error::image(
                    path,
                    format!(
                        "the mask is {}×{} but the source is {}×{}: they must be the same size",
                        mask.width(),
                        mask.height(),
                        source.width(),
                        source.height()
                    ),
                ));
            }
            FeatureSource::Mask(mask)
        }
    };
    let canvas = req.canvas_for(source.width(), source.height());
    let output_pixels =
        u64::from(req.frame_count()) * u64::from(canvas.width) * u64::from(canvas.height);
    if output_pixels > limits.max_output_pixels {
        return Err(Error::too_large(
            request_path,
            Some("keyframes".to_string()),
            format!(
                "{} frames of {}×{} are {output_pixels} output pixels; at most {} are allowed in one run (fewer frames or a smaller canvas, or raise --max-output-pixels)",
                req.frame_count(),
                canvas.width,
                canvas.height,
                limits.max_output_pixels
            ),
        ));
    }
    let input = TweenInput {
        anchors: req.anchors.iter().map(|(_, p)| *p).collect(),
        keyframes: req
            .keyframes
            .iter()
            .map(|k| KeyPose {
                frame: k.frame,
                pose: k.anchors.clone(),
                easing: k.easing,
            })
            .collect(),
        method,
        features,
        canvas,
        weights: req.weights,
        deformation: req.deformation,
        source,
    };
    Ok(input)
}

/// Errors from the core carry no file name; give them the request's.
fn relabel(err: Error, request_path: &Path) -> Error {
    match err {
        Error::Request {
            file,
            field,
            message,
        } if file.as_os_str().is_empty() => Error::Request {
            file: request_path.to_path_buf(),
            field,
            message,
        },
        Error::Image { file, message } if file.as_os_str().is_empty() => Error::Image {
            file: request_path.to_path_buf(),
            message,
        },
        other => other,
    }
}

/// Scale of `preview.gif` over the frames.
pub fn preview_scale(canvas: &Canvas) -> u32 {
    (256 / canvas.width.max(canvas.height).max(1)).clamp(1, 8)
}

/// Writes the frames, `result.json` and `preview.gif` of a tween into
/// `out_dir`, which appears complete by one rename or not at all.
pub fn write_tween(
    out_dir: &Path,
    input: &TweenInput,
    tween: &Tween,
    progress: Progress<'_>,
) -> Result<()> {
    write_output(
        Out::Path(out_dir),
        &input.canvas,
        input.method,
        tween,
        &[],
        progress,
    )
}

/// One layer's frames for [`write_output`], in the tween's frame order.
pub(crate) struct LayerFrames<'a> {
    pub name: &'a str,
    pub role: crate::protocol::LayerRole,
    pub frames: &'a [Sprite],
}

/// The one writer of a run's output folder, for single-layer and layered
/// tweens: `frame_NNNN.png` (the composite, when layered), each layer's
/// frames as `<layer>/frame_NNNN.png`, `preview.gif` and `result.json`
/// (with `layers` and `locked` when there are any). `out_dir` is filled as
/// a staged sibling and appears by one rename. Progress is asked before
/// anything is created (a daemon whose job folder vanished cancels there,
/// so the folder is not re-created) and before each file.
pub(crate) fn write_output(
    out: Out<'_>,
    canvas: &Canvas,
    method: Method,
    tween: &Tween,
    layers: &[LayerFrames<'_>],
    progress: Progress<'_>,
) -> Result<()> {
    let total = tween.frames.len() * (layers.len() + 1);
    let ask = |done: usize| {
        if progress(&ProgressReport {
            stage: "write",
            frames_done: done,
            frames_total: total,
        }) {
            Ok(())
        } else {
            Err(Error::Cancelled)
        }
    };
    ask(0)?;
    let staged = match out {
        Out::Path(p) => StagedDir::new(p)?,
        Out::In(parent, name) => StagedDir::new_in(
            parent
                .try_clone()
                .map_err(|e| Error::output(parent.path(), e))?,
            name,
        )?,
    };
    let dir = staged.folder();
    let mut done = 0;
    let mut listed = Vec::with_capacity(tween.frames.len());
    for f in &tween.frames {
        ask(done)?;
        let name = frame_file_name(f.frame);
        write_bytes_in(dir, &name, &encode_png(&f.image)?)?;
        listed.push(ResultFrame {
            frame: f.frame,
            file: name,
            keyframe: f.keyframe,
        });
        done += 1;
    }
    let mut result_layers = Vec::with_capacity(layers.len());
    for layer in layers {
        let layer_path = staged.path().join(layer.name);
        dir.create_dir(layer.name, 0o777)
            .map_err(|e| Error::output(&layer_path, e))?;
        let layer_dir = dir
            .open_dir(Path::new(layer.name))
            .map_err(|e| e.into_output_error(&layer_path))?;
        let mut files = Vec::with_capacity(layer.frames.len());
        for (f, image) in tween.frames.iter().zip(layer.frames) {
            ask(done)?;
            let name = frame_file_name(f.frame);
            write_bytes_in(&layer_dir, &name, &encode_png(image)?)?;
            files.push(format!("{}/{name}", layer.name));
            done += 1;
        }
        result_layers.push(ResultLayer {
            name: layer.name.to_string(),
            role: layer.role.as_str().to_string(),
            files,
        });
    }
    let images: Vec<Sprite> = tween.frames.iter().map(|f| f.image.clone()).collect();
    let gif = encode_gif(&images, preview_scale(canvas), 100)?;
    write_bytes_in(dir, "preview.gif", &gif)?;
    let t = &tween.timings;
    let mut result = ResultFile::new(
        method,
        listed,
        FeatureStats {
            threshold: tween.features.threshold,
            lines: tween.features.lines.len(),
            junctions: tween.features.junctions.len(),
        },
        ProtocolTimings {
            extract: t.extract,
            mesh: t.mesh,
            deform: t.deform,
            raster: t.raster,
            optimize: (method == Method::Optimized).then_some(t.optimize),
            total: t.total,
        },
    );
    result.layers = result_layers;
    result.locked = tween
        .locked
        .iter()
        .map(|l| ResultLocked {
            frame: l.frame,
            layer: l.layer.clone(),
            unmatched_lines: l.unmatched_lines.clone(),
        })
        .collect();
    write_bytes_in(dir, "result.json", result.to_json_string().as_bytes())?;
    staged.commit()?;
    Ok(())
}

/// Reads the locked frames of a request (`req.locked`, without `layer`)
/// and checks each against the output canvas; errors name
/// `locked[i].file`.
pub fn load_locked(
    request_path: &Path,
    req: &Request,
    canvas: &Canvas,
    limits: &Limits,
) -> Result<Vec<LockedFrame>> {
    load_locked_in(Files::Ambient, request_path, req, canvas, limits)
}

/// [`load_locked`] reading the frames through `files`.
pub fn load_locked_in(
    files: Files<'_>,
    request_path: &Path,
    req: &Request,
    canvas: &Canvas,
    limits: &Limits,
) -> Result<Vec<LockedFrame>> {
    req.locked
        .iter()
        .enumerate()
        .map(|(i, l)| {
            Ok(LockedFrame {
                frame: l.frame,
                image: read_locked_png(files, request_path, i, &l.file, canvas, limits)?,
            })
        })
        .collect()
}

/// Locked frame `i`'s PNG, which must be the canvas size.
pub(crate) fn read_locked_png(
    files: Files<'_>,
    request_path: &Path,
    i: usize,
    file: &Path,
    canvas: &Canvas,
    limits: &Limits,
) -> Result<Sprite> {
    let field = format!("locked[{i}].file");
    let image = read_png_in(files, file, limits).map_err(|e| match e {
        Error::TooLarge { file, message, .. } => Error::TooLarge {
            file,
            field: Some(field.clone()),
            message,
        },
        Error::Cancelled | Error::Internal(_) => e,
        other => Error::request(
            request_path,
            Some(field.clone()),
            format!("cannot use the locked frame: {other}"),
        ),
    })?;
    if (image.width(), image.height()) != (canvas.width, canvas.height) {
        return Err(Error::request(
            request_path,
            Some(field),
            format!(
                "{} is {}×{}; a locked frame must be the size of the output frames, {}×{}",
                file.display(),
                image.width(),
                image.height(),
                canvas.width,
                canvas.height
            ),
        ));
    }
    Ok(image)
}

/// Runs a `pixtween/1` request file and writes `frame_NNNN.png`,
/// `result.json` and `preview.gif` into `out_dir`, which must not exist yet:
/// it is created complete by one rename (a temporary sibling folder is
/// filled first). `method` overrides the request's method when given.
/// Uses the default [`Limits`]; see [`run_request_file_limited`].
pub fn run_request_file(
    request: &Path,
    out_dir: &Path,
    method: Option<&str>,
    progress: Progress<'_>,
) -> Result<RunSummary> {
    run_request_file_limited(request, out_dir, method, &Limits::default(), progress)
}

/// [`run_request_file`] within `limits`: sizes are checked on the way in,
/// and the whole run (tween and writing) gets `limits.time_budget` of wall
/// time. The budget is checked each time the pipeline reports progress
/// (between stages, frames and optimizer rounds); a run over it stops as a
/// cancel would and is reported as [`Error::TooLarge`], not as cancelled.
pub fn run_request_file_limited(
    request: &Path,
    out_dir: &Path,
    method: Option<&str>,
    limits: &Limits,
    progress: Progress<'_>,
) -> Result<RunSummary> {
    if out_dir.exists() {
        return Err(Error::io(
            out_dir,
            std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "the output folder already exists; pixtween never overwrites it",
            ),
        ));
    }
    run_request_in(
        Files::Ambient,
        request,
        Out::Path(out_dir),
        method,
        limits,
        progress,
    )
}

/// [`run_request_file_limited`] with every file the request names opened
/// through `files` and the output written to `out`: the daemon runs a job
/// with both beneath the job folder's handle
/// ([`crate::protocol::sealed`]).
pub fn run_request_in(
    files: Files<'_>,
    request: &Path,
    out: Out<'_>,
    method: Option<&str>,
    limits: &Limits,
    progress: Progress<'_>,
) -> Result<RunSummary> {
    let started = Instant::now();
    // The stage where the budget ran out, once it has.
    let over_budget: Mutex<Option<ProgressReport>> = Mutex::new(None);
    let budgeted = |r: &ProgressReport| -> bool {
        if started.elapsed() > limits.time_budget {
            let mut over = over_budget.lock().unwrap_or_else(|p| p.into_inner());
            over.get_or_insert_with(|| r.clone());
            return false;
        }
        progress(r)
    };
    let run = || -> Result<RunSummary> {
        let req = crate::protocol::parse_request_in(files, request, limits)?;
        if !req.layers.is_empty() {
            let input = layers::load_layered_in(files, request, &req, method, limits)?;
            let tween = layers::tween_layers(&input, &budgeted).map_err(|e| relabel(e, request))?;
            layers::write_layered(out, &input, &tween, &budgeted)?;
            return Ok(RunSummary {
                frames: tween.composite.frames.len(),
                method: input.base.method,
            });
        }
        let input = load_parsed_in(files, request, &req, method, limits)?;
        let locks = load_locked_in(files, request, &req, &input.canvas, limits)?;
        let tween = tween_locked(&input, &locks, &budgeted).map_err(|e| relabel(e, request))?;
        write_output(out, &input.canvas, input.method, &tween, &[], &budgeted)?;
        Ok(RunSummary {
            frames: tween.frames.len(),
            method: input.method,
        })
    };
    let result = run();
    let over = over_budget.into_inner().unwrap_or_else(|p| p.into_inner());
    match (result, over) {
        (Err(Error::Cancelled), Some(at)) => Err(Error::too_large(
            request,
            None,
            format!(
                "the run took longer than its time budget of {} s and was stopped in stage `{}` ({} of {} frames); raise the budget with --time-budget-secs",
                limits.time_budget.as_secs_f64(),
                at.stage,
                at.frames_done,
                at.frames_total
            ),
        )),
        (other, _) => other,
    }
}
