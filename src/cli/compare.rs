//! `pixtween compare REQUEST.json --out sheet.png [--ablation]`: the same
//! tween by every method, side by side (issue 3, item 6; the paper's
//! Figure 15 comparison and Figure 16 ablation).
//!
//! One row per method (nearest, rotsprite, cleanedge, bresenham,
//! downsample, optimized; a method this build lacks is skipped and said so), one column
//! per frame, every frame scaled up by an integer factor over a light
//! checkerboard (so transparency shows), and under each row a line of text
//! with the line-artefact counts of [`crate::quality`]: extra outline
//! components over the source summed over the frames (broken outlines) and
//! the worst frame, staircase L corners, jaggies, flicker and whole-sprite
//! shimmer (per in-between frame per 100 opaque source pixels), and whether
//! the palette stayed the source's. Frames the request locks (issue 7:
//! fixed by hand, written as given) are run as locked by every method and
//! drawn with an orange frame around their cell, explained by a legend
//! line under the title. The text is drawn with a hand-made 5×7
//! bitmap font ([`FONT`]); no font files or crates are involved.
//!
//! A **layered** request (`layers`, issue 8) is compared too: each row is
//! the layered tween by that method ([`tween_layers`]: one mesh and motion
//! for every layer, with the request's layer locks) and shows the layers'
//! **composite**, the counts taken against the composite source with the
//! `lines` layer (if any) as the feature pixels; the title says so and
//! names the layers.
//!
//! While the rows run, a progress bar on stderr names each row's tween
//! when stderr is a terminal ([`super::progress`]).

use std::path::{Path, PathBuf};

use crate::cli::progress::Bar;
use crate::error::{Error, Result};
use crate::geom::Pixel;
use crate::pipeline::layers::{Layer, LayerLock, LayeredInput, load_layered, tween_layers};
use crate::pipeline::{
    IMPLEMENTED_METHODS, LockedFrame, Method, ProgressReport, TweenInput, load_locked, load_parsed,
    tween_locked,
};
use crate::protocol::Limits;
use crate::quality::{Outline, SequenceCounts, available_methods, count_sequence};
use crate::raster::io::write_png_atomic;
use crate::raster::{Rgba, Sprite, is_opaque};

#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// The `pixtween/1` request file (its `method` is ignored: every
    /// method is run).
    pub request: PathBuf,
    /// Where to write the sheet (PNG, replaced atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Add the paper's Figure 16 rows: `optimized` with shape terms only,
    /// without the temporal term, and in full.
    #[arg(long)]
    pub ablation: bool,
    /// Scale of the frames (default: so that a frame is about 192 px).
    #[arg(long)]
    pub scale: Option<u32>,
}

/// Glyph width and height of [`FONT`], in font pixels.
pub const GLYPH_W: u32 = 5;
pub const GLYPH_H: u32 = 7;

