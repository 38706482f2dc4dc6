//! Deterministic generators for the property tests (`tests/props.rs`) and
//! the long fuzz run (`tests/fuzz.rs`): a xorshift64* random source, random
//! small sprites of several kinds, random keyframed tweens, and random or
//! damaged JSON and PNG bytes. Everything is a pure function of the seed, so
//! a failing case is reproduced from the seed printed with it.
//!
//! (A hand-written generator instead of `proptest`: no new dependency to
//! compile on a 2-core machine, and failures are reported with the seed and
//! the input itself rather than shrunk.)

#![allow(dead_code)]

use pixtween::arap::Easing;
use pixtween::geom::{Pixel, Point};
use pixtween::lines::FeatureSource;
use pixtween::pipeline::{KeyPose, Method, TweenInput};
use pixtween::raster::Sprite;
use pixtween::raster::warp::Canvas;

/// xorshift64* (Vigna 2016): small, fast, good enough for test inputs.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        // SplitMix64 step so that nearby seeds give unrelated streams.
        let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        Rng(if z == 0 { 1 } else { z })
    }
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n.max(1)
    }
    /// Uniform in `lo..=hi`.
    pub fn range(&mut self, lo: i64, hi: i64) -> i64 {
        lo + self.below((hi - lo + 1) as u64) as i64
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.f64() < p
    }
    /// Uniform in `[0, 1)`.
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len() as u64) as usize]
    }
}

pub const DARK: [u8; 4] = [0x14, 0x0c, 0x1c, 255];
pub const FILLS: [[u8; 4]; 5] = [
    [0x3c, 0xa0, 0x40, 255],
    [0xd0, 0x46, 0x48, 255],
    [0xde, 0xee, 0xd6, 255],
    [0x59, 0x7d, 0xce, 255],
    [0x85, 0x4c, 0x30, 255],
];

/// The kinds of sprite the generator draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A filled rectangle or ellipse with a one-pixel dark outline.
    Outline,
    /// A random-walk blob, filled, dark where it borders transparency.
    Blob,
    /// Every pixel random: transparent, dark, a fill, or any colour and alpha.
    Noise,
    /// Every pixel opaque and dark.
    FullyDark,
    /// One opaque pixel.
    SinglePixel,
    /// A sprite one pixel high (or wide).
    OneRow,
    /// Random dark strokes on a fill, crossing each other.
    Strokes,
}

pub const KINDS: [Kind; 7] = [
    Kind::Outline,
    Kind::Blob,
    Kind::Noise,
    Kind::FullyDark,
    Kind::SinglePixel,
    Kind::OneRow,
    Kind::Strokes,
];

fn fill(r: &mut Rng) -> [u8; 4] {
    *r.pick(&FILLS)
}

