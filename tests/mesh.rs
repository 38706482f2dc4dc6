//! Mesh construction on code-drawn sprites (paper §3: Delaunay mesh of the
//! smoothed boundary, anchors on mesh vertices).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use pixtween::Error;
use pixtween::geom::{Pixel, Point};
use pixtween::mesh::{BuiltMesh, Locator, Mesh, MeshParams, build, covers_all_opaque};
use pixtween::raster::Sprite;

const INK: [u8; 4] = [20, 20, 20, 255];

fn ascii(rows: &[&str]) -> Sprite {
    Sprite::from_ascii(rows, &[('#', INK)])
}

fn filled_rect() -> Sprite {
    let mut s = Sprite::new(12, 8);
    for y in 1..7 {
        for x in 2..11 {
            s.set(Pixel::new(x, y), INK);
        }
    }
    s
}

fn ring() -> Sprite {
    let mut s = Sprite::new(20, 20);
    for p in s.positions().collect::<Vec<_>>() {
        let d = ((p.x as f64 - 9.5).powi(2) + (p.y as f64 - 9.5).powi(2)).sqrt();
        if (4.0..8.5).contains(&d) {
            s.set(p, INK);
        }
    }
    s
}

fn l_shape() -> Sprite {
    ascii(&[
        "##......", "##......", "##......", "##......", "##......", "########", "########",
    ])
}

fn two_blobs() -> Sprite {
    ascii(&[
        "###.........",
        "####........",
        "###.........",
        "............",
        "........###.",
        ".......####.",
        "........###.",
    ])
}

fn single_pixel() -> Sprite {
    ascii(&["...", ".#.", "..."])
}

fn thin_line() -> Sprite {
    ascii(&[
        "#.........",
        ".#........",
        "..##......",
        "....###...",
        ".......###",
    ])
}

fn disc64() -> Sprite {
    let mut s = Sprite::new(64, 64);
    for p in s.positions().collect::<Vec<_>>() {
        let d = ((p.x as f64 - 31.5).powi(2) + (p.y as f64 - 31.5).powi(2)).sqrt();
        if d < 31.0 {
            s.set(p, [200, 40, 40, 255]);
        }
    }
    s
}

/// Opaque pixel centres of a sprite (the natural anchor positions).
fn opaque_centres(s: &Sprite) -> Vec<Point> {
    s.positions()
        .filter(|&p| s.is_opaque_at(p))
        .map(|p| p.center())
        .collect()
}

/// A few anchors: first, middle and last opaque pixel, plus a repeat.
fn anchors(s: &Sprite) -> Vec<Point> {
    let c = opaque_centres(s);
    vec![c[0], c[c.len() / 2], c[c.len() - 1], c[0]]
}

/// Deterministic pseudo-random points in the sprite box.
fn scatter(s: &Sprite, n: usize) -> Vec<Point> {
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            Point::new(
                next() * (s.width() as f64 + 2.0) - 1.5,
                next() * (s.height() as f64 + 2.0) - 1.5,
            )
        })
        .collect()
}