/// A 5×7 bitmap font: each glyph is seven rows of five cells, `#` on.
/// Lower-case letters are drawn as capitals; anything else as `?`.
#[rustfmt::skip]
pub const FONT: &[(char, [&str; 7])] = &[
    ('A', [
        ".###.",
        "#...#",
        "#...#",
        "#####",
        "#...#",
        "#...#",
        "#...#",
    ]),
    ('B', [
        "####.",
        "#...#",
        "#...#",
        "####.",
        "#...#",
        "#...#",
        "####.",
    ]),
    ('C', [
        ".###.",
        "#...#",
        "#....",
        "#....",
        "#....",
        "#...#",
        ".###.",
    ]),
    ('D', [
        "####.",
        "#...#",
        "#...#",
        "#...#",
        "#...#",
        "#...#",
        "####.",
    ]),
    ('E', [
        "#####",
        "#....",
        "#....",
        "####.",
        "#....",
        "#....",
        "#####",
    ]),
    ('F', [
        "#####",
        "#....",
        "#....",
        "####.",
        "#....",
        "#....",
        "#....",
    ]),
    ('G', [
        ".###.",
        "#...#",
        "#....",
        "#.###",
        "#...#",
        "#...#",
        ".####",
    ]),
    ('H', [
        "#...#",
        "#...#",
        "#...#",
        "#####",
        "#...#",
        "#...#",
        "#...#",
    ]),
    ('I', [
        ".###.",
        "..#..",
        "..#..",
        "..#..",
        "..#..",
        "..#..",
        ".###.",
    ]),
    ('J', [
        "..###",
        "...#.",
        "...#.",
        "...#.",
        "...#.",
        "#..#.",
        ".##..",
    ]),
    ('K', [
        "#...#",
        "#..#.",
        "#.#..",
        "##...",
        "#.#..",
        "#..#.",
        "#...#",
    ]),
    ('L', [
        "#....",
        "#....",
        "#....",
        "#....",
        "#....",
        "#....",
        "#####",
    ]),
    ('M', [
        "#...#",
        "##.##",
        "#.#.#",
        "#.#.#",
        "#...#",
        "#...#",
        "#...#",
    ]),
    ('N', [
        "#...#",
        "#...#",
        "##..#",
        "#.#.#",
        "#..##",
        "#...#",
        "#...#",
    ]),
    ('O', [
        ".###.",
        "#...#",
        "#...#",
        "#...#",
        "#...#",
        "#...#",
        ".###.",
    ]),
    ('P', [
        "####.",
        "#...#",
        "#...#",
        "####.",
        "#....",
        "#....",
        "#....",
    ]),
    ('Q', [
        ".###.",
        "#...#",
        "#...#",
        "#...#",
        "#.#.#",
        "#..#.",
        ".##.#",
    ]),
    ('R', [
        "####.",
        "#...#",
        "#...#",
        "####.",
        "#.#..",
        "#..#.",
        "#...#",
    ]),
    ('S', [
        ".####",
        "#....",
        "#....",
        ".###.",
        "....#",
        "....#",
        "####.",
    ]),
    ('T', [
        "#####",
        "..#..",
        "..#..",
        "..#..",
        "..#..",
        "..#..",
        "..#..",
    ]),
    ('U', [
        "#...#",
        "#...#",
        "#...#",
        "#...#",
        "#...#",
        "#...#",
        ".###.",
    ]),
    ('V', [
        "#...#",
        "#...#",
        "#...#",
        "#...#",
        "#...#",
        ".#.#.",
        "..#..",
    ]),
    ('W', [
        "#...#",
        "#...#",
        "#...#",
        "#.#.#",
        "#.#.#",
        "#.#.#",
        ".#.#.",
    ]),
    ('X', [
        "#...#",
        "#...#",
        ".#.#.",
        "..#..",
        ".#.#.",
        "#...#",
        "#...#",
    ]),
    ('Y', [
        "#...#",
        "#...#",
        ".#.#.",
        "..#..",
        "..#..",
        "..#..",
        "..#..",
    ]),
    ('Z', [
        "#####",
        "....#",
        "...#.",
        "..#..",
        ".#...",
        "#....",
        "#####",
    ]),
    ('0', [
        ".###.",
        "#...#",
        "#..##",
        "#.#.#",
        "##..#",
        "#...#",
        ".###.",
    ]),
    ('1', [
        "..#..",
        ".##..",
        "..#..",
        "..#..",
        "..#..",
        "..#..",
        ".###.",
    ]),
    ('2', [
        ".###.",
        "#...#",
        "....#",
        "...#.",
        "..#..",
        ".#...",
        "#####",
    ]),
    ('3', [
        "#####",
        "...#.",
        "..#..",
        "...#.",
        "....#",
        "#...#",
        ".###.",
    ]),
    ('4', [
        "...#.",
        "..##.",
        ".#.#.",
        "#..#.",
        "#####",
        "...#.",
        "...#.",
    ]),
    ('5', [
        "#####",
        "#....",
        "####.",
        "....#",
        "....#",
        "#...#",
        ".###.",
    ]),
    ('6', [
        "..##.",
        ".#...",
        "#....",
        "####.",
        "#...#",
        "#...#",
        ".###.",
    ]),
    ('7', [
        "#####",
        "....#",
        "...#.",
        "..#..",
        ".#...",
        ".#...",
        ".#...",
    ]),
    ('8', [
        ".###.",
        "#...#",
        "#...#",
        ".###.",
        "#...#",
        "#...#",
        ".###.",
    ]),
    ('9', [
        ".###.",
        "#...#",
        "#...#",
        ".####",
        "....#",
        "...#.",
        ".##..",
    ]),
    (' ', [
        ".....",
        ".....",
        ".....",
        ".....",
        ".....",
        ".....",
        ".....",
    ]),
    (':', [
        ".....",
        ".##..",
        ".##..",
        ".....",
        ".##..",
        ".##..",
        ".....",
    ]),
    ('-', [
        ".....",
        ".....",
        ".....",
        "#####",
        ".....",
        ".....",
        ".....",
    ]),
    ('.', [
        ".....",
        ".....",
        ".....",
        ".....",
        ".....",
        ".##..",
        ".##..",
    ]),
    (',', [
        ".....",
        ".....",
        ".....",
        ".....",
        ".##..",
        "..#..",
        ".#...",
    ]),
    ('(', [
        "...#.",
        "..#..",
        ".#...",
        ".#...",
        ".#...",
        "..#..",
        "...#.",
    ]),
    (')', [
        ".#...",
        "..#..",
        "...#.",
        "...#.",
        "...#.",
        "..#..",
        ".#...",
    ]),
    ('/', [
        ".....",
        "....#",
        "...#.",
        "..#..",
        ".#...",
        "#....",
        ".....",
    ]),
    ('=', [
        ".....",
        ".....",
        "#####",
        ".....",
        "#####",
        ".....",
        ".....",
    ]),
    ('_', [
        ".....",
        ".....",
        ".....",
        ".....",
        ".....",
        ".....",
        "#####",
    ]),
    ('%', [
        "##...",
        "##..#",
        "...#.",
        "..#..",
        ".#...",
        "#..##",
        "...##",
    ]),
    ('+', [
        ".....",
        "..#..",
        "..#..",
        "#####",
        "..#..",
        "..#..",
        ".....",
    ]),
    ('?', [
        ".###.",
        "#...#",
        "....#",
        "...#.",
        "..#..",
        ".....",
        "..#..",
    ]),
    ('!', [
        "..#..",
        "..#..",
        "..#..",
        "..#..",
        "..#..",
        ".....",
        "..#..",
    ]),
];

