//! `pixtween quality DIR [--frames 7] [--angle 30] [--out report.md]`: the
//! quality report of issues 2 and 3, measured on a folder of sprites.
//!
//! For every PNG in DIR (sorted by name), two motions are tweened with
//! every available method ([`crate::quality::available_methods`]): a rigid
//! turn by `--angle` degrees in `--frames` frames, the three automatic
//! anchors ([`crate::quality::auto_anchors`]: nearest the silhouette's
//! centroid, top and bottom) turned rigidly about the sprite centre on a
//! canvas large enough for any turn; and a nod, the top anchor swung
//! sideways by the same angle about the centre anchor, the others fixed;
//! and the two scale motions of issue 17 with `"deformation": "stretch"`
//! ([`crate::quality::scale_input`]): a grow to 1.5× and a squash to 1.3×
//! wide and 0.7× high, both about the bottom centre (the feet), whose
//! tables add the 2×2 outline blocks ([`crate::quality::outline_blocks`]:
//! those not inside a dark area of the source, as the frame's line-free
//! fill through its inverse map grows it; and, for reference, every 2×2
//! dark block beyond the source's) and the last frame's size error
//! ([`crate::quality::size_error`]).
//! Under each motion's summary a line gives, for method `optimized`, how
//! many frames' lines fail the optimizer's structure check
//! ([`crate::quality::invariant_failures`]).
//! Each tween is counted with [`crate::quality::count_sequence`] (outline =
//! the source's feature colours under its automatic threshold), and the
//! result is printed as Markdown tables: a summary per method over all
//! sprites, then one row per sprite. While it runs, a progress bar on
//! stderr names each tween when stderr is a terminal
//! ([`super::progress`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::cli::progress::Bar;
use crate::error::{Error, Result};
use crate::fill::fill_without_lines;
use crate::lines::FeatureSource;
use crate::pipeline::{Method, TweenInput, tween};
use crate::protocol::Limits;
use crate::quality::{
    Outline, SequenceCounts, available_methods, count_sequence, invariant_failures, nod_input,
    outline_blocks, scale_input, size_error, turn_input,
};
use crate::raster::io::{read_png, write_bytes_atomic};
use crate::raster::warp::{Canvas, inverse_map};
use crate::raster::{Sprite, is_opaque};

#[derive(Debug, clap::Args)]
pub struct QualityArgs {
    /// Folder of sprites (every `*.png` in it).
    pub dir: PathBuf,
    /// Frames of each motion, rest pose included.
    #[arg(long, default_value_t = 7)]
    pub frames: u32,
    /// Angle of the turn and of the nod, in degrees.
    #[arg(long, default_value_t = 30.0)]
    pub angle: f64,
    /// Also write the report to this Markdown file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also measure the coloured-line versions of every sprite (issue 16:
    /// sel-out recolourings and unseen variants; see `pixtween::quality::selout`).
    #[arg(long)]
    pub selout: bool,
    /// With `--selout`: write every measured version's source PNG here.
    #[arg(long, requires = "selout")]
    pub selout_png: Option<PathBuf>,
}

/// The two motions of the report.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Motion {
    Turn,
    Nod,
    /// Grow 1.5× about the feet (stretch).
    Grow,
    /// Squash 1.3× wide and 0.7× high about the feet (stretch).
    Squash,
}

impl Motion {
    fn title(self) -> &'static str {
        match self {
            Motion::Turn => "Rigid turn",
            Motion::Nod => "Nod (top anchor swung sideways, the others fixed)",
            Motion::Grow => "Grow 1.5× about the bottom centre (deformation stretch)",
            Motion::Squash => {
                "Squash 1.3× wide, 0.7× high about the bottom centre (deformation stretch)"
            }
        }
    }

    /// The scale of a scale motion, `None` for the turn and the nod.
    pub fn scale(self) -> Option<(f64, f64)> {
        match self {
            Motion::Turn | Motion::Nod => None,
            Motion::Grow => Some((1.5, 1.5)),
            Motion::Squash => Some((1.3, 0.7)),
        }
    }

    /// Every motion of the report, in order.
    pub const ALL: [Motion; 4] = [Motion::Turn, Motion::Nod, Motion::Grow, Motion::Squash];

    fn input(self, sprite: &Sprite, angle: f64, frames: u32, method: Method) -> TweenInput {
        match self {
            Motion::Turn => turn_input(sprite, angle, frames, method),
            Motion::Nod => nod_input(sprite, angle, frames, method),
            Motion::Grow | Motion::Squash => {
                let (sx, sy) = self.scale().unwrap_or((1.0, 1.0));
                scale_input(sprite, sx, sy, frames, method)
            }
        }
    }
}

