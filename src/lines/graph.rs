//! Feature pixels → feature lines and junctions (paper §3, "Preprocessing").
//!
//! The paper identifies "terminal pixels, each of which has one (ending) or
//! more than two (junction) neighboring pixels in its local 8-connected
//! neighborhood", forms lines from "pixels along a path connecting two
//! terminal pixels", and merges "adjacent feature lines that are continuously
//! connected at the shared terminal pixel, if the difference between tangent
//! directions is less than 45°". This module implements that on a pixel
//! graph:
//!
//! * **Graph** ([`PixelGraph`]): feature pixels linked to their 8-neighbours,
//!   except that a diagonal link is dropped when the two pixels share a
//!   4-neighbour that is a feature pixel. That removes the false junctions of
//!   staircase "L" corners (the corner pixel already connects them) and
//!   leaves no 3-cycles. Degree 1 = end, degree > 2 = junction.
//! * **Tracing** ([`trace`]): from every terminal, in row-major order, each
//!   unvisited link is followed through degree-2 pixels to the next terminal
//!   (both terminals included). What is left are loops of degree-2 pixels:
//!   closed lines, started at their first pixel in row-major order.
//! * **Junction clusters**: adjacent junction pixels are *not* collapsed:
//!   each stays a junction (every one is a real branching pixel that later
//!   stages keep fixed), and the link between two adjacent junctions is a
//!   two-pixel line. Every traced line has at least two pixels, so no
//!   zero-length line exists; such short connectors are usually absorbed by
//!   the merge below (e.g. a bar crossed by an offset stem becomes one bar
//!   line through both junctions).
//! * **Merging** ([`merge`]): at a junction, each incident line end gets a
//!   tangent, the vector from the junction to the pixel [`TANGENT_PIXELS`]
//!   steps into the line (fewer for shorter lines). Two ends continue each
//!   other when the deflection (angle between one end's incoming direction
//!   and the other's outgoing direction) is `< 45°`, tested exactly in integers.
//!   All candidate pairs of all junctions are merged greedily, smallest
//!   deflection first (ties: junction, then end order); each end merges at
//!   most once. A merge that would join a line to itself (close a loop) is
//!   skipped, so a loop attached to a junction ("lollipop") stays an open
//!   line from the junction back to it, and every merged line stays open.
//!   The merged line passes through the junction pixel, recorded in
//!   `through_junctions`; the junction stays a junction.

use crate::geom::{NEIGHBOURS8, Pixel};

/// How many pixels into a line its end tangent is measured.
pub const TANGENT_PIXELS: usize = 4;

/// Feature pixels and their links (module docs).
#[derive(Clone, Debug)]
pub struct PixelGraph {
    width: u32,
    height: u32,
    /// Per pixel, bit `k` set = linked to the neighbour `NEIGHBOURS8[k]`.
    links: Vec<u8>,
    mask: Vec<bool>,
}

impl PixelGraph {
    /// Builds the graph of a row-major feature mask.
    pub fn new(mask: &[bool], width: u32, height: u32) -> Self {
        let mut g = PixelGraph {
            width,
            height,
            links: vec![0; mask.len()],
            mask: mask.to_vec(),
        };
        for y in 0..height as i32 {
            for x in 0..width as i32 {
                let p = Pixel::new(x, y);
                if !g.is_feature(p) {
                    continue;
                }
                let mut bits = 0u8;
                for (k, (dx, dy)) in NEIGHBOURS8.iter().enumerate() {
                    let q = p.offset(*dx, *dy);
                    if !g.is_feature(q) {
                        continue;
                    }
                    let diagonal = *dx != 0 && *dy != 0;
                    if diagonal
                        && (g.is_feature(p.offset(*dx, 0)) || g.is_feature(p.offset(0, *dy)))
                    {
                        continue;
                    }
                    bits |= 1 << k;
                }
                g.links[(y as u32 * width + x as u32) as usize] = bits;
            }
        }
        g
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// Row-major index of an in-bounds pixel.
    pub fn index(&self, p: Pixel) -> Option<usize> {
        (p.x >= 0 && p.y >= 0 && (p.x as u32) < self.width && (p.y as u32) < self.height)
            .then(|| p.y as usize * self.width as usize + p.x as usize)
    }

    pub fn is_feature(&self, p: Pixel) -> bool {
        self.index(p).is_some_and(|i| self.mask[i])
    }

    /// The link bits of `p` (0 outside or for non-feature pixels).
    pub fn links(&self, p: Pixel) -> u8 {
        self.index(p).map_or(0, |i| self.links[i])
    }

    pub fn degree(&self, p: Pixel) -> u32 {
        self.links(p).count_ones()
    }

    /// True for ends (degree 1) and junctions (degree > 2).
    pub fn is_terminal(&self, p: Pixel) -> bool {
        let d = self.degree(p);
        d == 1 || d > 2
    }

    pub fn is_junction(&self, p: Pixel) -> bool {
        self.degree(p) > 2
    }

    /// Feature pixels in row-major order.
    pub fn pixels(&self) -> impl Iterator<Item = Pixel> + '_ {
        let w = self.width as usize;
        self.mask
            .iter()
            .enumerate()
            .filter(|(_, m)| **m)
            .map(move |(i, _)| Pixel::new((i % w) as i32, (i / w) as i32))
    }
}