fn glyph(c: char) -> &'static [&'static str; 7] {
    let c = c.to_ascii_uppercase();
    FONT.iter()
        .find(|(k, _)| *k == c)
        .or_else(|| FONT.iter().find(|(k, _)| *k == '?'))
        .map(|(_, g)| g)
        .unwrap_or(&FONT[0].1)
}

/// Width in pixels of `text` drawn at `scale` (one font pixel of spacing
/// between glyphs).
pub fn text_width(text: &str, scale: u32) -> u32 {
    let n = text.chars().count() as u32;
    if n == 0 {
        0
    } else {
        (n * (GLYPH_W + 1) - 1) * scale
    }
}

/// Draws `text` with its top-left corner at `(x, y)`, each font pixel a
/// `scale × scale` square of `colour`.
pub fn draw_text(img: &mut Sprite, x: i32, y: i32, text: &str, scale: u32, colour: Rgba) {
    let s = scale as i32;
    for (k, ch) in text.chars().enumerate() {
        let gx = x + k as i32 * (GLYPH_W as i32 + 1) * s;
        for (row, bits) in glyph(ch).iter().enumerate() {
            for (col, b) in bits.chars().enumerate() {
                if b != '#' {
                    continue;
                }
                for dy in 0..s {
                    for dx in 0..s {
                        img.set(
                            Pixel::new(gx + col as i32 * s + dx, y + row as i32 * s + dy),
                            colour,
                        );
                    }
                }
            }
        }
    }
}