/// The counts of one sprite: per method, the counts or the error message.
#[derive(Clone, Debug)]
pub struct SpriteResult {
    pub name: String,
    pub threshold: Option<u8>,
    pub per_method: Vec<(Method, std::result::Result<SequenceCounts, String>)>,
}

/// Measures one sprite in one motion with every method in `methods`.
pub fn measure_sprite(
    name: &str,
    sprite: &Sprite,
    motion: Motion,
    angle_deg: f64,
    frames: u32,
    methods: &[Method],
) -> Result<SpriteResult> {
    let all = Batch {
        bar: &Bar::hidden(),
        done: 0,
        total: methods.len(),
    };
    measure_sprite_with(name, sprite, (motion, angle_deg, frames), methods, all)
}

/// Where a run of many tweens is, for the progress bar: tweens `done`
/// before this sprite, of `total`.
#[derive(Clone, Copy)]
struct Batch<'a> {
    bar: &'a Bar,
    done: usize,
    total: usize,
}

/// [`measure_sprite`], each tween shown on `batch.bar`.
fn measure_sprite_with(
    name: &str,
    sprite: &Sprite,
    (motion, angle_deg, frames): (Motion, f64, u32),
    methods: &[Method],
    batch: Batch<'_>,
) -> Result<SpriteResult> {
    let outline = Outline::of_source(sprite, &FeatureSource::Auto)?;
    let per_method = methods
        .iter()
        .enumerate()
        .map(|(k, &m)| {
            let input = motion.input(sprite, angle_deg.to_radians(), frames, m);
            let what = format!("{name} {m}");
            batch.bar.tween(batch.done + k + 1, batch.total, &what);
            let counted = tween(&input, &|r| batch.bar.report(r)).and_then(|t| {
                let imgs: Vec<Sprite> = t.frames.iter().map(|f| f.image.clone()).collect();
                let mut c = count_sequence(sprite, &imgs, &outline)?;
                if m == Method::Optimized {
                    c.invariant_failures = invariant_failures(&t);
                }
                if let (Some((sx, sy)), Some(last)) = (motion.scale(), imgs.last()) {
                    c.size_error = size_error(sprite, last, sx, sy);
                    c.outline_blocks = Some(scaled_outline_blocks(sprite, &input, &t, &outline)?);
                }
                Ok(c)
            });
            (m, counted.map_err(|e| e.to_string()))
        })
        .collect();
    Ok(SpriteResult {
        name: name.to_string(),
        threshold: outline.threshold,
        per_method,
    })
}

/// Per frame of a scale motion's tween `t`: [`outline_blocks`] beyond the
/// source's own (the source measured against its own line-free fill).
pub fn scaled_outline_blocks(
    sprite: &Sprite,
    input: &TweenInput,
    t: &crate::pipeline::Tween,
    outline: &Outline,
) -> Result<Vec<usize>> {
    let dark = |px| outline.is_dark(px);
    let features = &t.features;
    let identity: Vec<_> = sprite.positions().map(|p| Some(p.center())).collect();
    let rest = Canvas::of_source(sprite.width(), sprite.height());
    let own = outline_blocks(
        sprite,
        &fill_without_lines(sprite, features, &identity, &rest),
        dark,
    );
    Ok((t.frames.iter().zip(&t.shapes))
        .map(|(f, shape)| {
            let map = inverse_map(&t.mesh, shape, &input.canvas);
            let areas = fill_without_lines(sprite, features, &map, &input.canvas);
            outline_blocks(&f.image, &areas, dark).saturating_sub(own)
        })
        .collect())
}

fn cell(c: &SequenceCounts) -> String {
    let scale = match c.size_error {
        Some(e) => format!(
            " / +{} blk ({} dark) / {e:.1} px",
            c.worst_outline_blocks(),
            c.worst_extra_blocks()
        ),
        None => String::new(),
    };
    format!(
        "{} ({}) / {} / {} / {} / {:.2}{scale}{}",
        c.broken(),
        c.worst_broken(),
        c.total_l_corners(),
        c.total_jaggies(),
        c.flicker,
        c.shimmer_per_frame(),
        if c.palette_ok { "" } else { " **palette!**" }
    )
}

