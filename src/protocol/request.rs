//! The `pixtween/1` request: parsing, validation and canonical JSON.
//!
//! A request is a JSON object (see `docs/request-format.md`). Parsing goes
//! through an order-preserving tree ([`super::json`]) and then validates by
//! hand, so every error names the JSON path of the offending field and says
//! what was expected. The result is a [`Request`] whose keyframes carry the
//! **full pose** (every anchor, in [`Request::anchors`] order): a keyframe
//! that omits an anchor keeps it where the previous keyframe put it, and the
//! first keyframe starts from the rest pose (paper §3: keyframes are made by
//! dragging anchors of the rest shape; intermediate frames are interpolated
//! between consecutive keyframes).

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use serde::ser::{SerializeMap, SerializeStruct};
use serde::{Serialize, Serializer};

use super::json::{self, Json, Num, ParseError, index_path, key_path, quote};
use super::{Limits, MAX_ANCHOR_NAME_CHARS};
use crate::error::{Error, Result};
use crate::geom::Point;

/// The `format` string of a request.
pub const REQUEST_FORMAT: &str = "pixtween/1";

/// How the deformed sprite is turned back into pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub enum Method {
    /// Nearest-neighbour resampling of the warped sprite.
    Nearest,
    /// Feature lines drawn with Bresenham's algorithm (paper §3, the
    /// initial animation).
    Bresenham,
    /// Bresenham followed by the feature-aware optimization (paper §4).
    #[default]
    Optimized,
    /// The coverage-based down-sampling of the paper's user study (§5 (ii)).
    Downsample,
    /// RotSprite-style upscale–rotate–downscale.
    Rotsprite,
    /// torcado's cleanEdge shader: each sample point takes the colour of
    /// the side of the edge (45° or 2:1) it lies on.
    Cleanedge,
}

impl Method {
    /// Every method, in the order of the documentation.
    pub const ALL: [Method; 6] = [
        Method::Nearest,
        Method::Bresenham,
        Method::Optimized,
        Method::Downsample,
        Method::Rotsprite,
        Method::Cleanedge,
    ];

    /// The name used in JSON and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Nearest => "nearest",
            Method::Bresenham => "bresenham",
            Method::Optimized => "optimized",
            Method::Downsample => "downsample",
            Method::Rotsprite => "rotsprite",
            Method::Cleanedge => "cleanedge",
        }
    }

    /// The method called `name`, if any.
    pub fn parse(name: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.as_str() == name)
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Serialize for Method {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> serde::Deserialize<'de> for Method {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        Method::parse(&name)
            .ok_or_else(|| serde::de::Error::custom(format!("unknown method `{name}`")))
    }
}

pub use crate::arap::{Deformation, Easing};

/// Which pixels are feature (outline) pixels (paper §3 "Preprocessing").
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub enum FeatureSpec {
    /// Choose the darkness threshold from the sprite.
    #[default]
    Auto,
    /// Pixels whose R, G and B are all at most this value are feature
    /// pixels (the paper uses 20).
    Threshold(u8),
    /// An image of the sprite's size whose opaque pixels are the feature
    /// pixels (resolved against the request's folder).
    Mask(PathBuf),
}

pub use crate::raster::warp::Canvas;

/// The weights of the optimizer's objective, paper Eq. 6 (one type for
/// the request and the optimizer).
pub use crate::optimize::metrics::Weights;

/// One keyframe with its full pose.
#[derive(Clone, Debug, PartialEq)]
pub struct Keyframe {
    /// Output frame number (0-based).
    pub frame: u32,
    /// Position of every anchor, in [`Request::anchors`] order.
    pub anchors: Vec<Point>,
    /// Easing of the segment from the previous keyframe to this one
    /// (meaningless on the first keyframe).
    pub easing: Easing,
}

/// What a layer of a layered request does (see [`LayerSpec`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LayerRole {
    /// Line art: every opaque pixel is a feature pixel, rasterized by the
    /// request's method.
    Lines,
    /// Colours, deformed by the same motion as the lines.
    #[default]
    Fill,
}

impl LayerRole {
    /// The name used in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            LayerRole::Lines => "lines",
            LayerRole::Fill => "fill",
        }
    }
}

/// One layer of a layered request: its own PNG, tweened with one shared
/// mesh and motion (`docs/request-format.md`, "Layers").
#[derive(Clone, Debug, PartialEq)]
pub struct LayerSpec {
    /// `[A-Za-z0-9_-]{1,64}`, unique (ignoring ASCII case): the name of the
    /// layer's output folder.
    pub name: String,
    /// The layer's PNG, resolved against the request file's folder.
    pub source: PathBuf,
    pub role: LayerRole,
}

