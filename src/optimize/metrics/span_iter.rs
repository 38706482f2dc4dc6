//! Spans of a pixel path without allocating (paper §4.1, Figures 8 and 9).
//!
//! [`SpanIter`] yields exactly the spans of [`crate::lines::spans::spans`]
//! (same rule: a run of horizontal or of vertical steps is one span; a pixel
//! reached and left diagonally is a [`SpanDir::Single`]; an L corner pixel
//! stays with the span it ends), one at a time, so the metrics that run
//! thousands of times per frame (`E_qj`, `E_tc`) need no `Vec`.

use crate::geom::Pixel;
use crate::lines::spans::{Span, SpanDir};

/// Iterator over the spans of a path, in path order.
#[derive(Clone, Debug)]
pub struct SpanIter<'a> {
    path: &'a [Pixel],
    /// Index of the next step's end pixel.
    next: usize,
    cur: Option<Span>,
}

impl<'a> SpanIter<'a> {
    pub fn new(path: &'a [Pixel]) -> Self {
        let cur = (!path.is_empty()).then_some(Span {
            start: 0,
            len: 1,
            dir: SpanDir::Single,
        });
        SpanIter { path, next: 1, cur }
    }
}

fn step_dir(a: Pixel, b: Pixel) -> Option<SpanDir> {
    if a.y == b.y && a.x != b.x {
        Some(SpanDir::Horizontal)
    } else if a.x == b.x && a.y != b.y {
        Some(SpanDir::Vertical)
    } else {
        None
    }
}

impl Iterator for SpanIter<'_> {
    type Item = Span;

    fn next(&mut self) -> Option<Span> {
        let mut cur = self.cur?;
        while self.next < self.path.len() {
            let i = self.next;
            self.next += 1;
            match (cur.dir, step_dir(self.path[i - 1], self.path[i])) {
                (SpanDir::Single, Some(d)) => {
                    cur.dir = d;
                    cur.len += 1;
                }
                (d, Some(s)) if d == s => cur.len += 1,
                _ => {
                    self.cur = Some(Span {
                        start: i,
                        len: 1,
                        dir: SpanDir::Single,
                    });
                    return Some(cur);
                }
            }
        }
        self.cur = None;
        Some(cur)
    }
}