/// Geometry of a comparison sheet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Frame size in pixels (the canvas) and how much it is scaled up.
    pub frame_w: u32,
    pub frame_h: u32,
    pub scale: u32,
    /// Number of frames (columns) and rows (methods).
    pub columns: u32,
    pub rows: u32,
    /// Scale of the text.
    pub text_scale: u32,
}

/// Outer margin, gap between frames, and space around a line of text.
pub const MARGIN: u32 = 8;
pub const GAP: u32 = 4;
pub const TEXT_PAD: u32 = 4;

impl Layout {
    /// Height of one line of text with its padding.
    pub fn text_h(&self) -> u32 {
        GLYPH_H * self.text_scale + 2 * TEXT_PAD
    }

    /// Width and height of one scaled frame.
    pub fn cell(&self) -> (u32, u32) {
        (self.frame_w * self.scale, self.frame_h * self.scale)
    }

    /// Height of one row: the frames and the text line under them.
    pub fn row_h(&self) -> u32 {
        self.cell().1 + self.text_h() + GAP
    }

    /// Top-left corner of frame `column` of row `row`. The sheet opens with
    /// one line of text (the title).
    pub fn frame_origin(&self, row: u32, column: u32) -> (u32, u32) {
        let (cw, _) = self.cell();
        (
            MARGIN + column * (cw + GAP),
            MARGIN + self.text_h() + row * self.row_h(),
        )
    }

    /// The sheet size for these rows when the widest text line has
    /// `widest_text` characters.
    pub fn size(&self, widest_text: usize) -> (u32, u32) {
        let (cw, _) = self.cell();
        let frames_w = self.columns * cw + self.columns.saturating_sub(1) * GAP;
        let text_w = text_width(&"x".repeat(widest_text), self.text_scale);
        (
            2 * MARGIN + frames_w.max(text_w),
            2 * MARGIN + self.text_h() + self.rows * self.row_h(),
        )
    }
}

/// The default scale: a frame about 192 pixels on its longer side, between
/// 1 and 8.
pub fn default_scale(frame_w: u32, frame_h: u32) -> u32 {
    (192 / frame_w.max(frame_h).max(1)).clamp(1, 8)
}

/// One row of a sheet: its label, frames and counts.
#[derive(Clone, Debug)]
pub struct Row {
    pub label: String,
    pub frames: Vec<Sprite>,
    pub counts: SequenceCounts,
    /// Per frame: true when the frame is locked (drawn outlined); may be
    /// shorter than `frames` (the rest unlocked).
    pub locked: Vec<bool>,
}

/// The text line under a row.
pub fn row_caption(row: &Row) -> String {
    let c = &row.counts;
    format!(
        "{}: broken {} (worst {})  L {}  jaggies {}  flicker {}  shimmer {:.2}  palette {}",
        row.label,
        c.broken(),
        c.worst_broken(),
        c.total_l_corners(),
        c.total_jaggies(),
        c.flicker,
        c.shimmer_per_frame(),
        if c.palette_ok { "ok" } else { "NEW COLOURS" }
    )
}

const INK: Rgba = [0x20, 0x20, 0x28, 255];
/// The frame drawn around a locked frame's cell.
pub const LOCKED_COLOUR: Rgba = [0xff, 0x80, 0x00, 255];
/// Width of that frame, in sheet pixels (inside the gap between cells).
pub const LOCKED_BORDER: u32 = 2;
const PAPER: Rgba = [0xff, 0xff, 0xff, 255];
const CHECK_A: Rgba = [0xec, 0xec, 0xf0, 255];
const CHECK_B: Rgba = [0xd8, 0xd8, 0xe0, 255];