/// Longest layer name, in characters.
pub const MAX_LAYER_NAME_CHARS: usize = 64;

/// A frame the artist fixed by hand (issue 7, `docs/request-format.md`,
/// "Locked frames"): written out exactly as given, and the optimizer's
/// temporal term (paper eq. 5) of the frames next to it is measured
/// against its feature lines.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LockSpec {
    /// Output frame number, `first ..= last keyframe's frame`.
    pub frame: u32,
    /// The frame's PNG (the output canvas size), resolved against the
    /// request file's folder.
    pub file: PathBuf,
    /// With [`Request::layers`]: the layer whose frame this is (one of the
    /// layer names); `None` without layers.
    pub layer: Option<String>,
}

/// A validated `pixtween/1` request.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    /// The sprite, resolved against the request file's folder; empty when
    /// the request gives [`Request::layers`] instead.
    pub source: PathBuf,
    /// The layers, top first, when the request gives `layers` instead of
    /// `source` (then never empty); empty otherwise.
    pub layers: Vec<LayerSpec>,
    /// Anchor names and rest positions, sorted by name (byte order).
    pub anchors: Vec<(String, Point)>,
    /// At least one; frames strictly increase. The first keyframe's frame is
    /// the first output frame (usually 0).
    pub keyframes: Vec<Keyframe>,
    pub method: Method,
    pub features: FeatureSpec,
    /// `None`: the sprite's size, no offset (see [`Request::canvas_for`]).
    pub canvas: Option<Canvas>,
    pub weights: Weights,
    /// `rigid` (default) or `stretch`: whether keyframes may scale,
    /// squash and stretch the sprite ([`crate::arap::stretch`]).
    pub deformation: Deformation,
    /// Frames fixed by hand, in request order; `(frame, layer)` unique.
    pub locked: Vec<LockSpec>,
}

impl Request {
    /// Number of output frames: first to last keyframe, both included.
    pub fn frame_count(&self) -> u32 {
        match (self.keyframes.first(), self.keyframes.last()) {
            (Some(first), Some(last)) => last.frame - first.frame + 1,
            _ => 0,
        }
    }

    /// The index of the anchor called `name`.
    pub fn anchor_index(&self, name: &str) -> Option<usize> {
        self.anchors
            .binary_search_by(|(n, _)| n.as_str().cmp(name))
            .ok()
    }

    /// The rest positions, in anchor order.
    pub fn rest_pose(&self) -> Vec<Point> {
        self.anchors.iter().map(|(_, p)| *p).collect()
    }

    /// The canvas, once the sprite's size is known.
    pub fn canvas_for(&self, source_width: u32, source_height: u32) -> Canvas {
        self.canvas
            .unwrap_or(Canvas::of_source(source_width, source_height))
    }

    /// The request as canonical JSON: every default spelled out, anchors
    /// sorted by name, each keyframe listing exactly the anchors it moves
    /// (so the size stays proportional to the request, not to frames ×
    /// anchors), paths resolved; pretty-printed with a trailing newline.
    /// Parsing it again (from a file in the current folder, or with
    /// absolute paths) gives the same request.
    pub fn to_canonical_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self)
            .unwrap_or_else(|e| format!("{{\"error\": {}}}", quote(&e.to_string())));
        s.push('\n');
        s
    }
}

fn path_string(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

struct PointJson(Point);

impl Serialize for PointJson {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("Point", 2)?;
        st.serialize_field("x", &self.0.x)?;
        st.serialize_field("y", &self.0.y)?;
        st.end()
    }
}

/// Named points; with `previous`, only those that differ from it.
struct Pose<'a> {
    names: &'a [(String, Point)],
    points: &'a [Point],
    previous: Option<&'a [Point]>,
}

impl Pose<'_> {
    fn entries(&self) -> impl Iterator<Item = (&str, Point)> + '_ {
        self.names
            .iter()
            .zip(self.points)
            .enumerate()
            .filter(|(i, (_, p))| {
                self.previous
                    .is_none_or(|prev| prev.get(*i).is_none_or(|q| q != *p))
            })
            .map(|(_, ((name, _), p))| (name.as_str(), *p))
    }
}

impl Serialize for Pose<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(None)?;
        for (name, p) in self.entries() {
            m.serialize_entry(name, &PointJson(p))?;
        }
        m.end()
    }
}

/// A keyframe as in a request: only the anchors it moves (relative to the
/// previous keyframe, or to the rest pose for the first).
struct KeyframeJson<'a> {
    moved: Pose<'a>,
    keyframe: &'a Keyframe,
}

