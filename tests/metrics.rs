//! Tests of the quality metrics of paper §4.1 (`pixtween::optimize::metrics`):
//! zero for a line against itself, and hand-computed values on small
//! authored lines.

use std::f64::consts::{FRAC_PI_4, PI};

use pixtween::geom::{Pixel, Point};
use pixtween::lines::spans::spans;
use pixtween::optimize::metrics::coverage::{CoverageRef, FULL_PIXEL_WEIGHT, coverage_energy};
use pixtween::optimize::metrics::extrema::{
    Axis, ExtremumKind, path_extrema, polyline_extrema, reference_extrema,
};
use pixtween::optimize::metrics::jaggy::{jaggy_energy, nonmonotonic_triplets};
use pixtween::optimize::metrics::shape::{polyline_shape_distance, shape_energy};
use pixtween::optimize::metrics::span_iter::SpanIter;
use pixtween::optimize::metrics::spiky::{SpikyRef, spiky_energy};
use pixtween::optimize::metrics::temporal::{
    SpanGeom, min_cost, span_geoms, temporal_energy, temporal_from_spans,
};
use pixtween::optimize::metrics::{
    LineReference, TemporalRef, Weights, line_energy, line_terms, path_polyline,
};

fn px(v: &[(i32, i32)]) -> Vec<Pixel> {
    v.iter().map(|&(x, y)| Pixel::new(x, y)).collect()
}

fn pts(v: &[(f64, f64)]) -> Vec<Point> {
    v.iter().map(|&(x, y)| Point::new(x, y)).collect()
}

fn row(x0: i32, x1: i32, y: i32) -> Vec<Pixel> {
    if x0 <= x1 {
        (x0..=x1).map(|x| Pixel::new(x, y)).collect()
    } else {
        (x1..=x0).rev().map(|x| Pixel::new(x, y)).collect()
    }
}

/// A path of horizontal runs of the given lengths, each one row lower
/// (`dy = +1`) or higher (`dy = -1`) than the previous, left to right.
fn staircase(runs: &[(usize, i32)]) -> Vec<Pixel> {
    let (mut x, mut y) = (0, 0);
    let mut out = Vec::new();
    for (k, &(len, dy)) in runs.iter().enumerate() {
        if k > 0 {
            y += dy;
        }
        for _ in 0..len {
            out.push(Pixel::new(x, y));
            x += 1;
        }
    }
    out
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

/// xorshift64*: a tiny deterministic generator for the randomized tests.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

// ---------------------------------------------------------------- spans

#[test]
fn span_iter_matches_lines_spans_on_random_paths() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for _ in 0..300 {
        let len = rng.below(25) as usize;
        let mut p = Pixel::new(0, 0);
        let mut path = Vec::new();
        for _ in 0..len {
            path.push(p);
            let (dx, dy) = pixtween::geom::NEIGHBOURS8[rng.below(8) as usize];
            p = p.offset(dx, dy);
        }
        let a: Vec<_> = SpanIter::new(&path).collect();
        assert_eq!(a, spans(&path), "path {path:?}");
    }
}

// ---------------------------------------------------------------- E_so

#[test]
fn shape_of_a_staircase_against_its_own_polyline_is_zero() {
    let line = staircase(&[(3, 1), (2, 1), (1, 1), (2, -1), (4, -1)]);
    let e = shape_energy(&line, &path_polyline(&line));
    assert!(e.abs() < 1e-12, "{e}");
}

#[test]
fn shape_of_straight_line_against_an_l_is_a_quarter_pi() {
    // L: right 2, then down 2 (length 4): T = 0 on [0, ½), π/2 on [½, 1].
    // Straight: T = 0. Area = ½ · π/2 = π/4.
    let l = pts(&[(0.0, 0.0), (2.0, 0.0), (2.0, 2.0)]);
    let straight = row(0, 4, 0);
    assert!(close(shape_energy(&straight, &l), FRAC_PI_4));
    let straight_poly = pts(&[(0.0, 0.0), (4.0, 0.0)]);
    assert!(close(
        polyline_shape_distance(&l, &straight_poly),
        FRAC_PI_4
    ));
    assert!(close(
        polyline_shape_distance(&straight_poly, &l),
        FRAC_PI_4
    ));
}