/// Draws the sheet: a title line, then per row the frames side by side and
/// the caption under them.
pub fn render_sheet(title: &str, rows: &[Row], scale: u32) -> Sprite {
    let (fw, fh) = rows
        .first()
        .and_then(|r| r.frames.first())
        .map_or((1, 1), |f| (f.width(), f.height()));
    let layout = Layout {
        frame_w: fw,
        frame_h: fh,
        scale: scale.max(1),
        columns: rows.iter().map(|r| r.frames.len()).max().unwrap_or(0) as u32,
        rows: rows.len() as u32,
        text_scale: 2,
    };
    let captions: Vec<String> = rows.iter().map(row_caption).collect();
    let widest = captions
        .iter()
        .map(|c| c.chars().count())
        .chain(std::iter::once(title.chars().count()))
        .max()
        .unwrap_or(0);
    let (w, h) = layout.size(widest);
    let mut img = Sprite::from_pixels(w, h, vec![PAPER; (w * h) as usize])
        .unwrap_or_else(|| Sprite::new(w, h));
    draw_text(
        &mut img,
        MARGIN as i32,
        (MARGIN + TEXT_PAD) as i32,
        title,
        layout.text_scale,
        INK,
    );
    let (cw, ch) = layout.cell();
    let check = (4 * layout.scale).max(1);
    for (r, (row, caption)) in rows.iter().zip(&captions).enumerate() {
        for (c, frame) in row.frames.iter().enumerate() {
            let (x0, y0) = layout.frame_origin(r as u32, c as u32);
            for y in 0..ch {
                for x in 0..cw {
                    let px = frame.get(Pixel::new(
                        (x / layout.scale) as i32,
                        (y / layout.scale) as i32,
                    ));
                    let colour = if is_opaque(px) {
                        px
                    } else if ((x / check) + (y / check)).is_multiple_of(2) {
                        CHECK_A
                    } else {
                        CHECK_B
                    };
                    img.set(Pixel::new((x0 + x) as i32, (y0 + y) as i32), colour);
                }
            }
        }
        for (c, _) in row.locked.iter().enumerate().filter(|(_, l)| **l) {
            let (x0, y0) = layout.frame_origin(r as u32, c as u32);
            outline_cell(&mut img, (x0, y0), (cw, ch));
        }
        let (x0, y0) = layout.frame_origin(r as u32, 0);
        draw_text(
            &mut img,
            x0 as i32,
            (y0 + ch + TEXT_PAD) as i32,
            caption,
            layout.text_scale,
            INK,
        );
    }
    img
}

/// Draws the [`LOCKED_BORDER`]-wide frame just outside a cell at `origin`
/// of `size`.
fn outline_cell(img: &mut Sprite, origin: (u32, u32), size: (u32, u32)) {
    let b = LOCKED_BORDER as i32;
    let (x0, y0) = (origin.0 as i32, origin.1 as i32);
    let (x1, y1) = (x0 + size.0 as i32, y0 + size.1 as i32);
    for y in y0 - b..y1 + b {
        for x in x0 - b..x1 + b {
            let inside = x >= x0 && x < x1 && y >= y0 && y < y1;
            let p = Pixel::new(x, y);
            if !inside && img.contains(p) {
                img.set(p, LOCKED_COLOUR);
            }
        }
    }
}

/// What the rows of a comparison run besides the base input: one sprite's
/// locked frames, or a layered request's layers and layer locks (the rows
/// then show the composite).
#[derive(Clone, Copy)]
enum Subject<'a> {
    Single(&'a [LockedFrame]),
    Layered {
        layers: &'a [Layer],
        locked: &'a [LayerLock],
    },
}

/// Runs one method on `input` (with `subject`'s locks or layers) and counts
/// its artefacts.
fn row_for(
    input: &TweenInput,
    subject: Subject<'_>,
    (method, label): (Method, &str),
    outline: &Outline,
    shown: Shown<'_>,
) -> Result<Row> {
    let mut inp = input.clone();
    inp.method = method;
    shown.bar.tween(shown.first + 1, shown.total, label);
    let progress = |r: &ProgressReport| shown.bar.report(r);
    let (frames, locked): (Vec<Sprite>, Vec<bool>) = match subject {
        Subject::Single(locks) => {
            let t = tween_locked(&inp, locks, &progress)?;
            t.frames
                .into_iter()
                .map(|f| (f.image, locks.iter().any(|l| l.frame == f.frame)))
                .unzip()
        }
        Subject::Layered { layers, locked } => {
            let layered = LayeredInput {
                layers: layers.to_vec(),
                base: inp.clone(),
                locked: locked.to_vec(),
            };
            let t = tween_layers(&layered, &progress)?;
            t.composite
                .frames
                .into_iter()
                .map(|f| (f.image, locked.iter().any(|l| l.frame == f.frame)))
                .unzip()
        }
    };
    let counts = count_sequence(&inp.source, &frames, outline)?;
    Ok(Row {
        label: label.to_string(),
        frames,
        counts,
        locked,
    })
}