/// The Markdown tables of one motion: a summary per method, then a row per
/// sprite.
pub fn motion_tables(motion: Motion, methods: &[Method], results: &[SpriteResult]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## {}\n", motion.title());
    let scaled = motion.scale().is_some();
    let _ = writeln!(
        s,
        "| method | sprites with a broken outline | broken Σ | worst frame | L corners Σ | jaggies Σ | flicker Σ | palette ok | errors | flicker / in-between (mean) | flicker / in-between / 100 px (mean) | shimmer / in-between / 100 px (mean) |{}",
        if scaled {
            " sprites with 2×2 outline blocks | 2×2 outline blocks, worst frame Σ | 2×2 dark blocks beyond the source's, worst frame Σ | size error max (px) | sprites over 1.5 px |"
        } else {
            ""
        }
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|{}",
        if scaled { "---|---|---|---|---|" } else { "" }
    );
    for (k, m) in methods.iter().enumerate() {
        let (mut sprites_broken, mut broken, mut worst, mut l, mut j, mut f) = (0, 0, 0, 0, 0, 0);
        let (mut ok, mut n, mut errors) = (0, 0u32, 0);
        let (mut blocky, mut blocks, mut size_max, mut size_over) = (0, 0, 0.0f64, 0);
        let mut dark_blocks = 0;
        let (mut flicker_per, mut flicker_rate, mut shimmer_rate) = (0.0, 0.0, 0.0);
        for r in results {
            match r.per_method.get(k).map(|(_, c)| c) {
                Some(Ok(c)) => {
                    n += 1;
                    sprites_broken += usize::from(c.broken() > 0);
                    broken += c.broken();
                    worst = worst.max(c.worst_broken());
                    l += c.total_l_corners();
                    j += c.total_jaggies();
                    f += c.flicker;
                    flicker_per += c.flicker_per_frame();
                    flicker_rate += c.flicker_rate();
                    shimmer_rate += c.shimmer_per_frame();
                    ok += usize::from(c.palette_ok);
                    blocky += usize::from(c.worst_outline_blocks() > 0);
                    blocks += c.worst_outline_blocks();
                    dark_blocks += c.worst_extra_blocks();
                    if let Some(e) = c.size_error {
                        size_max = size_max.max(e);
                        size_over += usize::from(e > 1.5);
                    }
                }
                _ => errors += 1,
            }
        }
        let extra = if scaled {
            format!(
                " {blocky} of {n} | {blocks} | {dark_blocks} | {size_max:.1} | {size_over} of {n} |"
            )
        } else {
            String::new()
        };
        let mean = |x: f64| if n == 0 { 0.0 } else { x / f64::from(n) };
        let (fp, fr, sr) = (mean(flicker_per), mean(flicker_rate), mean(shimmer_rate));
        let _ = writeln!(
            s,
            "| {m} | {sprites_broken} of {n} | {broken} | {worst} | {l} | {j} | {f} | {ok} of {n} | {errors} | {fp:.2} | {fr:.2} | {sr:.2} |{extra}"
        );
    }
    if let Some(k) = methods.iter().position(|m| *m == Method::Optimized) {
        let (mut failing, mut frames, mut sprites) = (0, 0, 0);
        for r in results {
            if let Some(Ok(c)) = r.per_method.get(k).map(|(_, c)| c)
                && let Some(f) = c.invariant_failures
            {
                failing += f;
                frames += c.frames;
                sprites += usize::from(f > 0);
            }
        }
        let _ = writeln!(
            s,
            "\nLine invariants, method optimized: {failing} of {frames} frames fail `optimize::check_invariants` (lines connected, at their junctions, one pixel wide), on {sprites} sprites."
        );
    }
    let _ = writeln!(
        s,
        "\nPer sprite: broken Σ (worst frame) / L corners Σ / jaggies Σ / flicker Σ / shimmer per in-between frame per 100 opaque source pixels{}; the source's own L corners and jaggies per frame in brackets after the name.\n",
        if scaled {
            " / 2×2 outline blocks in the worst frame (2×2 outline blocks are 2×2 blocks of outline-coloured pixels not inside a dark area of the source, i.e. not all four dark in the frame's line-free fill, beyond the source's own; in brackets the old count, every 2×2 dark block beyond the source's) / size error of the last frame"
        } else {
            ""
        }
    );
    let header: Vec<&str> = methods.iter().map(|m| m.as_str()).collect();
    let _ = writeln!(s, "| sprite | {} |", header.join(" | "));
    let _ = writeln!(s, "|---|{}", "---|".repeat(methods.len()));
    for r in results {
        let src = r
            .per_method
            .iter()
            .find_map(|(_, c)| c.as_ref().ok())
            .map_or(String::new(), |c| {
                format!(" ({} L, {} J)", c.source_l_corners, c.source_jaggies)
            });
        let cells: Vec<String> = r
            .per_method
            .iter()
            .map(|(_, c)| match c {
                Ok(c) => cell(c),
                Err(e) => format!("error: {}", e.replace('|', "/")),
            })
            .collect();
        let _ = writeln!(s, "| {}{src} | {} |", r.name, cells.join(" | "));
    }
    s
}

