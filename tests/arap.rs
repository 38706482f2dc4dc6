//! Integration tests of the ARAP keyframe deformation (Igarashi et al. 2005)
//! and in-between interpolation (Alexa et al. 2000) on hand-built meshes.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use pixtween::Error;
use pixtween::arap::{Deformer, Easing, Interpolator};
use pixtween::geom::{Point, Vector};
use pixtween::mesh::Mesh;

// ---------------------------------------------------------------- meshes --

/// Makes every triangle counter-clockwise on screen (cross > 0).
fn orient(mut mesh: Mesh) -> Mesh {
    for t in &mut mesh.triangles {
        let [a, b, c] = *t;
        let p = &mesh.vertices;
        if (p[b] - p[a]).cross(p[c] - p[a]) < 0.0 {
            t.swap(1, 2);
        }
    }
    mesh
}

/// A `w × h` grid of `cell`-sized squares, each split along one diagonal.
fn grid(w: usize, h: usize, cell: f64) -> Mesh {
    let mut vertices = Vec::new();
    for y in 0..=h {
        for x in 0..=w {
            vertices.push(Point::new(x as f64 * cell, y as f64 * cell));
        }
    }
    let id = |x: usize, y: usize| y * (w + 1) + x;
    let mut triangles = Vec::new();
    for y in 0..h {
        for x in 0..w {
            triangles.push([id(x, y), id(x + 1, y), id(x + 1, y + 1)]);
            triangles.push([id(x, y), id(x + 1, y + 1), id(x, y + 1)]);
        }
    }
    orient(Mesh {
        vertices,
        triangles,
    })
}

/// Deterministic pseudo-random numbers in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// An irregular L-shaped mesh: a 20 × 20 jittered grid (interior vertices
/// moved by up to ±0.3 cell), random diagonals, the top-right 8 × 8 block of
/// cells removed and unused vertices dropped. 377 vertices.
fn irregular() -> Mesh {
    let (w, h) = (20usize, 20usize);
    let mut rng = Lcg(12345);
    let cell = 3.0;
    let mut vertices = Vec::new();
    for y in 0..=h {
        for x in 0..=w {
            let interior = x > 0 && y > 0 && x < w && y < h;
            let (jx, jy) = if interior {
                (rng.next() - 0.5, rng.next() - 0.5)
            } else {
                (0.0, 0.0)
            };
            vertices.push(Point::new(
                (x as f64 + 0.6 * jx) * cell,
                (y as f64 + 0.6 * jy) * cell,
            ));
        }
    }
    let id = |x: usize, y: usize| y * (w + 1) + x;
    let mut triangles = Vec::new();
    for y in 0..h {
        for x in 0..w {
            if x >= 12 && y < 8 {
                continue; // the notch
            }
            if rng.next() < 0.5 {
                triangles.push([id(x, y), id(x + 1, y), id(x + 1, y + 1)]);
                triangles.push([id(x, y), id(x + 1, y + 1), id(x, y + 1)]);
            } else {
                triangles.push([id(x, y), id(x + 1, y), id(x, y + 1)]);
                triangles.push([id(x + 1, y), id(x + 1, y + 1), id(x, y + 1)]);
            }
        }
    }
    // Drop unused vertices.
    let mut used = vec![false; vertices.len()];
    for t in &triangles {
        for &v in t {
            used[v] = true;
        }
    }
    let mut new_id = vec![usize::MAX; vertices.len()];
    let mut kept = Vec::new();
    for (v, p) in vertices.iter().enumerate() {
        if used[v] {
            new_id[v] = kept.len();
            kept.push(*p);
        }
    }
    let triangles = triangles.iter().map(|t| t.map(|v| new_id[v])).collect();
    orient(Mesh {
        vertices: kept,
        triangles,
    })
}

/// A fan of `k` triangles around a centre vertex 0.
fn fan(k: usize, radius: f64) -> Mesh {
    let mut vertices = vec![Point::new(0.0, 0.0)];
    for i in 0..k {
        let a = i as f64 / k as f64 * std::f64::consts::TAU;
        vertices.push(Point::new(radius * a.cos(), radius * a.sin()));
    }
    let triangles = (0..k).map(|i| [0, 1 + i, 1 + (i + 1) % k]).collect();
    orient(Mesh {
        vertices,
        triangles,
    })
}

// --------------------------------------------------------------- helpers --