/// A random sprite of `kind`, at most `max_side` pixels per side.
pub fn sprite(r: &mut Rng, kind: Kind, max_side: u32) -> Sprite {
    let max_side = max_side.max(3) as i64;
    let (w, h) = match kind {
        Kind::SinglePixel => (r.range(1, 4) as u32, r.range(1, 4) as u32),
        Kind::OneRow => {
            let n = r.range(1, max_side) as u32;
            if r.chance(0.5) { (n, 1) } else { (1, n) }
        }
        _ => (r.range(2, max_side) as u32, r.range(2, max_side) as u32),
    };
    let mut s = Sprite::new(w, h);
    let (wi, hi) = (w as i32, h as i32);
    match kind {
        Kind::Outline => {
            let x0 = r.range(0, (wi / 3) as i64) as i32;
            let y0 = r.range(0, (hi / 3) as i64) as i32;
            let x1 = r.range(x0 as i64, (wi - 1) as i64) as i32;
            let y1 = r.range(y0 as i64, (hi - 1) as i64) as i32;
            let ellipse = r.chance(0.5);
            let (cx, cy) = ((x0 + x1) as f64 / 2.0, (y0 + y1) as f64 / 2.0);
            let (rx, ry) = (
                ((x1 - x0) as f64 / 2.0 + 0.5).max(0.5),
                ((y1 - y0) as f64 / 2.0 + 0.5).max(0.5),
            );
            let c = fill(r);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let inside = !ellipse || {
                        let (dx, dy) = ((x as f64 - cx) / rx, (y as f64 - cy) / ry);
                        dx * dx + dy * dy <= 1.0
                    };
                    if inside {
                        s.set(Pixel::new(x, y), c);
                    }
                }
            }
            outline_border(&mut s);
        }
        Kind::Blob => {
            let c = fill(r);
            let mut p = Pixel::new(
                r.range(0, (wi - 1) as i64) as i32,
                r.range(0, (hi - 1) as i64) as i32,
            );
            let steps = r.range(1, (w * h * 2) as i64);
            for _ in 0..steps {
                s.set(p, c);
                let (dx, dy) = *r.pick(&[(1, 0), (-1, 0), (0, 1), (0, -1)]);
                let q = Pixel::new(p.x + dx, p.y + dy);
                if s.contains(q) {
                    p = q;
                }
            }
            if r.chance(0.8) {
                outline_border(&mut s);
            }
        }
        Kind::Noise => {
            let transparent = r.f64();
            for y in 0..hi {
                for x in 0..wi {
                    let c = if r.chance(transparent) {
                        [0, 0, 0, 0]
                    } else {
                        match r.below(4) {
                            0 => DARK,
                            1 => fill(r),
                            2 => [
                                r.below(256) as u8,
                                r.below(256) as u8,
                                r.below(256) as u8,
                                255,
                            ],
                            _ => [
                                r.below(256) as u8,
                                r.below(256) as u8,
                                r.below(256) as u8,
                                r.below(256) as u8,
                            ],
                        }
                    };
                    s.set(Pixel::new(x, y), c);
                }
            }
        }
        Kind::FullyDark => {
            for y in 0..hi {
                for x in 0..wi {
                    s.set(Pixel::new(x, y), DARK);
                }
            }
        }
        Kind::SinglePixel => {
            let p = Pixel::new(
                r.range(0, (wi - 1) as i64) as i32,
                r.range(0, (hi - 1) as i64) as i32,
            );
            s.set(p, if r.chance(0.5) { DARK } else { fill(r) });
        }
        Kind::OneRow => {
            for y in 0..hi {
                for x in 0..wi {
                    let c = match r.below(3) {
                        0 => DARK,
                        1 => fill(r),
                        _ if r.chance(0.3) => [0, 0, 0, 0],
                        _ => DARK,
                    };
                    s.set(Pixel::new(x, y), c);
                }
            }
        }
        Kind::Strokes => {
            let c = fill(r);
            for y in 0..hi {
                for x in 0..wi {
                    s.set(Pixel::new(x, y), c);
                }
            }
            for _ in 0..r.range(1, 4) {
                let mut p = Pixel::new(
                    r.range(0, (wi - 1) as i64) as i32,
                    r.range(0, (hi - 1) as i64) as i32,
                );
                let (dx, dy) = (r.range(-1, 1) as i32, r.range(-1, 1) as i32);
                for _ in 0..r.range(1, max_side) {
                    s.set(p, DARK);
                    let q = Pixel::new(
                        p.x + dx + r.range(-1, 1) as i32 * (r.chance(0.2) as i32),
                        p.y + dy,
                    );
                    if !s.contains(q) {
                        break;
                    }
                    p = q;
                }
            }
        }
    }
    s
}

/// Darkens every opaque pixel that touches a transparent pixel or the edge
/// (4-neighbourhood): a one-pixel outline.
fn outline_border(s: &mut Sprite) {
    let orig = s.clone();
    for p in orig.positions() {
        if !orig.is_opaque_at(p) {
            continue;
        }
        let edge = [(1, 0), (-1, 0), (0, 1), (0, -1)]
            .iter()
            .any(|&(dx, dy)| !orig.is_opaque_at(Pixel::new(p.x + dx, p.y + dy)));
        if edge {
            s.set(p, DARK);
        }
    }
}