#[test]
fn shape_merges_unequal_breakpoints_exactly() {
    // Path: one horizontal step (length 1) then one diagonal (length √2);
    // against a straight horizontal reference the area is
    // π/4 · √2 / (1 + √2).
    let line = px(&[(0, 0), (1, 0), (2, 1)]);
    let r = pts(&[(0.0, 0.0), (1.0, 0.0)]);
    let s2 = 2f64.sqrt();
    assert!(close(shape_energy(&line, &r), FRAC_PI_4 * s2 / (1.0 + s2)));
}

#[test]
fn shape_is_invariant_to_translation_and_scale_but_not_orientation() {
    let line = row(0, 4, 0);
    assert!(close(
        shape_energy(&line, &pts(&[(10.0, 7.0), (30.0, 7.0)])),
        0.0
    ));
    // Reversed direction: angle π everywhere.
    assert!(close(
        shape_energy(&row(4, 0, 0), &pts(&[(0.0, 0.0), (4.0, 0.0)])),
        PI
    ));
    // Rotated by 90°.
    assert!(close(
        shape_energy(&line, &pts(&[(0.0, 0.0), (0.0, 4.0)])),
        PI / 2.0
    ));
}

#[test]
fn shape_aligns_the_start_angle_across_the_branch_cut() {
    // Reference heads left and very slightly down: angle π − δ. The line
    // heads up-left, angle −3π/4 ≡ 5π/4: they are π/4 + δ apart, not 7π/4.
    let r = pts(&[(0.0, 0.0), (-10.0, 0.1)]);
    let delta = PI - 0.1f64.atan2(-10.0);
    let line = px(&[(0, 0), (-1, -1), (-2, -2)]);
    assert!(close(shape_energy(&line, &r), FRAC_PI_4 + delta));
}

#[test]
fn shape_unwraps_turns_across_the_branch_cut() {
    // Left (π), then up-left: a turn of +π/4 to 5π/4 (not −3π/4). Against a
    // straight leftward reference: π/4 · √2 / (1 + √2).
    let line = px(&[(0, 0), (-1, 0), (-2, -1)]);
    let s2 = 2f64.sqrt();
    let e = shape_energy(&line, &pts(&[(0.0, 0.0), (-4.0, 0.0)]));
    assert!(close(e, FRAC_PI_4 * s2 / (1.0 + s2)), "{e}");
}

#[test]
fn shape_of_degenerate_lines_is_zero() {
    assert_eq!(
        shape_energy(&px(&[(1, 1)]), &pts(&[(0.0, 0.0), (3.0, 0.0)])),
        0.0
    );
    assert_eq!(
        shape_energy(&row(0, 3, 0), &pts(&[(2.0, 2.0), (2.0, 2.0)])),
        0.0
    );
    assert_eq!(shape_energy(&[], &[]), 0.0);
}

// ---------------------------------------------------------------- E_sc

#[test]
fn coverage_normaliser_is_the_pattern_of_one_covered_pixel() {
    // A one-point reference is the unit square around it: its block holds
    // Σ min(i+1, 10−i, j+1, 10−j) = 36·1 + 28·2 + 20·3 + 12·4 + 4·5 = 220.
    let c = CoverageRef::new(&pts(&[(3.0, 4.0)]));
    assert_eq!(FULL_PIXEL_WEIGHT, 220);
    assert_eq!(c.block_weight(Pixel::new(3, 4)), 220);
    assert_eq!(c.pixel_coverage(Pixel::new(3, 4)), 1.0);
    for n in Pixel::new(3, 4).neighbours8() {
        assert_eq!(c.block_weight(n), 0);
    }
}

#[test]
fn coverage_of_horizontal_line_against_its_centre_line_is_exactly_zero() {
    let r = pts(&[(0.0, 0.0), (7.0, 0.0)]);
    let c = CoverageRef::new(&r);
    // Interior block: 10 columns of 1+2+3+4+5+5+4+3+2+1 = 300.
    assert_eq!(c.block_weight(Pixel::new(3, 0)), 300);
    // End block: Σ_rows Σ_i min(i+1, r) for r = 1..5 twice = 2·130 = 260.
    assert_eq!(c.block_weight(Pixel::new(0, 0)), 260);
    assert_eq!(c.block_weight(Pixel::new(7, 0)), 260);
    assert_eq!(c.block_weight(Pixel::new(8, 0)), 0);
    assert_eq!(c.evaluate(&row(0, 7, 0)), 0.0);
    // One row off: nothing covered, every pixel costs 1.
    assert_eq!(c.evaluate(&row(0, 7, 1)), 1.0);
    assert_eq!(c.evaluate(&[]), 0.0);
}

