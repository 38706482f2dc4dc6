//! `pixtween quality DIR --selout`: the coloured-line scenarios of issue 16,
//! appended to the quality report.
//!
//! Each sprite of DIR is measured in four versions, each with line colours
//! known without the feature detector under test
//! ([`crate::quality::selout`]):
//!
//! 1. **black outline**: the sprite as drawn; line pixels = the colours at or
//!    below its dark-cluster threshold ([`crate::lines::extract::auto_threshold`]);
//! 2. **sel-out**: every such pixel recoloured to a darker shade (×0.45) of
//!    the colour it borders most ([`crate::quality::selout::selout`]); line
//!    pixels = exactly the shades given;
//! 3. **sel-out, unseen**: the sprite mirrored, its channels rotated
//!    (R, G, B → G, B, R) and sel-out with a lighter shade (×0.6): art in other
//!    hues and shapes than the detector was tuned on;
//! 4. **as drawn, all dark colours**: only for sprites whose palette has
//!    dark colours that are not in the dark cluster (such as the dark-blue
//!    inner lines of `cr_elephant.png`): line pixels = every colour with
//!    `max(R, G, B) <=` [`INNER_MAX`].
//!
//! Each version is tweened with every method in the turn and the nod of the
//! report, and counted with [`crate::quality::count_sequence`] (broken =
//! extra 8-connected components of the line pixels against the source's, L
//! corners of the line pixels) and
//! [`crate::quality::selout::details_lost_per_frame`] (small details of the
//! version's source, line colours excluded).

use std::fmt::Write as _;
use std::path::Path;

use crate::cli::progress::Bar;
use crate::error::Result;
use crate::lines::extract::{auto_threshold, darkness};
use crate::pipeline::{Method, tween};
use crate::quality::selout::{
    Shade, channels_rotated, details_lost_per_frame, mirrored, selout, small_details,
};
use crate::quality::{Outline, count_sequence, nod_input, turn_input};
use crate::raster::io::write_png_atomic;
use crate::raster::{Rgba, Sprite};

/// Version 4 (module doc): colours this dark are lines.
pub const INNER_MAX: u8 = 64;

/// One version of one sprite to measure.
struct Case {
    sprite: Sprite,
    outline: Outline,
}

fn dark_outline(sp: &Sprite) -> Option<Outline> {
    auto_threshold(sp).map(|t| Outline {
        threshold: Some(t),
        colours: Vec::new(),
    })
}

/// The versions of one sprite, in the order of the module doc (`None` where
/// a version does not apply).
fn cases(sp: &Sprite) -> [Option<Case>; 4] {
    let Some(black) = dark_outline(sp) else {
        return [None, None, None, None];
    };
    let sel = selout(sp, |c| black.is_dark(c), Shade::default());
    let turned = channels_rotated(&mirrored(sp));
    let unseen = dark_outline(&turned)
        .map(|o| selout(&turned, |c| o.is_dark(c), Shade { factor: 0.6 }))
        .map(|r| Case {
            outline: r.outline(),
            sprite: r.sprite,
        });
    let inner: Vec<Rgba> = sp
        .palette()
        .into_iter()
        .filter(|c| darkness(*c) <= INNER_MAX)
        .collect();
    let drawn = (inner.iter().any(|c| !black.is_dark(*c))).then(|| Case {
        sprite: sp.clone(),
        outline: Outline {
            threshold: None,
            colours: inner,
        },
    });
    [
        Some(Case {
            sprite: sp.clone(),
            outline: black,
        }),
        Some(Case {
            outline: sel.outline(),
            sprite: sel.sprite,
        }),
        unseen,
        drawn,
    ]
}

const TITLES: [&str; 4] = [
    "black outline (as drawn)",
    "sel-out (×0.45)",
    "sel-out unseen (mirrored, channels rotated, ×0.6)",
    "as drawn, every colour up to max channel 64 is line",
];

/// Per method: sprites broken, broken Σ, worst frame, L Σ, details lost Σ,
/// frames, palette ok, sprites, errors.
#[derive(Clone, Copy, Default)]
struct Sum {
    sprites_broken: usize,
    broken: usize,
    worst: usize,
    l: usize,
    lost: f64,
    frames: usize,
    palette_ok: usize,
    n: usize,
    errors: usize,
}