fn rotate_about(p: Point, c: Point, angle: f64) -> Point {
    c + (p - c).rotate(angle)
}

fn rigid(points: &[Point], c: Point, angle: f64, shift: Vector) -> Vec<Point> {
    points
        .iter()
        .map(|&p| rotate_about(p, c, angle) + shift)
        .collect()
}

fn max_err(a: &[Point], b: &[Point]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| p.distance(*q))
        .fold(0.0, f64::max)
}

fn signed_areas(mesh: &Mesh, pos: &[Point]) -> Vec<f64> {
    mesh.triangles
        .iter()
        .map(|&[a, b, c]| (pos[b] - pos[a]).cross(pos[c] - pos[a]) / 2.0)
        .collect()
}

fn total_area(mesh: &Mesh, pos: &[Point]) -> f64 {
    signed_areas(mesh, pos).iter().sum()
}

fn deg(d: f64) -> f64 {
    d.to_radians()
}

/// Anchor sets of 2, 3 and 5 vertices spread over a mesh.
fn anchor_sets(mesh: &Mesh) -> Vec<Vec<usize>> {
    let n = mesh.vertices.len();
    vec![
        vec![0, n - 1],
        vec![0, n / 2, n - 1],
        vec![0, n / 5, n / 2, 3 * n / 4, n - 1],
    ]
}

fn targets(points: &[Point], anchors: &[usize]) -> Vec<Point> {
    anchors.iter().map(|&a| points[a]).collect()
}

// ------------------------------------------------------------ deformation --

#[test]
fn rest_anchors_return_the_rest_mesh() {
    for mesh in [grid(6, 4, 2.0), irregular(), fan(7, 5.0)] {
        for anchors in anchor_sets(&mesh) {
            let d = Deformer::new(&mesh, &anchors).unwrap();
            let out = d.deform(&targets(&mesh.vertices, &anchors));
            assert!(max_err(&out, &mesh.vertices) <= 1e-9);
        }
    }
}

#[test]
fn integer_translation_is_exact() {
    for (mesh, exact) in [
        (grid(6, 4, 2.0), true),
        (fan(6, 4.0), false),
        (irregular(), false),
    ] {
        for anchors in anchor_sets(&mesh) {
            let d = Deformer::new(&mesh, &anchors).unwrap();
            let shift = Vector::new(3.0, -7.0);
            let moved: Vec<Point> = mesh.vertices.iter().map(|&p| p + shift).collect();
            let out = d.deform(&targets(&moved, &anchors));
            if exact {
                // Pixel-grid coordinates: bit-exact.
                assert_eq!(out, moved);
            } else {
                // Jittered coordinates: `(p + 3) − p` is not exactly 3 in
                // floating point, so only to rounding.
                assert!(max_err(&out, &moved) <= 1e-9);
            }
        }
    }
}

#[test]
fn rigid_rotation_of_anchors_is_reproduced() {
    let angles = [1.0, 30.0, 90.0, 180.0, 275.0];
    for mesh in [grid(8, 5, 2.0), irregular()] {
        let centres = [
            Point::new(0.0, 0.0),
            Point::new(7.5, 4.25),
            Point::new(100.0, -50.0),
        ];
        for anchors in anchor_sets(&mesh) {
            let d = Deformer::new(&mesh, &anchors).unwrap();
            for &a in &angles {
                for &c in &centres {
                    for shift in [Vector::ZERO, Vector::new(2.5, -1.0)] {
                        let want = rigid(&mesh.vertices, c, deg(a), shift);
                        let out = d.deform(&targets(&want, &anchors));
                        let e = max_err(&out, &want);
                        assert!(e <= 1e-6, "angle {a} centre {c:?} anchors {anchors:?}: {e}");
                    }
                }
            }
        }
    }
}

#[test]
fn non_rigid_nod_is_finite_exact_at_anchors_and_not_inverted() {
    let mesh = grid(10, 6, 2.0);
    // Fix the two left corners, move the top-right corner down and left.
    let anchors = [0, 66, 10];
    let mut t = targets(&mesh.vertices, &anchors);
    t[2] += Vector::new(-2.0, 4.0);
    let d = Deformer::new(&mesh, &anchors).unwrap();
    let out = d.deform(&t);
    assert!(out.iter().all(|p| p.is_finite()));
    for (k, &a) in anchors.iter().enumerate() {
        assert_eq!(out[a], t[k]);
    }
    assert!(
        signed_areas(&mesh, &out).iter().all(|&a| a > 0.0),
        "a triangle inverted"
    );
    // It really moved, and more near the dragged corner.
    assert!(out[21].distance(mesh.vertices[21]) > out[55].distance(mesh.vertices[55]));
    // Step 2 keeps the area close to the rest area (no ballooning).
    let ratio = total_area(&mesh, &out) / total_area(&mesh, &mesh.vertices);
    assert!((0.85..1.15).contains(&ratio), "area ratio {ratio}");
}

