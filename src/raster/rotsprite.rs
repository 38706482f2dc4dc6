//! Method `rotsprite`: Aseprite's rotation algorithm (Xenowing's RotSprite)
//! generalised from one rotation to the deformed mesh. This is the
//! strongest classic peer of the paper's method (issue 3, item 5), and the
//! way most pixel artists rotate sprites today.
//!
//! **Scale2x (EPX).** RotSprite first enlarges the sprite 8× by applying
//! Scale2x three times. Scale2x replaces every pixel `E` by a 2×2 block,
//! looking at its four edge neighbours `B` (up), `D` (left), `F` (right)
//! and `H` (down):
//!
//! ```text
//!     B         E0 E1     E0 = D if D == B && B != F && D != H, else E
//!   D E F  ->   E2 E3     E1 = F if B == F && B != D && F != H, else E
//!     H                   E2 = D if D == H && D != B && H != F, else E
//!                         E3 = F if H == F && D != H && B != F, else E
//! ```
//!
//! Colours are compared exactly (every fully transparent pixel counts as
//! the one colour [`TRANSPARENT`]); outside the sprite everything is
//! transparent. Each output pixel is a copy of `E` or of one of its
//! neighbours, so no colour is ever invented: the palette of the result is
//! the source's. Two diagonal neighbours of the same colour are joined by
//! a staircase corner, which is what makes a rotated staircase stay a
//! clean staircase.
//!
//! **Sampling through the mesh, then back down.** Aseprite rotates the 8×
//! image with nearest-neighbour sampling and shrinks it back in the same
//! step. Here the rotation is any deformation: every output pixel centre is
//! mapped back through the deformed mesh to a rest-pose source point `p`
//! ([`super::warp::inverse_map`]), and the output pixel takes the colour of
//! the 8× pixel whose square contains `p`. Source pixel `(x, y)` covers the
//! square `[x − ½, x + ½] × [y − ½, y + ½]`; its 8× sub-pixel `(i, j)`
//! (`0 ≤ i, j < 8`) covers `[x − ½ + i/8, x − ½ + (i+1)/8]` across, so the
//! 8× pixel containing `p` is `(⌊8 (p.x + ½)⌋, ⌊8 (p.y + ½)⌋)` in 8×
//! coordinates. One output pixel = one 8× sample: this *is* the
//! down-sampling (the output grid is the original resolution).
//!
//! **Ties and the rest pose.** A pixel centre of the source, `p = (x, y)`,
//! lies exactly on the corner shared by the four inner sub-pixels
//! `(3..=4, 3..=4)` of its 8×8 block, so the rest pose and integer
//! translations sample exactly on sub-pixel corners, where rounding noise
//! of the inverse map could pick any of the four. A sample within 10⁻⁶
//! source pixels of a sub-pixel corner (or edge) is a tie between the
//! sub-pixels around it; the tie goes to the one whose colour is the source
//! pixel's own colour under `p` when there is one (RotSprite's final pass
//! prefers original colours), else to the sub-pixel below-right of the
//! corner (the `floor` rule above). Three rounds of Scale2x leave all four
//! inner sub-pixels of every block equal to the source pixel (they depend
//! only on the 13 source pixels within Manhattan distance 2; `tests/peers.rs`
//! checks every colouring of those with up to 3 colours, and a one-off run
//! checked all 10.3 million with up to 5), so the rest pose and integer
//! translations reproduce the source exactly ([`inner_block_keeps_source`]
//! checks a given sprite).
//!
//! **Memory.** The 8× image is never stored: [`Upscaled8`] evaluates a
//! sub-pixel on demand from the 5-pixel neighbourhoods of the coarser
//! levels (125 source reads at most), so a 4096×4096 sprite costs no more
//! memory than its frames.

use super::image::{Rgba, Sprite, TRANSPARENT, is_opaque};
use super::warp::Canvas;
use crate::geom::{Pixel, Point};

/// Transparent pixels all compare as [`TRANSPARENT`].
fn norm(c: Rgba) -> Rgba {
    if is_opaque(c) { c } else { TRANSPARENT }
}

/// The 2×2 block of one pixel `e` with edge neighbours `b` (up), `d`
/// (left), `f` (right), `h` (down): `[E0, E1, E2, E3]` (row-major, module
/// doc).
pub fn scale2x_block(e: Rgba, b: Rgba, d: Rgba, f: Rgba, h: Rgba) -> [Rgba; 4] {
    let e0 = if d == b && b != f && d != h { d } else { e };
    let e1 = if b == f && b != d && f != h { f } else { e };
    let e2 = if d == h && d != b && h != f { d } else { e };
    let e3 = if h == f && d != h && b != f { f } else { e };
    [e0, e1, e2, e3]
}

/// Scale2x of a whole sprite: twice the width and height (module doc).
pub fn scale2x(src: &Sprite) -> Sprite {
    let mut out = Sprite::new(src.width() * 2, src.height() * 2);
    for p in src.positions() {
        let g = |dx, dy| norm(src.get(p.offset(dx, dy)));
        let block = scale2x_block(g(0, 0), g(0, -1), g(-1, 0), g(1, 0), g(0, 1));
        for (k, c) in block.into_iter().enumerate() {
            let (i, j) = ((k % 2) as i32, (k / 2) as i32);
            out.set(Pixel::new(2 * p.x + i, 2 * p.y + j), c);
        }
    }
    out
}