/// The sel-out section of the report for `sprites` (name, sprite); when
/// `png_dir` is given, every version's source is written there.
pub fn report(
    sprites: &[(String, Sprite)],
    methods: &[Method],
    (frames, angle_deg): (u32, f64),
    png_dir: Option<&Path>,
    bar: &Bar,
) -> Result<String> {
    let all: Vec<(String, [Option<Case>; 4])> = sprites
        .iter()
        .map(|(n, sp)| (n.clone(), cases(sp)))
        .collect();
    if let Some(dir) = png_dir {
        std::fs::create_dir_all(dir).map_err(|e| crate::error::Error::io(dir, e))?;
        for (name, cs) in &all {
            for (k, c) in cs.iter().enumerate() {
                if let Some(c) = c {
                    let stem = name.trim_end_matches(".png");
                    write_png_atomic(&dir.join(format!("{stem}.v{}.png", k + 1)), &c.sprite)?;
                }
            }
        }
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n# Coloured lines (issue 16)\n\nLine pixels known from the recolouring, not from the detector (see `src/cli/selout.rs`). Broken = extra 8-connected components of the line pixels against the source, L = L corners of the line pixels, details lost = small details (colour used by at most 12 source pixels, line colours excluded) with fewer than half their pixels left, per frame (mean over all frames of all sprites).\n"
    );
    let total = all
        .iter()
        .map(|(_, cs)| cs.iter().flatten().count())
        .sum::<usize>()
        * methods.len()
        * 2;
    let mut done = 0;
    for (motion, title) in [(0, "Rigid turn"), (1, "Nod")] {
        let _ = writeln!(s, "\n## {title}, {angle_deg}° in {frames} frames\n");
        for (k, version) in TITLES.iter().enumerate() {
            let mut sums = vec![Sum::default(); methods.len()];
            let mut rows = Vec::new();
            for (name, cs) in &all {
                let Some(case) = &cs[k] else { continue };
                let details = small_details(&case.sprite, |c| case.outline.is_dark(c));
                let mut cells = Vec::new();
                for (mi, &m) in methods.iter().enumerate() {
                    done += 1;
                    bar.tween(done, total, &format!("{name} v{} {m}", k + 1));
                    let input = if motion == 0 {
                        turn_input(&case.sprite, angle_deg.to_radians(), frames, m)
                    } else {
                        nod_input(&case.sprite, angle_deg.to_radians(), frames, m)
                    };
                    let sum = &mut sums[mi];
                    let counted = tween(&input, &|r| bar.report(r)).and_then(|t| {
                        let imgs: Vec<Sprite> = t.frames.into_iter().map(|f| f.image).collect();
                        let c = count_sequence(&case.sprite, &imgs, &case.outline)?;
                        Ok((c, details_lost_per_frame(&details, &imgs), imgs.len()))
                    });
                    match counted {
                        Ok((c, lost, nf)) => {
                            sum.n += 1;
                            sum.sprites_broken += usize::from(c.broken() > 0);
                            sum.broken += c.broken();
                            sum.worst = sum.worst.max(c.worst_broken());
                            sum.l += c.total_l_corners();
                            sum.lost += lost * nf as f64;
                            sum.frames += nf;
                            sum.palette_ok += usize::from(c.palette_ok);
                            cells.push(format!(
                                "{} ({}) / {} / {:.2}{}",
                                c.broken(),
                                c.worst_broken(),
                                c.total_l_corners(),
                                lost,
                                if c.palette_ok { "" } else { " **palette!**" }
                            ));
                        }
                        Err(e) => {
                            sum.errors += 1;
                            cells.push(format!("error: {}", e.to_string().replace('|', "/")));
                        }
                    }
                }
                rows.push(format!(
                    "| {name} ({} line colours, {} details) | {} |",
                    case.outline.colours.len(),
                    details.len(),
                    cells.join(" | ")
                ));
            }
            if rows.is_empty() {
                continue;
            }
            let _ = writeln!(s, "### {version}\n");
            let _ = writeln!(
                s,
                "| method | sprites with a broken line | broken Σ | broken per frame | worst frame | L corners Σ | details lost per frame | palette ok | errors |\n|---|---|---|---|---|---|---|---|---|"
            );
            for (m, u) in methods.iter().zip(&sums) {
                let per = |v: f64| {
                    if u.frames > 0 {
                        v / u.frames as f64
                    } else {
                        0.0
                    }
                };
                let _ = writeln!(
                    s,
                    "| {m} | {} of {} | {} | {:.2} | {} | {} | {:.2} | {} of {} | {} |",
                    u.sprites_broken,
                    u.n,
                    u.broken,
                    per(u.broken as f64),
                    u.worst,
                    u.l,
                    per(u.lost),
                    u.palette_ok,
                    u.n,
                    u.errors
                );
            }
            let header: Vec<&str> = methods.iter().map(|m| m.as_str()).collect();
            let _ = writeln!(
                s,
                "\nPer sprite: broken Σ (worst frame) / L corners Σ / details lost per frame.\n\n| sprite | {} |\n|---|{}",
                header.join(" | "),
                "---|".repeat(methods.len())
            );
            for r in rows {
                let _ = writeln!(s, "{r}");
            }
            s.push('\n');
        }
    }
    Ok(s)
}

/// The non-transparent sprites of `dir` that load, sorted by name (the
/// others are skipped here; the main report lists them).
pub fn load(dir: &Path) -> Result<Vec<(String, Sprite)>> {
    let limits = crate::protocol::Limits::default();
    let mut out = Vec::new();
    for f in super::quality::sprite_files(dir)? {
        let name = f
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        if let Ok(sp) = crate::raster::io::read_png(&f, &limits)
            && sp.opaque_count() > 0
        {
            out.push((name, sp));
        }
    }
    Ok(out)
}
