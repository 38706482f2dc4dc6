//! Aseprite sheet jobs (`pixtween/1-aseprite`) → `pixtween/1` requests.
//!
//! The Aseprite extension does not speak `pixtween/1` itself: it exports the
//! active layer with Aseprite's own `ExportSpriteSheet` (`JSON_ARRAY`,
//! `listSlices`) and names that sheet in a small job file. This module turns
//! such a sheet into the request the engine runs (the keyframe input of the
//! paper, §3: a source sprite plus anchor positions per keyframe):
//!
//! * **source** — frame `source_frame` cut from the sheet PNG (trimmed frames
//!   are put back on their `sourceSize` canvas; indexed PNGs are expanded to
//!   RGBA by the decoder);
//! * **anchors** — one per slice. A slice key's anchor is its pivot if it has
//!   one (relative to the bounds' origin, as Aseprite writes it), else the
//!   centre of its bounds in pixel-centre coordinates: `x + (w-1)/2,
//!   y + (h-1)/2` (a 1×1 slice at x, y is the anchor x, y);
//! * **keyframes** — a slice's keys (`keys[].frame`, 0-based) are that
//!   anchor's keyframes; a slice named `NAME@F` places anchor `NAME` on frame
//!   `F` (1-based, as Aseprite numbers frames). Between keys an anchor keeps
//!   its last key's value (before its first key, its first key's value).
//!   Keyframes are the frames in `frames.from..=frames.to` where any anchor
//!   has a key, plus `from` and `to` themselves; each lists the anchors that
//!   moved since the previous keyframe (the first: since the rest pose, which
//!   is the anchors' value on `source_frame`).
//!
//! A **layered** job gives `layers` (one sheet per layer, each that layer's
//! own export of the same sprite) instead of `sheet`: anchors, keyframes and
//! durations come from the first sheet as above, each sheet gives its layer's
//! source image, and the request is the layered `pixtween/1` request (issue
//! 8: one mesh and one motion for every layer).
//!
//! Frames, sizes and durations are read with the `aseprite` crate's `Frame`;
//! `meta` is read here with serde because that crate neither reads
//! `meta.slices` nor accepts the `pingpong_reverse` tag direction or group
//! layers (its `Direction`/`Layer` types would fail the whole sheet). Slice
//! order is never relied on and unknown fields are ignored, so newer
//! Aseprite versions keep working.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};

use super::{Limits, MAX_LAYER_NAME_CHARS};
use crate::error::{Error, Result};

/// The `format` string of an Aseprite job.
pub const JOB_FORMAT: &str = "pixtween/1-aseprite";
/// The `format` string of the sidecar written next to the results.
pub const SIDECAR_FORMAT: &str = "pixtween/1-aseprite-frames";
// Size limits (sheet JSON bytes, sheet pixels, frame side and count) come
// from [`Limits`]; the functions without a `limits` argument use
// `Limits::default()`.

/// `job.json` of an Aseprite job. Unknown fields are an error (a typo must
/// not be silently ignored), as in `pixtween/1`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AsepriteJob {
    pub format: String,
    /// The sheet JSON, relative to the job folder; empty when the job gives
    /// [`AsepriteJob::layers`] instead (exactly one of the two).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub sheet: String,
    /// A layered job: one sheet per layer, top first (see [`AsepriteLayer`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layers: Option<Vec<AsepriteLayer>>,
    /// The exported layer's name (checked against `meta.layers` when listed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layer: Option<String>,
    /// 0-based frame whose image is the source sprite.
    #[serde(default)]
    pub source_frame: u32,
    /// 0-based inclusive range to fill; default `source_frame` to the last
    /// frame where an anchor has a key.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames: Option<FrameRange>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// Easing of every keyframe segment.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub easing: Option<String>,
    /// `"rigid"` or `"stretch"` (issue 17: squash and stretch), passed to
    /// the request as is (and checked there).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deformation: Option<String>,
    /// Passed to the request as is (`{"threshold": "auto" | N}` or
    /// `{"mask": "file.png"}`, the mask relative to the job folder).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub features: Option<Value>,
    /// Frames edited by hand (issue 7): written back exactly, and the
    /// optimizer's neighbours follow them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub locked: Vec<AsepriteLock>,
}

/// One locked frame of an Aseprite job.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct AsepriteLock {
    /// The sheet's 0-based frame number (the number the output
    /// `frame_NNNN.png` carries), within the produced `frames` range.
    pub frame: u32,
    /// A PNG of the sheet's `sourceSize` in the job folder.
    pub file: String,
    /// With a layered job: the layer this frame belongs to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layer: Option<String>,
}

/// Checks `job.locked` against the produced frame range and the job's
/// layer names (`layers`: empty for a single-sheet job, where `layer` is
/// refused) and gives the request's `locked` array (files as the job names
/// them; [`convert_job_limited`] resolves them). Errors name
/// `locked[i].frame` / `locked[i].file` / `locked[i].layer`.
pub fn locked_entries(
    job: &AsepriteJob,
    job_file: &Path,
    range: FrameRange,
    layers: &[&str],
) -> Result<Vec<Value>> {
    let mut out: Vec<Value> = Vec::with_capacity(job.locked.len());
    let mut seen: Vec<(u32, Option<&str>)> = Vec::with_capacity(job.locked.len());
    for (i, lock) in job.locked.iter().enumerate() {
        let field = |f: &str| Some(format!("locked[{i}].{f}"));
        if lock.frame < range.from || lock.frame > range.to {
            return Err(Error::request(
                job_file,
                field("frame"),
                format!(
                    "frame {} is not produced by this job: expected a frame in {}..={} (0-based)",
                    lock.frame, range.from, range.to
                ),
            ));
        }
        if lock.file.is_empty() {
            return Err(Error::request(
                job_file,
                field("file"),
                "expected a file name",
            ));
        }
        match (&lock.layer, layers.is_empty()) {
            (Some(_), true) => {
                return Err(Error::request(
                    job_file,
                    field("layer"),
                    "`layer` is only for a job with `layers`; this job has one `sheet`",
                ));
            }
            (None, false) => {
                return Err(Error::request(
                    job_file,
                    field("layer"),
                    format!(
                        "missing; expected one of the job's layers: {}",
                        layers.join(", ")
                    ),
                ));
            }
            (Some(l), false) if !layers.contains(&l.as_str()) => {
                return Err(Error::request(
                    job_file,
                    field("layer"),
                    format!(
                        "`{l}` is not one of the job's layers: {}",
                        layers.join(", ")
                    ),
                ));
            }
            _ => {}
        }
        let key = (lock.frame, lock.layer.as_deref());
        if let Some(prev) = seen.iter().position(|k| *k == key) {
            return Err(Error::request(
                job_file,
                field("frame"),
                format!(
                    "frame {} is already locked by locked[{prev}]; lock each frame once",
                    lock.frame
                ),
            ));
        }
        seen.push(key);
        let mut entry = Map::new();
        entry.insert("frame".into(), json!(lock.frame));
        entry.insert("file".into(), json!(lock.file));
        if let Some(l) = &lock.layer {
            entry.insert("layer".into(), json!(l));
        }
        out.push(Value::Object(entry));
    }
    Ok(out)
}