impl Serialize for KeyframeJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("Keyframe", 3)?;
        st.serialize_field("frame", &self.keyframe.frame)?;
        if self.moved.entries().next().is_some() {
            st.serialize_field("anchors", &self.moved)?;
        }
        st.serialize_field("easing", self.keyframe.easing.as_str())?;
        st.end()
    }
}

struct LayerJson<'a>(&'a LayerSpec);

impl Serialize for LayerJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("Layer", 3)?;
        st.serialize_field("name", &self.0.name)?;
        st.serialize_field("source", &path_string(&self.0.source))?;
        st.serialize_field("role", self.0.role.as_str())?;
        st.end()
    }
}

impl Serialize for FeatureSpec {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(1))?;
        match self {
            FeatureSpec::Auto => m.serialize_entry("threshold", "auto")?,
            FeatureSpec::Threshold(t) => m.serialize_entry("threshold", t)?,
            FeatureSpec::Mask(p) => m.serialize_entry("mask", &path_string(p))?,
        }
        m.end()
    }
}

impl Serialize for Canvas {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Offset {
            x: i32,
            y: i32,
        }
        let mut st = s.serialize_struct("Canvas", 3)?;
        st.serialize_field("width", &self.width)?;
        st.serialize_field("height", &self.height)?;
        st.serialize_field(
            "offset",
            &Offset {
                x: self.offset_x,
                y: self.offset_y,
            },
        )?;
        st.end()
    }
}

impl Serialize for Weights {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("Weights", 5)?;
        st.serialize_field("so", &self.so)?;
        st.serialize_field("sc", &self.sc)?;
        st.serialize_field("qs", &self.qs)?;
        st.serialize_field("qj", &self.qj)?;
        st.serialize_field("tc", &self.tc)?;
        st.end()
    }
}

impl Serialize for Request {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let n = 8 + usize::from(self.canvas.is_some()) + usize::from(!self.locked.is_empty());
        let mut st = s.serialize_struct("Request", n)?;
        st.serialize_field("format", REQUEST_FORMAT)?;
        if self.layers.is_empty() {
            st.serialize_field("source", &path_string(&self.source))?;
        } else {
            let layers: Vec<LayerJson<'_>> = self.layers.iter().map(LayerJson).collect();
            st.serialize_field("layers", &layers)?;
        }
        let rest = self.rest_pose();
        let rest_pose = Pose {
            names: &self.anchors,
            points: &rest,
            previous: None,
        };
        st.serialize_field("anchors", &rest_pose)?;
        let keyframes: Vec<KeyframeJson<'_>> = self
            .keyframes
            .iter()
            .enumerate()
            .map(|(i, k)| KeyframeJson {
                moved: Pose {
                    names: &self.anchors,
                    points: &k.anchors,
                    previous: Some(match i.checked_sub(1) {
                        Some(j) => &self.keyframes[j].anchors,
                        None => &rest,
                    }),
                },
                keyframe: k,
            })
            .collect();
        st.serialize_field("keyframes", &keyframes)?;
        st.serialize_field("method", &self.method)?;
        st.serialize_field("deformation", self.deformation.as_str())?;
        // A `lines` layer gives the features; the field is refused then.
        if !self.layers.iter().any(|l| l.role == LayerRole::Lines) {
            st.serialize_field("features", &self.features)?;
        }
        if let Some(c) = &self.canvas {
            st.serialize_field("canvas", c)?;
        }
        st.serialize_field("weights", &self.weights)?;
        if !self.locked.is_empty() {
            let locked: Vec<LockJson<'_>> = self.locked.iter().map(LockJson).collect();
            st.serialize_field("locked", &locked)?;
        }
        st.end()
    }
}

struct LockJson<'a>(&'a LockSpec);

impl Serialize for LockJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let n = if self.0.layer.is_some() { 3 } else { 2 };
        let mut st = s.serialize_struct("Locked", n)?;
        st.serialize_field("frame", &self.0.frame)?;
        st.serialize_field("file", &path_string(&self.0.file))?;
        if let Some(layer) = &self.0.layer {
            st.serialize_field("layer", layer)?;
        }
        st.end()
    }
}

// ---------------------------------------------------------------------------
// Parsing

/// Reads and validates the request file at `path`. Relative paths inside
/// are resolved against the file's folder.
pub fn parse_request(path: &Path, limits: &Limits) -> Result<Request> {
    parse_request_in(super::sealed::Files::Ambient, path, limits)
}

