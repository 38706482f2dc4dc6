//! Timing curves for in-betweens.
//!
//! The interpolation of Alexa et al. 2000 is parametrised by a time
//! `t ∈ [0, 1]` between two keyframes (paper §3: "the intermediate frames are
//! interpolated using the method by \[ACOL00\]"). An easing curve remaps the
//! uniform frame time before it is handed to
//! [`Interpolator::at`](super::Interpolator::at), so motion can start or stop
//! gently. Every curve maps 0 → 0 and 1 → 1 and is monotone non-decreasing:
//!
//! | variant       | JSON            | curve                         |
//! |---------------|-----------------|-------------------------------|
//! | `Linear`      | `"linear"`      | `t`                           |
//! | `EaseIn`      | `"ease-in"`     | `t²` (quadratic)              |
//! | `EaseOut`     | `"ease-out"`    | `1 − (1 − t)²` (quadratic)    |
//! | `EaseInOut`   | `"ease-in-out"` | `3t² − 2t³` (cubic smoothstep)|

use serde::{Deserialize, Serialize};

/// A timing curve from frame time to interpolation fraction.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Easing {
    #[default]
    Linear,
    EaseIn,
    EaseOut,
    EaseInOut,
}

impl Easing {
    pub const ALL: [Easing; 4] = [
        Easing::Linear,
        Easing::EaseIn,
        Easing::EaseOut,
        Easing::EaseInOut,
    ];

    /// The name used in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Easing::Linear => "linear",
            Easing::EaseIn => "ease-in",
            Easing::EaseOut => "ease-out",
            Easing::EaseInOut => "ease-in-out",
        }
    }

    pub fn parse(name: &str) -> Option<Easing> {
        Easing::ALL.into_iter().find(|e| e.as_str() == name)
    }

    /// The eased fraction for time `t`. `t` is clamped to `[0, 1]` (NaN is
    /// treated as 0).
    pub fn apply(self, t: f64) -> f64 {
        let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
        match self {
            Easing::Linear => t,
            Easing::EaseIn => t * t,
            Easing::EaseOut => 1.0 - (1.0 - t) * (1.0 - t),
            Easing::EaseInOut => t * t * (3.0 - 2.0 * t),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    const ALL: [Easing; 4] = [
        Easing::Linear,
        Easing::EaseIn,
        Easing::EaseOut,
        Easing::EaseInOut,
    ];

    #[test]
    fn endpoints_and_monotone() {
        for e in ALL {
            assert_eq!(e.apply(0.0), 0.0, "{e:?}");
            assert_eq!(e.apply(1.0), 1.0, "{e:?}");
            let mut prev = 0.0;
            for i in 1..=1000 {
                let v = e.apply(i as f64 / 1000.0);
                assert!(v >= prev, "{e:?} not monotone at {i}");
                assert!((0.0..=1.0).contains(&v));
                prev = v;
            }
            assert_eq!(e.apply(-3.0), 0.0);
            assert_eq!(e.apply(7.0), 1.0);
            assert_eq!(e.apply(f64::NAN), 0.0);
        }
    }

    #[test]
    fn shapes() {
        assert_eq!(Easing::Linear.apply(0.25), 0.25);
        assert_eq!(Easing::EaseIn.apply(0.5), 0.25);
        assert_eq!(Easing::EaseOut.apply(0.5), 0.75);
        assert_eq!(Easing::EaseInOut.apply(0.5), 0.5);
        assert!(Easing::EaseInOut.apply(0.25) < 0.25);
        assert!(Easing::EaseInOut.apply(0.75) > 0.75);
        assert_eq!(Easing::default(), Easing::Linear);
    }

    #[test]
    fn deserializes_kebab_case() {
        let parsed: Vec<Easing> =
            serde_json::from_str(r#"["linear", "ease-in", "ease-out", "ease-in-out"]"#).unwrap();
        assert_eq!(parsed, ALL.to_vec());
        assert!(serde_json::from_str::<Easing>(r#""easeIn""#).is_err());
    }
}