/// One layer of a layered Aseprite job: a layer's own `ExportSpriteSheet`
/// of the sprite. `name` follows `pixtween/1`'s layer-name rule (the
/// extension maps Aseprite's names, which may hold spaces, to safe ones);
/// `role` is `lines` or `fill` (required).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct AsepriteLayer {
    pub name: String,
    pub sheet: String,
    pub role: String,
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct FrameRange {
    pub from: u32,
    pub to: u32,
}

/// A sprite sheet as Aseprite's `JSON_ARRAY` export writes it.
#[derive(Clone, Debug, Deserialize)]
pub struct Sheet {
    pub frames: Vec<aseprite::Frame>,
    pub meta: Meta,
}

/// `meta` of a sheet; every field Aseprite may omit is optional.
#[derive(Clone, Debug, Deserialize)]
pub struct Meta {
    pub size: aseprite::Dimensions,
    #[serde(default)]
    pub format: Option<String>,
    #[serde(default)]
    pub scale: Option<String>,
    #[serde(default)]
    pub image: Option<String>,
    #[serde(default, rename = "frameTags")]
    pub frame_tags: Vec<Tag>,
    #[serde(default)]
    pub layers: Vec<LayerInfo>,
    #[serde(default)]
    pub slices: Vec<Slice>,
}

/// A frame tag. `direction` is kept as text: `forward`, `reverse`,
/// `pingpong`, `pingpong_reverse` or anything a later Aseprite adds.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq, Eq)]
pub struct Tag {
    pub name: String,
    pub from: u32,
    pub to: u32,
    #[serde(default)]
    pub direction: String,
}

#[derive(Clone, Debug, Deserialize)]
pub struct LayerInfo {
    pub name: String,
}

#[derive(Clone, Debug, Deserialize)]
pub struct Slice {
    pub name: String,
    #[serde(default)]
    pub keys: Vec<SliceKey>,
}

#[derive(Clone, Copy, Debug, Deserialize)]
pub struct SliceKey {
    pub frame: u32,
    pub bounds: Bounds,
    #[serde(default)]
    pub pivot: Option<IPoint>,
}

/// Slice bounds; `x`, `y` may be negative (a slice may reach off canvas).
#[derive(Clone, Copy, Debug, Deserialize)]
pub struct Bounds {
    pub x: i64,
    pub y: i64,
    pub w: i64,
    pub h: i64,
}

#[derive(Clone, Copy, Debug, Deserialize)]
pub struct IPoint {
    pub x: i64,
    pub y: i64,
}

/// An anchor position in source pixel coordinates (integer = pixel centre).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnchorPos {
    pub x: f64,
    pub y: f64,
}

impl SliceKey {
    /// The anchor of this key: pivot if any (relative to the bounds'
    /// origin), else the centre of the bounds in pixel-centre coordinates.
    pub fn anchor(&self) -> AnchorPos {
        match self.pivot {
            Some(p) => AnchorPos {
                x: (self.bounds.x + p.x) as f64,
                y: (self.bounds.y + p.y) as f64,
            },
            None => AnchorPos {
                x: self.bounds.x as f64 + (self.bounds.w - 1) as f64 / 2.0,
                y: self.bounds.y as f64 + (self.bounds.h - 1) as f64 / 2.0,
            },
        }
    }
}

/// Parses sheet JSON text. `file` names the sheet in errors.
pub fn parse_sheet(text: &str, file: &Path) -> Result<Sheet> {
    let value: Value = serde_json::from_str(text)
        .map_err(|e| Error::request(file, None, format!("not valid JSON: {e}")))?;
    if value.get("frames").is_some_and(Value::is_object) {
        return Err(Error::request(
            file,
            Some("frames".to_string()),
            "frames is an object (JSON_HASH); export the sheet with dataFormat = JSON_ARRAY",
        ));
    }
    let sheet: Sheet = serde_json::from_value(value).map_err(|e| {
        Error::request(file, None, format!("not an Aseprite JSON_ARRAY sheet: {e}"))
    })?;
    if sheet.frames.is_empty() {
        return Err(Error::request(
            file,
            Some("frames".to_string()),
            "the sheet has no frames",
        ));
    }
    if let Some(scale) = &sheet.meta.scale
        && scale.trim() != "1"
    {
        return Err(Error::request(
            file,
            Some("meta.scale".to_string()),
            format!("sheet exported at scale {scale}; export at scale 1"),
        ));
    }
    for (i, f) in sheet.frames.iter().enumerate() {
        if f.rotated {
            return Err(Error::request(
                file,
                Some(format!("frames[{i}].rotated")),
                "rotated frames are not supported; export without rotation",
            ));
        }
    }
    for (i, s) in sheet.meta.slices.iter().enumerate() {
        if s.keys.is_empty() {
            return Err(Error::request(
                file,
                Some(format!("meta.slices[{i}].keys")),
                "a slice without keys",
            ));
        }
        for (k, key) in s.keys.iter().enumerate() {
            if key.bounds.w < 1 || key.bounds.h < 1 {
                return Err(Error::request(
                    file,
                    Some(format!("meta.slices[{i}].keys[{k}].bounds")),
                    "slice bounds must be at least 1×1",
                ));
            }
        }
    }
    Ok(sheet)
}

/// One anchor's keys: 0-based frame → position, plus where each came from.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timeline {
    pub keys: BTreeMap<u32, AnchorPos>,
}

impl Timeline {
    /// The value in effect on `frame`: the last key at or before it, else
    /// the first key.
    pub fn at(&self, frame: u32) -> Option<AnchorPos> {
        self.keys
            .range(..=frame)
            .next_back()
            .or_else(|| self.keys.iter().next())
            .map(|(_, p)| *p)
    }
}

/// Splits `NAME@F` into (`NAME`, 0-based frame). `None` when the name has no
/// `@` followed by digits; `Some(Err)` for `@0`.
fn split_at_frame(name: &str) -> Option<std::result::Result<(&str, u32), String>> {
    let (base, num) = name.rsplit_once('@')?;
    if num.is_empty() || !num.bytes().all(|b| b.is_ascii_digit()) || base.is_empty() {
        return None;
    }
    match num.parse::<u32>() {
        Ok(f) if f >= 1 => Some(Ok((base, f - 1))),
        _ => Some(Err(format!("`{name}`: frame numbers after `@` start at 1"))),
    }
}

