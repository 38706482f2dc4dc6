//! Method `cleanedge`: torcado's cleanEdge (2022, MIT), the pixel-art
//! rotation shader game engines ship, as a peer of the paper's method
//! (issue 15), run through our inverse map instead of a rotated quad.
//!
//! **What it decides.** A shader sees one output pixel at a time. Its
//! centre is mapped back to a rest-pose source point `p`
//! ([`super::warp::inverse_map`]); `p` lies in source pixel `c` (the one
//! whose square `[x − ½, x + ½] × [y − ½, y + ½]` contains it), in one of
//! the four quadrants of that square. Plain nearest-neighbour sampling
//! would answer `c`'s colour. cleanEdge instead reads the sprite as if its
//! stair-stepped edges were the straight lines the artist meant: where the
//! neighbourhood around the quadrant shows an edge of slope 1 (45°) or 2:1
//! (shallow or steep) cutting the corner of `c`, and `p` lies beyond that
//! line, the pixel takes the colour of the neighbours across it. Every
//! output pixel is therefore a copy of some source pixel: the palette is
//! kept.
//!
//! **The quadrant frame.** All rules are written for the bottom-right
//! quadrant; any other quadrant is mirrored onto it, so that "forward"
//! (`f`, +x) and "down" (`d`, +y) point towards the quadrant's corner.
//! Neighbour names below are offsets in that frame: `c` (0, 0), `f`
//! (1, 0), `d` (0, 1), `b` (−1, 0), `u` (0, −1), `df` (1, 1), `uf` (1, −1),
//! `ff` (2, 0), `dd` (0, 2), and so on. The point is written in the unit
//! square of `c` with the centre at (½, ½); in the quadrant frame it lies in
//! `[½, 1]²`.
//!
//! **Three slices.** A line cutting `c` may come from the quadrant's own
//! corner (the *corner* slice) but a 2:1 line from a neighbouring corner
//! can reach across the pixel's middle too, so the rules are also run on
//! the neighbourhood mirrored left–right (the *back* slice, the corner
//! behind the point) and top–bottom (the *up* slice); each slice that
//! claims the point overrides the ones before it (corner, then back, then
//! up), as in the published shader.
//!
//! **One slice** ([`slice`]), in the frame where the cut corner is the
//! bottom-right:
//!
//! 1. *Is there an edge between `f` and `d`, or between `c` and `df`?* The
//!    colour differences across the anti-diagonal (`f`–`d` counted four
//!    times, plus `uf`–`c`, `c`–`db`, `ff`–`df`, `df`–`dd`) are weighed
//!    against those across the diagonal (`c`–`df` four times, plus `u`–`f`,
//!    `f`–`dff`, `b`–`d`, `d`–`ddf`); the corner is cut when the first sum
//!    is smaller (on a tie, when `c` is not the higher-priority colour).
//!    A checkerboard (`f`, `d`, `b`, `u` alike, the four diagonals alike,
//!    `c` different) is never cut.
//! 2. *Which slope?* A shallow 2:1 stair (`f`, `d`, `db` alike, `b` not,
//!    `uf` unlike `db`); a steep one (`uf`, `f`, `d` alike, `u` not); a 45°
//!    one (`f` like `d`); or `c`'s corner is the far end of a 2:1 stair that
//!    starts one pixel further on (`ff`, `df`, `d` alike, or `f`, `df`,
//!    `dd` alike). Each has its line through the midpoints of the pixel
//!    pairs that make the stair.
//! 3. *Which side keeps the line?* Normally the cut line runs through the
//!    neighbours' midpoints and `c` loses the corner beyond it, less half a
//!    line width. When `c` is the higher-priority colour (a thin light
//!    line crossing a dark area, and a few single-pixel patterns), the cut
//!    is *flipped*: measured from `c`'s own diagonal, so `c` keeps a band of
//!    half a line width on the far side of its centre.
//! 4. *Transitions.* Where a 45° stair meets a 2:1 one, the two lines are
//!    combined (the larger or smaller distance), so the join has no notch.
//! 5. The point takes the colour of `f` or `d`, whichever is nearer to `c`
//!    (of `ff`/`df` or `df`/`dd` for a far corner), if it lies within the
//!    cut.
//!
//! **Choices of this implementation.** Colours are *similar* when they are
//! equal (every fully transparent pixel counts as one colour; the shader's
//! similarity threshold is 0 by default). Colour distance is the Euclidean
//! distance in YUV (BT.601) of RGB scaled to `[0, 1]`, plus 1 when exactly
//! one of the two is transparent. *Higher* priority means: opaque over
//! transparent, otherwise nearer in YUV to the shader's default highest
//! colour, white. The line width is the shader's default, 1. Outside the
//! sprite everything is transparent.
//!
//! **The rest pose is exact.** At a pixel centre, `(½, ½)` in the unit
//! square, no rule's line comes within half a line width (the nearest is
//! 0.71 − 0.5 away for the 45° cut, 0.67 − 0.5 for the 2:1 ones, and the
//! flipped cuts start half a width beyond `c`'s own diagonal), so the rest
//! pose and integer translations reproduce the source exactly; samples
//! within 10⁻⁶ of a centre cannot flip that.

