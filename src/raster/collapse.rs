//! Lines that a shrink or squash brings together are merged deliberately
//! (issue 17, item 2: "on downscale lines that would collapse into each
//! other are merged or dropped deliberately, never scattered").
//!
//! The paper's initial frames (§3, "Keyframe-based animation") rasterize
//! every deformed polyline by Bresenham on its own. Under a rigid motion
//! two lines keep their distance, but squashed to 0.7× two lines drawn one
//! pixel apart (a fill row between them: centres 2 px apart) come 1.4 px
//! apart, and wherever they round to neighbouring rows they are drawn as a
//! two-pixel band: 2×2 blocks of line pixels, which the paper's lines never
//! have (§4.2: the lines are one pixel wide) and which read as a smudge,
//! not as two lines. The fill row between them is gone at that size: the
//! two lines have *collapsed* into one. [`merge_collapsed`] makes that
//! explicit, before the optimizer sees the frame:
//!
//! - a 2×2 block of line pixels (all lines of the frame together) made of
//!   pixels of two lines `A` and `B` is a place where the two rasters run
//!   side by side; the *absorbed* line `B` is the shorter one (fewer
//!   pixels; the later line on ties), `A` is *kept*;
//! - the *run* of `B` there is the stretch of its path, grown both ways
//!   from its pixel in the block, of free pixels (not a line end, not a
//!   junction pixel) that are pixels of `A` or share an edge with one: the
//!   stretch where the two rasters are one pixel apart;
//! - the run is replaced by `A`'s own path from the pixel of `A` next to
//!   the pixel before the run to the one next to the pixel after it (the
//!   two nearest, along `A`, to where the run touches `A`; where the pixel
//!   before the run touches no pixel of `A`, because `B` comes in at an
//!   angle, the run's first pixel stays as the step onto `A`, and the same
//!   at its end); those pixels take `A`'s colours. So `B` now leaves its raster, walks along `A`'s
//!   pixels for the length of the run and comes back: one 8-connected path
//!   that keeps all its junctions, the pair is drawn as one line there
//!   (what the artist sees: one connected line, no gap, no blob), and
//!   outside the run both lines are as Bresenham drew them;
//! - a merge is made only when it lowers the number of 2×2 blocks of the
//!   frame, `B`'s new path repeats no pixel, passes through no junction
//!   pixel (a line never holds another line's junction,
//!   [`crate::optimize::check_invariants`]) and is at most twice the run
//!   plus two pixels long (no detour along `A`). Otherwise the next
//!   candidate (the other line of the block as `B`, another pixel, another
//!   pair) is tried; a block no merge can break is left to the optimizer's
//!   width repair ([`crate::optimize`], "Legality").
//!
//! The optimizer keeps the merge: a shared pixel belongs to both lines,
//! and the legality rules ([`crate::optimize::operators`], rule 3) forbid
//! either line a new pixel touching the other away from their junctions,
//! so neither can step back out of the shared stretch into a band again.
//! Which pixels a merge keeps does not depend on the drawing order: the
//! blocks are visited in row-major order and every choice has a fixed tie
//! order, so the result depends on the frame only.
//!
//! Run only under `"deformation": "stretch"` (rigid frames keep their
//! lines apart and stay byte for byte); a frame without 2×2 blocks is left
//! as it is.
//!
//! Measured (`pixtween quality /work/shared/sprites --selout`, 23 sprites,
//! squash 1.3× 0.7× about the feet, 7 frames, method `optimized`): 2×2
//! outline blocks (worst frame, beyond the source's) 51 on 9 sprites → 25
//! on 7 (`tx_nut`'s stacked feet 23 → 0), broken outlines 0 → 0, size
//! error max 1.4 → 1.4 px; `examples/line_invariants` squash frames with a
//! 2×2 block of line pixels 23 → 9. The blocks left are mostly a line
//! beside a dark fill area (a line and a fill region squashed together),
//! which this line-level merge does not see. L corners: a first version
//! without the angled-entry rule above (a run whose neighbour pixel does
//! not touch `A` was not merged) read 1501; with the rule 1530 (`tx_nut`
//! 202 → 225: more merges, each step onto `A` a corner), the rule kept
//! because it merges lines that meet `A` at an angle (test
//! `a_shorter_line_beside_a_longer_one_walks_along_it`).

use std::collections::{BTreeSet, HashMap};

use super::bresenham::RasterLine;
use crate::geom::Pixel;
use crate::lines::FeatureSet;

/// Pixel → the lines holding it (line indices, ascending, each once).
type Occupancy = HashMap<Pixel, Vec<usize>>;