/// The anchors of a sheet: name → keys. Keys from a slice's own keys and
/// from `NAME@F` slices are merged; two keys of one anchor on one frame must
/// agree.
pub fn anchor_timelines(sheet: &Sheet, file: &Path) -> Result<BTreeMap<String, Timeline>> {
    let mut out: BTreeMap<String, Timeline> = BTreeMap::new();
    // Visit slices sorted by name so the result never depends on their order.
    let mut order: Vec<usize> = (0..sheet.meta.slices.len()).collect();
    order.sort_by(|&a, &b| sheet.meta.slices[a].name.cmp(&sheet.meta.slices[b].name));
    for i in order {
        let slice = &sheet.meta.slices[i];
        let field = format!("meta.slices[{i}].name");
        let events: Vec<(String, u32, AnchorPos)> = match split_at_frame(&slice.name) {
            Some(Err(msg)) => return Err(Error::request(file, Some(field), msg)),
            Some(Ok((base, frame))) => {
                // A `NAME@F` slice: its value on frame F is the pose.
                let key = slice
                    .keys
                    .iter()
                    .filter(|k| k.frame <= frame)
                    .max_by_key(|k| k.frame);
                let key = key.or_else(|| slice.keys.iter().min_by_key(|k| k.frame));
                key.map(|k| vec![(base.to_string(), frame, k.anchor())])
                    .unwrap_or_default()
            }
            None => slice
                .keys
                .iter()
                .map(|k| (slice.name.clone(), k.frame, k.anchor()))
                .collect(),
        };
        for (name, frame, pos) in events {
            let tl = out.entry(name.clone()).or_default();
            if let Some(old) = tl.keys.get(&frame) {
                if *old != pos {
                    return Err(Error::request(
                        file,
                        Some(field),
                        format!(
                            "anchor `{name}` has two different positions on frame {} ({}, {}) and ({}, {})",
                            frame + 1,
                            old.x,
                            old.y,
                            pos.x,
                            pos.y
                        ),
                    ));
                }
            } else {
                tl.keys.insert(frame, pos);
            }
        }
    }
    if out.is_empty() {
        return Err(Error::request(
            file,
            Some("meta.slices".to_string()),
            "no anchors: add slices (export with listSlices = true)",
        ));
    }
    Ok(out)
}

/// What a conversion produced: the `pixtween/1` request (its `source` is
/// `source.png` next to it, a mask, if any, `mask.png`), the source pixels,
/// and the sidecar with frame durations for the importer.
#[derive(Clone, Debug)]
pub struct Conversion {
    pub request: Value,
    pub source: image::RgbaImage,
    /// The mask file to copy next to the request as `mask.png`, if any.
    pub mask: Option<PathBuf>,
    pub sidecar: Value,
    /// A layered job's layers (job order, top first): each layer's name and
    /// its `source_frame` image, written as [`layer_source_file`] next to
    /// the request. Empty for a single-sheet job (then `source` is used).
    pub layers: Vec<(String, image::RgbaImage)>,
    /// The sheet frames the request produces.
    pub range: FrameRange,
}

/// Where a layered job's layer image goes, relative to the request:
/// `layers/<name>.png` (names are `[A-Za-z0-9_-]`, unique ignoring case).
pub fn layer_source_file(name: &str) -> String {
    format!("layers/{name}.png")
}

fn pos_json(p: AnchorPos) -> Value {
    json!({"x": p.x, "y": p.y})
}

/// Builds the request from a parsed job and sheet. `image` is the decoded
/// sheet PNG; `mask` the resolved mask path if the features name one.
pub fn convert(
    job: &AsepriteJob,
    job_file: &Path,
    sheet: &Sheet,
    sheet_file: &Path,
    image: &image::RgbaImage,
    mask: Option<PathBuf>,
) -> Result<Conversion> {
    convert_limited(
        job,
        job_file,
        sheet,
        sheet_file,
        image,
        mask,
        &Limits::default(),
    )
}

/// [`convert`] with explicit [`Limits`] (frames, frame size).
pub fn convert_limited(
    job: &AsepriteJob,
    job_file: &Path,
    sheet: &Sheet,
    sheet_file: &Path,
    image: &image::RgbaImage,
    mask: Option<PathBuf>,
    limits: &Limits,
) -> Result<Conversion> {
    if job.format != JOB_FORMAT {
        return Err(Error::request(
            job_file,
            Some("format".to_string()),
            format!("expected `{JOB_FORMAT}`, found `{}`", job.format),
        ));
    }
    if let Some(layer) = &job.layer
        && !sheet.meta.layers.is_empty()
        && !sheet.meta.layers.iter().any(|l| &l.name == layer)
    {
        return Err(Error::request(
            job_file,
            Some("layer".to_string()),
            format!("the sheet has no layer `{layer}`"),
        ));
    }
    let count = sheet.frames.len() as u32;
    if job.source_frame >= count {
        return Err(Error::request(
            job_file,
            Some("source_frame".to_string()),
            format!(
                "frame {} does not exist; the sheet has {count} frames (0-based)",
                job.source_frame
            ),
        ));
    }
    let timelines = anchor_timelines(sheet, sheet_file)?;
    let key_frames: BTreeSet<u32> = timelines
        .values()
        .flat_map(|t| t.keys.keys().copied())
        .collect();
    let range = match job.frames {
        Some(r) => r,
        None => FrameRange {
            from: job.source_frame,
            to: key_frames
                .iter()
                .next_back()
                .copied()
                .unwrap_or(job.source_frame)
                .max(job.source_frame),
        },
    };
    if range.from > range.to {
        return Err(Error::request(
            job_file,
            Some("frames".to_string()),
            "`from` is after `to`",
        ));
    }
    if range.to >= limits.max_frames {
        return Err(Error::too_large(
            job_file,
            Some("frames.to".to_string()),
            format!("frames are numbered below {}", limits.max_frames),
        ));
    }
    let mut frames: BTreeSet<u32> = key_frames.range(range.from..=range.to).copied().collect();
    frames.insert(range.from);
    frames.insert(range.to);

    // Rest pose: every anchor's value on the source frame.
    let mut anchors = Map::new();
    let mut prev: BTreeMap<&str, AnchorPos> = BTreeMap::new();
    for (name, tl) in &timelines {
        if let Some(p) = tl.at(job.source_frame) {
            anchors.insert(name.clone(), pos_json(p));
            prev.insert(name.as_str(), p);
        }
    }
    let mut keyframes = Vec::new();
    for (i, &f) in frames.iter().enumerate() {
        let mut moved = Map::new();
        for (name, tl) in &timelines {
            if let Some(p) = tl.at(f)
                && prev.get(name.as_str()) != Some(&p)
            {
                moved.insert(name.clone(), pos_json(p));
                prev.insert(name.as_str(), p);
            }
        }
        let mut kf = Map::new();
        kf.insert("frame".into(), json!(f));
        if !moved.is_empty() {
            kf.insert("anchors".into(), Value::Object(moved));
        }
        if i > 0
            && let Some(e) = &job.easing
        {
            kf.insert("easing".into(), json!(e));
        }
        keyframes.push(Value::Object(kf));
    }

    let mut req = Map::new();
    req.insert("format".into(), json!("pixtween/1"));
    req.insert("source".into(), json!("source.png"));
    req.insert("anchors".into(), Value::Object(anchors));
    req.insert("keyframes".into(), Value::Array(keyframes));
    if let Some(m) = &job.method {
        req.insert("method".into(), json!(m));
    }
    if let Some(d) = &job.deformation {
        req.insert("deformation".into(), json!(d));
    }
    if let Some(features) = &job.features {
        let mut features = features.clone();
        if mask.is_some()
            && let Some(obj) = features.as_object_mut()
        {
            obj.insert("mask".into(), json!("mask.png"));
        }
        req.insert("features".into(), features);
    }

    let locked = locked_entries(job, job_file, range, &[])?;
    if !locked.is_empty() {
        req.insert("locked".into(), Value::Array(locked));
    }

    let source = cut_frame_limited(sheet, sheet_file, image, job.source_frame, limits)?;

    let last_duration = sheet.frames.last().map(|f| f.duration).unwrap_or(100);
    let durations: Vec<Value> = (range.from..=range.to)
        .map(|f| {
            let d = sheet
                .frames
                .get(f as usize)
                .map(|fr| fr.duration)
                .unwrap_or(last_duration);
            json!({"frame": f, "duration_ms": d})
        })
        .collect();
    let sidecar = json!({
        "format": SIDECAR_FORMAT,
        "sheet": job.sheet,
        "layer": job.layer,
        "source_frame": job.source_frame,
        "from": range.from,
        "to": range.to,
        "keyframes": frames.iter().collect::<Vec<_>>(),
        "frames": durations,
        "tags": sheet.meta.frame_tags,
    });
    Ok(Conversion {
        request: Value::Object(req),
        source,
        mask,
        sidecar,
        layers: Vec::new(),
        range,
    })
}