#[test]
fn coverage_of_a_half_pixel_offset_line() {
    // Centre line at y = 0.5: rows 0 and 1 each get half the stroke,
    // weights 1..5 in each. Interior block 10·15 = 150, end block 130.
    let r = pts(&[(0.0, 0.5), (7.0, 0.5)]);
    let c = CoverageRef::new(&r);
    assert_eq!(c.block_weight(Pixel::new(3, 0)), 150);
    assert_eq!(c.block_weight(Pixel::new(3, 1)), 150);
    assert_eq!(c.block_weight(Pixel::new(0, 0)), 130);
    // Both ≥ 0.5: E = (6·(1 − 150/220) + 2·(1 − 130/220)) / 8 = 600/1760.
    assert!(close(c.evaluate(&row(0, 7, 0)), 600.0 / 1760.0));
}

#[test]
fn coverage_of_a_diagonal() {
    // Diagonal stroke: sub-pixels with |u − v| ≤ 7 (|x − y| ≤ 0.5·√2), weight
    // 8 − |u − v|. On-diagonal block: 8·10 + 2·Σ_{d=1..7} (8−d)(10−d) = 472.
    // Off-diagonal block (x − y = 1): Σ_{k=3..9} (k−2)(10−k) = 84.
    let r = pts(&[(0.0, 0.0), (4.0, 4.0)]);
    let c = CoverageRef::new(&r);
    assert_eq!(c.block_weight(Pixel::new(2, 2)), 472);
    assert_eq!(c.block_weight(Pixel::new(2, 1)), 84);
    assert_eq!(c.block_weight(Pixel::new(1, 2)), 84);
    assert_eq!(c.pixel_coverage(Pixel::new(2, 2)), 1.0);
    assert!(close(c.pixel_coverage(Pixel::new(2, 1)), 84.0 / 220.0));
    // The end pixels (square cap) are covered too.
    assert!(c.block_weight(Pixel::new(0, 0)) >= 220);
    let diag: Vec<Pixel> = (0..=4).map(|k| Pixel::new(k, k)).collect();
    assert_eq!(c.evaluate(&diag), 0.0);
    // A 4-connected staircase: its 4 off-diagonal pixels have c = 0.38 < 0.5
    // and count as uncovered: E = 4 / 9.
    let stairs = px(&[
        (0, 0),
        (1, 0),
        (1, 1),
        (2, 1),
        (2, 2),
        (3, 2),
        (3, 3),
        (4, 3),
        (4, 4),
    ]);
    assert!(close(c.evaluate(&stairs), 4.0 / 9.0));
}

#[test]
fn coverage_penalises_stray_pixels_and_tiles_long_lines() {
    let r = pts(&[(0.0, 0.0), (7.0, 0.0)]);
    let mut line = row(0, 7, 0);
    line.push(Pixel::new(8, 3));
    assert!(close(coverage_energy(&line, &r), 1.0 / 9.0));
    // A reference spanning many 16-pixel tiles, with a bend.
    let long = pts(&[(-40.0, 3.0), (60.0, 3.0), (60.0, 90.0)]);
    let c = CoverageRef::new(&long);
    let mut l = row(-40, 60, 3);
    l.extend((4..=90).map(|y| Pixel::new(60, y)));
    assert_eq!(c.evaluate(&l), 0.0);
    assert_eq!(c.block_weight(Pixel::new(10, 3)), 300);
    assert_eq!(c.block_weight(Pixel::new(60, 50)), 300);
    assert_eq!(c.block_weight(Pixel::new(10, 50)), 0);
    // No reference at all: nothing is covered.
    assert_eq!(coverage_energy(&row(0, 3, 0), &[]), 1.0);
}

// ---------------------------------------------------------------- E_qs