/// [`parse_request`] opening the request through `files` (beneath a job
/// folder's handle for the daemon); its size is checked on that handle.
pub fn parse_request_in(
    files: super::sealed::Files<'_>,
    path: &Path,
    limits: &Limits,
) -> Result<Request> {
    let file = files.open(path).map_err(|e| e.into_error(path, None))?;
    let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    if len > limits.max_json_bytes {
        return Err(too_big_json(path, len, limits));
    }
    let mut bytes = Vec::new();
    // `take` guards against files that grow, or are not regular files.
    file.take(limits.max_json_bytes.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > limits.max_json_bytes {
        return Err(too_big_json(path, bytes.len() as u64, limits));
    }
    let text = String::from_utf8(bytes).map_err(|e| {
        Error::request(
            path,
            None,
            format!(
                "the file is not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        )
    })?;
    parse_request_str(&text, path, limits)
}

fn too_big_json(path: &Path, len: u64, limits: &Limits) -> Error {
    Error::too_large(
        path,
        None,
        format!(
            "the request is {len} bytes; at most {} bytes are accepted",
            limits.max_json_bytes
        ),
    )
}

/// Validates request text as if read from `path` (used for error messages
/// and to resolve relative paths; the file itself is not read).
pub fn parse_request_str(text: &str, path: &Path, limits: &Limits) -> Result<Request> {
    if text.len() as u64 > limits.max_json_bytes {
        return Err(too_big_json(path, text.len() as u64, limits));
    }
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let root = json::parse(text).map_err(|e| match e {
        ParseError::Syntax(m) => Error::request(path, None, format!("invalid JSON: {m}")),
        ParseError::Duplicate {
            path: field,
            message,
        } => Error::request(path, Some(field), message),
    })?;
    Parser { file: path, limits }.request(&root)
}

struct Parser<'a> {
    file: &'a Path,
    limits: &'a Limits,
}

/// An object being validated: its path and members.
struct Obj<'j> {
    path: String,
    members: &'j [(String, Json)],
}

impl<'j> Obj<'j> {
    fn get(&self, key: &str) -> Option<&'j Json> {
        self.members.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }

    fn child(&self, key: &str) -> String {
        key_path(&self.path, key)
    }
}