use super::image::{Rgba, Sprite, TRANSPARENT, is_opaque};
use super::warp::Canvas;
use crate::geom::{Pixel, Point};

/// The shader's default line width.
const LINE_WIDTH: f64 = 1.0;

/// Every fully transparent pixel is the one colour [`TRANSPARENT`].
fn norm(c: Rgba) -> Rgba {
    if is_opaque(c) { c } else { TRANSPARENT }
}

fn similar(a: Rgba, b: Rgba) -> bool {
    a == b
}

fn similar3(a: Rgba, b: Rgba, c: Rgba) -> bool {
    similar(a, b) && similar(b, c)
}

fn similar4(a: Rgba, b: Rgba, c: Rgba, d: Rgba) -> bool {
    similar(a, b) && similar(b, c) && similar(c, d)
}

/// BT.601 luma and chroma of an RGB colour scaled to `[0, 1]`.
fn yuv(c: Rgba) -> [f64; 3] {
    let [r, g, b] = [c[0], c[1], c[2]].map(|v| f64::from(v) / 255.0);
    [
        0.299 * r + 0.587 * g + 0.114 * b,
        -0.169 * r - 0.331 * g + 0.5 * b,
        0.5 * r - 0.419 * g - 0.081 * b,
    ]
}

fn yuv_distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Colour distance (module doc, "Choices").
fn distance(a: Rgba, b: Rgba) -> f64 {
    match (is_opaque(a), is_opaque(b)) {
        (false, false) => 0.0,
        (true, true) => yuv_distance(yuv(a), yuv(b)),
        _ => 1.0 + yuv_distance(yuv(a), yuv(b)),
    }
}

/// True when `a` has priority over `b`: different, and opaque over
/// transparent, else nearer to white.
fn higher(a: Rgba, b: Rgba) -> bool {
    if similar(a, b) {
        return false;
    }
    match (is_opaque(a), is_opaque(b)) {
        (true, false) => true,
        (false, _) => false,
        (true, true) => {
            let white = yuv([255, 255, 255, 255]);
            yuv_distance(yuv(a), white) < yuv_distance(yuv(b), white)
        }
    }
}

/// Signed distance from `q` to the line through `a` and `b`, positive when
/// `q` lies on the side away from `towards` (the cut corner's side is
/// `towards`).
fn behind(q: (f64, f64), a: (f64, f64), b: (f64, f64), towards: (f64, f64)) -> f64 {
    let (lx, ly) = (b.0 - a.0, b.1 - a.1);
    let len = lx.hypot(ly);
    if len == 0.0 {
        return f64::INFINITY;
    }
    let (mut nx, mut ny) = (ly / len, -lx / len);
    if nx * towards.0 + ny * towards.1 < 0.0 {
        (nx, ny) = (-nx, -ny);
    }
    nx * (a.0 - q.0) + ny * (a.1 - q.1)
}

/// The direction of the cut corner in the quadrant frame, and its opposite.
const CORNER: (f64, f64) = (1.0, 1.0);
const AWAY: (f64, f64) = (-1.0, -1.0);