/// The rows of a comparison of `input`: every available method in
/// [`crate::quality::COMPARED_METHODS`] order. Also returns the methods
/// skipped because this build lacks them.
pub fn comparison_rows(input: &TweenInput) -> Result<(Vec<Row>, Vec<Method>)> {
    comparison_rows_locked(input, &[])
}

/// [`comparison_rows`] with locked frames (outlined in the sheet).
pub fn comparison_rows_locked(
    input: &TweenInput,
    locks: &[LockedFrame],
) -> Result<(Vec<Row>, Vec<Method>)> {
    rows_of(input, Subject::Single(locks), Shown::hidden(&Bar::hidden()))
}

/// [`comparison_rows`] of a layered request: every row is the layered
/// tween's composite (layer locks outlined).
pub fn comparison_rows_layered(input: &LayeredInput) -> Result<(Vec<Row>, Vec<Method>)> {
    rows_of(
        &input.base,
        Subject::Layered {
            layers: &input.layers,
            locked: &input.locked,
        },
        Shown::hidden(&Bar::hidden()),
    )
}

/// Where the progress bar is: the next row is number `first + 1` of
/// `total` ([`super::progress`]).
#[derive(Clone, Copy)]
struct Shown<'a> {
    bar: &'a Bar,
    first: usize,
    total: usize,
}

impl<'a> Shown<'a> {
    fn hidden(bar: &'a Bar) -> Shown<'a> {
        Shown {
            bar,
            first: 0,
            total: 0,
        }
    }

    /// The `k`-th row after `first`.
    fn nth(self, k: usize) -> Shown<'a> {
        Shown {
            first: self.first + k,
            ..self
        }
    }
}

fn rows_of(
    input: &TweenInput,
    subject: Subject<'_>,
    shown: Shown<'_>,
) -> Result<(Vec<Row>, Vec<Method>)> {
    let outline = Outline::of_source(&input.source, &input.features)?;
    let (methods, skipped) = available_methods();
    let rows = (methods.iter().enumerate())
        .map(|(k, m)| row_for(input, subject, (*m, m.as_str()), &outline, shown.nth(k)))
        .collect::<Result<Vec<_>>>()?;
    Ok((rows, skipped))
}

/// Why `--ablation` adds no rows in this build, or `None` when it can.
pub fn ablation_unavailable() -> Option<&'static str> {
    if IMPLEMENTED_METHODS.contains(&Method::Optimized) {
        None
    } else {
        Some(
            "--ablation needs the optimizer (method `optimized`), which this build lacks; no ablation rows drawn",
        )
    }
}

/// The paper's Figure 16 settings as extra `optimized` rows: shape only
/// (w_qs = w_qj = w_tc = 0), no temporal term (w_tc = 0), and the full model
/// (the request's own weights).
fn ablation_rows(
    input: &TweenInput,
    subject: Subject<'_>,
    outline: &Outline,
    shown: Shown<'_>,
) -> Result<Vec<Row>> {
    let full = input.weights;
    let shape_only = crate::optimize::Weights {
        qs: 0.0,
        qj: 0.0,
        tc: 0.0,
        ..full
    };
    let no_temporal = crate::optimize::Weights { tc: 0.0, ..full };
    [
        ("optimized: shape only", shape_only),
        ("optimized: no temporal", no_temporal),
        ("optimized: full", full),
    ]
    .into_iter()
    .enumerate()
    .map(|(k, (label, w))| {
        let mut inp = input.clone();
        inp.weights = w;
        row_for(
            &inp,
            subject,
            (Method::Optimized, label),
            outline,
            shown.nth(k),
        )
    })
    .collect()
}