/// A traced path between terminals, or a closed loop.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    pub pixels: Vec<Pixel>,
    pub closed: bool,
}

fn step(p: Pixel, k: usize) -> Pixel {
    let (dx, dy) = NEIGHBOURS8[k];
    p.offset(dx, dy)
}

/// Junction pixels (row-major) and all segments of the graph (module docs).
pub fn trace(g: &PixelGraph) -> (Vec<Pixel>, Vec<Segment>) {
    let junctions: Vec<Pixel> = g.pixels().filter(|p| g.is_junction(*p)).collect();
    let mut visited = vec![0u8; g.links.len()];
    let mut segments = Vec::new();
    let mark = |visited: &mut Vec<u8>, p: Pixel, k: usize| {
        if let Some(i) = g.index(p) {
            visited[i] |= 1 << k;
        }
        if let Some(j) = g.index(step(p, k)) {
            visited[j] |= 1 << ((k + 4) % 8);
        }
    };
    let unvisited =
        |visited: &Vec<u8>, p: Pixel| g.links(p) & !g.index(p).map_or(0, |i| visited[i]);
    let terminals: Vec<Pixel> = g.pixels().filter(|p| g.is_terminal(*p)).collect();
    for t in terminals {
        for k in 0..8 {
            if unvisited(&visited, t) & (1 << k) == 0 {
                continue;
            }
            let mut path = vec![t];
            let mut dir = k;
            let mut cur = t;
            loop {
                mark(&mut visited, cur, dir);
                cur = step(cur, dir);
                path.push(cur);
                if g.is_terminal(cur) {
                    break;
                }
                let back = (dir + 4) % 8;
                match (0..8).find(|&j| j != back && g.links(cur) & (1 << j) != 0) {
                    Some(j) => dir = j,
                    None => break, // unreachable for degree 2
                }
            }
            segments.push(Segment {
                pixels: path,
                closed: false,
            });
        }
    }
    // Remaining links form loops of degree-2 pixels.
    let starts: Vec<Pixel> = g.pixels().collect();
    for s in starts {
        let free = unvisited(&visited, s);
        if free == 0 {
            continue;
        }
        let Some(k) = (0..8).find(|&j| free & (1 << j) != 0) else {
            continue;
        };
        let mut path = vec![s];
        let mut dir = k;
        let mut cur = s;
        loop {
            mark(&mut visited, cur, dir);
            cur = step(cur, dir);
            if cur == s || path.len() > g.links.len() {
                break;
            }
            path.push(cur);
            let back = (dir + 4) % 8;
            match (0..8).find(|&j| j != back && g.links(cur) & (1 << j) != 0) {
                Some(j) => dir = j,
                None => break,
            }
        }
        segments.push(Segment {
            pixels: path,
            closed: true,
        });
    }
    (junctions, segments)
}

/// A line assembled from one or more segments.
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    pub pixels: Vec<Pixel>,
    pub closed: bool,
    /// `(index in pixels, junction pixel)` of each junction passed through.
    pub through: Vec<(usize, Pixel)>,
}

/// Outward tangent of a segment end (side 0 = start, 1 = end).
fn tangent(seg: &Segment, side: usize) -> (i64, i64) {
    let n = seg.pixels.len();
    let k = TANGENT_PIXELS.min(n - 1);
    let (a, b) = if side == 0 {
        (seg.pixels[0], seg.pixels[k])
    } else {
        (seg.pixels[n - 1], seg.pixels[n - 1 - k])
    };
    (i64::from(b.x - a.x), i64::from(b.y - a.y))
}

