//! Spans: a pixel path cut into horizontal and vertical runs.
//!
//! The paper uses spans twice: to vectorize a feature line (Appendix A: "we
//! divide each feature line composed by pixels into a set of
//! horizontal/vertical segments, each of which is called a span") and to
//! measure jaggies and temporal coherence (§4.1, Figures 8 and 9).
//!
//! A path is a sequence of 8-connected pixels. Consecutive pixels on the same
//! row extend a horizontal span, on the same column a vertical span; any
//! other step (a diagonal, or a turn from horizontal to vertical) starts a new
//! span. A pixel whose both steps are diagonal is a span of length one,
//! [`SpanDir::Single`]. At a turn (an "L" corner) the corner pixel stays with
//! the span it ends.

use crate::geom::Pixel;

/// Orientation of a span.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SpanDir {
    Horizontal,
    Vertical,
    /// One pixel, reached and left diagonally.
    Single,
}

/// A maximal horizontal or vertical run of a path: `path[start..start + len]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Span {
    pub start: usize,
    pub len: usize,
    pub dir: SpanDir,
}

impl Span {
    /// Index of the last pixel of the span in the path.
    pub fn end(&self) -> usize {
        self.start + self.len - 1
    }

    /// Index of the centre pixel (the earlier one for even lengths).
    pub fn middle(&self) -> usize {
        self.start + (self.len - 1) / 2
    }
}

/// Cuts an 8-connected path into spans, in path order. The spans cover every
/// pixel exactly once. An empty path has no spans.
pub fn spans(path: &[Pixel]) -> Vec<Span> {
    let mut out = Vec::new();
    if path.is_empty() {
        return out;
    }
    let mut cur = Span { start: 0, len: 1, dir: SpanDir::Single };
    for i in 1..path.len() {
        let (a, b) = (path[i - 1], path[i]);
        let step = if a.y == b.y && a.x != b.x {
            Some(SpanDir::Horizontal)
        } else if a.x == b.x && a.y != b.y {
            Some(SpanDir::Vertical)
        } else {
            None
        };
        match (cur.dir, step) {
            (SpanDir::Single, Some(d)) => {
                cur.dir = d;
                cur.len += 1;
            }
            (d, Some(s)) if d == s => cur.len += 1,
            _ => {
                out.push(cur);
                cur = Span { start: i, len: 1, dir: SpanDir::Single };
            }
        }
    }
    out.push(cur);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn px(v: &[(i32, i32)]) -> Vec<Pixel> {
        v.iter().map(|&(x, y)| Pixel::new(x, y)).collect()
    }

    #[test]
    fn staircase_of_threes() {
        let p = px(&[(0, 0), (1, 0), (2, 0), (3, 1), (4, 1), (5, 1), (6, 2)]);
        let s = spans(&p);
        assert_eq!(s.len(), 3);
        assert_eq!((s[0].start, s[0].len, s[0].dir), (0, 3, SpanDir::Horizontal));
        assert_eq!((s[1].start, s[1].len, s[1].dir), (3, 3, SpanDir::Horizontal));
        assert_eq!((s[2].start, s[2].len, s[2].dir), (6, 1, SpanDir::Single));
    }

    #[test]
    fn corner_pixel_stays_with_first_span() {
        let p = px(&[(0, 0), (1, 0), (2, 0), (2, 1), (2, 2)]);
        let s = spans(&p);
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].len, s[0].dir), (3, SpanDir::Horizontal));
        assert_eq!((s[1].start, s[1].len, s[1].dir), (3, 2, SpanDir::Vertical));
    }

    #[test]
    fn diagonal_is_singles_and_cover_is_exact() {
        let p = px(&[(0, 0), (1, 1), (2, 2)]);
        let s = spans(&p);
        assert_eq!(s.iter().map(|s| s.len).sum::<usize>(), 3);
        assert!(s.iter().all(|s| s.dir == SpanDir::Single));
        assert!(spans(&[]).is_empty());
    }
}
