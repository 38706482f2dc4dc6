//! Feature-aware optimization (paper §4).
//!
//! The optimizer (Algorithm 1) refines the pixels of each rasterized feature
//! line by local operators, keeping a change when the objective of eq. 6
//! decreases. The objective is a weighted sum of the five quality metrics of
//! §4.1, which live in [`metrics`]: shape similarity (eq. 1), coverage
//! (eq. 2), spiky (eq. 3) and jaggy (eq. 4) pixel-art quality, and temporal
//! coherence (eq. 5).

pub mod metrics;