/// Frame `index` of the sheet as a `sourceSize` image (trimmed frames are
/// placed back at `spriteSourceSize`); fully transparent pixels become
/// `[0, 0, 0, 0]`.
pub fn cut_frame(
    sheet: &Sheet,
    sheet_file: &Path,
    image: &image::RgbaImage,
    index: u32,
) -> Result<image::RgbaImage> {
    cut_frame_limited(sheet, sheet_file, image, index, &Limits::default())
}

/// [`cut_frame`] with explicit [`Limits`]: the frame's canvas must be within
/// `max_side` and `max_pixels` before it is allocated.
pub fn cut_frame_limited(
    sheet: &Sheet,
    sheet_file: &Path,
    image: &image::RgbaImage,
    index: u32,
    limits: &Limits,
) -> Result<image::RgbaImage> {
    let field = Some(format!("frames[{index}]"));
    let f = sheet
        .frames
        .get(index as usize)
        .ok_or_else(|| Error::request(sheet_file, field.clone(), "no such frame"))?;
    let (sw, sh) = (f.source_size.w, f.source_size.h);
    if sw == 0 || sh == 0 {
        return Err(Error::request(sheet_file, field, "empty frame"));
    }
    if !crate::raster::io::size_within(sw, sh, limits) {
        return Err(Error::too_large(
            sheet_file,
            field,
            format!(
                "frame is {sw}×{sh}; at most {} per side and {} pixels",
                limits.max_side, limits.max_pixels
            ),
        ));
    }
    let r = f.frame;
    let ss = f.sprite_source_size;
    let fits_sheet = u64::from(r.x) + u64::from(r.w) <= u64::from(image.width())
        && u64::from(r.y) + u64::from(r.h) <= u64::from(image.height());
    let fits_canvas = u64::from(ss.x) + u64::from(r.w) <= u64::from(sw)
        && u64::from(ss.y) + u64::from(r.h) <= u64::from(sh);
    if !fits_sheet || !fits_canvas {
        return Err(Error::request(
            sheet_file,
            field,
            format!(
                "frame rectangle {}×{} at ({}, {}) does not fit the {}×{} sheet image or its {sw}×{sh} canvas",
                r.w,
                r.h,
                r.x,
                r.y,
                image.width(),
                image.height()
            ),
        ));
    }
    let mut out = image::RgbaImage::new(sw, sh);
    for y in 0..r.h {
        for x in 0..r.w {
            let mut px = *image.get_pixel(r.x + x, r.y + y);
            if px.0[3] == 0 {
                // Transparent carries no colour (indexed sheets decode it as
                // white with alpha 0): store the crate's TRANSPARENT.
                px = image::Rgba(crate::raster::TRANSPARENT);
            }
            out.put_pixel(ss.x + x, ss.y + y, px);
        }
    }
    Ok(out)
}

/// The sheet PNG named by `meta.image`: only its file name is used, looked
/// up next to the sheet JSON (Aseprite writes the texture's file name; an
/// older or scripted export may write a path that no longer exists once the
/// job folder moved). Without `meta.image`, the sheet's name with `.png`.
pub fn sheet_image_name(sheet: &Sheet, sheet_rel: &str) -> String {
    let from_meta = sheet
        .meta
        .image
        .as_deref()
        .and_then(|s| s.rsplit(['/', '\\']).next())
        .filter(|s| !s.is_empty() && *s != "." && *s != "..")
        .map(str::to_string);
    from_meta.unwrap_or_else(|| {
        let p = Path::new(sheet_rel);
        let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("sheet");
        format!("{stem}.png")
    })
}

/// Decodes a PNG after checking its size against the default
/// [`Limits::max_sheet_pixels`].
pub fn load_png(path: &Path) -> Result<image::RgbaImage> {
    load_png_limited(path, &Limits::default())
}

/// Decodes a sheet PNG after checking the size in its header against
/// `limits.max_sheet_pixels` (nothing is allocated for a bigger one).
pub fn load_png_limited(path: &Path, limits: &Limits) -> Result<image::RgbaImage> {
    let file =
        std::fs::File::open(path).map_err(|e| Error::image(path, format!("cannot open: {e}")))?;
    load_png_file(file, path, limits)
}