/// A neighbourhood in the quadrant frame: `n(i, j)` is the (normalised)
/// colour at offset `(i, j)` from `c`.
struct Hood<'a> {
    source: &'a Sprite,
    centre: Pixel,
    /// Mirror signs of x and y (quadrant, times the slice's own mirror).
    sx: i32,
    sy: i32,
}

impl Hood<'_> {
    fn n(&self, i: i32, j: i32) -> Rgba {
        norm(
            self.source
                .get(self.centre.offset(i * self.sx, j * self.sy)),
        )
    }
}

/// Whether the cut of one slice (module doc, "One slice") claims the point
/// `q` (unit square of `c`, quadrant frame of this slice), and the colour
/// it gives it.
fn slice(h: &Hood<'_>, q: (f64, f64)) -> Option<Rgba> {
    let n = |i, j| h.n(i, j);
    let (ub, u, uf, uff) = (n(-1, -1), n(0, -1), n(1, -1), n(2, -1));
    let (b, c, f, ff) = (n(-1, 0), n(0, 0), n(1, 0), n(2, 0));
    let (db, d, df, dff) = (n(-1, 1), n(0, 1), n(1, 1), n(2, 1));
    let (ddb, dd, ddf) = (n(-1, 2), n(0, 2), n(1, 2));
    let cd = distance;

    // 1. An edge along the anti-diagonal, not along the diagonal?
    let across = 4.0 * cd(f, d) + cd(uf, c) + cd(c, db) + cd(ff, df) + cd(df, dd);
    let along = 4.0 * cd(c, df) + cd(u, f) + cd(f, dff) + cd(b, d) + cd(d, ddf);
    let mut cut = across < along || (across < along + 1e-3 && !higher(c, f));
    if similar4(f, d, b, u) && similar4(uf, df, db, ub) && !similar(c, f) {
        cut = false;
    }
    if !cut {
        return None;
    }
    let half = LINE_WIDTH / 2.0;
    let nearer = |a: Rgba, x: Rgba, y: Rgba| if cd(a, x) <= cd(a, y) { x } else { y };
    let claim = |dist: f64, colour: Rgba| (dist - half <= 0.0).then_some(colour);
    // A stair's cut: measured from the neighbours' midpoints (`a`, `b`),
    // or, flipped, half a width beyond `c`'s own line (`fa`, `fb`).
    let measure = |flip: bool, line: [(f64, f64); 2], flipped: [(f64, f64); 2]| {
        if flip {
            LINE_WIDTH - behind(q, flipped[0], flipped[1], AWAY)
        } else {
            behind(q, line[0], line[1], CORNER)
        }
    };

    // 2. Which slope.
    if similar3(f, d, db) && !similar3(f, d, b) && !similar(uf, db) {
        // Shallow 2:1 stair.
        let flip = if similar(c, df) && higher(c, f) {
            false
        } else {
            higher(c, f) || (similar(u, f) && !similar(c, df) && !higher(c, u))
        };
        let mut dist = measure(flip, [(2.0, 0.5), (0.0, 1.5)], [(2.0, -0.5), (0.0, 0.5)]);
        let lone = similar3(c, uf, uff) && !similar3(c, uf, ff) && !similar(d, uff);
        if !flip && similar(c, uf) && !lone {
            dist = dist.min(behind(q, (2.5, -0.5), (0.5, 1.5), CORNER));
        }
        return claim(dist, nearer(c, f, d));
    }
    if similar3(uf, f, d) && !similar3(u, f, d) && !similar(uf, db) {
        // Steep 2:1 stair.
        let flip = if similar(c, df) && higher(c, d) {
            false
        } else {
            higher(c, d) || (similar(b, d) && !similar(c, df) && !higher(c, d))
        };
        let mut dist = measure(flip, [(1.5, 0.0), (0.5, 2.0)], [(0.5, 0.0), (-0.5, 2.0)]);
        let lone = similar3(c, db, ddb) && !similar3(c, db, dd) && !similar(f, ddb);
        if !flip && similar(c, db) && !lone {
            dist = dist.min(behind(q, (1.5, 0.5), (-0.5, 2.5), CORNER));
        }
        return claim(dist, nearer(c, f, d));
    }
    if similar(f, d) {
        // 45° stair.
        let mut flip = if similar(c, df) && higher(c, f) {
            !similar(c, dd) && !similar(c, ff)
        } else {
            higher(c, f) || (!similar(c, b) && similar4(b, f, d, u))
        };
        let lone_slope =
            (similar(f, db) && similar3(u, f, df)) || (similar(uf, d) && similar3(b, d, df));
        if lone_slope && !similar(c, df) {
            flip = true;
        }
        let mut dist = measure(flip, [(1.5, 0.5), (0.5, 1.5)], [(1.5, -0.5), (-0.5, 1.5)]);
        if !flip && similar3(c, uf, uff) && !similar3(c, uf, ff) && !similar(d, uff) {
            // Joins a shallow stair above.
            dist = dist.max(behind(q, (2.0, 0.5), (0.0, 1.5), CORNER));
        }
        if !flip && similar3(ddb, db, c) && !similar3(dd, db, c) && !similar(ddb, f) {
            // Joins a steep stair to the left.
            dist = dist.max(behind(q, (1.5, 0.0), (0.5, 2.0), CORNER));
        }
        return claim(dist, nearer(c, f, d));
    }
    if similar3(ff, df, d) && !similar3(ff, df, c) && !similar(uff, d) {
        // Far end of a shallow stair that starts at `f`.
        let flip = if similar(f, dff) && higher(f, ff) {
            false
        } else {
            higher(f, ff) || (similar(uf, ff) && !similar(f, dff) && !higher(f, uf))
        };
        let dist = measure(flip, [(3.0, 0.5), (1.0, 1.5)], [(3.0, -0.5), (1.0, 0.5)]);
        return claim(dist, nearer(f, ff, df));
    }
    if similar3(f, df, dd) && !similar3(c, df, dd) && !similar(f, ddb) {
        // Far end of a steep stair that starts at `d`.
        let flip = if similar(d, ddf) && higher(d, dd) {
            false
        } else {
            higher(d, dd) || (similar(db, dd) && !similar(d, ddf) && !higher(d, dd))
        };
        let dist = measure(flip, [(1.5, 1.0), (0.5, 3.0)], [(0.5, 1.0), (-0.5, 3.0)]);
        return claim(dist, nearer(d, df, dd));
    }
    None
}