#[test]
fn extrema_of_a_pixel_path_and_of_its_polyline_agree() {
    // A peak drawn as a 3-pixel span, left diagonally on both sides.
    let line = px(&[(0, 2), (1, 1), (2, 0), (3, 0), (4, 0), (5, 1), (6, 2)]);
    let e = path_extrema(&line, Axis::Vertical);
    assert_eq!(e.len(), 1);
    assert_eq!(e[0].kind, ExtremumKind::Min);
    assert_eq!(e[0].position, Point::new(3.0, 0.0));
    assert_eq!(
        (e[0].width, e[0].height, e[0].first, e[0].last),
        (3.0, 2.0, 2, 4)
    );
    assert!(path_extrema(&line, Axis::Horizontal).is_empty());
    let p = polyline_extrema(&path_polyline(&line), Axis::Vertical);
    assert_eq!(p.len(), 1);
    assert_eq!(
        (p[0].kind, p[0].position, p[0].width, p[0].height),
        (ExtremumKind::Min, Point::new(3.0, 0.0), 3.0, 2.0)
    );
    assert_eq!(spiky_energy(&line, &path_polyline(&line)), 0.0);
}

#[test]
fn polyline_extremum_width_is_the_range_within_half_a_pixel() {
    // 45° peak: within 0.5 of the top from x = 1.5 to 2.5.
    let p = polyline_extrema(&pts(&[(0.0, 2.0), (2.0, 0.0), (4.0, 2.0)]), Axis::Vertical);
    assert_eq!((p.len(), p[0].width), (1, 1.0));
    // Slope ½: 0.5 lower after one pixel on each side.
    let p = polyline_extrema(&pts(&[(0.0, 2.0), (4.0, 0.0), (8.0, 2.0)]), Axis::Vertical);
    assert_eq!(p[0].width, 2.0);
}

#[test]
fn horizontal_extrema_are_processed_analogously() {
    // "(" shape: leftmost plateau at x = 0 spans y = 2..3 (2 pixels).
    let line = px(&[(2, 0), (1, 1), (0, 2), (0, 3), (1, 4), (2, 5)]);
    let e = path_extrema(&line, Axis::Horizontal);
    assert_eq!(e.len(), 1);
    assert_eq!(
        (e[0].kind, e[0].position, e[0].width),
        (ExtremumKind::Min, Point::new(0.0, 2.5), 2.0)
    );
    assert!(path_extrema(&line, Axis::Vertical).is_empty());
    let r = reference_extrema(&path_polyline(&line), Axis::Horizontal);
    assert_eq!((r.len(), r[0].width), (1, 2.0));
    assert_eq!(spiky_energy(&line, &path_polyline(&line)), 0.0);
}

#[test]
fn unmatched_spike_costs_one_over_its_width() {
    let flat = pts(&[(0.0, 0.0), (6.0, 0.0)]);
    let spike1 = px(&[(0, 0), (1, 0), (2, 0), (3, -1), (4, 0), (5, 0), (6, 0)]);
    assert_eq!(spiky_energy(&spike1, &flat), 1.0);
    let spike2 = px(&[(0, 0), (1, 0), (2, 0), (3, -1), (4, -1), (5, 0), (6, 0)]);
    assert_eq!(spiky_energy(&spike2, &flat), 0.5);
    let none = spiky_energy(&row(0, 6, 0), &flat);
    assert!(none == 0.0 && none.is_sign_positive());
}

#[test]
fn matched_extremum_costs_the_relative_width_difference() {
    // Reference peak of width 3 at (3, 0); the line peaks with a one-pixel
    // spike at the same place: |1 − 3| / (1 + 3) = 0.5.
    let refline = px(&[(0, 2), (1, 1), (2, 0), (3, 0), (4, 0), (5, 1), (6, 2)]);
    let r = SpikyRef::new(&path_polyline(&refline));
    assert_eq!(r.extrema().len(), 1);
    let spike = px(&[(0, 2), (1, 1), (2, 1), (3, 0), (4, 1), (5, 1), (6, 2)]);
    assert_eq!(r.evaluate(&spike), 0.5);
    // Moved 2 px right: still matched; 3 px: unmatched, costs 1/1.
    let shifted: Vec<Pixel> = spike.iter().map(|p| p.offset(2, 0)).collect();
    assert_eq!(r.evaluate(&shifted), 0.5);
    let far: Vec<Pixel> = spike.iter().map(|p| p.offset(3, 0)).collect();
    assert_eq!(r.evaluate(&far), 1.0);
    // A valley is not matched by a peak.
    let valley: Vec<Pixel> = spike.iter().map(|p| Pixel::new(p.x, -p.y)).collect();
    assert_eq!(r.evaluate(&valley), 1.0);
}