impl Parser<'_> {
    fn err(&self, field: &str, message: impl Into<String>) -> Error {
        let field = (!field.is_empty()).then(|| field.to_string());
        Error::request(self.file, field, message)
    }

    fn too_large(&self, field: &str, message: impl Into<String>) -> Error {
        Error::too_large(self.file, Some(field.to_string()), message)
    }

    fn type_err(&self, path: &str, expected: &str, found: &Json) -> Error {
        self.err(
            path,
            format!("expected {expected}, found {}", found.describe()),
        )
    }

    /// `value` as an object whose keys are all in `allowed`.
    fn object<'j>(
        &self,
        path: String,
        value: &'j Json,
        what: &str,
        allowed: &[&str],
    ) -> Result<Obj<'j>> {
        let Json::Obj(members) = value else {
            return Err(self.type_err(&path, what, value));
        };
        for (key, _) in members {
            if !allowed.contains(&key.as_str()) {
                let mut message = format!("unknown field {}", quote(key));
                if let Some(near) = nearest(key, allowed) {
                    message.push_str(&format!(" (did you mean {}?)", quote(near)));
                }
                let list: Vec<String> = allowed.iter().map(|a| quote(a)).collect();
                message.push_str(&format!("; expected one of {}", list.join(", ")));
                return Err(self.err(&key_path(&path, key), message));
            }
        }
        Ok(Obj { path, members })
    }

    fn required<'j>(&self, obj: &Obj<'j>, key: &str, what: &str) -> Result<&'j Json> {
        obj.get(key).ok_or_else(|| {
            self.err(
                &obj.child(key),
                format!("missing required field; expected {what}"),
            )
        })
    }

    fn string<'j>(&self, path: &str, value: &'j Json, what: &str) -> Result<&'j str> {
        match value {
            Json::Str(s) => Ok(s),
            other => Err(self.type_err(path, what, other)),
        }
    }

    fn number(&self, path: &str, value: &Json, what: &str) -> Result<Num> {
        match value {
            Json::Num(n) => Ok(*n),
            other => Err(self.type_err(path, what, other)),
        }
    }

    /// An integer in `lo..=hi`; `too_large` reports the upper bound as a
    /// limit (TooLarge) rather than a malformed value.
    fn integer(
        &self,
        path: &str,
        value: &Json,
        lo: i128,
        hi: i128,
        too_large: bool,
    ) -> Result<i128> {
        let what = format!("an integer in {lo}..={hi}");
        let n = self.number(path, value, &what)?;
        let i = n
            .as_i128()
            .ok_or_else(|| self.type_err(path, &what, value))?;
        if i > hi && too_large {
            return Err(self.too_large(path, format!("{i} is above the limit {hi}")));
        }
        if i < lo || i > hi {
            return Err(self.type_err(path, &what, value));
        }
        Ok(i)
    }

    fn coordinate(&self, path: &str, value: &Json) -> Result<f64> {
        let max = self.limits.max_coord;
        let what = format!("a number in -{max}..={max}");
        let v = self.number(path, value, &what)?.as_f64();
        if !(v.is_finite() && v.abs() <= max) {
            return Err(self.type_err(path, &what, value));
        }
        Ok(v)
    }

    fn point(&self, path: String, value: &Json) -> Result<Point> {
        let obj = self.object(path, value, "a point {\"x\": …, \"y\": …}", &["x", "y"])?;
        let x = self.coordinate(&obj.child("x"), self.required(&obj, "x", "a number")?)?;
        let y = self.coordinate(&obj.child("y"), self.required(&obj, "y", "a number")?)?;
        Ok(Point::new(x, y))
    }

    /// A relative or absolute file path, resolved against the request's
    /// folder.
    fn file_path(&self, path: &str, value: &Json) -> Result<PathBuf> {
        let s = self.string(path, value, "a file path (string)")?;
        if s.is_empty() || s.contains('\0') {
            return Err(self.err(path, "expected a non-empty file path"));
        }
        let base = self.file.parent().unwrap_or(Path::new(""));
        Ok(base.join(s))
    }

    fn request(&self, root: &Json) -> Result<Request> {
        const FIELDS: &[&str] = &[
            "format",
            "source",
            "layers",
            "anchors",
            "keyframes",
            "method",
            "features",
            "canvas",
            "weights",
            "deformation",
            "locked",
        ];
        let obj = self.object(
            String::new(),
            root,
            "a JSON object at the top level",
            FIELDS,
        )?;

        let format = self.required(&obj, "format", &format!("\"{REQUEST_FORMAT}\""))?;
        let format_s = self.string("format", format, &format!("\"{REQUEST_FORMAT}\""))?;
        if format_s != REQUEST_FORMAT {
            return Err(self.type_err("format", &format!("\"{REQUEST_FORMAT}\""), format));
        }

        let (source, layers) = match (obj.get("source"), obj.get("layers")) {
            (Some(_), Some(_)) => {
                return Err(self.err("layers", "give either `source` or `layers`, not both"));
            }
            (None, None) => {
                return Err(self.err(
                    "source",
                    "missing required field; expected the sprite's PNG file (or `layers`)",
                ));
            }
            (Some(v), None) => (self.file_path("source", v)?, Vec::new()),
            (None, Some(v)) => (PathBuf::new(), self.layers(v)?),
        };
        let anchors =
            self.anchors(self.required(&obj, "anchors", "an object of named points")?)?;
        let keyframes = self.keyframes(
            self.required(&obj, "keyframes", "an array of keyframes")?,
            &anchors,
        )?;

        let method = match obj.get("method") {
            None => Method::default(),
            Some(v) => {
                let names: Vec<&str> = Method::ALL.iter().map(|m| m.as_str()).collect();
                let what = format!("one of {}", names.join(", "));
                let s = self.string("method", v, &what)?;
                Method::parse(s).ok_or_else(|| self.type_err("method", &what, v))?
            }
        };
        let deformation = match obj.get("deformation") {
            None => Deformation::default(),
            Some(v) => {
                let names: Vec<&str> = Deformation::ALL.iter().map(|d| d.as_str()).collect();
                let what = format!("one of {}", names.join(", "));
                let s = self.string("deformation", v, &what)?;
                Deformation::parse(s).ok_or_else(|| self.type_err("deformation", &what, v))?
            }
        };
        let features = match obj.get("features") {
            None => FeatureSpec::Auto,
            Some(v) => self.features(v)?,
        };
        let canvas = obj.get("canvas").map(|v| self.canvas(v)).transpose()?;
        let weights = match obj.get("weights") {
            None => Weights::default(),
            Some(v) => self.weights(v)?,
        };
        if layers.iter().any(|l| l.role == LayerRole::Lines) && obj.get("features").is_some() {
            return Err(self.err(
                "features",
                "a request with a `lines` layer takes its feature lines from that layer; leave `features` out",
            ));
        }
        let locked = match obj.get("locked") {
            None => Vec::new(),
            Some(v) => self.locked(v, &keyframes, &layers)?,
        };
        Ok(Request {
            source,
            layers,
            anchors,
            keyframes,
            method,
            features,
            canvas,
            weights,
            deformation,
            locked,
        })
    }

    /// `locked`: frames within the animation, unique per (frame, layer),
    /// `layer` exactly when the request has layers.
    fn locked(
        &self,
        value: &Json,
        keyframes: &[Keyframe],
        layers: &[LayerSpec],
    ) -> Result<Vec<LockSpec>> {
        let Json::Arr(items) = value else {
            return Err(self.type_err("locked", "an array of locked frames", value));
        };
        let first = keyframes.first().map_or(0, |k| k.frame);
        let last = keyframes.last().map_or(0, |k| k.frame);
        if items.len() > self.limits.max_frames as usize {
            return Err(self.too_large(
                "locked",
                format!(
                    "{} locked frames; at most {} are allowed",
                    items.len(),
                    self.limits.max_frames
                ),
            ));
        }
        let mut out: Vec<LockSpec> = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            let obj = self.object(
                index_path("locked", i),
                item,
                "a locked frame {\"frame\": …, \"file\": …}",
                &["frame", "file", "layer"],
            )?;
            let frame_path = obj.child("frame");
            let frame_v = self.required(&obj, "frame", "an output frame number")?;
            let frame = self.integer(&frame_path, frame_v, 0, i128::from(u32::MAX), false)?;
            if frame < i128::from(first) || frame > i128::from(last) {
                return Err(self.err(
                    &frame_path,
                    format!(
                        "frame {frame} is outside the animation: expected an output frame in {first}..={last} (first to last keyframe)"
                    ),
                ));
            }
            let frame = frame as u32;
            let file_path = obj.child("file");
            let file = self.file_path(
                &file_path,
                self.required(&obj, "file", "the frame's PNG file")?,
            )?;
            let layer_path = obj.child("layer");
            let layer = match (obj.get("layer"), layers.is_empty()) {
                (Some(_), true) => {
                    return Err(self.err(
                        &layer_path,
                        "`layer` is only for a request with `layers`; this request has one `source`",
                    ));
                }
                (None, true) => None,
                (None, false) => {
                    return Err(self.err(
                        &layer_path,
                        "missing required field; a request with `layers` locks one layer's frame: expected a layer name",
                    ));
                }
                (Some(v), false) => {
                    let names: Vec<String> = layers.iter().map(|l| quote(&l.name)).collect();
                    let what = format!("one of the layer names {}", names.join(", "));
                    let name = self.string(&layer_path, v, &what)?;
                    if !layers.iter().any(|l| l.name == name) {
                        return Err(self.type_err(&layer_path, &what, v));
                    }
                    Some(name.to_string())
                }
            };
            if let Some(prev) = out
                .iter()
                .position(|l| l.frame == frame && l.layer == layer)
            {
                let what = match &layer {
                    Some(name) => format!("frame {frame} of layer {} ", quote(name)),
                    None => format!("frame {frame} "),
                };
                return Err(self.err(
                    &frame_path,
                    format!("{what}is already locked by locked[{prev}]; lock each frame once"),
                ));
            }
            out.push(LockSpec { frame, file, layer });
        }
        Ok(out)
    }

    fn layers(&self, value: &Json) -> Result<Vec<LayerSpec>> {
        let Json::Arr(items) = value else {
            return Err(self.type_err("layers", "an array of layers", value));
        };
        if items.is_empty() {
            return Err(self.err("layers", "expected at least one layer"));
        }
        if items.len() > self.limits.max_anchors {
            return Err(self.too_large(
                "layers",
                format!(
                    "{} layers; at most {} are allowed",
                    items.len(),
                    self.limits.max_anchors
                ),
            ));
        }
        let mut out: Vec<LayerSpec> = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            let obj = self.object(
                index_path("layers", i),
                item,
                "a layer object {\"name\": …, \"source\": …, \"role\": …}",
                &["name", "source", "role"],
            )?;
            let name_path = obj.child("name");
            let what = format!(
                "a layer name of 1 to {MAX_LAYER_NAME_CHARS} characters from A-Z, a-z, 0-9, `_` and `-`"
            );
            let name_v = self.required(&obj, "name", &what)?;
            let name = self.string(&name_path, name_v, &what)?;
            let len = name.chars().count();
            if len == 0
                || len > MAX_LAYER_NAME_CHARS
                || !name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            {
                return Err(self.type_err(&name_path, &what, name_v));
            }
            if let Some(prev) = out.iter().position(|l| l.name.eq_ignore_ascii_case(name)) {
                return Err(self.err(
                    &name_path,
                    format!(
                        "layer name {} is already used by layers[{prev}] (names are folder names and must differ, ignoring case)",
                        quote(name)
                    ),
                ));
            }
            let source_path = obj.child("source");
            let source = self.file_path(
                &source_path,
                self.required(&obj, "source", "the layer's PNG file")?,
            )?;
            let role = match obj.get("role") {
                None => LayerRole::default(),
                Some(v) => {
                    let path = obj.child("role");
                    let what = "one of lines, fill";
                    match self.string(&path, v, what)? {
                        "lines" => LayerRole::Lines,
                        "fill" => LayerRole::Fill,
                        _ => return Err(self.type_err(&path, what, v)),
                    }
                }
            };
            if role == LayerRole::Lines
                && let Some(prev) = out.iter().position(|l| l.role == LayerRole::Lines)
            {
                return Err(self.err(
                    &obj.child("role"),
                    format!("only one layer may have role `lines`; layers[{prev}] already has it"),
                ));
            }
            out.push(LayerSpec {
                name: name.to_string(),
                source,
                role,
            });
        }
        Ok(out)
    }

    fn anchor_name(&self, path: &str, name: &str) -> Result<()> {
        let chars = name.chars().count();
        if chars == 0 || chars > MAX_ANCHOR_NAME_CHARS {
            return Err(self.err(
                path,
                format!("expected an anchor name of 1 to {MAX_ANCHOR_NAME_CHARS} characters, found {chars}"),
            ));
        }
        if name.chars().any(char::is_control) {
            return Err(self.err(path, "anchor names may not contain control characters"));
        }
        Ok(())
    }

    fn anchors(&self, value: &Json) -> Result<Vec<(String, Point)>> {
        let Json::Obj(members) = value else {
            return Err(self.type_err("anchors", "an object of named points", value));
        };
        if members.is_empty() {
            return Err(self.err("anchors", "expected at least one anchor"));
        }
        if members.len() > self.limits.max_anchors {
            return Err(self.too_large(
                "anchors",
                format!(
                    "{} anchors; at most {} are allowed",
                    members.len(),
                    self.limits.max_anchors
                ),
            ));
        }
        let mut anchors = Vec::with_capacity(members.len());
        for (name, v) in members {
            let path = key_path("anchors", name);
            self.anchor_name(&path, name)?;
            anchors.push((name.clone(), self.point(path, v)?));
        }
        anchors.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(anchors)
    }

    fn keyframes(&self, value: &Json, anchors: &[(String, Point)]) -> Result<Vec<Keyframe>> {
        let Json::Arr(items) = value else {
            return Err(self.type_err("keyframes", "an array of keyframes", value));
        };
        if items.is_empty() {
            return Err(self.err("keyframes", "expected at least one keyframe"));
        }
        let index: BTreeMap<&str, usize> = anchors
            .iter()
            .enumerate()
            .map(|(i, (n, _))| (n.as_str(), i))
            .collect();
        let max_frame = i128::from(self.limits.max_frames) - 1;
        let mut pose: Vec<Point> = anchors.iter().map(|(_, p)| *p).collect();
        let mut out: Vec<Keyframe> = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            let obj = self.object(
                index_path("keyframes", i),
                item,
                "a keyframe object",
                &["frame", "anchors", "easing"],
            )?;
            let frame_path = obj.child("frame");
            let frame_v = self.required(&obj, "frame", "an integer frame number")?;
            let frame = self.integer(&frame_path, frame_v, 0, max_frame, true)? as u32;
            match out.last() {
                Some(prev) if frame <= prev.frame => {
                    return Err(self.err(
                        &frame_path,
                        format!(
                            "keyframe frames must strictly increase: expected a frame after {}, found {frame}",
                            prev.frame
                        ),
                    ));
                }
                _ => {}
            }
            if let Some(moved) = obj.get("anchors") {
                let moved_path = obj.child("anchors");
                let Json::Obj(members) = moved else {
                    return Err(self.type_err(&moved_path, "an object of named points", moved));
                };
                for (name, v) in members {
                    let path = key_path(&moved_path, name);
                    let Some(&k) = index.get(name.as_str()) else {
                        let names: Vec<&str> = anchors.iter().map(|(n, _)| n.as_str()).collect();
                        let mut message = format!("unknown anchor {}", quote(name));
                        if let Some(near) = nearest(name, &names) {
                            message.push_str(&format!(" (did you mean {}?)", quote(near)));
                        }
                        message.push_str("; anchors must be declared in the top-level `anchors`");
                        return Err(self.err(&path, message));
                    };
                    pose[k] = self.point(path, v)?;
                }
            }
            let easing = match obj.get("easing") {
                None => Easing::default(),
                Some(v) => {
                    let names: Vec<&str> = Easing::ALL.iter().map(|e| e.as_str()).collect();
                    let what = format!("one of {}", names.join(", "));
                    let path = obj.child("easing");
                    let s = self.string(&path, v, &what)?;
                    Easing::parse(s).ok_or_else(|| self.type_err(&path, &what, v))?
                }
            };
            out.push(Keyframe {
                frame,
                anchors: pose.clone(),
                easing,
            });
        }
        Ok(out)
    }

    fn features(&self, value: &Json) -> Result<FeatureSpec> {
        let obj = self.object(
            "features".into(),
            value,
            "a features object",
            &["threshold", "mask"],
        )?;
        match (obj.get("threshold"), obj.get("mask")) {
            (Some(_), Some(_)) => {
                Err(self.err("features", "give either `threshold` or `mask`, not both"))
            }
            (None, None) => Ok(FeatureSpec::Auto),
            (None, Some(m)) => Ok(FeatureSpec::Mask(self.file_path("features.mask", m)?)),
            (Some(t), None) => match t {
                Json::Str(s) if s == "auto" => Ok(FeatureSpec::Auto),
                Json::Num(_) => {
                    let v = self.integer("features.threshold", t, 0, 255, false)?;
                    Ok(FeatureSpec::Threshold(v as u8))
                }
                other => Err(self.type_err(
                    "features.threshold",
                    "\"auto\" or an integer in 0..=255",
                    other,
                )),
            },
        }
    }

    fn canvas(&self, value: &Json) -> Result<Canvas> {
        let obj = self.object(
            "canvas".into(),
            value,
            "a canvas object",
            &["width", "height", "offset"],
        )?;
        let max = i128::from(self.limits.max_side);
        let w = self.integer(
            "canvas.width",
            self.required(&obj, "width", "an integer")?,
            1,
            max,
            true,
        )?;
        let h = self.integer(
            "canvas.height",
            self.required(&obj, "height", "an integer")?,
            1,
            max,
            true,
        )?;
        let pixels = (w * h) as u64;
        if pixels > self.limits.max_pixels {
            return Err(self.too_large(
                "canvas",
                format!(
                    "{w}×{h} = {pixels} pixels; at most {} are allowed",
                    self.limits.max_pixels
                ),
            ));
        }
        let (mut ox, mut oy) = (0, 0);
        if let Some(off) = obj.get("offset") {
            let o = self.object(
                "canvas.offset".into(),
                off,
                "an offset {\"x\": …, \"y\": …}",
                &["x", "y"],
            )?;
            let ox_v = self.required(&o, "x", "an integer")?;
            let oy_v = self.required(&o, "y", "an integer")?;
            ox = self.integer("canvas.offset.x", ox_v, -max, max, false)? as i32;
            oy = self.integer("canvas.offset.y", oy_v, -max, max, false)? as i32;
        }
        Ok(Canvas {
            width: w as u32,
            height: h as u32,
            offset_x: ox,
            offset_y: oy,
        })
    }

    fn weights(&self, value: &Json) -> Result<Weights> {
        let obj = self.object(
            "weights".into(),
            value,
            "a weights object",
            &["so", "sc", "qs", "qj", "tc"],
        )?;
        let mut w = Weights::default();
        for (key, slot) in [
            ("so", &mut w.so),
            ("sc", &mut w.sc),
            ("qs", &mut w.qs),
            ("qj", &mut w.qj),
            ("tc", &mut w.tc),
        ] {
            if let Some(v) = obj.get(key) {
                let path = obj.child(key);
                let what = "a finite number >= 0";
                let x = self.number(&path, v, what)?.as_f64();
                if !(x.is_finite() && x >= 0.0) {
                    return Err(self.type_err(&path, what, v));
                }
                *slot = x;
            }
        }
        Ok(w)
    }
}

/// The allowed name closest to `key` (edit distance at most 2), to suggest
/// a fix for a typo.
fn nearest<'a>(key: &str, allowed: &[&'a str]) -> Option<&'a str> {
    if key.len() > 4 * MAX_ANCHOR_NAME_CHARS {
        return None; // not a typo, and too long to compare cheaply
    }
    allowed
        .iter()
        .map(|a| (edit_distance(key, a), *a))
        .filter(|(d, _)| *d <= 2)
        .min()
        .map(|(_, a)| a)
}

/// Levenshtein distance over characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = if ca == *cb {
                prev
            } else {
                1 + prev.min(cur).min(row[j])
            };
            prev = cur;
        }
    }
    row[b.len()]
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance_and_suggestions() {
        assert_eq!(edit_distance("anchor", "anchors"), 1);
        assert_eq!(edit_distance("hed", "head"), 1);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(nearest("metod", &["method", "source"]), Some("method"));
        assert_eq!(nearest("zzzzzz", &["method"]), None);
    }
}
