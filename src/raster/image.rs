//! The RGBA sprite buffer every stage reads and writes.
//!
//! A [`Sprite`] is a row-major grid of 8-bit RGBA pixels. Pixel art is
//! binary in alpha: a pixel is **opaque** when its alpha is not zero (see
//! [`is_opaque`]); everything else is transparent and carries no colour.
//! Pixels are addressed with [`Pixel`] (integer = pixel centre, y down; see
//! [`crate::geom`]).

use crate::geom::Pixel;

/// One RGBA colour, 8 bits per channel, not premultiplied.
pub type Rgba = [u8; 4];

/// The transparent colour every pixel outside a shape gets.
pub const TRANSPARENT: Rgba = [0, 0, 0, 0];

/// True when the colour is not fully transparent.
pub fn is_opaque(c: Rgba) -> bool {
    c[3] != 0
}

/// A sprite or frame: `width × height` RGBA pixels, row-major.
#[derive(Clone, PartialEq, Eq)]
pub struct Sprite {
    width: u32,
    height: u32,
    pixels: Vec<Rgba>,
}

impl std::fmt::Debug for Sprite {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Sprite({}×{})", self.width, self.height)
    }
}

impl Sprite {
    /// A fully transparent sprite.
    pub fn new(width: u32, height: u32) -> Self {
        Sprite {
            width,
            height,
            pixels: vec![TRANSPARENT; width as usize * height as usize],
        }
    }

    /// A sprite from row-major pixels; `None` when the length does not match.
    pub fn from_pixels(width: u32, height: u32, pixels: Vec<Rgba>) -> Option<Self> {
        (pixels.len() == width as usize * height as usize).then_some(Sprite {
            width,
            height,
            pixels,
        })
    }

    /// Draws a sprite from rows of characters, one char per pixel, looking
    /// each up in `palette`; a char not in the palette (e.g. `.`) is
    /// transparent. For authoring fixtures in code:
    /// ```
    /// use pixtween::raster::Sprite;
    /// let s = Sprite::from_ascii(&["#.#", ".#."], &[('#', [0, 0, 0, 255])]);
    /// assert_eq!(s.width(), 3);
    /// ```
    pub fn from_ascii(rows: &[&str], palette: &[(char, Rgba)]) -> Self {
        let height = rows.len() as u32;
        let width = rows.iter().map(|r| r.chars().count()).max().unwrap_or(0) as u32;
        let mut s = Sprite::new(width, height);
        for (y, row) in rows.iter().enumerate() {
            for (x, ch) in row.chars().enumerate() {
                if let Some((_, c)) = palette.iter().find(|(k, _)| *k == ch) {
                    s.set(Pixel::new(x as i32, y as i32), *c);
                }
            }
        }
        s
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    pub fn pixels(&self) -> &[Rgba] {
        &self.pixels
    }

    pub fn pixels_mut(&mut self) -> &mut [Rgba] {
        &mut self.pixels
    }

    pub fn contains(&self, p: Pixel) -> bool {
        p.x >= 0 && p.y >= 0 && (p.x as u32) < self.width && (p.y as u32) < self.height
    }

    /// Row-major index of an in-bounds pixel.
    pub fn index(&self, p: Pixel) -> Option<usize> {
        self.contains(p)
            .then(|| p.y as usize * self.width as usize + p.x as usize)
    }

    /// The colour at `p`; transparent outside the sprite.
    pub fn get(&self, p: Pixel) -> Rgba {
        self.index(p).map_or(TRANSPARENT, |i| self.pixels[i])
    }

    /// True when `p` is inside and opaque.
    pub fn is_opaque_at(&self, p: Pixel) -> bool {
        is_opaque(self.get(p))
    }

    /// Sets the colour at `p`; ignored outside the sprite.
    pub fn set(&mut self, p: Pixel, c: Rgba) {
        if let Some(i) = self.index(p) {
            self.pixels[i] = c;
        }
    }

    /// Every pixel position, row by row.
    pub fn positions(&self) -> impl Iterator<Item = Pixel> + '_ {
        let w = self.width as i32;
        (0..self.height as i32).flat_map(move |y| (0..w).map(move |x| Pixel::new(x, y)))
    }

    /// The 8-connected region around `start` of the pixels whose row-major
    /// index satisfies `inside`, in the order a depth-first walk from
    /// `start` reaches them. Every pixel taken is marked in `seen` (one
    /// flag per pixel, row-major), and marked pixels are never taken, so
    /// calling this for every unmarked pixel in turn finds each region
    /// once. Empty when `start` is outside, marked, or not `inside`.
    pub fn region8(
        &self,
        start: Pixel,
        seen: &mut [bool],
        inside: impl Fn(usize) -> bool,
    ) -> Vec<Pixel> {
        let Some(i) = self.index(start) else {
            return Vec::new();
        };
        if seen[i] || !inside(i) {
            return Vec::new();
        }
        seen[i] = true;
        let (mut region, mut stack) = (vec![start], vec![start]);
        while let Some(q) = stack.pop() {
            for r in q.neighbours8() {
                if let Some(j) = self.index(r)
                    && !seen[j]
                    && inside(j)
                {
                    seen[j] = true;
                    region.push(r);
                    stack.push(r);
                }
            }
        }
        region
    }

    /// Number of opaque pixels.
    pub fn opaque_count(&self) -> usize {
        self.pixels.iter().filter(|c| is_opaque(**c)).count()
    }

    /// The distinct opaque colours, sorted.
    pub fn palette(&self) -> Vec<Rgba> {
        let mut p: Vec<Rgba> = self
            .pixels
            .iter()
            .copied()
            .filter(|c| is_opaque(*c))
            .collect();
        p.sort_unstable();
        p.dedup();
        p
    }

    /// This sprite scaled up by an integer factor (nearest neighbour), for
    /// viewing.
    pub fn scaled(&self, factor: u32) -> Sprite {
        let factor = factor.max(1);
        let mut out = Sprite::new(self.width * factor, self.height * factor);
        for p in out.positions().collect::<Vec<_>>() {
            let src = Pixel::new(p.x / factor as i32, p.y / factor as i32);
            out.set(p, self.get(src));
        }
        out
    }

    /// A copy shifted by `(dx, dy)` on a canvas of the same size (pixels
    /// moved outside are dropped).
    pub fn shifted(&self, dx: i32, dy: i32) -> Sprite {
        let mut out = Sprite::new(self.width, self.height);
        for p in self.positions() {
            out.set(p.offset(dx, dy), self.get(p));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ascii_fixture_and_palette() {
        let s = Sprite::from_ascii(
            &["#a.", ".#a"],
            &[('#', [0, 0, 0, 255]), ('a', [9, 9, 9, 255])],
        );
        assert_eq!((s.width(), s.height()), (3, 2));
        assert_eq!(s.get(Pixel::new(1, 0)), [9, 9, 9, 255]);
        assert_eq!(s.get(Pixel::new(2, 0)), TRANSPARENT);
        assert_eq!(s.get(Pixel::new(-1, 0)), TRANSPARENT);
        assert_eq!(s.palette(), vec![[0, 0, 0, 255], [9, 9, 9, 255]]);
        assert_eq!(s.opaque_count(), 4);
    }
}