#[test]
fn reference_extrema_lower_than_a_pixel_are_filtered() {
    // A 0.3 px wiggle on a slope: both extrema go.
    // (Cancelling only one of them would leave the other, 1.7 px above the
    // start, standing.)
    let wiggle = pts(&[(0.0, 0.0), (2.0, 2.0), (3.0, 1.7), (5.0, 4.0)]);
    assert_eq!(polyline_extrema(&wiggle, Axis::Vertical).len(), 2);
    assert!(reference_extrema(&wiggle, Axis::Vertical).is_empty());
    // A 0.2 px notch on a 5 px peak: the notch goes, one peak stays.
    let notch = pts(&[(0.0, 5.0), (4.0, 0.0), (5.0, 0.2), (6.0, 0.0), (10.0, 5.0)]);
    assert_eq!(polyline_extrema(&notch, Axis::Vertical).len(), 3);
    let kept = reference_extrema(&notch, Axis::Vertical);
    assert_eq!(kept.len(), 1);
    assert_eq!((kept[0].kind, kept[0].height), (ExtremumKind::Min, 5.0));
    assert!(kept[0].width > 2.0);
}

// ---------------------------------------------------------------- E_qj

#[test]
fn jaggy_counts_one_triplet_in_2_1_2() {
    let line = staircase(&[(2, 1), (1, 1), (2, 1)]);
    assert_eq!(spans(&line).len(), 3);
    assert_eq!(nonmonotonic_triplets(&line), 1);
    assert!(close(jaggy_energy(&line, 3), 1.0 / 3.0));
    assert!(close(jaggy_energy(&line, 6), 1.0 / 6.0));
}

#[test]
fn jaggy_counts_one_triplet_in_3_3_1_3_3_with_ties_monotone() {
    let line = staircase(&[(3, 1), (3, 1), (1, 1), (3, 1), (3, 1)]);
    assert_eq!(nonmonotonic_triplets(&line), 1);
    assert!(close(jaggy_energy(&line, 5), 0.2));
    // 3, 3, 2, 2: non-strict, monotone.
    assert_eq!(
        nonmonotonic_triplets(&staircase(&[(3, 1), (3, 1), (2, 1), (2, 1)])),
        0
    );
    // A tie on either side of the middle is monotone, whichever way it goes.
    for runs in [[2, 2, 3], [3, 2, 2], [2, 3, 3], [3, 3, 2]] {
        let line = staircase(&runs.map(|l| (l, 1)));
        assert_eq!(nonmonotonic_triplets(&line), 0, "{runs:?}");
    }
    // 1, 3, 1, 3: two.
    assert_eq!(
        nonmonotonic_triplets(&staircase(&[(1, 1), (3, 1), (1, 1), (3, 1)])),
        2
    );
}

#[test]
fn jaggy_of_monotone_lines_is_zero() {
    assert_eq!(
        jaggy_energy(&staircase(&[(1, 1), (2, 1), (3, 1), (4, 1)]), 4),
        0.0
    );
    assert_eq!(jaggy_energy(&row(0, 9, 0), 1), 0.0);
    assert_eq!(jaggy_energy(&[], 0), 0.0);
}

#[test]
fn jaggy_splits_the_line_at_extrema() {
    // Rising 1, 2, 3, peak span 4, falling 3, 2, 1: the peak span is an
    // extremum and is cut out, so (3, 4, 3) is not a triplet.
    let bump = staircase(&[(1, -1), (2, -1), (3, -1), (4, -1), (3, 1), (2, 1), (1, 1)]);
    assert_eq!(path_extrema(&bump, Axis::Vertical).len(), 1);
    assert_eq!(nonmonotonic_triplets(&bump), 0);
    // Peak span 2 followed by 3, 2, 1: were the peak kept in the falling
    // stretch, (2, 3, 2) would count.
    let peak2 = staircase(&[(1, -1), (2, -1), (2, -1), (3, 1), (2, 1), (1, 1)]);
    assert_eq!(path_extrema(&peak2, Axis::Vertical).len(), 1);
    assert_eq!(nonmonotonic_triplets(&peak2), 0);
    // A jag inside one side still counts.
    let jag = staircase(&[(2, -1), (1, -1), (2, -1), (4, -1), (3, 1), (2, 1), (1, 1)]);
    assert_eq!(nonmonotonic_triplets(&jag), 1);
}