/// Everything the brief requires of one sprite's mesh.
fn check_sprite(name: &str, s: &Sprite) -> BuiltMesh {
    let req = anchors(s);
    let built = build(s, &req, &MeshParams::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
    let m = &built.mesh;
    m.check_invariants()
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(
        covers_all_opaque(m, s),
        "{name}: some opaque pixel square is not covered"
    );
    assert_eq!(built.required_vertices.len(), req.len());
    for (p, &v) in req.iter().zip(&built.required_vertices) {
        assert_eq!(
            m.vertices[v], *p,
            "{name}: required point is not a vertex at its position"
        );
    }
    assert_eq!(
        built.required_vertices[0], built.required_vertices[3],
        "{name}: duplicate anchors share a vertex"
    );
    // Round trip through barycentric coordinates, inside points and vertices.
    let loc = Locator::new(m, &m.vertices);
    let mut located = 0;
    for p in scatter(s, 300)
        .into_iter()
        .chain(m.vertices.iter().copied())
    {
        if let Some(b) = loc.locate(p) {
            located += 1;
            assert!(b.weights.iter().all(|&w| w >= -1e-9));
            let q = m.eval(&m.vertices, &b);
            assert!(q.distance(p) < 1e-9, "{name}: eval(locate({p:?})) = {q:?}");
            // Lowest index: no earlier triangle contains p.
            for t in 0..b.triangle {
                let [i, j, k] = m.triangles[t];
                let w = pixtween::mesh::barycentric(m.vertices[i], m.vertices[j], m.vertices[k], p)
                    .unwrap();
                assert!(
                    w.iter().any(|&x| x < -1e-9),
                    "{name}: {p:?} also in earlier triangle {t}"
                );
            }
        }
    }
    assert!(
        located > m.vertices.len(),
        "{name}: scatter points should hit the mesh"
    );
    if let Ok(out) = std::env::var("MESH_PNG_DIR") {
        render(
            s,
            &built,
            &std::path::Path::new(&out).join(format!("fixture_{name}.png")),
        );
    }
    let again = build(s, &req, &MeshParams::default()).unwrap();
    assert_eq!(again, built, "{name}: build is not deterministic");
    built
}

#[test]
fn filled_rectangle() {
    let b = check_sprite("rect", &filled_rect());
    // The domain is the rectangle grown by about one pixel, not more.
    let m = &b.mesh;
    let area = m.total_area();
    assert!(area > 9.0 * 6.0 && area < 12.0 * 9.0, "area {area}");
}

#[test]
fn ring_hole_is_filled() {
    let s = ring();
    let b = check_sprite("ring", &s);
    let centre = Point::new(9.5, 9.5);
    assert!(!s.is_opaque_at(Pixel::new(9, 9)));
    assert!(
        b.mesh.locate(centre).is_some(),
        "the hole must be part of the mesh"
    );
    // Its centre can be a required point too.
    let b2 = build(&s, &[centre], &MeshParams::default()).unwrap();
    assert_eq!(b2.mesh.vertices[b2.required_vertices[0]], centre);
}

#[test]
fn l_shape_concave_corner_stays_outside() {
    let b = check_sprite("L", &l_shape());
    // Far inside the concave notch is not part of the mesh.
    assert!(b.mesh.locate(Point::new(6.0, 1.0)).is_none());
}

#[test]
fn two_blobs_are_bridged() {
    let s = two_blobs();
    let b = check_sprite("blobs", &s);
    // check_invariants already requires one edge-connected piece; the bridge
    // also makes a path of triangles between the blobs.
    assert!(
        b.mesh.locate(Point::new(6.0, 3.0)).is_some(),
        "bridge between the blobs"
    );
    // Anchors on both blobs.
    let b2 = build(
        &s,
        &[Point::new(1.0, 1.0), Point::new(9.0, 5.0)],
        &MeshParams::default(),
    )
    .unwrap();
    b2.mesh.check_invariants().unwrap();
}

#[test]
fn far_apart_parts_get_one_connected_mesh() {
    let mut s = Sprite::new(40, 30);
    for p in [
        Pixel::new(2, 2),
        Pixel::new(37, 3),
        Pixel::new(20, 27),
        Pixel::new(20, 14),
    ] {
        s.set(p, INK);
    }
    check_sprite("dots", &s);
}

#[test]
fn single_pixel_sprite() {
    let s = single_pixel();
    let b = check_sprite("pixel", &s);
    assert!(b.mesh.vertices.len() >= 4);
    // Also a single pixel at the sprite's corner (domain leaves the canvas).
    let c = ascii(&["#"]);
    let bc = build(&c, &[Point::new(0.0, 0.0)], &MeshParams::default()).unwrap();
    bc.mesh.check_invariants().unwrap();
    assert!(covers_all_opaque(&bc.mesh, &c));
}

#[test]
fn one_pixel_wide_line() {
    check_sprite("line", &thin_line());
}

#[test]
fn disc_64_has_a_modest_vertex_count() {
    let s = disc64();
    let b = check_sprite("disc", &s);
    let n = b.mesh.vertices.len();
    assert!((150..1000).contains(&n), "vertex count {n}");
    let max_area = (0..b.mesh.triangles.len())
        .map(|t| b.mesh.area(t))
        .fold(0.0, f64::max);
    assert!(max_area <= 6.0 + 1e-9, "max triangle area {max_area}");
}

#[test]
fn fully_transparent_is_an_image_error() {
    let s = Sprite::new(8, 8);
    let e = build(&s, &[], &MeshParams::default()).unwrap_err();
    assert!(matches!(e, Error::Image { .. }), "{e}");
    assert!(e.to_string().contains("fully transparent"));
}

#[test]
fn point_outside_is_a_request_error_naming_it() {
    let s = filled_rect();
    let e = build(
        &s,
        &[Point::new(3.0, 3.0), Point::new(30.0, 2.0)],
        &MeshParams::default(),
    )
    .unwrap_err();
    match &e {
        Error::Request { field, message, .. } => {
            assert!(field.is_none());
            assert!(message.contains("(30, 2)"), "{message}");
        }
        other => panic!("expected a request error, got {other:?}"),
    }
    assert!(build(&s, &[Point::new(f64::NAN, 2.0)], &MeshParams::default()).is_err());
}

#[test]
fn invalid_params_are_refused() {
    let s = filled_rect();
    let bad = MeshParams {
        max_triangle_area: 0.0,
        ..MeshParams::default()
    };
    assert!(matches!(
        build(&s, &[], &bad),
        Err(Error::Request { field: Some(_), .. })
    ));
    let bad = MeshParams {
        min_angle_deg: 45.0,
        ..MeshParams::default()
    };
    assert!(build(&s, &[], &bad).is_err());
}

#[test]
fn neighbours_are_symmetric_and_share_the_opposite_edge() {
    let b = build(&ring(), &[], &MeshParams::default()).unwrap();
    let m = &b.mesh;
    let nb = m.triangle_neighbours();
    let mut boundary_edges = 0;
    for (t, n) in nb.iter().enumerate() {
        for c in 0..3 {
            let tri = m.triangles[t];
            let (a, bb) = (tri[(c + 1) % 3], tri[(c + 2) % 3]);
            match n[c] {
                Some(u) => {
                    assert!(nb[u].contains(&Some(t)));
                    assert!(m.triangles[u].contains(&a) && m.triangles[u].contains(&bb));
                }
                None => boundary_edges += 1,
            }
        }
    }
    // Hole filled: the boundary is one loop, as many edges as boundary vertices.
    let on_boundary: std::collections::BTreeSet<usize> = nb
        .iter()
        .enumerate()
        .flat_map(|(t, n)| {
            (0..3)
                .filter(move |&c| n[c].is_none())
                .flat_map(move |c| [(t, (c + 1) % 3), (t, (c + 2) % 3)])
        })
        .map(|(t, c)| m.triangles[t][c])
        .collect();
    assert_eq!(boundary_edges, on_boundary.len());
}

#[test]
fn locator_in_deformed_positions() {
    let s = l_shape();
    let b = build(&s, &[], &MeshParams::default()).unwrap();
    let m = &b.mesh;
    // A rotation + stretch: the embedding of a rest point, evaluated in the
    // deformed positions, is located back to the same barycentric point.
    let f = |p: Point| {
        Point::new(
            0.8 * p.x - 0.6 * p.y * 1.5 + 10.0,
            0.6 * p.x + 0.8 * p.y * 1.5 - 4.0,
        )
    };
    let moved: Vec<Point> = m.vertices.iter().map(|&p| f(p)).collect();
    let loc = Locator::new(m, &moved);
    let rest = m.embed(&opaque_centres(&s)).unwrap();
    for b in &rest {
        let q = m.eval(&moved, b);
        let found = loc.locate(q).unwrap();
        assert!(m.eval(&moved, &found).distance(q) < 1e-9);
        if b.weights.iter().all(|&w| w > 1e-6) {
            assert_eq!(found.triangle, b.triangle);
        }
    }
    assert!(m.embed(&[Point::new(100.0, 100.0)]).is_none());
}

#[test]
fn check_invariants_rejects_bad_meshes() {
    let sq = || Mesh {
        vertices: vec![
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(1.0, 1.0),
            Point::new(0.0, 1.0),
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    };
    assert!(sq().check_invariants().is_ok());
    let mut m = sq();
    m.triangles[1] = [0, 3, 2]; // clockwise
    assert!(m.check_invariants().is_err());
    let mut m = sq();
    m.triangles[1] = [0, 2, 7];
    assert!(m.check_invariants().is_err());
    let mut m = sq();
    m.vertices.push(Point::new(5.0, 5.0)); // unused
    assert!(m.check_invariants().is_err());
    let mut m = sq();
    m.vertices[3] = Point::new(1.0, 0.0); // duplicate position
    assert!(m.check_invariants().is_err());
    let m = Mesh {
        vertices: vec![
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(0.0, 1.0),
            Point::new(5.0, 0.0),
            Point::new(6.0, 0.0),
            Point::new(5.0, 1.0),
        ],
        triangles: vec![[0, 1, 2], [3, 4, 5]],
    };
    assert!(m.check_invariants().unwrap_err().contains("pieces"));
}

/// Vertex counts and build times on the shared sprites (not a test of
/// correctness beyond invariants): `cargo test --release --test mesh -- --ignored --nocapture`.
#[test]
#[ignore]
fn report_shared_sprites() {
    let dir = std::path::Path::new("/work/shared/sprites");
    let mut paths: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    paths.retain(|p| p.extension().is_some_and(|e| e == "png"));
    paths.sort();
    for p in paths {
        let img = image::open(&p).unwrap().to_rgba8();
        let (w, h) = img.dimensions();
        let s = Sprite::from_pixels(w, h, img.pixels().map(|px| px.0).collect()).unwrap();
        let t0 = std::time::Instant::now();
        let b = build(&s, &[], &MeshParams::default()).unwrap();
        let dt = t0.elapsed();
        b.mesh.check_invariants().unwrap();
        assert!(covers_all_opaque(&b.mesh, &s));
        if let Ok(out) = std::env::var("MESH_PNG_DIR") {
            let name = p.file_stem().unwrap().to_string_lossy().to_string();
            render(
                &s,
                &b,
                &std::path::Path::new(&out).join(format!("{name}.png")),
            );
        }
        println!(
            "{:<28} {w:>3}x{h:<3} opaque {:>5}  boundary {:>4}  vertices {:>5}  triangles {:>5}  {:>7.2} ms",
            p.file_name().unwrap().to_string_lossy(),
            s.opaque_count(),
            b.boundary.len(),
            b.mesh.vertices.len(),
            b.mesh.triangles.len(),
            dt.as_secs_f64() * 1e3
        );
    }
    let s = disc64();
    let t0 = std::time::Instant::now();
    let n = 20;
    for _ in 0..n {
        build(&s, &[], &MeshParams::default()).unwrap();
    }
    println!(
        "disc64: {:.2} ms per build",
        t0.elapsed().as_secs_f64() * 1e3 / n as f64
    );
    let mut solid = Sprite::new(64, 64);
    for p in solid.positions().collect::<Vec<_>>() {
        solid.set(p, INK);
    }
    let b = build(&solid, &[], &MeshParams::default()).unwrap();
    println!(
        "solid 64x64: {} vertices, {} triangles",
        b.mesh.vertices.len(),
        b.mesh.triangles.len()
    );
}

/// Draws the sprite scaled ×12 with the mesh edges (grey), the boundary
/// (blue) and the vertices, for looking at.
fn render(s: &Sprite, b: &BuiltMesh, path: &std::path::Path) {
    let k = 12.0;
    let off = 3.0;
    let (w, h) = (
        ((s.width() as f64 + 2.0 * off) * k) as u32,
        ((s.height() as f64 + 2.0 * off) * k) as u32,
    );
    let mut img = image::RgbaImage::from_pixel(w, h, image::Rgba([255, 255, 255, 255]));
    let to = |p: Point| ((p.x + 0.5 + off) * k, (p.y + 0.5 + off) * k);
    for p in s.positions() {
        let c = s.get(p);
        if c[3] != 0 {
            let (x0, y0) = to(Point::new(p.x as f64 - 0.5, p.y as f64 - 0.5));
            for y in y0 as u32..(y0 + k) as u32 {
                for x in x0 as u32..(x0 + k) as u32 {
                    img.put_pixel(
                        x,
                        y,
                        image::Rgba([c[0] / 2 + 127, c[1] / 2 + 127, c[2] / 2 + 127, 255]),
                    );
                }
            }
        }
    }
    let mut line = |a: Point, bb: Point, col: [u8; 4]| {
        let (a, bb) = (to(a), to(bb));
        let n = ((bb.0 - a.0).abs().max((bb.1 - a.1).abs()) as usize).max(1);
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let (x, y) = (a.0 + (bb.0 - a.0) * t, a.1 + (bb.1 - a.1) * t);
            if x >= 0.0 && y >= 0.0 && (x as u32) < w && (y as u32) < h {
                img.put_pixel(x as u32, y as u32, image::Rgba(col));
            }
        }
    };
    for t in &b.mesh.triangles {
        for c in 0..3 {
            line(
                b.mesh.vertices[t[c]],
                b.mesh.vertices[t[(c + 1) % 3]],
                [90, 90, 90, 255],
            );
        }
    }
    for i in 0..b.boundary.len() {
        line(
            b.boundary[i],
            b.boundary[(i + 1) % b.boundary.len()],
            [0, 0, 255, 255],
        );
    }
    img.save(path).unwrap();
}

#[test]
fn comb_with_one_pixel_gaps_and_diagonal_touches() {
    check_sprite(
        "comb",
        &ascii(&[
            "#.#.#.#.#.#",
            "#.#.#.#.#.#",
            "#.#.#.#.#.#",
            "###########",
            "...#.#.....",
            "..#...#....",
            ".#.....#...",
            "#.......#..",
        ]),
    );
}

#[test]
fn many_dots_one_mesh() {
    let mut s = Sprite::new(48, 48);
    for y in (1..48).step_by(5) {
        for x in (1..48).step_by(4) {
            s.set(Pixel::new(x + (y % 3), y), INK);
        }
    }
    check_sprite("many_dots", &s);
}

#[test]
fn random_sprites() {
    let mut state: u64 = 12345;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as u32
    };
    for case in 0..12 {
        let (w, h) = (4 + next() % 28, 4 + next() % 28);
        let density = 5 + next() % 60;
        let mut s = Sprite::new(w, h);
        for p in s.positions().collect::<Vec<_>>() {
            if next() % 100 < density {
                s.set(p, INK);
            }
        }
        if s.opaque_count() == 0 {
            s.set(Pixel::new(0, 0), INK);
        }
        check_sprite(&format!("random{case}"), &s);
    }
}