/// The PNG files of `dir`, sorted by name.
pub fn sprite_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
        .collect();
    files.sort();
    Ok(files)
}

/// The whole report for the sprites of `dir`.
pub fn report(dir: &Path, frames: u32, angle_deg: f64) -> Result<String> {
    report_with(dir, frames, angle_deg, &Bar::hidden())
}

/// [`report`], each tween shown on `bar`.
pub fn report_with(dir: &Path, frames: u32, angle_deg: f64, bar: &Bar) -> Result<String> {
    let (methods, skipped) = available_methods();
    let files = sprite_files(dir)?;
    let limits = Limits::default();
    let mut s = String::new();
    let _ = writeln!(s, "# pixtween quality report\n");
    let _ = writeln!(
        s,
        "{} sprites from `{}`; {angle_deg}° in {frames} frames (rest pose at frame 0, linear). Anchors: the opaque pixels nearest the silhouette's centroid, top and bottom. Outline = the source's feature colours (automatic threshold). Counted over all frames: broken = outline components beyond the source's; L corners = staircase corner pixels; jaggies = non-monotonic span triplets of the lines extracted from each frame (eq. 4); flicker = outline pixels that differ from both neighbouring frames while those agree; shimmer = pixels of any colour (RGBA value) that do so, per in-between frame per 100 opaque pixels of the source. The per-in-between means are taken per sprite, then averaged over the sprites.",
        files.len(),
        dir.display()
    );
    let methods_line: Vec<&str> = methods.iter().map(|m| m.as_str()).collect();
    let _ = write!(s, "\nMethods: {}", methods_line.join(", "));
    if !skipped.is_empty() {
        let names: Vec<&str> = skipped.iter().map(|m| m.as_str()).collect();
        let _ = write!(s, " (not in this build: {})", names.join(", "));
    }
    let _ = writeln!(s, ".\n");
    let mut sprites: Vec<(String, Sprite)> = Vec::new();
    for f in &files {
        let name = f
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        match read_png(f, &limits) {
            Ok(sp) if sp.pixels().iter().any(|c| is_opaque(*c)) => sprites.push((name, sp)),
            Ok(_) => {
                let _ = writeln!(s, "- skipped `{name}`: fully transparent");
            }
            Err(e) => {
                let _ = writeln!(s, "- skipped `{name}`: {e}");
            }
        }
    }
    let motions = Motion::ALL;
    let total = motions.len() * sprites.len() * methods.len();
    let mut done = 0;
    for motion in motions {
        let mut results = Vec::new();
        for (name, sp) in &sprites {
            let batch = Batch { bar, done, total };
            results.push(measure_sprite_with(
                name,
                sp,
                (motion, angle_deg, frames),
                &methods,
                batch,
            )?);
            done += methods.len();
        }
        s.push('\n');
        s.push_str(&motion_tables(motion, &methods, &results));
    }
    Ok(s)
}

pub fn run(args: &QualityArgs) -> Result<i32> {
    if args.frames < 2 {
        return Err(Error::request(
            Path::new("--frames"),
            None,
            "a motion needs at least 2 frames",
        ));
    }
    let bar = Bar::stderr();
    let mut text = report_with(&args.dir, args.frames, args.angle, &bar)?;
    if args.selout {
        let sprites = super::selout::load(&args.dir)?;
        let (methods, _) = available_methods();
        let png = args.selout_png.as_deref();
        text.push_str(&super::selout::report(
            &sprites,
            &methods,
            (args.frames, args.angle),
            png,
            &bar,
        )?);
    }
    drop(bar);
    out!("{text}");
    if let Some(out) = &args.out {
        write_bytes_atomic(out, text.as_bytes())?;
    }
    Ok(0)
}