#[test]
fn jaggy_bend_from_horizontal_to_vertical_spans_is_monotone() {
    // H3, H2, single, V2, V3: lengths 3, 2, 1, 2, 3 but slopes increase.
    let arc = px(&[
        (0, 0),
        (1, 0),
        (2, 0),
        (3, 1),
        (4, 1),
        (5, 2),
        (6, 3),
        (6, 4),
        (7, 5),
        (7, 6),
        (7, 7),
    ]);
    assert_eq!(spans(&arc).len(), 5);
    assert_eq!(nonmonotonic_triplets(&arc), 0);
}

// ---------------------------------------------------------------- E_tc

#[test]
fn temporal_of_a_line_with_itself_is_zero() {
    let line = staircase(&[(3, 1), (2, 1), (1, 1), (2, -1)]);
    assert_eq!(temporal_energy(&line, &line), 0.0);
    assert_eq!(temporal_energy(&[], &[]), 0.0);
}

#[test]
fn temporal_of_a_line_shifted_by_one_pixel() {
    // One span of 5, moved down one row: substitute costs 1 + 1 = 2;
    // normaliser 5 + 5 = 10.
    assert!(close(temporal_energy(&row(0, 4, 0), &row(0, 4, 1)), 0.2));
    // Staircase 3, 3 moved down: 2 + 2 = 4 over 12.
    let a = staircase(&[(3, 1), (3, 1)]);
    let b: Vec<Pixel> = a.iter().map(|p| p.offset(0, 1)).collect();
    assert!(close(temporal_energy(&a, &b), 4.0 / 12.0));
    // Moved right by one: same.
    let c: Vec<Pixel> = a.iter().map(|p| p.offset(1, 0)).collect();
    assert!(close(temporal_energy(&a, &c), 4.0 / 12.0));
}

#[test]
fn temporal_merge_and_split_of_a_step() {
    // (0..2, 0), (3..5, 1) → (0..5, 0): merge, the second piece's ends
    // move up by one: cost 2, over 6 + 6.
    let step = staircase(&[(3, 1), (3, 1)]);
    let flat = row(0, 5, 0);
    assert_eq!(min_cost(&span_geoms(&step), &span_geoms(&flat)), 2);
    assert!(close(temporal_energy(&step, &flat), 2.0 / 12.0));
    assert!(close(temporal_energy(&flat, &step), 2.0 / 12.0));
    // Appearing from nothing costs everything.
    assert_eq!(temporal_energy(&[], &flat), 1.0);
}

/// Span operators for the brute-force search.
#[derive(Clone, Copy, Debug)]
enum Op {
    Delete,
    Add,
    Substitute,
    Merge,
    Split,
}

fn pixels_of(s: &SpanGeom) -> Vec<Pixel> {
    (0..s.len).map(|t| s.pixel_at(t)).collect()
}

fn run_of(p: &[Pixel]) -> SpanGeom {
    SpanGeom {
        start: p[0],
        end: p[p.len() - 1],
        len: p.len(),
    }
}

fn manh(a: Pixel, b: Pixel) -> u64 {
    u64::from(a.x.abs_diff(b.x) + a.y.abs_diff(b.y))
}

fn sub(a: &SpanGeom, b: &SpanGeom) -> u64 {
    manh(a.start, b.start) + manh(a.end, b.end)
}

/// Cheapest cut of `whole` into two pixel runs, each paired with one part.
fn best_cut(whole: &SpanGeom, p1: &SpanGeom, p2: &SpanGeom) -> Option<u64> {
    let px = pixels_of(whole);
    (1..px.len())
        .map(|k| sub(&run_of(&px[..k]), p1) + sub(&run_of(&px[k..]), p2))
        .min()
}

/// Every operator sequence turning `old` into `new` (spans consumed in
/// order), collected explicitly.
fn all_sequences(n: usize, m: usize, prefix: &mut Vec<Op>, out: &mut Vec<Vec<Op>>) {
    if n == 0 && m == 0 {
        out.push(prefix.clone());
        return;
    }
    let mut go = |op: Op, dn: usize, dm: usize, prefix: &mut Vec<Op>| {
        if n >= dn && m >= dm {
            prefix.push(op);
            all_sequences(n - dn, m - dm, prefix, out);
            prefix.pop();
        }
    };
    go(Op::Delete, 1, 0, prefix);
    go(Op::Add, 0, 1, prefix);
    go(Op::Substitute, 1, 1, prefix);
    go(Op::Merge, 2, 1, prefix);
    go(Op::Split, 1, 2, prefix);
}

