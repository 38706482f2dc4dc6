//! `result.json`: what a finished run wrote, and how long each stage took.
//!
//! The stages are those of the paper's pipeline (Figure 2): feature
//! extraction (§3 "Preprocessing"), meshing, deformation and interpolation
//! (§3 "Keyframe-based animation"), rasterization, and the optional
//! feature-aware optimization (§4).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::request::Method;

/// The `format` string of a result file.
pub const RESULT_FORMAT: &str = "pixtween/1-result";

/// The file name of output frame `i`: `frame_0000.png`.
pub fn frame_file_name(i: u32) -> String {
    format!("frame_{i:04}.png")
}

/// One written frame.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResultFrame {
    pub frame: u32,
    /// File name inside the output folder.
    pub file: String,
    /// True for frames the request gave as keyframes.
    pub keyframe: bool,
}

/// What feature extraction found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureStats {
    /// The darkness threshold used; `None` (JSON `null`) when a mask gave
    /// the feature pixels.
    pub threshold: Option<u8>,
    /// Number of feature lines.
    pub lines: usize,
    /// Number of junctions between feature lines.
    pub junctions: usize,
}

/// Wall time of each stage, in milliseconds.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timings {
    pub extract: f64,
    pub mesh: f64,
    pub deform: f64,
    pub raster: f64,
    /// Only when the method runs the optimizer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimize: Option<f64>,
    pub total: f64,
}

/// The frames of one layer of a layered request.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResultLayer {
    /// The layer's name, which is also its folder inside the output folder.
    pub name: String,
    /// `lines` or `fill`.
    pub role: String,
    /// The layer's frames, file names relative to the output folder
    /// (`<name>/frame_0000.png`), in frame order.
    pub files: Vec<String>,
}

/// What became of one locked frame (issue 7): written as given; these
/// source feature lines could not be matched in it, so the frames next to
/// it have no temporal term for them.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResultLocked {
    pub frame: u32,
    /// The locked layer, in a layered request.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layer: Option<String>,
    /// Source line indices (the order of `features.lines`), ascending;
    /// empty when every line was matched.
    pub unmatched_lines: Vec<usize>,
}

/// The whole `result.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResultFile {
    /// Always [`RESULT_FORMAT`] (set by [`ResultFile::new`]).
    pub format: String,
    pub method: Method,
    pub frames: Vec<ResultFrame>,
    pub features: FeatureStats,
    pub timings_ms: Timings,
    /// Layered requests only: each layer's frames, top layer first (the
    /// `frames` are then the composite).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub layers: Vec<ResultLayer>,
    /// Requests with `locked` frames only, in request order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub locked: Vec<ResultLocked>,
    /// Free-form additions (statistics, diagnostics); written only when
    /// not empty. Sorted by key.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub extra: BTreeMap<String, serde_json::Value>,
}

impl ResultFile {
    pub fn new(
        method: Method,
        frames: Vec<ResultFrame>,
        features: FeatureStats,
        timings_ms: Timings,
    ) -> Self {
        ResultFile {
            format: RESULT_FORMAT.to_string(),
            method,
            frames,
            features,
            timings_ms,
            layers: Vec::new(),
            locked: Vec::new(),
            extra: BTreeMap::new(),
        }
    }

    /// Frame entries for `frame_count` frames named by [`frame_file_name`],
    /// marking those listed in `keyframes`.
    pub fn frames_for(frame_count: u32, keyframes: &[u32]) -> Vec<ResultFrame> {
        (0..frame_count)
            .map(|i| ResultFrame {
                frame: i,
                file: frame_file_name(i),
                keyframe: keyframes.contains(&i),
            })
            .collect()
    }

    /// Pretty JSON with a trailing newline. Non-finite timings (which JSON
    /// cannot hold) are written as `null`.
    pub fn to_json_string(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_else(|e| {
            format!(
                "{{\"format\": \"{RESULT_FORMAT}\", \"error\": {}}}",
                serde_json::Value::from(e.to_string())
            )
        });
        s.push('\n');
        s
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn frame_names() {
        assert_eq!(frame_file_name(0), "frame_0000.png");
        assert_eq!(frame_file_name(9999), "frame_9999.png");
        let f = ResultFile::frames_for(3, &[0, 2]);
        assert_eq!(
            f[1],
            ResultFrame {
                frame: 1,
                file: "frame_0001.png".into(),
                keyframe: false
            }
        );
        assert!(f[2].keyframe);
    }

    #[test]
    fn optional_parts_are_omitted_and_round_trip() {
        let r = ResultFile::new(
            Method::Bresenham,
            ResultFile::frames_for(1, &[0]),
            FeatureStats {
                threshold: None,
                lines: 0,
                junctions: 0,
            },
            Timings::default(),
        );
        let s = r.to_json_string();
        assert!(
            !s.contains("\"optimize\"") && !s.contains("\"extra\""),
            "{s}"
        );
        assert!(s.contains("\"threshold\": null"), "{s}");
        let back: ResultFile = serde_json::from_str(&s).unwrap();
        assert_eq!(back, r);
    }
}