/// The sprite after `levels` applications of Scale2x, evaluated lazily one
/// pixel at a time (module doc, "Memory").
#[derive(Clone, Debug)]
pub struct Upscaled8<'a> {
    source: &'a Sprite,
    levels: u32,
}

impl<'a> Upscaled8<'a> {
    /// Scale2x three times (8×), RotSprite's factor.
    pub fn new(source: &'a Sprite) -> Self {
        Upscaled8::with_levels(source, 3)
    }

    /// Scale2x `levels` times (`2^levels`×).
    pub fn with_levels(source: &'a Sprite, levels: u32) -> Self {
        Upscaled8 { source, levels }
    }

    /// The enlargement factor, `2^levels`.
    pub fn factor(&self) -> i32 {
        1 << self.levels
    }

    /// The pixel at `p` of the enlarged image (transparent outside it).
    pub fn get(&self, p: Pixel) -> Rgba {
        self.at(self.levels, p)
    }

    fn at(&self, level: u32, p: Pixel) -> Rgba {
        if level == 0 {
            return norm(self.source.get(p));
        }
        let size = 1i32 << level;
        let (w, h) = (self.source.width() as i32, self.source.height() as i32);
        if p.x < 0 || p.y < 0 || p.x >= w * size || p.y >= h * size {
            return TRANSPARENT;
        }
        let parent = Pixel::new(p.x.div_euclid(2), p.y.div_euclid(2));
        let k = (p.x.rem_euclid(2) + 2 * p.y.rem_euclid(2)) as usize;
        let g = |dx, dy| self.at(level - 1, parent.offset(dx, dy));
        let e = g(0, 0);
        scale2x_block(e, g(0, -1), g(-1, 0), g(1, 0), g(0, 1))[k]
    }

    /// Materialises the whole enlarged image (for tests and pictures).
    pub fn to_sprite(&self) -> Sprite {
        let f = self.factor() as u32;
        let mut out = Sprite::new(self.source.width() * f, self.source.height() * f);
        for p in out.positions().collect::<Vec<_>>() {
            out.set(p, self.get(p));
        }
        out
    }
}

/// Tolerance (source pixels) within which a sample counts as lying on a
/// sub-pixel corner.
const TIE_EPS: f64 = 1e-6;

/// The colour RotSprite gives an output pixel whose centre maps to the
/// source point `p` (module doc: "Sampling" and "Ties").
pub fn sample(up: &Upscaled8<'_>, p: Point) -> Rgba {
    let f = f64::from(up.factor());
    let u = (p.x + 0.5) * f;
    let v = (p.y + 0.5) * f;
    let base = Pixel::new(u.floor() as i32, v.floor() as i32);
    let (ru, rv) = (u.round(), v.round());
    let on_corner_x = (u - ru).abs() < TIE_EPS * f;
    let on_corner_y = (v - rv).abs() < TIE_EPS * f;
    if !(on_corner_x || on_corner_y) {
        return up.get(base);
    }
    // Candidates around the corner or edge, in a fixed order: the floor
    // rule's pixel (below-right of the corner) first.
    let cx = ru as i32;
    let cy = rv as i32;
    let xs: &[i32] = if on_corner_x {
        &[cx, cx - 1]
    } else {
        &[base.x]
    };
    let ys: &[i32] = if on_corner_y {
        &[cy, cy - 1]
    } else {
        &[base.y]
    };
    let own = norm(up.source.get(p.to_pixel()));
    let mut first = None;
    for &y in ys {
        for &x in xs {
            let c = up.get(Pixel::new(x, y));
            if c == own {
                return c;
            }
            first.get_or_insert(c);
        }
    }
    first.unwrap_or(TRANSPARENT)
}

/// RotSprite through the deformed mesh: every canvas pixel mapped to a
/// source point (from [`super::warp::inverse_map`]) takes [`sample`] of the
/// 8× Scale2x image there; pixels outside the deformed mesh are
/// transparent.
pub fn rotsprite(source: &Sprite, map: &[Option<Point>], canvas: &Canvas) -> Sprite {
    let up = Upscaled8::new(source);
    let pixels = map
        .iter()
        .map(|m| m.map_or(TRANSPARENT, |p| sample(&up, p)))
        .collect();
    Sprite::from_pixels(canvas.width, canvas.height, pixels)
        .unwrap_or_else(|| Sprite::new(canvas.width, canvas.height))
}

/// True when, for every source pixel, the four inner sub-pixels
/// `(3..=4, 3..=4)` of its 8×8 block all keep the pixel's colour: the
/// property that makes the rest pose exact (module doc, "Ties").
pub fn inner_block_keeps_source(source: &Sprite) -> bool {
    let up = Upscaled8::new(source);
    source.positions().all(|p| {
        let own = norm(source.get(p));
        [(3, 3), (4, 3), (3, 4), (4, 4)]
            .iter()
            .all(|&(i, j)| up.get(Pixel::new(8 * p.x + i, 8 * p.y + j)) == own)
    })
}