/// The colour cleanEdge gives an output pixel whose centre maps to the
/// source point `p` (module doc).
pub fn sample(source: &Sprite, p: Point) -> Rgba {
    let centre = p.to_pixel();
    // Offset from the pixel centre, in [−½, ½).
    let (ox, oy) = (p.x - f64::from(centre.x), p.y - f64::from(centre.y));
    let (qx, qy) = (
        if ox >= 0.0 { 1 } else { -1 },
        if oy >= 0.0 { 1 } else { -1 },
    );
    // The point in the quadrant frame: [½, 1]² for the corner slice,
    // mirrored for the back and up slices.
    let (ax, ay) = (0.5 + ox.abs(), 0.5 + oy.abs());
    let mut colour = norm(source.get(centre));
    for (mx, my) in [(1, 1), (-1, 1), (1, -1)] {
        let hood = Hood {
            source,
            centre,
            sx: qx * mx,
            sy: qy * my,
        };
        let q = (
            if mx > 0 { ax } else { 1.0 - ax },
            if my > 0 { ay } else { 1.0 - ay },
        );
        if let Some(c) = slice(&hood, q) {
            colour = c;
        }
    }
    colour
}

/// cleanEdge through the deformed mesh: every canvas pixel mapped to a
/// source point (from [`super::warp::inverse_map`]) takes [`sample`] there;
/// pixels outside the deformed mesh are transparent.
pub fn cleanedge(source: &Sprite, map: &[Option<Point>], canvas: &Canvas) -> Sprite {
    let pixels = map
        .iter()
        .map(|m| m.map_or(TRANSPARENT, |p| sample(source, p)))
        .collect();
    Sprite::from_pixels(canvas.width, canvas.height, pixels)
        .unwrap_or_else(|| Sprite::new(canvas.width, canvas.height))
}
