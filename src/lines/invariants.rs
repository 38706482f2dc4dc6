//! The structural invariants of a [`FeatureSet`] (listed on
//! [`FeatureSet::check_invariants`]): what extraction (paper §3,
//! Appendix A) guarantees to the mesh, rasterizer and optimizer.

use crate::geom::{Pixel, Point};
use crate::lines::FeatureSet;

pub(crate) fn check(fs: &FeatureSet) -> Result<(), String> {
    let (w, h) = (fs.width as usize, fs.height as usize);
    if fs.feature_mask.len() != w * h {
        return Err(format!(
            "feature_mask has {} entries, expected {}×{}",
            fs.feature_mask.len(),
            w,
            h
        ));
    }
    for y in 0..h.saturating_sub(1) {
        for x in 0..w.saturating_sub(1) {
            let i = y * w + x;
            let m = &fs.feature_mask;
            if m[i] && m[i + 1] && m[i + w] && m[i + w + 1] {
                return Err(format!("2×2 block of feature pixels at ({x}, {y})"));
            }
        }
    }
    let key = |p: Pixel| (p.y, p.x);
    let index = |p: Pixel| p.y as usize * w + p.x as usize;
    let mut is_junction = vec![false; w * h];
    let mut covered = vec![false; w * h];
    for (j, jn) in fs.junctions.iter().enumerate() {
        if !fs.is_feature(jn.pixel) {
            return Err(format!(
                "junction {j} at {:?} is not a feature pixel",
                jn.pixel
            ));
        }
        if j > 0 && key(fs.junctions[j - 1].pixel) >= key(jn.pixel) {
            return Err(format!(
                "junction {j} is not after junction {} in row-major order",
                j - 1
            ));
        }
        is_junction[index(jn.pixel)] = true;
        covered[index(jn.pixel)] = true;
    }
    let junction_at = |j: usize| fs.junctions.get(j).map(|jn| jn.pixel);
    for (l, line) in fs.lines.iter().enumerate() {
        let px = &line.pixels;
        let n = px.len();
        let min_len = if line.closed { 3 } else { 2 };
        if n < min_len {
            return Err(format!("line {l} has {n} pixels"));
        }
        for (i, p) in px.iter().enumerate() {
            if !fs.is_feature(*p) {
                return Err(format!("line {l} pixel {i} {p:?} is not a feature pixel"));
            }
            covered[index(*p)] = true;
            if i > 0 && !px[i - 1].is_8_neighbour(*p) {
                return Err(format!(
                    "line {l} pixels {} and {i} are not 8-neighbours",
                    i - 1
                ));
            }
        }
        let mut sorted: Vec<Pixel> = px.clone();
        sorted.sort_unstable_by_key(|p| key(*p));
        if let Some(d) = sorted
            .windows(2)
            .find(|d| d[0] == d[1] && !is_junction[index(d[0])])
        {
            return Err(format!("line {l} repeats non-junction pixel {:?}", d[0]));
        }
        if line.closed {
            if line.start_junction.is_some() || line.end_junction.is_some() {
                return Err(format!("closed line {l} has a terminal junction"));
            }
            if !px[n - 1].is_8_neighbour(px[0]) {
                return Err(format!(
                    "closed line {l} does not close: last pixel does not neighbour the first"
                ));
            }
        } else {
            for (name, jref, p) in [
                ("start", line.start_junction, px[0]),
                ("end", line.end_junction, px[n - 1]),
            ] {
                match jref {
                    Some(j) if junction_at(j) != Some(p) => {
                        return Err(format!(
                            "line {l} {name}_junction {j} is not at its {name} pixel {p:?}"
                        ));
                    }
                    None if is_junction[index(p)] => {
                        return Err(format!(
                            "line {l} {name} pixel {p:?} is a junction but {name}_junction is None"
                        ));
                    }
                    _ => {}
                }
            }
        }
        let mut listed = line.through_junctions.iter().peekable();
        for (i, p) in px.iter().enumerate() {
            let interior = i > 0 && i + 1 < n;
            let expected = is_junction[index(*p)] && (interior || line.closed);
            match listed.peek() {
                Some(&&(ti, tj)) if ti == i => {
                    if !expected || junction_at(tj) != Some(*p) {
                        return Err(format!(
                            "line {l} through_junctions entry ({ti}, {tj}) is wrong"
                        ));
                    }
                    listed.next();
                }
                _ if expected => {
                    return Err(format!(
                        "line {l} passes junction pixel {p:?} at {i} without listing it"
                    ));
                }
                _ => {}
            }
        }
        if let Some(t) = listed.next() {
            return Err(format!(
                "line {l} through_junctions entry {t:?} is out of order or range"
            ));
        }
        let poly = &line.polyline;
        let (Some(first), Some(last)) = (poly.first(), poly.last()) else {
            return Err(format!("line {l} has an empty polyline"));
        };
        if *first != px[0].center() {
            return Err(format!(
                "line {l} polyline does not start at its first pixel"
            ));
        }
        if !line.closed && *last != px[n - 1].center() {
            return Err(format!("line {l} polyline does not end at its last pixel"));
        }
        if line.closed && poly.len() > 1 && first == last {
            return Err(format!("closed line {l} polyline repeats its first point"));
        }
        for (k, q) in poly.iter().enumerate() {
            let p = q.to_pixel();
            if p.center() != *q || sorted.binary_search_by_key(&key(p), |s| key(*s)).is_err() {
                return Err(format!(
                    "line {l} polyline point {k} {q:?} is not a pixel centre of the line"
                ));
            }
        }
        for &(ti, _) in &line.through_junctions {
            let c: Point = px[ti].center();
            if !poly.contains(&c) {
                return Err(format!(
                    "line {l} polyline misses the junction it passes at {ti}"
                ));
            }
        }
    }
    for (i, m) in fs.feature_mask.iter().enumerate() {
        if *m && !covered[i] {
            return Err(format!(
                "feature pixel ({}, {}) is on no line and is not a junction",
                i % w,
                i / w
            ));
        }
    }
    Ok(())
}