/// Writes the comparison sheet of `request` to `out`; returns the messages
/// printed about skipped methods and rows.
pub fn write_comparison(
    request: &Path,
    out: &Path,
    ablation: bool,
    scale: Option<u32>,
) -> Result<Vec<String>> {
    write_comparison_with(request, out, (ablation, scale), &Bar::hidden())
}

/// [`write_comparison`], each row's tween shown on `bar`.
pub fn write_comparison_with(
    request: &Path,
    out: &Path,
    (ablation, scale): (bool, Option<u32>),
    bar: &Bar,
) -> Result<Vec<String>> {
    let limits = Limits::default();
    // The request's own method does not matter: every method is run.
    let any = Some(Method::Nearest.as_str());
    let req = crate::protocol::parse_request(request, &limits)?;
    let (input, layers, single_locks, layer_locks) = if req.layers.is_empty() {
        let input = load_parsed(request, &req, any, &limits)?;
        let locks = load_locked(request, &req, &input.canvas, &limits)?;
        (input, Vec::new(), locks, Vec::new())
    } else {
        let l = load_layered(request, &req, any, &limits)?;
        (l.base, l.layers, Vec::new(), l.locked)
    };
    let subject = if layers.is_empty() {
        Subject::Single(&single_locks)
    } else {
        Subject::Layered {
            layers: &layers,
            locked: &layer_locks,
        }
    };
    let relabel = |e: Error| match e {
        Error::Request { field, message, .. } => Error::Request {
            file: request.to_path_buf(),
            field,
            message,
        },
        other => other,
    };
    let (methods, _) = available_methods();
    let extra = if ablation && ablation_unavailable().is_none() {
        3
    } else {
        0
    };
    let shown = Shown {
        bar,
        first: 0,
        total: methods.len() + extra,
    };
    let (mut rows, skipped) = rows_of(&input, subject, shown).map_err(relabel)?;
    let mut notes: Vec<String> = skipped
        .iter()
        .map(|m| format!("skipped method `{m}`: not available in this build"))
        .collect();
    if ablation {
        match ablation_unavailable() {
            Some(why) => notes.push(why.to_string()),
            None => {
                let outline =
                    Outline::of_source(&input.source, &input.features).map_err(relabel)?;
                let shown = shown.nth(rows.len());
                rows.extend(ablation_rows(&input, subject, &outline, shown).map_err(relabel)?);
            }
        }
    }
    let (fw, fh) = (input.canvas.width, input.canvas.height);
    let scale = scale.unwrap_or_else(|| default_scale(fw, fh));
    let first = input.keyframes.first().map_or(0, |k| k.frame);
    let last = input.keyframes.last().map_or(0, |k| k.frame);
    let name = request
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let mut title = format!("pixtween compare {name}: frames {first}-{last}, scale {scale}");
    if !layers.is_empty() {
        let names: Vec<&str> = layers.iter().map(|l| l.name.as_str()).collect();
        title.push_str(&format!(
            " - rows show the composite of layers {}",
            names.join(", ")
        ));
    }
    let lock_frames: Vec<u32> = single_locks
        .iter()
        .map(|l| l.frame)
        .chain(layer_locks.iter().map(|l| l.frame))
        .collect();
    if !lock_frames.is_empty() {
        let mut frames = lock_frames;
        frames.sort_unstable();
        frames.dedup();
        let list: Vec<String> = frames.iter().map(u32::to_string).collect();
        title.push_str(&format!("  (orange frame = locked: {})", list.join(", ")));
    }
    let sheet = render_sheet(&title, &rows, scale);
    write_png_atomic(out, &sheet)?;
    Ok(notes)
}

pub fn run(args: &CompareArgs) -> Result<i32> {
    let bar = Bar::stderr();
    let notes = write_comparison_with(&args.request, &args.out, (args.ablation, args.scale), &bar)?;
    drop(bar);
    for n in notes {
        outln!("pixtween compare: {n}");
    }
    outln!("pixtween compare: sheet -> {}", args.out.display());
    Ok(0)
}