/// [`load_png_limited`] from an opened `file` (`path` names it): the size
/// is read from the header and the pixels decoded from the same handle.
pub fn load_png_file(
    mut file: std::fs::File,
    path: &Path,
    limits: &Limits,
) -> Result<image::RgbaImage> {
    use std::io::{BufReader, Seek, SeekFrom};
    let header = file
        .try_clone()
        .map_err(|e| Error::image(path, format!("cannot read: {e}")))?;
    let reader = image::ImageReader::new(BufReader::new(header))
        .with_guessed_format()
        .map_err(|e| Error::image(path, format!("cannot read: {e}")))?;
    if reader.format() != Some(image::ImageFormat::Png) {
        return Err(Error::image(path, "not a PNG file"));
    }
    let (w, h) = reader
        .into_dimensions()
        .map_err(|e| Error::image(path, format!("not a readable PNG: {e}")))?;
    if u64::from(w) * u64::from(h) > limits.max_sheet_pixels {
        return Err(Error::too_large(
            path,
            None,
            format!(
                "image is {w}×{h}; at most {} pixels",
                limits.max_sheet_pixels
            ),
        ));
    }
    file.seek(SeekFrom::Start(0))
        .map_err(|e| Error::image(path, format!("cannot read: {e}")))?;
    let img = image::ImageReader::with_format(BufReader::new(file), image::ImageFormat::Png)
        .decode()
        .map_err(|e| Error::image(path, format!("not a readable PNG: {e}")))?;
    Ok(img.to_rgba8())
}

/// Reads a UTF-8 text file of at most `max` bytes; reading stops past
/// `max` even if the file grows while it is read (or is not a regular file).
pub fn read_text_limited(path: &Path, max: u64) -> Result<String> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    read_text_file(file, path, max)
}