fn occupancy(lines: &[RasterLine]) -> Occupancy {
    let mut occ: Occupancy = HashMap::new();
    for (m, l) in lines.iter().enumerate() {
        for p in &l.pixels {
            let v = occ.entry(*p).or_default();
            if v.last() != Some(&m) {
                v.push(m);
            }
        }
    }
    occ
}

/// The top-left pixels of the 2×2 blocks of line pixels, row-major.
fn blocks(occ: &Occupancy) -> Vec<Pixel> {
    let on = |p: Pixel| occ.contains_key(&p);
    let mut out: Vec<Pixel> = occ
        .keys()
        .copied()
        .filter(|p| on(p.offset(1, 0)) && on(p.offset(0, 1)) && on(p.offset(1, 1)))
        .collect();
    out.sort_by_key(|p| (p.y, p.x));
    out
}

/// Merges the lines of one frame that run side by side into 2×2 blocks
/// (module doc). `junctions` are the frame's junction pixels. Returns the
/// number of merges made.
pub fn merge_collapsed(
    lines: &mut [RasterLine],
    features: &FeatureSet,
    junctions: &[Pixel],
) -> usize {
    let closed: Vec<bool> = features.lines.iter().map(|l| l.closed).collect();
    let junction_set: BTreeSet<Pixel> = junctions.iter().copied().collect();
    let mut merges = 0;
    let mut stuck: BTreeSet<Pixel> = BTreeSet::new();
    // Each merge lowers the number of blocks, each failure marks one
    // block: this ends.
    loop {
        let occ = occupancy(lines);
        let all = blocks(&occ);
        let Some(&corner) = all.iter().find(|c| !stuck.contains(c)) else {
            return merges;
        };
        let ctx = Ctx {
            closed: &closed,
            junctions: &junction_set,
        };
        match ctx.resolve(lines, &occ, corner, all.len()) {
            Some((m, line)) => {
                lines[m] = line;
                merges += 1;
            }
            None => {
                stuck.insert(corner);
            }
        }
    }
}

struct Ctx<'a> {
    closed: &'a [bool],
    junctions: &'a BTreeSet<Pixel>,
}