fn sequence_cost(ops: &[Op], old: &[SpanGeom], new: &[SpanGeom]) -> Option<u64> {
    let (mut i, mut j, mut total) = (0, 0, 0);
    for op in ops {
        total += match op {
            Op::Delete => {
                i += 1;
                old[i - 1].len as u64
            }
            Op::Add => {
                j += 1;
                new[j - 1].len as u64
            }
            Op::Substitute => {
                i += 1;
                j += 1;
                sub(&old[i - 1], &new[j - 1])
            }
            Op::Merge => {
                i += 2;
                j += 1;
                best_cut(&new[j - 1], &old[i - 2], &old[i - 1])?
            }
            Op::Split => {
                i += 1;
                j += 2;
                best_cut(&old[i - 1], &new[j - 2], &new[j - 1])?
            }
        };
    }
    Some(total)
}

fn random_spans(rng: &mut Rng) -> Vec<SpanGeom> {
    let n = rng.below(5) as usize;
    (0..n)
        .map(|_| {
            let start = Pixel::new(rng.below(7) as i32, rng.below(7) as i32);
            let len = 1 + rng.below(4) as usize;
            let (dx, dy) = [(1, 0), (-1, 0), (0, 1), (0, -1)][rng.below(4) as usize];
            let l = len as i32 - 1;
            SpanGeom {
                start,
                end: start.offset(dx * l, dy * l),
                len,
            }
        })
        .collect()
}

#[test]
fn temporal_dynamic_programme_equals_exhaustive_search() {
    let mut rng = Rng(0x0123_4567_89AB_CDEF);
    let mut seen_merge_or_split_win = false;
    for _ in 0..400 {
        let old = random_spans(&mut rng);
        let new = random_spans(&mut rng);
        let mut seqs = Vec::new();
        all_sequences(old.len(), new.len(), &mut Vec::new(), &mut seqs);
        let brute = seqs
            .iter()
            .filter_map(|s| sequence_cost(s, &old, &new))
            .min();
        assert_eq!(Some(min_cost(&old, &new)), brute, "old {old:?} new {new:?}");
        let plain = seqs
            .iter()
            .filter(|s| s.iter().all(|op| !matches!(op, Op::Merge | Op::Split)))
            .filter_map(|s| sequence_cost(s, &old, &new))
            .min();
        seen_merge_or_split_win |= brute < plain;
        let norm = old.iter().chain(&new).map(|s| s.len).sum::<usize>();
        if norm > 0 {
            let e = temporal_from_spans(&old, &new);
            assert!(close(e, min_cost(&old, &new) as f64 / norm as f64));
            assert!((0.0..=1.0).contains(&e));
        }
    }
    assert!(
        seen_merge_or_split_win,
        "the random cases never exercised merge/split"
    );
}

// ---------------------------------------------------------------- eq. 6

#[test]
fn default_weights_are_the_papers() {
    let w = Weights::default();
    assert_eq!((w.so, w.sc, w.qs, w.qj, w.tc), (1.0, 0.5, 1.0, 0.5, 2.0));
}

#[test]
fn line_energy_combines_the_terms() {
    let r = pts(&[(0.0, 0.0), (6.0, 0.0)]);
    let line = row(0, 6, 0);
    let reference = LineReference::new(&r, &line);
    assert_eq!(reference.initial_spans, 1);
    let w = Weights::default();
    assert_eq!(line_energy(&line, &reference, None, &w), 0.0);
    let prev = TemporalRef::new(&row(0, 6, 1));
    let t = line_terms(&line, &reference, Some(&prev));
    assert_eq!(t.tc, Some(2.0 / 14.0));
    assert!(close(
        line_energy(&line, &reference, Some(&prev), &w),
        2.0 * 2.0 / 14.0
    ));
    // A one-pixel spike: every term moves.
    let spike = px(&[(0, 0), (1, 0), (2, 0), (3, -1), (4, 0), (5, 0), (6, 0)]);
    let t = line_terms(&spike, &reference, None);
    assert_eq!(t.qs, 1.0);
    assert!(t.so > 0.0 && t.sc > 0.0);
    assert_eq!(t.tc, None);
    let total = t.so + 0.5 * t.sc + t.qs + 0.5 * t.qj;
    assert!(close(line_energy(&spike, &reference, None, &w), total));
}