/// A random tween of `source`: 1 to 4 anchors on distinct opaque pixels,
/// 1 to 3 keyframes (frames 0, then gaps of 1 to `max_gap`), moves from
/// sub-pixel nudges to rotations and long drags, a random easing, feature
/// source and canvas. `None` when the sprite has no opaque pixel.
pub fn tween_input(
    r: &mut Rng,
    source: Sprite,
    method: Method,
    max_gap: u32,
) -> Option<TweenInput> {
    let opaque: Vec<Pixel> = source
        .positions()
        .filter(|&p| source.is_opaque_at(p))
        .collect();
    if opaque.is_empty() {
        return None;
    }
    let n = r.range(1, 4.min(opaque.len() as i64)) as usize;
    let mut anchors: Vec<Point> = Vec::new();
    for _ in 0..n * 4 {
        if anchors.len() == n {
            break;
        }
        let p = r.pick(&opaque).center();
        if !anchors.contains(&p) {
            anchors.push(p);
        }
    }
    let mut keyframes = vec![KeyPose {
        frame: 0,
        pose: anchors.clone(),
        easing: Easing::Linear,
    }];
    let mut frame = 0u32;
    for _ in 0..r.range(0, 2) {
        frame += r.range(1, max_gap.max(1) as i64) as u32;
        let prev = &keyframes[keyframes.len() - 1].pose;
        let pose: Vec<Point> = match r.below(4) {
            0 => prev
                .iter()
                .map(|p| Point::new(p.x + r.range(-2, 2) as f64, p.y + r.range(-2, 2) as f64))
                .collect(),
            1 => prev
                .iter()
                .map(|p| Point::new(p.x + (r.f64() - 0.5) * 3.0, p.y + (r.f64() - 0.5) * 3.0))
                .collect(),
            2 => {
                let n = prev.len() as f64;
                let (cx, cy) = (
                    prev.iter().map(|p| p.x).sum::<f64>() / n,
                    prev.iter().map(|p| p.y).sum::<f64>() / n,
                );
                let a = (r.f64() - 0.5) * std::f64::consts::TAU;
                let (s, c) = a.sin_cos();
                prev.iter()
                    .map(|p| {
                        let (dx, dy) = (p.x - cx, p.y - cy);
                        Point::new(cx + c * dx - s * dy, cy + s * dx + c * dy)
                    })
                    .collect()
            }
            _ => {
                let (dx, dy) = (r.range(-20, 20) as f64, r.range(-20, 20) as f64);
                prev.iter()
                    .map(|p| Point::new(p.x + dx, p.y + dy))
                    .collect()
            }
        };
        keyframes.push(KeyPose {
            frame,
            pose,
            easing: *r.pick(&Easing::ALL),
        });
    }
    let features = match r.below(4) {
        0 | 1 => FeatureSource::Auto,
        2 => FeatureSource::Threshold(r.below(256) as u8),
        _ => {
            let mut mask = Sprite::new(source.width(), source.height());
            for p in source.positions() {
                if r.chance(0.3) {
                    mask.set(p, [255, 255, 255, 255]);
                }
            }
            FeatureSource::Mask(mask)
        }
    };
    let canvas = if r.chance(0.5) {
        Canvas::of_source(source.width(), source.height())
    } else {
        let pad = r.range(0, 6) as u32;
        Canvas {
            width: source.width() + 2 * pad,
            height: source.height() + 2 * pad,
            offset_x: r.range(0, pad as i64) as i32,
            offset_y: r.range(0, pad as i64) as i32,
        }
    };
    Some(TweenInput {
        source,
        anchors,
        keyframes,
        method,
        features,
        canvas,
        weights: Default::default(),
        deformation: Default::default(),
    })
}

/// A valid `pixtween/1` request naming `sprite.png` (anchors fit a 16×16
/// sprite).
pub const VALID_REQUEST: &str = r#"{"format": "pixtween/1", "source": "sprite.png",
  "anchors": {"l": {"x": 4, "y": 8}, "r": {"x": 11, "y": 8}},
  "keyframes": [{"frame": 0}, {"frame": 4, "anchors": {"r": {"x": 11, "y": 6}}, "easing": "ease-in"}],
  "method": "bresenham", "features": {"threshold": 40},
  "canvas": {"width": 20, "height": 20, "offset": {"x": 2, "y": 2}},
  "weights": {"so": 1, "sc": 0.5, "qs": 1, "qj": 0.5, "tc": 2}}"#;