impl Ctx<'_> {
    /// The first merge (module doc's order) that breaks the block at
    /// `corner` and lowers the frame's `count` of blocks: the absorbed
    /// line's index and new raster.
    fn resolve(
        &self,
        lines: &[RasterLine],
        occ: &Occupancy,
        corner: Pixel,
        count: usize,
    ) -> Option<(usize, RasterLine)> {
        let quad = [
            corner,
            corner.offset(1, 0),
            corner.offset(0, 1),
            corner.offset(1, 1),
        ];
        let mut involved: Vec<usize> = quad
            .iter()
            .flat_map(|q| occ.get(q).into_iter().flatten().copied())
            .collect();
        involved.sort_unstable();
        involved.dedup();
        // Absorbed line first: fewer pixels, then the later line.
        let mut absorbed = involved.clone();
        absorbed.sort_by_key(|&m| (lines[m].pixels.len(), std::cmp::Reverse(m)));
        // Kept line first: more pixels, then the earlier line.
        let mut kept = involved;
        kept.sort_by_key(|&m| (std::cmp::Reverse(lines[m].pixels.len()), m));
        for &b in &absorbed {
            for &a in &kept {
                if a == b {
                    continue;
                }
                for q in quad {
                    let held = occ.get(&q).map_or(&[][..], |v| v.as_slice());
                    if !held.contains(&b) || held.contains(&a) {
                        continue;
                    }
                    let Some(seed) = lines[b].pixels.iter().position(|p| *p == q) else {
                        continue;
                    };
                    let Some(line) = self.absorb(lines, occ, (b, a), seed) else {
                        continue;
                    };
                    let mut trial: Vec<RasterLine> = lines.to_vec();
                    trial[b] = line;
                    if blocks(&occupancy(&trial)).len() < count {
                        return trial.into_iter().nth(b).map(|l| (b, l));
                    }
                }
            }
        }
        None
    }

    /// True when path position `k` of line `m` may not move: an open
    /// line's end, or any junction pixel.
    fn fixed(&self, lines: &[RasterLine], m: usize, k: usize) -> bool {
        let n = lines[m].pixels.len();
        let closed = self.closed.get(m).copied().unwrap_or(false);
        (!closed && (k == 0 || k + 1 == n)) || self.junctions.contains(&lines[m].pixels[k])
    }

    /// Line `b` with its run around path position `seed` replaced by the
    /// path of line `a` (module doc), or `None` when that is not a clean
    /// merge.
    fn absorb(
        &self,
        lines: &[RasterLine],
        occ: &Occupancy,
        (b, a): (usize, usize),
        seed: usize,
    ) -> Option<RasterLine> {
        let path = &lines[b].pixels;
        let n = path.len();
        let on_a = |p: Pixel| occ.get(&p).is_some_and(|v| v.contains(&a));
        let member = |k: usize| {
            let p = path[k];
            !self.fixed(lines, b, k) && (on_a(p) || p.neighbours4().iter().any(|q| on_a(*q)))
        };
        if !member(seed) {
            return None;
        }
        // The run stays inside the stored path (it does not wrap over a
        // closed line's seam), so it has a pixel before and after it.
        let (mut i, mut j) = (seed, seed);
        while i > 0 && member(i - 1) {
            i -= 1;
        }
        while j + 1 < n && member(j + 1) {
            j += 1;
        }
        if i == 0 || j + 1 >= n {
            return None;
        }
        let kept = &lines[a];
        let ap = &kept.pixels;
        let a_closed = self.closed.get(a).copied().unwrap_or(false);
        // Where a pixel of the run touches A (the pixel itself or an edge
        // neighbour, first in A's path order).
        let touch = |p: Pixel| {
            ap.iter()
                .position(|q| *q == p)
                .or_else(|| ap.iter().position(|q| q.is_4_neighbour(p)))
        };
        let along = |x: usize, y: usize| {
            let d = x.abs_diff(y);
            if a_closed { d.min(ap.len() - d) } else { d }
        };
        // A's pixel next to the pixel before (after) the run, nearest along
        // A to where the run starts (ends).
        let attach = |end: Pixel, home: usize| {
            (0..ap.len())
                .filter(|&t| ap[t].is_8_neighbour(end) && !self.junctions.contains(&ap[t]))
                .min_by_key(|&t| (along(t, home), t))
        };
        // Where the pixel before the run does not touch A (the line comes
        // in at an angle), the run's first pixel stays, as the one that
        // steps onto A; the same at the end.
        let mut start = None;
        for k in i..=j {
            if let Some(s) = attach(path[k - 1], touch(path[k])?) {
                start = Some((k, s));
                break;
            }
        }
        let (i, s) = start?;
        let mut end = None;
        for k in (i..=j).rev() {
            if let Some(e) = attach(path[k + 1], touch(path[k])?) {
                end = Some((k, e));
                break;
            }
        }
        let (j, e) = end?;
        let stretch = sub_path(ap.len(), a_closed, s, e);
        if stretch.len() > 2 * (j - i + 1) + 2 {
            return None;
        }
        let mut pixels: Vec<Pixel> = path[..i].to_vec();
        let mut colours = lines[b].colours[..i].to_vec();
        for &t in &stretch {
            pixels.push(ap[t]);
            colours.push(kept.colours[t]);
        }
        pixels.extend_from_slice(&path[j + 1..]);
        colours.extend_from_slice(&lines[b].colours[j + 1..]);
        let mut seen = BTreeSet::new();
        let clean = stretch.iter().all(|&t| !self.junctions.contains(&ap[t]))
            && pixels
                .iter()
                .all(|p| seen.insert(*p) || self.junctions.contains(p))
            && pixels.windows(2).all(|w| w[0].is_8_neighbour(w[1]));
        clean.then_some(RasterLine { pixels, colours })
    }
}