#[test]
fn one_anchor_translates_everything() {
    let mesh = irregular();
    let d = Deformer::new(&mesh, &[17]).unwrap();
    let shift = Vector::new(1.25, -0.375);
    let out = d.deform(&[mesh.vertices[17] + shift]);
    let want: Vec<Point> = mesh.vertices.iter().map(|&p| p + shift).collect();
    assert_eq!(out, want);
}

#[test]
fn zero_anchors_is_a_request_error() {
    let mesh = grid(2, 2, 1.0);
    let err = Deformer::new(&mesh, &[]).unwrap_err();
    assert!(matches!(err, Error::Request { .. }));
    assert_eq!(err.field(), Some("anchors"));
    let err = Deformer::new(&mesh, &[0, 99]).unwrap_err();
    assert_eq!(err.field(), Some("anchors"));
}

#[test]
fn duplicate_anchors_are_merged_first_wins() {
    let mesh = grid(5, 3, 2.0);
    let a = Deformer::new(&mesh, &[0, 23, 0, 5]).unwrap();
    let b = Deformer::new(&mesh, &[0, 23, 5]).unwrap();
    assert_eq!(a.anchors(), &[0, 23, 5]);
    let t = [
        Point::new(1.0, 0.5),
        Point::new(12.0, 7.0),
        Point::new(40.0, 40.0),
        Point::new(9.0, -1.0),
    ];
    let out_a = a.deform(&t);
    let out_b = b.deform(&[t[0], t[1], t[3]]);
    assert_eq!(out_a, out_b);
    assert_eq!(out_a[0], t[0]);
    // Wrong target count is refused by try_deform.
    assert_eq!(a.try_deform(&t[..2]).unwrap_err().field(), Some("targets"));
}

// ---------------------------------------------------------- interpolation --

/// Checks every in-between of keyframes made by rigidly turning `base` about
/// `c` by `angles[k]`: the in-between at fraction `s` of segment `k` must be
/// `base` turned by `angles[k] + s (angles[k+1] − angles[k])`.
fn check_rigid_turn(mesh: &Mesh, base: &[Point], anchors: &[usize], c: Point, angles: &[f64]) {
    let keys: Vec<Vec<Point>> = angles
        .iter()
        .map(|&a| rigid(base, c, deg(a), Vector::ZERO))
        .collect();
    let interp = Interpolator::new(mesh, &keys, anchors).unwrap();
    for k in 0..angles.len() - 1 {
        for s in [0.0, 0.1, 0.25, 0.5, 0.8, 1.0] {
            let a = angles[k] + s * (angles[k + 1] - angles[k]);
            let want = rigid(base, c, deg(a), Vector::ZERO);
            let e = max_err(&interp.at(k, s), &want);
            assert!(
                e <= 1e-6,
                "angles {angles:?} segment {k} s {s} centre {c:?}: {e}"
            );
        }
    }
}

#[test]
fn in_betweens_of_rigid_turns_are_rigid() {
    for mesh in [grid(8, 5, 2.0), irregular()] {
        for anchors in anchor_sets(&mesh) {
            for c in [
                Point::new(0.0, 0.0),
                Point::new(9.0, 3.0),
                Point::new(-40.0, 70.0),
            ] {
                check_rigid_turn(&mesh, &mesh.vertices, &anchors, c, &[0.0, 30.0]);
                check_rigid_turn(&mesh, &mesh.vertices, &anchors, c, &[0.0, 90.0]);
                check_rigid_turn(&mesh, &mesh.vertices, &anchors, c, &[0.0, 100.0, 200.0]);
                check_rigid_turn(&mesh, &mesh.vertices, &anchors, c, &[10.0, -80.0]);
            }
        }
    }
}