/// A valid Aseprite JSON_ARRAY sheet of `frames` 4×3 frames side by side,
/// with a keyed slice, a named slice and a pivot.
pub fn valid_sheet(frames: usize) -> String {
    let fr: Vec<String> = (0..frames)
        .map(|i| {
            format!(
                r#"{{"filename": "f{i}", "frame": {{"x": {}, "y": 0, "w": 4, "h": 3}}, "rotated": false,
  "trimmed": false, "spriteSourceSize": {{"x": 0, "y": 0, "w": 4, "h": 3}},
  "sourceSize": {{"w": 4, "h": 3}}, "duration": {}}}"#,
                4 * i,
                100 + i
            )
        })
        .collect();
    format!(
        r##"{{"frames": [{}], "meta": {{"app": "x", "version": "1.3", "image": "sheet.png", "format": "RGBA8888",
  "size": {{"w": {}, "h": 3}}, "scale": "1",
  "slices": [{{"name": "p", "color": "#0000ffff", "keys": [{{"frame": 0, "bounds": {{"x": 1, "y": 1, "w": 1, "h": 1}}}},
                {{"frame": 1, "bounds": {{"x": 2, "y": 0, "w": 2, "h": 2}}, "pivot": {{"x": 1, "y": 1}}}}]}},
             {{"name": "q@2", "keys": [{{"frame": 0, "bounds": {{"x": 0, "y": 2, "w": 1, "h": 1}}}}]}}],
  "frameTags": [{{"name": "t", "from": 0, "to": 1, "direction": "pingpong_reverse", "color": "#fff"}}]}}}}"##,
        fr.join(","),
        4 * frames
    )
}

/// Random JSON-ish text: tokens of JSON (and near-JSON) glued together.
pub fn json_soup(r: &mut Rng, max_tokens: usize) -> String {
    const TOKENS: &[&str] = &[
        "{",
        "}",
        "[",
        "]",
        ":",
        ",",
        "\"",
        "\"format\"",
        "\"pixtween/1\"",
        "\"source\"",
        "\"anchors\"",
        "\"keyframes\"",
        "\"frame\"",
        "\"x\"",
        "\"y\"",
        "\"method\"",
        "\"canvas\"",
        "\"width\"",
        "\"height\"",
        "\"offset\"",
        "\"features\"",
        "\"threshold\"",
        "\"mask\"",
        "\"weights\"",
        "\"easing\"",
        "\"a\"",
        "0",
        "1",
        "-1",
        "1e308",
        "-1e400",
        "1.5",
        "18446744073709551616",
        "-9223372036854775809",
        "9999",
        "10000",
        "null",
        "true",
        "false",
        "\"\\u0000\"",
        "\"\\ud800\"",
        "\"auto\"",
        "NaN",
        "Infinity",
        " ",
        "\n",
        "\u{feff}",
        "é",
        "\"../x\"",
        "\"/etc/passwd\"",
    ];
    let n = r.range(0, max_tokens as i64) as usize;
    let mut s = String::new();
    for _ in 0..n {
        s.push_str(TOKENS[r.below(TOKENS.len() as u64) as usize]);
    }
    s
}

