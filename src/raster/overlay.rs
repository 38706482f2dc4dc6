//! The `inspect` overlay: why a sprite animates the way it does.
//!
//! The sprite is scaled up and dimmed; the mesh is drawn as thin grey
//! edges, every feature line in its own colour through its pixel centres,
//! junctions as red squares and line ends as blue squares. This picture is
//! a diagnostic, so unlike frames it does blend colours.

use super::image::{Rgba, Sprite};
use crate::geom::{Pixel, Point};
use crate::lines::FeatureSet;
use crate::mesh::Mesh;

/// Scale factor of the overlay.
pub const SCALE: u32 = 12;

fn blend(dst: Rgba, src: Rgba, alpha: f64) -> Rgba {
    let mix = |d: u8, s: u8| (f64::from(d) * (1.0 - alpha) + f64::from(s) * alpha).round() as u8;
    [
        mix(dst[0], src[0]),
        mix(dst[1], src[1]),
        mix(dst[2], src[2]),
        255,
    ]
}

/// A distinct, saturated colour for line `i` (golden-angle hues).
pub fn line_colour(i: usize) -> Rgba {
    let h = (i as f64 * 137.507_764) % 360.0;
    let (s, v) = (0.85, 0.95);
    let c = v * s;
    let x = c * (1.0 - ((h / 60.0) % 2.0 - 1.0).abs());
    let (r, g, b) = match (h / 60.0) as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    let to = |f: f64| ((f + m) * 255.0).round() as u8;
    [to(r), to(g), to(b), 255]
}

/// Screen position of a pixel-coordinate point on the overlay.
fn screen(p: Point) -> (f64, f64) {
    let s = f64::from(SCALE);
    ((p.x + 0.5) * s, (p.y + 0.5) * s)
}

fn draw_segment(img: &mut Sprite, a: Point, b: Point, colour: Rgba, alpha: f64, width: f64) {
    let (ax, ay) = screen(a);
    let (bx, by) = screen(b);
    let len = (bx - ax).hypot(by - ay);
    let steps = (len * 2.0).ceil().max(1.0) as usize;
    let r = (width / 2.0).max(0.5);
    let mut seen = std::collections::BTreeSet::new();
    for k in 0..=steps {
        let t = k as f64 / steps as f64;
        let (x, y) = (ax + (bx - ax) * t, ay + (by - ay) * t);
        let ri = r.ceil() as i32;
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                let q = Pixel::new(x.floor() as i32 + dx, y.floor() as i32 + dy);
                let (cx, cy) = (f64::from(q.x) + 0.5, f64::from(q.y) + 0.5);
                if (cx - x).hypot(cy - y) <= r && img.contains(q) && seen.insert(q) {
                    let c = blend(img.get(q), colour, alpha);
                    img.set(q, c);
                }
            }
        }
    }
}

fn draw_square(img: &mut Sprite, p: Point, half: i32, colour: Rgba) {
    let (x, y) = screen(p);
    let (x, y) = (x.floor() as i32, y.floor() as i32);
    for dy in -half..=half {
        for dx in -half..=half {
            img.set(Pixel::new(x + dx, y + dy), colour);
        }
    }
}

/// Draws the overlay of `sprite` with its feature lines and mesh.
pub fn overlay(sprite: &Sprite, features: &FeatureSet, mesh: &Mesh) -> Sprite {
    let mut img = sprite.scaled(SCALE);
    let checker = |p: Pixel| {
        if ((p.x / 6) + (p.y / 6)) % 2 == 0 {
            [236, 236, 236, 255]
        } else {
            [214, 214, 214, 255]
        }
    };
    for p in img.positions().collect::<Vec<_>>() {
        let c = img.get(p);
        let base = checker(p);
        let shown = if c[3] == 0 {
            base
        } else {
            blend(base, c, 0.55)
        };
        img.set(p, shown);
    }
    for t in &mesh.triangles {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            if a < b
                || !mesh
                    .triangles
                    .iter()
                    .any(|u| u.contains(&a) && u.contains(&b) && u != t)
            {
                draw_segment(
                    &mut img,
                    mesh.vertices[a],
                    mesh.vertices[b],
                    [90, 90, 110, 255],
                    0.6,
                    1.0,
                );
            }
        }
    }
    for (i, line) in features.lines.iter().enumerate() {
        let colour = line_colour(i);
        let pts: Vec<Point> = line.pixels.iter().map(|p| p.center()).collect();
        for w in pts.windows(2) {
            draw_segment(&mut img, w[0], w[1], colour, 1.0, 3.0);
        }
        if line.closed && pts.len() > 2 {
            draw_segment(&mut img, pts[pts.len() - 1], pts[0], colour, 1.0, 3.0);
        }
        for p in &line.polyline {
            draw_square(&mut img, *p, 1, [20, 20, 20, 255]);
        }
        if !line.closed {
            for (end, j) in [
                (line.pixels.first(), line.start_junction),
                (line.pixels.last(), line.end_junction),
            ] {
                if let (Some(p), None) = (end, j) {
                    draw_square(&mut img, p.center(), 3, [40, 90, 230, 255]);
                }
            }
        }
    }
    for j in &features.junctions {
        draw_square(&mut img, j.pixel.center(), 3, [230, 40, 40, 255]);
    }
    img
}