#[test]
fn coverage_check_can_fail() {
    let s = filled_rect();
    // A mesh over the pixel centres only misses the outer half pixels.
    let m = Mesh {
        vertices: vec![
            Point::new(2.0, 1.0),
            Point::new(10.0, 1.0),
            Point::new(10.0, 6.0),
            Point::new(2.0, 6.0),
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    };
    m.check_invariants().unwrap();
    assert!(!covers_all_opaque(&m, &s));
    let grown = Mesh {
        vertices: vec![
            Point::new(1.5, 0.5),
            Point::new(10.5, 0.5),
            Point::new(10.5, 6.5),
            Point::new(1.5, 6.5),
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    };
    assert!(covers_all_opaque(&grown, &s));
}

#[test]
fn required_points_on_the_boundary() {
    let s = l_shape();
    let first = build(&s, &[], &MeshParams::default()).unwrap();
    let corner = first.boundary[0];
    let (a, b) = (first.boundary[1], first.boundary[2]);
    let on_edge = a.lerp(b, 0.5);
    let built = build(
        &s,
        &[corner, on_edge, Point::new(1.0, 1.0)],
        &MeshParams::default(),
    )
    .unwrap();
    built.mesh.check_invariants().unwrap();
    assert!(covers_all_opaque(&built.mesh, &s));
    for (p, &v) in [corner, on_edge].iter().zip(&built.required_vertices) {
        assert_eq!(built.mesh.vertices[v], *p);
    }
    // Just outside the boundary edge is refused.
    let n = (b - a).perp() * (1e-3 / (b - a).length());
    let outside = [on_edge + n, on_edge - n];
    let refused = outside
        .iter()
        .filter(|&&p| build(&s, &[p], &MeshParams::default()).is_err())
        .count();
    assert_eq!(refused, 1);
}