/// [`read_text_limited`] from an opened `file` (`path` names it).
pub fn read_text_file(file: std::fs::File, path: &Path, max: u64) -> Result<String> {
    use std::io::Read;
    let mut bytes = Vec::new();
    file.take(max.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > max {
        return Err(Error::too_large(
            path,
            None,
            format!("larger than {max} bytes"),
        ));
    }
    String::from_utf8(bytes).map_err(|_| Error::request(path, None, "not UTF-8 text"))
}

/// A file a job names, opened: the handle to read, and its path for
/// messages (and for the request, where a path is written).
#[derive(Debug)]
pub struct Resolved {
    pub file: std::fs::File,
    pub path: PathBuf,
}

/// Opens a file named by a job file inside the job folder; supplied by the
/// caller (the daemon opens it beneath the job folder's handle,
/// [`crate::protocol::sealed`]). Everything read from the file is read
/// from the returned handle.
pub type Resolve<'a> = &'a dyn Fn(&str, &Path, &str) -> Result<Resolved>;

/// Reads an Aseprite job file and everything it names and converts it.
/// `resolve(relative_path, file_naming_it, field)` must refuse anything
/// outside the job folder.
pub fn convert_job(job_file: &Path, job_text: &str, resolve: Resolve<'_>) -> Result<Conversion> {
    convert_job_limited(job_file, job_text, resolve, &Limits::default())
}

/// [`convert_job`] with explicit [`Limits`] (sheet JSON bytes, sheet
/// pixels, frames, frame size).
pub fn convert_job_limited(
    job_file: &Path,
    job_text: &str,
    resolve: Resolve<'_>,
    limits: &Limits,
) -> Result<Conversion> {
    let raw: Value = serde_json::from_str(job_text)
        .map_err(|e| Error::request(job_file, None, format!("not valid JSON: {e}")))?;
    check_sheet_or_layers(&raw, job_file, limits)?;
    let job: AsepriteJob = serde_json::from_str(job_text).map_err(|e| {
        let msg = e.to_string();
        let field = msg
            .split('`')
            .nth(1)
            .filter(|_| msg.starts_with("unknown field") || msg.starts_with("missing field"))
            .map(str::to_string);
        Error::request(job_file, field, msg)
    })?;
    if job.format != JOB_FORMAT {
        return Err(Error::request(
            job_file,
            Some("format".to_string()),
            format!("expected `{JOB_FORMAT}`, found `{}`", job.format),
        ));
    }
    if let Some(layers) = &job.layers {
        return convert_layered_job(&job, layers, job_file, resolve, limits);
    }
    let (sheet, sheet_file) = load_sheet(&job.sheet, job_file, "sheet", resolve, limits)?;
    let image = load_sheet_image(&sheet, &job.sheet, &sheet_file, resolve, limits)?;
    let mask = resolve_mask(&job, job_file, resolve)?;
    let mut conv = convert_limited(&job, job_file, &sheet, &sheet_file, &image, mask, limits)?;
    resolve_locked(&job, job_file, resolve, &mut conv)?;
    Ok(conv)
}

/// Resolves every locked frame's file inside the job folder, checks it is
/// a PNG of the source's size, and puts its resolved path in the request.
fn resolve_locked(
    job: &AsepriteJob,
    job_file: &Path,
    resolve: Resolve<'_>,
    conv: &mut Conversion,
) -> Result<()> {
    let (w, h) = (conv.source.width(), conv.source.height());
    let Some(Value::Array(entries)) = conv.request.get_mut("locked") else {
        return Ok(());
    };
    for (i, (lock, entry)) in job.locked.iter().zip(entries.iter_mut()).enumerate() {
        let field = format!("locked[{i}].file");
        let Resolved { file, path } = resolve(&lock.file, job_file, &field)?;
        let size = image::ImageReader::new(std::io::BufReader::new(file))
            .with_guessed_format()
            .map_err(image::ImageError::IoError)
            .and_then(|r| r.into_dimensions())
            .map_err(|e| {
                Error::request(
                    job_file,
                    Some(field.clone()),
                    format!("`{}` is not a readable PNG: {e}", lock.file),
                )
            })?;
        if size != (w, h) {
            return Err(Error::request(
                job_file,
                Some(field),
                format!(
                    "`{}` is {}×{}; a locked frame must be the sheet's frame size {w}×{h}",
                    lock.file, size.0, size.1
                ),
            ));
        }
        entry["file"] = json!(path.to_string_lossy());
    }
    Ok(())
}

/// Checks the `sheet` / `layer` / `layers` fields of a job before it is
/// deserialized, so every mistake names its field: exactly one of `sheet`
/// and `layers`; `layer` only with `sheet`; each `layers[i]` an object of
/// exactly `name` (`[A-Za-z0-9_-]{1,64}`, unique ignoring ASCII case, as in
/// `pixtween/1`), `sheet` (a string) and `role` (`lines` | `fill`), at most
/// one `lines`; at most `limits.max_anchors` layers (`pixtween/1`'s bound).
fn check_sheet_or_layers(raw: &Value, job_file: &Path, limits: &Limits) -> Result<()> {
    let bad = |field: String, msg: String| Error::request(job_file, Some(field), msg);
    let Some(obj) = raw.as_object() else {
        return Err(Error::request(job_file, None, "must be a JSON object"));
    };
    let layers = match (obj.get("sheet"), obj.get("layers")) {
        (Some(_), Some(_)) => {
            return Err(bad(
                "layers".into(),
                "give either `sheet` (one layer) or `layers`, not both".into(),
            ));
        }
        (None, None) => {
            return Err(bad(
                "sheet".into(),
                "missing: give `sheet` (one layer's sheet) or `layers`".into(),
            ));
        }
        (Some(_), None) => return Ok(()),
        (None, Some(l)) => l,
    };
    if obj.contains_key("layer") {
        return Err(bad(
            "layer".into(),
            "`layer` goes with `sheet`; a layered job names its layers in `layers`".into(),
        ));
    }
    let Some(items) = layers.as_array() else {
        return Err(bad("layers".into(), "must be an array of layers".into()));
    };
    if items.is_empty() {
        return Err(bad("layers".into(), "expected at least one layer".into()));
    }
    if items.len() > limits.max_anchors {
        return Err(Error::too_large(
            job_file,
            Some("layers".to_string()),
            format!(
                "{} layers; at most {} are allowed",
                items.len(),
                limits.max_anchors
            ),
        ));
    }
    let mut names: Vec<&str> = Vec::with_capacity(items.len());
    let mut lines: Option<usize> = None;
    for (i, item) in items.iter().enumerate() {
        let at = |key: &str| format!("layers[{i}].{key}");
        let Some(layer) = item.as_object() else {
            return Err(bad(
                format!("layers[{i}]"),
                "must be a layer object {\"name\": …, \"sheet\": …, \"role\": …}".into(),
            ));
        };
        if let Some(key) = layer
            .keys()
            .find(|k| !matches!(k.as_str(), "name" | "sheet" | "role"))
        {
            return Err(bad(
                at(key),
                format!("unknown field `{key}`; a layer has `name`, `sheet` and `role`"),
            ));
        }
        let name_rule = format!(
            "a layer name of 1 to {MAX_LAYER_NAME_CHARS} characters from A-Z, a-z, 0-9, `_` and `-`"
        );
        let name = match layer.get("name") {
            Some(Value::String(n))
                if (1..=MAX_LAYER_NAME_CHARS).contains(&n.chars().count())
                    && n.chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') =>
            {
                n.as_str()
            }
            Some(_) => return Err(bad(at("name"), format!("expected {name_rule}"))),
            None => return Err(bad(at("name"), format!("missing: {name_rule}"))),
        };
        if let Some(prev) = names.iter().position(|n| n.eq_ignore_ascii_case(name)) {
            return Err(bad(
                at("name"),
                format!(
                    "layer name `{name}` is already used by layers[{prev}] (names are folder names and must differ, ignoring case)"
                ),
            ));
        }
        names.push(name);
        match layer.get("sheet") {
            Some(Value::String(_)) => {}
            Some(_) => return Err(bad(at("sheet"), "must be a file name".into())),
            None => return Err(bad(at("sheet"), "missing: the layer's sheet JSON".into())),
        }
        match layer.get("role").and_then(Value::as_str) {
            Some("lines") => {
                if let Some(prev) = lines {
                    return Err(bad(
                        at("role"),
                        format!(
                            "only one layer may have role `lines`; layers[{prev}] already has it"
                        ),
                    ));
                }
                lines = Some(i);
            }
            Some("fill") => {}
            _ => {
                return Err(bad(
                    at("role"),
                    "expected `lines` or `fill` (required)".into(),
                ));
            }
        }
    }
    if lines.is_some() && obj.contains_key("features") {
        return Err(bad(
            "features".into(),
            "a job with a `lines` layer takes its feature lines from that layer; leave `features` out"
                .into(),
        ));
    }
    Ok(())
}

/// The job's `features.mask` file resolved inside the job folder, if any.
fn resolve_mask(
    job: &AsepriteJob,
    job_file: &Path,
    resolve: Resolve<'_>,
) -> Result<Option<PathBuf>> {
    match job.features.as_ref().and_then(|f| f.get("mask")) {
        Some(Value::String(m)) => Ok(Some(resolve(m, job_file, "features.mask")?.path)),
        Some(_) => Err(Error::request(
            job_file,
            Some("features.mask".to_string()),
            "must be a file name",
        )),
        None => Ok(None),
    }
}

/// Reads sheet JSON `rel` (named by `file` at `field`) within the limits.
fn load_sheet(
    rel: &str,
    file: &Path,
    field: &str,
    resolve: Resolve<'_>,
    limits: &Limits,
) -> Result<(Sheet, PathBuf)> {
    let Resolved {
        file: handle,
        path: sheet_file,
    } = resolve(rel, file, field)?;
    let len = handle
        .metadata()
        .map_err(|e| Error::io(&sheet_file, e))?
        .len();
    if len > limits.max_json_bytes {
        return Err(Error::too_large(
            &sheet_file,
            None,
            format!("larger than {} bytes", limits.max_json_bytes),
        ));
    }
    let text = read_text_file(handle, &sheet_file, limits.max_json_bytes)?;
    let sheet = parse_sheet(&text, &sheet_file)?;
    Ok((sheet, sheet_file))
}

/// Decodes the PNG of sheet `rel` (see [`sheet_image_name`]).
fn load_sheet_image(
    sheet: &Sheet,
    rel: &str,
    sheet_file: &Path,
    resolve: Resolve<'_>,
    limits: &Limits,
) -> Result<image::RgbaImage> {
    let image_name = sheet_image_name(sheet, rel);
    let sheet_dir = Path::new(rel).parent().unwrap_or(Path::new(""));
    let image_rel = sheet_dir.join(&image_name);
    let Resolved { file, path } = resolve(&image_rel.to_string_lossy(), sheet_file, "meta.image")?;
    load_png_file(file, &path, limits)
}

/// Why sheet `other` cannot be a layer of the same sprite as `first`
/// (frame count, each frame's `sourceSize` and duration must agree).
fn sheet_mismatch(first: &Sheet, other: &Sheet) -> Option<String> {
    if first.frames.len() != other.frames.len() {
        return Some(format!(
            "it has {} frames but layers[0].sheet has {}",
            other.frames.len(),
            first.frames.len()
        ));
    }
    for (f, (a, b)) in first.frames.iter().zip(&other.frames).enumerate() {
        if (a.source_size.w, a.source_size.h) != (b.source_size.w, b.source_size.h) {
            return Some(format!(
                "frame {f} is {}×{} (sourceSize) but {}×{} in layers[0].sheet",
                b.source_size.w, b.source_size.h, a.source_size.w, a.source_size.h
            ));
        }
        if a.duration != b.duration {
            return Some(format!(
                "frame {f} lasts {} ms but {} ms in layers[0].sheet",
                b.duration, a.duration
            ));
        }
    }
    None
}

/// A layered job (`layers` instead of `sheet`, `docs/protocol.md`): anchors,
/// keyframes, tags and durations come from the first sheet exactly as for a
/// single-sheet job; every sheet must be an export of the same sprite (same
/// frame count, `sourceSize`s and durations, else `bad_request` naming
/// `layers[i].sheet`), and each gives its layer's `source_frame` image. The
/// request names the layers instead of `source` (the `pixtween/1` layered
/// form), the sidecar lists them with their output folders. Sheets are
/// read one at a time, so at most one sheet image is held.
fn convert_layered_job(
    job: &AsepriteJob,
    layers: &[AsepriteLayer],
    job_file: &Path,
    resolve: Resolve<'_>,
    limits: &Limits,
) -> Result<Conversion> {
    let mask = resolve_mask(job, job_file, resolve)?;
    let mut conv: Option<Conversion> = None;
    let mut first: Option<Sheet> = None;
    let mut images: Vec<(String, image::RgbaImage)> = Vec::with_capacity(layers.len());
    for (i, layer) in layers.iter().enumerate() {
        let field = format!("layers[{i}].sheet");
        let (sheet, sheet_file) = load_sheet(&layer.sheet, job_file, &field, resolve, limits)?;
        if let Some(f) = &first
            && let Some(why) = sheet_mismatch(f, &sheet)
        {
            return Err(Error::request(
                job_file,
                Some(field),
                format!(
                    "`{}` is not a sheet of the same sprite as `{}`: {why}",
                    layer.sheet, layers[0].sheet
                ),
            ));
        }
        let image = load_sheet_image(&sheet, &layer.sheet, &sheet_file, resolve, limits)?;
        match &conv {
            None => {
                let mut one = job.clone();
                one.layers = None;
                one.sheet = layer.sheet.clone();
                // Layer locks are checked below, against the layer names.
                one.locked = Vec::new();
                let c = convert_limited(
                    &one,
                    job_file,
                    &sheet,
                    &sheet_file,
                    &image,
                    mask.clone(),
                    limits,
                )?;
                images.push((layer.name.clone(), c.source.clone()));
                conv = Some(c);
                first = Some(sheet);
            }
            Some(_) => {
                let frame =
                    cut_frame_limited(&sheet, &sheet_file, &image, job.source_frame, limits)?;
                images.push((layer.name.clone(), frame));
            }
        }
    }
    let mut conv = conv.ok_or_else(|| {
        Error::request(
            job_file,
            Some("layers".to_string()),
            "expected at least one layer",
        )
    })?;
    let entries: Vec<Value> = layers
        .iter()
        .map(|l| json!({"name": l.name, "source": layer_source_file(&l.name), "role": l.role}))
        .collect();
    if let Some(req) = conv.request.as_object_mut() {
        // Rebuilt so `layers` stands where `source` stood.
        let old = std::mem::take(req);
        for (k, v) in old {
            if k == "source" {
                req.insert("layers".into(), Value::Array(entries.clone()));
            } else {
                req.insert(k, v);
            }
        }
    }
    if let Some(side) = conv.sidecar.as_object_mut() {
        side.insert("sheet".into(), json!(layers[0].sheet));
        let listed: Vec<Value> = layers
            .iter()
            .map(|l| json!({"name": l.name, "dir": l.name}))
            .collect();
        side.insert("layers".into(), Value::Array(listed));
    }
    if let Some((_, top)) = images.first() {
        // `source` of a layered conversion: the layers stacked (top first).
        let mut stacked = top.clone();
        for (_, img) in images.iter().skip(1) {
            for (o, c) in stacked.pixels_mut().zip(img.pixels()) {
                if o.0[3] == 0 {
                    *o = *c;
                }
            }
        }
        conv.source = stacked;
    }
    conv.layers = images;
    if !job.locked.is_empty() {
        let range = conv.range;
        let names: Vec<&str> = layers.iter().map(|l| l.name.as_str()).collect();
        let locked = locked_entries(job, job_file, range, &names)?;
        if let Some(req) = conv.request.as_object_mut() {
            req.insert("locked".into(), Value::Array(locked));
        }
        resolve_locked(job, job_file, resolve, &mut conv)?;
    }
    Ok(conv)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn sheet(slices: &str, frames: usize) -> Sheet {
        let fr: Vec<String> = (0..frames)
            .map(|i| {
                format!(
                    r#"{{"filename": "{i}", "frame": {{"x": {}, "y": 0, "w": 4, "h": 3}}, "rotated": false,
                    "trimmed": false, "spriteSourceSize": {{"x": 0, "y": 0, "w": 4, "h": 3}},
                    "sourceSize": {{"w": 4, "h": 3}}, "duration": {}}}"#,
                    4 * i,
                    100 + i
                )
            })
            .collect();
        let text = format!(
            r##"{{"frames": [{}], "meta": {{"app": "x", "version": "1.3", "format": "RGBA8888",
            "size": {{"w": {}, "h": 3}}, "scale": "1", "slices": [{slices}],
            "frameTags": [{{"name": "t", "from": 0, "to": 1, "direction": "pingpong_reverse", "color": "#fff"}}]}}}}"##,
            fr.join(","),
            4 * frames
        );
        parse_sheet(&text, Path::new("s.json")).unwrap()
    }

    #[test]
    fn anchor_is_pivot_or_centre() {
        let k = SliceKey {
            frame: 0,
            bounds: Bounds {
                x: -2,
                y: 5,
                w: 4,
                h: 3,
            },
            pivot: Some(IPoint { x: 1, y: 2 }),
        };
        assert_eq!(k.anchor(), AnchorPos { x: -1.0, y: 7.0 });
        let k = SliceKey {
            frame: 0,
            bounds: Bounds {
                x: 4,
                y: 3,
                w: 1,
                h: 1,
            },
            pivot: None,
        };
        assert_eq!(k.anchor(), AnchorPos { x: 4.0, y: 3.0 });
        let k = SliceKey {
            frame: 0,
            bounds: Bounds {
                x: 4,
                y: 3,
                w: 4,
                h: 3,
            },
            pivot: None,
        };
        assert_eq!(k.anchor(), AnchorPos { x: 5.5, y: 4.0 });
    }

    #[test]
    fn named_slices_merge_with_keys_and_order_does_not_matter() {
        let a = r#"{"name": "p@3", "keys": [{"frame": 0, "bounds": {"x": 2, "y": 1, "w": 1, "h": 1}}]},
                   {"name": "p", "keys": [{"frame": 0, "bounds": {"x": 1, "y": 1, "w": 1, "h": 1}}]}"#;
        let b = r#"{"name": "p", "keys": [{"frame": 0, "bounds": {"x": 1, "y": 1, "w": 1, "h": 1}}]},
                   {"name": "p@3", "keys": [{"frame": 0, "bounds": {"x": 2, "y": 1, "w": 1, "h": 1}}]}"#;
        let ta = anchor_timelines(&sheet(a, 3), Path::new("s")).unwrap();
        let tb = anchor_timelines(&sheet(b, 3), Path::new("s")).unwrap();
        assert_eq!(ta, tb);
        let p = &ta["p"];
        assert_eq!(p.keys.keys().copied().collect::<Vec<_>>(), vec![0, 2]);
        assert_eq!(p.at(1), Some(AnchorPos { x: 1.0, y: 1.0 }));
        assert_eq!(p.at(5), Some(AnchorPos { x: 2.0, y: 1.0 }));
    }

    #[test]
    fn conflicting_keys_and_frame_zero_are_refused() {
        let c = r#"{"name": "p@1", "keys": [{"frame": 0, "bounds": {"x": 2, "y": 1, "w": 1, "h": 1}}]},
                   {"name": "p", "keys": [{"frame": 0, "bounds": {"x": 1, "y": 1, "w": 1, "h": 1}}]}"#;
        assert!(anchor_timelines(&sheet(c, 2), Path::new("s")).is_err());
        let z = r#"{"name": "p@0", "keys": [{"frame": 0, "bounds": {"x": 2, "y": 1, "w": 1, "h": 1}}]}"#;
        let e = anchor_timelines(&sheet(z, 2), Path::new("s")).unwrap_err();
        assert_eq!(e.field(), Some("meta.slices[0].name"));
        // A name with a non-numeric suffix is a plain anchor name.
        let plain = r#"{"name": "a@b", "keys": [{"frame": 0, "bounds": {"x": 2, "y": 1, "w": 1, "h": 1}}]}"#;
        assert!(
            anchor_timelines(&sheet(plain, 2), Path::new("s"))
                .unwrap()
                .contains_key("a@b")
        );
    }

    #[test]
    fn keyframes_list_moved_anchors_only_and_durations_follow_frames() {
        let s = sheet(
            r#"{"name": "a", "keys": [{"frame": 0, "bounds": {"x": 1, "y": 1, "w": 1, "h": 1}},
                                      {"frame": 2, "bounds": {"x": 2, "y": 1, "w": 1, "h": 1}}]},
               {"name": "b", "keys": [{"frame": 0, "bounds": {"x": 0, "y": 0, "w": 1, "h": 1}}]}"#,
            3,
        );
        let job = AsepriteJob {
            format: JOB_FORMAT.into(),
            sheet: "s.json".into(),
            layers: None,
            layer: None,
            source_frame: 0,
            frames: Some(FrameRange { from: 0, to: 4 }),
            method: Some("nearest".into()),
            easing: Some("ease-in".into()),
            deformation: Some("stretch".into()),
            features: None,
            locked: Vec::new(),
        };
        let img = image::RgbaImage::new(12, 3);
        let c = convert(
            &job,
            Path::new("job.json"),
            &s,
            Path::new("s.json"),
            &img,
            None,
        )
        .unwrap();
        let want = json!({"format": "pixtween/1", "source": "source.png",
            "anchors": {"a": {"x": 1.0, "y": 1.0}, "b": {"x": 0.0, "y": 0.0}},
            "keyframes": [{"frame": 0},
                          {"frame": 2, "anchors": {"a": {"x": 2.0, "y": 1.0}}, "easing": "ease-in"},
                          {"frame": 4, "easing": "ease-in"}],
            "method": "nearest", "deformation": "stretch"});
        assert_eq!(c.request, want);
        let d: Vec<u64> = c.sidecar["frames"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f["duration_ms"].as_u64().unwrap())
            .collect();
        assert_eq!(d, vec![100, 101, 102, 102, 102]);
        assert_eq!(c.sidecar["tags"][0]["direction"], "pingpong_reverse");
    }

    #[test]
    fn hash_sheets_and_bad_ranges_are_refused() {
        let e = parse_sheet(r#"{"frames": {"a": {}}, "meta": {}}"#, Path::new("s")).unwrap_err();
        assert_eq!(e.field(), Some("frames"));
        let s = sheet(
            r#"{"name": "a", "keys": [{"frame": 0, "bounds": {"x": 1, "y": 1, "w": 1, "h": 1}}]}"#,
            2,
        );
        let mut job = AsepriteJob {
            format: JOB_FORMAT.into(),
            sheet: "s.json".into(),
            layers: None,
            layer: None,
            source_frame: 2,
            frames: None,
            method: None,
            easing: None,
            deformation: None,
            features: None,
            locked: Vec::new(),
        };
        let img = image::RgbaImage::new(8, 3);
        let e = convert(&job, Path::new("j"), &s, Path::new("s"), &img, None).unwrap_err();
        assert_eq!(e.field(), Some("source_frame"));
        job.source_frame = 0;
        job.frames = Some(FrameRange { from: 1, to: 0 });
        let e = convert(&job, Path::new("j"), &s, Path::new("s"), &img, None).unwrap_err();
        assert_eq!(e.field(), Some("frames"));
    }

    #[test]
    fn trimmed_frames_go_back_on_their_canvas() {
        let text = r#"{"frames": [{"filename": "0", "frame": {"x": 1, "y": 0, "w": 2, "h": 1}, "rotated": false,
            "trimmed": true, "spriteSourceSize": {"x": 1, "y": 2, "w": 2, "h": 1}, "sourceSize": {"w": 4, "h": 3},
            "duration": 100}], "meta": {"size": {"w": 3, "h": 1}}}"#;
        let s = parse_sheet(text, Path::new("s")).unwrap();
        let mut img = image::RgbaImage::new(3, 1);
        img.put_pixel(1, 0, image::Rgba([1, 2, 3, 255]));
        img.put_pixel(2, 0, image::Rgba([4, 5, 6, 255]));
        let out = cut_frame(&s, Path::new("s"), &img, 0).unwrap();
        assert_eq!((out.width(), out.height()), (4, 3));
        assert_eq!(out.get_pixel(1, 2).0, [1, 2, 3, 255]);
        assert_eq!(out.get_pixel(2, 2).0, [4, 5, 6, 255]);
        assert_eq!(out.pixels().filter(|p| p.0[3] != 0).count(), 2);
    }
}