/// The path positions from `s` to `e` of a path of `n` pixels, both
/// included, stepping by one; the shorter way round for a closed path.
fn sub_path(n: usize, closed: bool, s: usize, e: usize) -> Vec<usize> {
    if s <= e {
        let forward: Vec<usize> = (s..=e).collect();
        if closed && n - (e - s) < e - s {
            // Backwards over the seam: s, s-1, …, 0, n-1, …, e.
            return (0..=n - (e - s)).map(|k| (s + n - k) % n).collect();
        }
        forward
    } else {
        let mut back = sub_path(n, closed, e, s);
        back.reverse();
        back
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lines::FeatureLine;

    fn px(v: &[(i32, i32)]) -> Vec<Pixel> {
        v.iter().map(|&(x, y)| Pixel::new(x, y)).collect()
    }

    fn raster(pixels: Vec<Pixel>, colour: u8) -> RasterLine {
        let colours = vec![[colour, 0, 0, 255]; pixels.len()];
        RasterLine { pixels, colours }
    }

    /// A feature set of `n` open lines: only what the merge reads (which
    /// lines are closed).
    fn open_lines(n: usize) -> FeatureSet {
        let line = FeatureLine {
            pixels: Vec::new(),
            closed: false,
            start_junction: None,
            end_junction: None,
            through_junctions: Vec::new(),
            polyline: Vec::new(),
        };
        FeatureSet {
            width: 0,
            height: 0,
            threshold: None,
            feature_mask: Vec::new(),
            dark_areas: Vec::new(),
            junctions: Vec::new(),
            lines: vec![line; n],
        }
    }

    fn row(y: i32, xs: std::ops::RangeInclusive<i32>) -> Vec<(i32, i32)> {
        xs.map(|x| (x, y)).collect()
    }

    #[test]
    fn a_shorter_line_beside_a_longer_one_walks_along_it() {
        // A: row 1 from x = 0 to 9. B comes up from (1, 3), runs along
        // row 2 from x = 2 to 7 (a band with A: five 2×2 blocks) and goes
        // down to (8, 3).
        let a = px(&row(1, 0..=9));
        let mut b = vec![(1, 3)];
        b.extend(row(2, 2..=7));
        b.push((8, 3));
        let mut lines = vec![raster(a.clone(), 1), raster(px(&b), 2)];
        assert_eq!(blocks(&occupancy(&lines)).len(), 5);
        let merges = merge_collapsed(&mut lines, &open_lines(2), &[]);
        assert_eq!(merges, 1);
        assert_eq!(lines[0].pixels, a, "the kept line is unchanged");
        // B keeps its ends and the steps onto A, and walks on A between.
        let mut want = vec![(1, 3), (2, 2)];
        want.extend(row(1, 3..=6));
        want.extend([(7, 2), (8, 3)]);
        assert_eq!(lines[1].pixels, px(&want));
        // The walk takes A's colours, the rest keeps B's.
        let reds: Vec<u8> = lines[1].colours.iter().map(|c| c[0]).collect();
        assert_eq!(reds, vec![2, 2, 1, 1, 1, 1, 2, 2]);
        assert!(blocks(&occupancy(&lines)).is_empty());
    }

    #[test]
    fn a_rung_between_two_junctions_merges_onto_the_next_rung() {
        // A ladder squashed: two rungs between the same two rails, on rows
        // 2 and 3; each rung ends at its own junction on each rail.
        let left = px(&[(0, 0), (0, 1), (0, 2), (0, 3), (0, 4)]);
        let right = px(&[(7, 0), (7, 1), (7, 2), (7, 3), (7, 4)]);
        let upper = px(&row(2, 0..=7));
        let lower = px(&row(3, 0..=7));
        let junctions = px(&[(0, 2), (7, 2), (0, 3), (7, 3)]);
        let mut lines = vec![
            raster(left.clone(), 1),
            raster(right.clone(), 1),
            raster(upper, 2),
            raster(lower.clone(), 3),
        ];
        let merges = merge_collapsed(&mut lines, &open_lines(4), &junctions);
        assert_eq!(merges, 1);
        assert!(blocks(&occupancy(&lines)).is_empty());
        // Equal length: the later rung is absorbed, from its junction on
        // the left rail along the upper rung to its junction on the right.
        let mut want = vec![(0, 3)];
        want.extend(row(2, 1..=6));
        want.push((7, 3));
        assert_eq!(lines[3].pixels, px(&want));
        assert_eq!(lines[0].pixels, left);
        assert_eq!(lines[1].pixels, right);
    }

    #[test]
    fn a_merge_never_runs_through_a_junction_pixel() {
        // B beside A, but A's only pixels B could walk on are a junction
        // of other lines: the block stays (left to the optimizer).
        let a = px(&row(1, 0..=3));
        let b = px(&[(0, 3), (1, 2), (2, 2), (3, 3)]);
        let junctions = px(&[(1, 1), (2, 1)]);
        let mut lines = vec![raster(a.clone(), 1), raster(b.clone(), 2)];
        assert_eq!(merge_collapsed(&mut lines, &open_lines(2), &junctions), 0);
        assert_eq!((&lines[0].pixels, &lines[1].pixels), (&a, &b));
    }

    #[test]
    fn lines_one_pixel_apart_are_left_alone() {
        let a = px(&row(1, 0..=9));
        let b = px(&row(3, 0..=9));
        let mut lines = vec![raster(a.clone(), 1), raster(b.clone(), 2)];
        assert_eq!(merge_collapsed(&mut lines, &open_lines(2), &[]), 0);
        assert_eq!((&lines[0].pixels, &lines[1].pixels), (&a, &b));
    }

    #[test]
    fn sub_paths_step_by_one_the_short_way() {
        assert_eq!(sub_path(10, false, 2, 5), vec![2, 3, 4, 5]);
        assert_eq!(sub_path(10, false, 5, 2), vec![5, 4, 3, 2]);
        assert_eq!(sub_path(10, true, 1, 8), vec![1, 0, 9, 8]);
        assert_eq!(sub_path(10, true, 8, 1), vec![8, 9, 0, 1]);
        assert_eq!(sub_path(10, true, 3, 3), vec![3]);
    }
}