#[test]
fn rigid_turn_from_a_deformed_first_keyframe() {
    // Keyframe 0 is a non-rigid deformation; later keyframes turn it rigidly.
    let mesh = grid(10, 6, 2.0);
    let anchors = [0, 66, 10];
    let d = Deformer::new(&mesh, &anchors).unwrap();
    let mut t = targets(&mesh.vertices, &anchors);
    t[2] += Vector::new(-2.0, 4.0);
    let nod = d.deform(&t);
    let c = Point::new(5.0, 20.0);
    check_rigid_turn(&mesh, &nod, &anchors, c, &[0.0, 60.0, 150.0, 250.0]);
    // The same with the caller easing the time.
    let keys = vec![nod.clone(), rigid(&nod, c, deg(80.0), Vector::ZERO)];
    let interp = Interpolator::new(&mesh, &keys, &anchors).unwrap();
    for t in [0.2, 0.5, 0.9] {
        let s = Easing::EaseInOut.apply(t);
        let want = rigid(&nod, c, deg(80.0 * s), Vector::ZERO);
        assert!(max_err(&interp.at(0, s), &want) <= 1e-6);
    }
}

#[test]
fn halfway_of_a_quarter_turn_is_an_eighth_turn_with_the_same_area() {
    let mesh = irregular();
    let anchors = [0, mesh.vertices.len() - 1];
    let c = Point::new(30.0, 30.0);
    let keys = vec![
        mesh.vertices.clone(),
        rigid(&mesh.vertices, c, deg(90.0), Vector::ZERO),
    ];
    let interp = Interpolator::new(&mesh, &keys, &anchors).unwrap();
    let half = interp.at(0, 0.5);
    let rest_area = total_area(&mesh, &mesh.vertices);
    assert!((total_area(&mesh, &half) - rest_area).abs() <= 1e-9 * rest_area);
    // Every edge is turned by 45°.
    for &[a, b, _] in &mesh.triangles {
        let r = mesh.vertices[b] - mesh.vertices[a];
        let h = half[b] - half[a];
        let turn = r.cross(h).atan2(r.dot(h));
        assert!((turn - deg(45.0)).abs() < 1e-9, "{turn}");
        assert!((h.length() - r.length()).abs() < 1e-9);
    }
    // Linear interpolation of positions would shrink it by cos²(45°) = 1/2.
    let lerp: Vec<Point> = keys[0]
        .iter()
        .zip(&keys[1])
        .map(|(p, q)| p.lerp(*q, 0.5))
        .collect();
    assert!(total_area(&mesh, &lerp) < 0.6 * rest_area);
}

#[test]
fn full_turn_in_three_keyframe_steps() {
    let mesh = fan(9, 6.0);
    let c = Point::new(2.0, -1.0);
    let angles = [0.0, 120.0, 240.0, 360.0];
    let anchors = [1, 4, 7];
    check_rigid_turn(&mesh, &mesh.vertices, &anchors, c, &angles);
    let keys: Vec<Vec<Point>> = angles
        .iter()
        .map(|&a| rigid(&mesh.vertices, c, deg(a), Vector::ZERO))
        .collect();
    let interp = Interpolator::new(&mesh, &keys, &anchors).unwrap();
    for t in 0..mesh.triangles.len() {
        let last = interp.angle(3, t).unwrap();
        assert!(
            (last - std::f64::consts::TAU).abs() < 1e-9,
            "triangle {t}: {last}"
        );
    }
    // Segment 2 halfway is at 300°, i.e. −60°, not at 180° or 60°.
    let want = rigid(&mesh.vertices, c, deg(300.0), Vector::ZERO);
    assert!(max_err(&interp.at(2, 0.5), &want) <= 1e-6);
}

#[test]
fn one_segment_past_half_a_turn_takes_the_short_way() {
    // A single 200° step is ambiguous; the temporal unwrap takes −160°.
    let mesh = grid(4, 4, 2.0);
    let c = Point::new(4.0, 4.0);
    let keys = vec![
        mesh.vertices.clone(),
        rigid(&mesh.vertices, c, deg(200.0), Vector::ZERO),
    ];
    let interp = Interpolator::new(&mesh, &keys, &[0, 24]).unwrap();
    let want = rigid(&mesh.vertices, c, deg(-80.0), Vector::ZERO);
    assert!(max_err(&interp.at(0, 0.5), &want) <= 1e-6);
}