/// Merges segments that continue each other at junctions (module docs).
pub fn merge(junctions: &[Pixel], segments: &[Segment]) -> Vec<Chain> {
    // Ends at junctions, grouped by junction: (junction index, end id = seg*2+side).
    let mut ends: Vec<(usize, usize)> = Vec::new();
    for (s, seg) in segments.iter().enumerate() {
        if seg.closed || seg.pixels.len() < 2 {
            continue;
        }
        let n = seg.pixels.len();
        for (side, p) in [(0, seg.pixels[0]), (1, seg.pixels[n - 1])] {
            if let Ok(j) = junctions.binary_search_by_key(&(p.y, p.x), |q| (q.y, q.x)) {
                ends.push((j, s * 2 + side));
            }
        }
    }
    ends.sort_unstable();
    // Candidate pairs with deflection < 45°: cos(deflection) = -a·b / |a||b|.
    let mut candidates: Vec<(f64, usize, usize, usize)> = Vec::new();
    let mut i = 0;
    while i < ends.len() {
        let j0 = ends[i].0;
        let mut e = i;
        while e < ends.len() && ends[e].0 == j0 {
            e += 1;
        }
        for a in i..e {
            for b in a + 1..e {
                let (ea, eb) = (ends[a].1, ends[b].1);
                let ta = tangent(&segments[ea / 2], ea % 2);
                let tb = tangent(&segments[eb / 2], eb % 2);
                let dot = -(ta.0 * tb.0 + ta.1 * tb.1);
                let la = ta.0 * ta.0 + ta.1 * ta.1;
                let lb = tb.0 * tb.0 + tb.1 * tb.1;
                // cos > cos 45° ⇔ dot > 0 ∧ 2·dot² > |a|²|b|².
                if dot > 0 && 2 * dot * dot > la * lb {
                    let cos = dot as f64 / ((la as f64) * (lb as f64)).sqrt();
                    candidates.push((cos, j0, ea, eb));
                }
            }
        }
        i = e;
    }
    candidates.sort_by(|x, y| {
        y.0.total_cmp(&x.0)
            .then((x.1, x.2, x.3).cmp(&(y.1, y.2, y.3)))
    });
    let mut partner: Vec<Option<usize>> = vec![None; segments.len() * 2];
    let mut parent: Vec<usize> = (0..segments.len()).collect();
    for (_, _, ea, eb) in candidates {
        if partner[ea].is_some() || partner[eb].is_some() {
            continue;
        }
        let (ra, rb) = (
            crate::geom::union_root(&mut parent, ea / 2),
            crate::geom::union_root(&mut parent, eb / 2),
        );
        if ra == rb {
            continue;
        }
        parent[ra] = rb;
        partner[ea] = Some(eb);
        partner[eb] = Some(ea);
    }
    // Assemble chains from their free ends.
    let mut used = vec![false; segments.len()];
    let mut chains = Vec::new();
    for s in 0..segments.len() {
        if used[s] {
            continue;
        }
        if segments[s].closed {
            used[s] = true;
            chains.push(Chain {
                pixels: segments[s].pixels.clone(),
                closed: true,
                through: Vec::new(),
            });
            continue;
        }
        // Walk to a free end: the chain enters its first segment there.
        let mut e = s * 2;
        let mut guard = 0;
        while let Some(f) = partner[e] {
            e = (f / 2) * 2 + (1 - f % 2);
            guard += 1;
            if guard > segments.len() {
                break; // unreachable: merges never close a cycle
            }
        }
        let mut chain = Chain {
            pixels: Vec::new(),
            closed: false,
            through: Vec::new(),
        };
        let mut entry = e;
        loop {
            let seg = entry / 2;
            used[seg] = true;
            let mut px = segments[seg].pixels.clone();
            if entry % 2 == 1 {
                px.reverse();
            }
            if chain.pixels.is_empty() {
                chain.pixels = px;
            } else {
                let at = chain.pixels.len() - 1;
                chain.through.push((at, chain.pixels[at]));
                chain.pixels.extend_from_slice(&px[1..]);
            }
            let exit = seg * 2 + (1 - entry % 2);
            match partner[exit] {
                Some(next) if !used[next / 2] => entry = next,
                _ => break,
            }
        }
        chains.push(chain);
    }
    chains
}

#[cfg(test)]
mod tests {
    use super::*;

    fn graph(rows: &[&str]) -> PixelGraph {
        let w = rows[0].len() as u32;
        let mask: Vec<bool> = rows
            .iter()
            .flat_map(|r| r.chars().map(|c| c == '#'))
            .collect();
        PixelGraph::new(&mask, w, rows.len() as u32)
    }

    #[test]
    fn staircase_corner_is_not_a_junction() {
        let g = graph(&["##..", ".##.", "..##"]);
        assert_eq!(g.degree(Pixel::new(1, 0)), 2);
        assert_eq!(g.degree(Pixel::new(0, 0)), 1);
        assert!(g.pixels().all(|p| !g.is_junction(p)));
        let (j, s) = trace(&g);
        assert!(j.is_empty());
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].pixels.len(), 6);
    }

    #[test]
    fn diamond_is_a_closed_loop() {
        let g = graph(&[".#.", "#.#", ".#."]);
        let (j, s) = trace(&g);
        assert!(j.is_empty());
        assert_eq!(
            s,
            vec![Segment {
                pixels: vec![
                    Pixel::new(1, 0),
                    Pixel::new(2, 1),
                    Pixel::new(1, 2),
                    Pixel::new(0, 1)
                ],
                closed: true
            }]
        );
    }
}