/// `text` damaged in one of several ways: truncated, a byte range
/// deleted, duplicated or overwritten, a token swapped for a random one,
/// or a numeric literal replaced by an extreme one.
pub fn mutate_text(r: &mut Rng, text: &str) -> String {
    let b = text.as_bytes();
    let mut out: Vec<u8> = b.to_vec();
    let at = r.below(b.len() as u64 + 1) as usize;
    match r.below(6) {
        0 => out.truncate(at),
        1 => {
            let end = (at + r.below(16) as usize).min(out.len());
            out.drain(at..end);
        }
        2 => {
            let end = (at + r.below(32) as usize).min(b.len());
            let piece = b[at..end].to_vec();
            out.splice(at..at, piece);
        }
        3 => {
            for _ in 0..r.range(1, 4) {
                if !out.is_empty() {
                    let i = r.below(out.len() as u64) as usize;
                    out[i] = r.below(128) as u8;
                }
            }
        }
        4 => {
            let soup = json_soup(r, 3);
            out.splice(at..at, soup.into_bytes());
        }
        _ => {
            // Replace the first number at or after `at` by an extreme value.
            if let Some(start) = (at..out.len()).find(|&i| out[i].is_ascii_digit()) {
                let end = (start..out.len())
                    .find(|&i| !(out[i].is_ascii_digit() || out[i] == b'.'))
                    .unwrap_or(out.len());
                let v = *r.pick(&[
                    "1e308",
                    "-1e308",
                    "4294967296",
                    "-2147483649",
                    "0.5",
                    "-0",
                    "65537",
                    "100000000000",
                    "4097",
                    "0",
                    "-1",
                ]);
                out.splice(start..end, v.bytes());
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// CRC-32 (ISO-HDLC), as PNG chunks use it.
pub fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// PNG bytes of `sprite` (RGBA8).
pub fn png_of(sprite: &Sprite) -> Vec<u8> {
    pixtween::raster::io::encode_png(sprite).expect("encode")
}

/// The chunks of a PNG: `(offset of the length field, type, data range)`.
pub fn png_chunks(png: &[u8]) -> Vec<(usize, [u8; 4], std::ops::Range<usize>)> {
    let mut out = Vec::new();
    let mut i = 8;
    while i + 12 <= png.len() {
        let len = u32::from_be_bytes([png[i], png[i + 1], png[i + 2], png[i + 3]]) as usize;
        let ty = [png[i + 4], png[i + 5], png[i + 6], png[i + 7]];
        let data = i + 8..(i + 8 + len).min(png.len());
        out.push((i, ty, data.clone()));
        i = data.end + 4;
    }
    out
}

/// Recomputes the CRC of every complete chunk, so damage inside a chunk
/// reaches the decoder instead of stopping at the checksum.
pub fn fix_crcs(png: &mut [u8]) {
    for (at, _, data) in png_chunks(png) {
        if data.end + 4 <= png.len() {
            let crc = crc32(&png[at + 4..data.end]);
            png[data.end..data.end + 4].copy_from_slice(&crc.to_be_bytes());
        }
    }
}

/// `png` damaged: truncated, bytes flipped (with or without fixing the
/// checksums), IHDR fields set to extreme values (huge or zero sizes, bad
/// bit depths and colour types), chunks dropped or repeated.
pub fn mutate_png(r: &mut Rng, png: &[u8]) -> Vec<u8> {
    let mut out = png.to_vec();
    if out.len() < 9 {
        out.push(r.below(256) as u8);
        return out;
    }
    match r.below(6) {
        0 => out.truncate(r.below(png.len() as u64 + 1) as usize),
        1 | 2 => {
            for _ in 0..r.range(1, 8) {
                let i = r.below(out.len() as u64) as usize;
                out[i] ^= 1 << r.below(8);
            }
            if r.chance(0.7) {
                fix_crcs(&mut out);
            }
        }
        3 => {
            // IHDR: width 16..20, height 20..24, depth 24, colour 25,
            // compression 26, filter 27, interlace 28.
            if out.len() >= 33 {
                let field = r.below(7);
                match field {
                    0 | 1 => {
                        let v: u32 =
                            *r.pick(&[0, 1, 4096, 4097, 65_536, 1 << 24, u32::MAX, 0x8000_0000]);
                        let at = 16 + 4 * field as usize;
                        out[at..at + 4].copy_from_slice(&v.to_be_bytes());
                    }
                    f => out[24 + (f as usize - 2)] = r.below(256) as u8,
                }
                fix_crcs(&mut out);
            }
        }
        4 => {
            let chunks = png_chunks(&out);
            if chunks.len() > 1 {
                let (at, _, data) = chunks[r.below(chunks.len() as u64) as usize].clone();
                out.drain(at..(data.end + 4).min(out.len()));
            }
        }
        _ => {
            let chunks = png_chunks(&out);
            if !chunks.is_empty() {
                let (at, _, data) = chunks[r.below(chunks.len() as u64) as usize].clone();
                let piece = out[at..(data.end + 4).min(out.len())].to_vec();
                let to = r.below(out.len() as u64 - 8) as usize + 8;
                out.splice(to..to, piece);
            }
        }
    }
    out
}

/// Short printable form of bytes for a failure message.
pub fn show(bytes: &[u8]) -> String {
    let s = String::from_utf8_lossy(&bytes[..bytes.len().min(400)]).into_owned();
    format!("{s:?}{}", if bytes.len() > 400 { " …" } else { "" })
}

/// Methods in a stable order for reports.
pub fn methods() -> Vec<Method> {
    pixtween::pipeline::IMPLEMENTED_METHODS.to_vec()
}