#[test]
fn non_rigid_keyframes_are_reproduced_at_segment_ends() {
    let mesh = irregular();
    let n = mesh.vertices.len();
    let anchors = [0, n / 2, n - 1];
    let d = Deformer::new(&mesh, &anchors).unwrap();
    let mut keys = vec![mesh.vertices.clone()];
    for (k, shift) in [Vector::new(5.0, -3.0), Vector::new(-4.0, 6.0)]
        .into_iter()
        .enumerate()
    {
        let mut t = targets(&mesh.vertices, &anchors);
        t[1] += shift;
        t[2] = rotate_about(t[2], t[0], deg(20.0 * (k as f64 + 1.0)));
        keys.push(d.deform(&t));
    }
    let interp = Interpolator::new(&mesh, &keys, &anchors).unwrap();
    assert_eq!(interp.segment_count(), 2);
    for k in 0..2 {
        assert!(max_err(&interp.at(k, 0.0), &keys[k]) <= 1e-6);
        assert!(max_err(&interp.at(k, 1.0), &keys[k + 1]) <= 1e-6);
        for s in [0.25, 0.5, 0.75] {
            let frame = interp.at(k, s);
            assert!(frame.iter().all(|p| p.is_finite()));
            assert!(signed_areas(&mesh, &frame).iter().all(|&a| a > 0.0));
        }
    }
}

#[test]
fn collapsed_and_reflected_keyframe_triangles_stay_finite() {
    let mesh = grid(3, 3, 2.0);
    let mut key = mesh.vertices.clone();
    key[5] = key[6]; // collapses the triangles between vertices 5 and 6
    key[15] = Point::new(3.0, 3.0); // pushes a corner through, reflecting
    let keys = vec![mesh.vertices.clone(), key.clone()];
    let interp = Interpolator::new(&mesh, &keys, &[0, 3]).unwrap();
    for s in [0.0, 0.3, 0.7, 1.0] {
        assert!(interp.at(0, s).iter().all(|p| p.is_finite()));
    }
    assert!(max_err(&interp.at(0, 1.0), &key) <= 1e-6);
}

#[test]
fn interpolator_input_errors() {
    let mesh = grid(2, 2, 1.0);
    assert_eq!(
        Interpolator::new(&mesh, &[], &[0]).unwrap_err().field(),
        Some("keyframes")
    );
    let short = vec![mesh.vertices.clone(), mesh.vertices[..3].to_vec()];
    assert_eq!(
        Interpolator::new(&mesh, &short, &[0]).unwrap_err().field(),
        Some("keyframes[1]")
    );
    let keys = vec![mesh.vertices.clone()];
    assert_eq!(
        Interpolator::new(&mesh, &keys, &[42]).unwrap_err().field(),
        Some("anchors")
    );
    // One keyframe: every frame is that keyframe.
    let one = Interpolator::new(&mesh, &keys, &[0]).unwrap();
    assert_eq!(one.at(0, 0.5), mesh.vertices);
}

// ------------------------------------------------------------ performance --

#[test]
#[ignore = "timing report, run with --ignored --nocapture"]
fn timing_400_vertices_12_keyframes_12_frames() {
    use std::time::Instant;
    let mesh = irregular();
    let n = mesh.vertices.len();
    let anchors = [0, n / 5, n / 2, 3 * n / 4, n - 1];
    for _round in 0..3 {
        let start = Instant::now();
        let d = Deformer::new(&mesh, &anchors).unwrap();
        let t_new = start.elapsed();
        let mut keys = Vec::new();
        for k in 0..12 {
            let mut t = targets(&mesh.vertices, &anchors);
            t[2] += Vector::new(k as f64 * 0.5, -(k as f64) * 0.3);
            t[4] = rotate_about(t[4], t[0], deg(k as f64 * 3.0));
            keys.push(d.deform(&t));
        }
        let t_deform = start.elapsed();
        let interp = Interpolator::new(&mesh, &keys, &anchors).unwrap();
        let t_interp_new = start.elapsed();
        let mut frames = Vec::new();
        for f in 0..12 {
            frames.push(interp.at(f.min(10), if f == 11 { 1.0 } else { 0.5 }));
        }
        let t_frames = start.elapsed();
        assert_eq!(frames.len(), 12);
        println!(
            "{n} vertices, {} triangles: Deformer::new {:?}, +12 deforms {:?}, +Interpolator::new {:?}, +12 frames {:?} (total)",
            mesh.triangles.len(),
            t_new,
            t_deform - t_new,
            t_interp_new - t_deform,
            t_frames - t_interp_new,
        );
    }
}
