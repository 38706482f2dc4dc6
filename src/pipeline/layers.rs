//! Layered sprites: one deformation for many layers, with a line-art layer
//! driving the outlines (issue 8).
//!
//! The paper (§3) tweens one sprite: one mesh over its opaque pixels, one
//! set of anchors, one ARAP motion, one set of feature lines. Artists often
//! keep line art and flat colours on separate layers; tweening each layer
//! on its own would give each its own mesh and motion, and the character
//! would fall apart. Here the layers (listed top first) are **composited**
//! into one sprite (each pixel takes the topmost opaque layer's colour), and
//! that composite is what is meshed, anchored and deformed, exactly as a
//! single sprite. The feature lines are those of the `lines` layer, if any
//! (every opaque pixel of it is a feature pixel whatever its colour:
//! [`FeatureSource::Mask`] of that layer), otherwise those the request's
//! `features` find in the composite (dark pixels, as for one layer).
//!
//! **Splitting by provenance.** Methods `nearest`, `bresenham`,
//! `optimized` and `downsample` never blend: every output pixel is a copy
//! of one source pixel (the fill samples the nearest non-line source pixel,
//! a line pixel takes the colour of the source line pixel it came from, the
//! optimizer and the down-sampler recolour from those). So the single-layer
//! pipeline is run once on a *provenance sprite*: the composite with every
//! opaque pixel replaced by a unique colour that encodes its position
//! (feature lines fixed beforehand from the real composite, so the run is
//! the same run). Each output pixel then names the source pixel `s` it
//! shows, and **every layer's frame shows that layer's own pixel at `s`**
//! (transparent where the layer has none). Consequences, all tested in
//! `tests/layers.rs`:
//!
//! * the layers stacked again (top first) give exactly the single-layer
//!   result of the composite sprite;
//! * the `lines` layer is what the chosen method rasterized (its line
//!   pixels come from source line pixels, which belong to it); a `fill`
//!   layer is the method's nearest-neighbour fill of that layer (pixels
//!   that land on an old outline pixel take the nearest non-line pixel, so
//!   flats reach up to the moved lines without holes), plus its own pixels
//!   under the moved lines when the flats were drawn under the line art;
//! * a layer's colours stay within its own palette, and a layer empty on
//!   the source gives fully transparent frames.
//!
//! **Locked layer frames** (issue 7). A lock names one layer's frame; that
//! layer's output frame is exactly the given image, and the composite
//! frame is the layer frames stacked again with it. Only a lock of the
//! `lines` layer steers the optimizer (its lines, every opaque pixel of the
//! locked image as for that layer, are matched as in
//! [`super::locked`]); a `fill` layer lock, and any lock in a request
//! without a `lines` layer, is written exactly but does not drive
//! coherence, and `result.json` lists all its lines as unmatched.
//!
//! **RotSprite** compares colours (Scale2x), so a provenance sprite would
//! change what it does. With `rotsprite` the composite is run as one
//! sprite, and each output pixel is attributed to the source pixel nearest
//! to its inverse-mapped point (within the 5×5 block around it) that has
//! the colour RotSprite chose; every layer shows its own pixel there. The
//! stack is again exactly RotSprite of the composite. (Running RotSprite
//! on each layer alone was tried first: its Scale2x decisions then see
//! transparency where the other layers are, and the stacked outlines of
//! the demo differ from the composite's from frame 1 on.)

use std::path::Path;

use crate::error::{Error, Result};
use crate::geom::Point;
use crate::lines::FeatureSource;
use crate::protocol::sealed::Files;
use crate::protocol::{LayerRole, Limits, Request};
use crate::raster::Sprite;
use crate::raster::bresenham::RasterLine;
use crate::raster::image::{Rgba, TRANSPARENT, is_opaque};
use crate::raster::io::read_png_in;
use crate::raster::warp::{Canvas, inverse_map};

use super::{
    Guide, LayerFrames, LockReport, Method, Progress, Tween, TweenInput, input_for_source,
    read_locked_png, request_method, tween_guided, write_output,
};

/// One layer's source image.
#[derive(Clone, Debug)]
pub struct Layer {
    /// Folder-safe, unique name (see [`crate::protocol::LayerSpec`]).
    pub name: String,
    pub role: LayerRole,
    pub image: Sprite,
}

/// A validated layered tween.
#[derive(Clone, Debug)]
pub struct LayeredInput {
    /// Top first; all the size of `base.source`.
    pub layers: Vec<Layer>,
    /// The tween of the composite: `base.source` is [`composite`] of the
    /// layers, `base.features` the `lines` layer as a mask (when there is
    /// one) or the request's features.
    pub base: TweenInput,
    /// Layer frames fixed by hand, in request order (empty from
    /// [`layered_input`]; see the module doc).
    pub locked: Vec<LayerLock>,
}

/// One layer's frame fixed by hand.
#[derive(Clone, Debug, PartialEq)]
pub struct LayerLock {
    /// The layer's name (one of [`LayeredInput::layers`]).
    pub layer: String,
    pub frame: u32,
    /// The canvas size.
    pub image: Sprite,
}

/// The result of a layered tween.
#[derive(Clone, Debug)]
pub struct LayeredTween {
    /// The tween of the composite, its frames the layer frames stacked.
    pub composite: Tween,
    /// `frames[layer][i]`: layer `layer` (input order) in frame `i` of
    /// `composite.frames`.
    pub frames: Vec<Vec<Sprite>>,
}

/// The layers stacked, top first: each pixel is the first layer's that is
/// opaque there. `None` without layers or when sizes differ.
pub fn composite<'a>(layers: impl IntoIterator<Item = &'a Sprite>) -> Option<Sprite> {
    let mut it = layers.into_iter();
    let mut out = it.next()?.clone();
    for layer in it {
        if (layer.width(), layer.height()) != (out.width(), out.height()) {
            return None;
        }
        for (o, c) in out.pixels_mut().iter_mut().zip(layer.pixels()) {
            if !is_opaque(*o) {
                *o = *c;
            }
        }
    }
    Some(out)
}

/// Builds the layered input from the layers (top first) and a
/// single-layer input whose `source` is ignored (replaced by the
/// composite) and whose `features` apply only when no layer has role
/// [`LayerRole::Lines`].
pub fn layered_input(layers: Vec<Layer>, mut base: TweenInput) -> Result<LayeredInput> {
    let source = composite(layers.iter().map(|l| &l.image)).ok_or_else(|| {
        Error::request(
            Path::new(""),
            Some("layers".to_string()),
            "the layers must all be the same size",
        )
    })?;
    if let Some(lines) = layers.iter().find(|l| l.role == LayerRole::Lines) {
        base.features = FeatureSource::Mask(lines.image.clone());
    }
    base.source = source;
    Ok(LayeredInput {
        layers,
        base,
        locked: Vec::new(),
    })
}

/// Loads a request with `layers`: every layer read and checked to be the
/// size of the first, then the composite checked as a single source would
/// be (anchors on it, canvas, output size).
pub fn load_layered(
    request_path: &Path,
    req: &Request,
    method: Option<&str>,
    limits: &Limits,
) -> Result<LayeredInput> {
    load_layered_in(Files::Ambient, request_path, req, method, limits)
}

/// [`load_layered`] reading the layers and locked frames through `files`.
pub fn load_layered_in(
    files: Files<'_>,
    request_path: &Path,
    req: &Request,
    method: Option<&str>,
    limits: &Limits,
) -> Result<LayeredInput> {
    let method = request_method(request_path, req, method)?;
    let mut layers: Vec<Layer> = Vec::with_capacity(req.layers.len());
    for spec in &req.layers {
        let image = read_png_in(files, &spec.source, limits)?;
        if let Some(first) = layers.first()
            && (image.width(), image.height()) != (first.image.width(), first.image.height())
        {
            return Err(Error::image(
                &spec.source,
                format!(
                    "layer `{}` is {}×{} but layer `{}` is {}×{}: all layers must be the same size",
                    spec.name,
                    image.width(),
                    image.height(),
                    first.name,
                    first.image.width(),
                    first.image.height()
                ),
            ));
        }
        layers.push(Layer {
            name: spec.name.clone(),
            role: spec.role,
            image,
        });
    }
    let source = composite(layers.iter().map(|l| &l.image))
        .ok_or_else(|| Error::Internal("layers of different sizes".into()))?;
    // Every layer's frames are held with the composite's.
    let canvas = req.canvas_for(source.width(), source.height());
    limits.check_output_pixels(
        request_path,
        "keyframes",
        req.frame_count(),
        canvas.width,
        canvas.height,
        layers.len() + 1,
    )?;
    let base = input_for_source(
        files,
        request_path,
        req,
        method,
        source,
        request_path,
        limits,
    )?;
    let mut input = layered_input(layers, base)?;
    for (i, l) in req.locked.iter().enumerate() {
        let layer = l.layer.clone().ok_or_else(|| {
            Error::request(
                request_path,
                Some(format!("locked[{i}].layer")),
                "missing required field; expected a layer name",
            )
        })?;
        let image = read_locked_png(files, request_path, i, &l.file, &input.base.canvas, limits)?;
        input.locked.push(LayerLock {
            layer,
            frame: l.frame,
            image,
        });
    }
    Ok(input)
}

/// The provenance colour of source pixel index `i` (alpha never 0).
fn encode(i: usize) -> Option<Rgba> {
    let hi = i >> 24;
    (hi < 255).then_some([i as u8, (i >> 8) as u8, (i >> 16) as u8, hi as u8 + 1])
}

/// The source pixel index a provenance colour names.
pub(crate) fn decode(c: Rgba) -> Option<usize> {
    is_opaque(c).then(|| {
        usize::from(c[0])
            | usize::from(c[1]) << 8
            | usize::from(c[2]) << 16
            | usize::from(c[3] - 1) << 24
    })
}

/// The composite with every opaque pixel replaced by its provenance colour.
fn provenance_sprite(source: &Sprite) -> Result<Sprite> {
    let pixels = source
        .pixels()
        .iter()
        .enumerate()
        .map(|(i, c)| {
            if is_opaque(*c) {
                encode(i).ok_or_else(|| Error::Internal("sprite too large for layers".into()))
            } else {
                Ok(TRANSPARENT)
            }
        })
        .collect::<Result<Vec<_>>>()?;
    Sprite::from_pixels(source.width(), source.height(), pixels)
        .ok_or_else(|| Error::Internal("provenance sprite size".into()))
}

/// `image` (provenance colours) with each pixel replaced by `layer`'s pixel
/// at the source pixel it names.
fn resolve(image: &Sprite, layer: &Sprite) -> Result<Sprite> {
    let pixels = image
        .pixels()
        .iter()
        .map(|c| match decode(*c) {
            None => Ok(TRANSPARENT),
            Some(i) => layer
                .pixels()
                .get(i)
                .copied()
                .ok_or_else(|| Error::Internal(format!("provenance {i} outside the sprite"))),
        })
        .collect::<Result<Vec<_>>>()?;
    Sprite::from_pixels(image.width(), image.height(), pixels)
        .ok_or_else(|| Error::Internal("frame size".into()))
}

/// For each pixel of a RotSprite or cleanEdge frame of `source`, the source
/// pixel it shows: of the pixels within the 5×5 block around the mapped
/// point that have the colour the method chose (both copy a pixel from
/// that block), the nearest to the point (ties: first
/// in row-major order); `None` for transparent pixels.
fn attribute(image: &Sprite, map: &[Option<Point>], source: &Sprite) -> Vec<Option<usize>> {
    image
        .pixels()
        .iter()
        .zip(map)
        .map(|(c, m)| {
            let p = (*m)?;
            if !is_opaque(*c) {
                return None;
            }
            let centre = p.to_pixel();
            let mut best: Option<(f64, usize)> = None;
            for dy in -2..=2 {
                for dx in -2..=2 {
                    let q = centre.offset(dx, dy);
                    if source.contains(q) && source.get(q) == *c {
                        let d = (q.center() - p).length_squared();
                        if best.is_none_or(|(bd, _)| d < bd) {
                            best = source.index(q).map(|i| (d, i));
                        }
                    }
                }
            }
            best.map(|(_, i)| i).or_else(|| source.index(centre))
        })
        .collect()
}

/// `layer`'s pixel at each attributed source pixel.
fn pick(origin: &[Option<usize>], layer: &Sprite, canvas: &Canvas) -> Result<Sprite> {
    let pixels = origin
        .iter()
        .map(|o| {
            o.and_then(|i| layer.pixels().get(i).copied())
                .unwrap_or(TRANSPARENT)
        })
        .collect();
    Sprite::from_pixels(canvas.width, canvas.height, pixels)
        .ok_or_else(|| Error::Internal("frame size".into()))
}

fn resolve_line(line: &mut RasterLine, source: &Sprite) {
    for c in &mut line.colours {
        *c = decode(*c)
            .and_then(|i| source.pixels().get(i).copied())
            .unwrap_or(TRANSPARENT);
    }
}

/// Runs a layered tween (module doc): one mesh, one motion, one set of
/// feature lines for all layers.
pub fn tween_layers(input: &LayeredInput, progress: Progress<'_>) -> Result<LayeredTween> {
    // Only `lines` layer locks steer the optimizer (module doc).
    let guides: Vec<Guide<'_>> = input
        .locked
        .iter()
        .filter(|l| {
            input
                .layers
                .iter()
                .any(|layer| layer.name == l.layer && layer.role == LayerRole::Lines)
        })
        .map(|l| Guide {
            frame: l.frame,
            image: &l.image,
            features: Some(FeatureSource::Mask(l.image.clone())),
            layer: Some(l.layer.clone()),
        })
        .collect();
    let mut out = tween_layers_guided(input, &guides, progress)?;
    apply_locks(input, &mut out)?;
    Ok(out)
}

/// Puts the locked layer frames in, stacks the composite frames they are
/// in again, and lists every lock (in request order) in the report.
fn apply_locks(input: &LayeredInput, out: &mut LayeredTween) -> Result<()> {
    let first = out.composite.frames.first().map_or(0, |f| f.frame);
    let line_count = out.composite.features.lines.len();
    let mut reports = Vec::with_capacity(input.locked.len());
    for lock in &input.locked {
        let li = input
            .layers
            .iter()
            .position(|l| l.name == lock.layer)
            .ok_or_else(|| {
                Error::request(
                    Path::new(""),
                    Some("locked".to_string()),
                    format!("no layer `{}`", lock.layer),
                )
            })?;
        let n = lock.frame.checked_sub(first).map(|n| n as usize);
        let slot = n.and_then(|n| out.frames.get_mut(li).and_then(|f| f.get_mut(n)));
        let Some(slot) = slot else {
            return Err(Error::Internal(format!(
                "locked frame {} missing",
                lock.frame
            )));
        };
        *slot = lock.image.clone();
        if let Some(n) = n {
            let stacked = composite(out.frames.iter().filter_map(|f| f.get(n)))
                .ok_or_else(|| Error::Internal("locked layer frame size".into()))?;
            if let Some(f) = out.composite.frames.get_mut(n) {
                f.image = stacked;
            }
        }
        let found = out
            .composite
            .locked
            .iter()
            .find(|r| r.frame == lock.frame && r.layer.as_deref() == Some(lock.layer.as_str()))
            .cloned();
        reports.push(found.unwrap_or_else(|| LockReport {
            frame: lock.frame,
            layer: Some(lock.layer.clone()),
            unmatched_lines: (0..line_count).collect(),
        }));
    }
    out.composite.locked = reports;
    Ok(())
}

fn tween_layers_guided(
    input: &LayeredInput,
    guides: &[Guide<'_>],
    progress: Progress<'_>,
) -> Result<LayeredTween> {
    let base = &input.base;
    if matches!(base.method, Method::Rotsprite | Method::Cleanedge) {
        let t = tween_guided(base, guides, progress, None)?;
        let mut frames: Vec<Vec<Sprite>> = vec![Vec::new(); input.layers.len()];
        for (f, shape) in t.frames.iter().zip(&t.shapes) {
            let map = inverse_map(&t.mesh, shape, &base.canvas);
            let origin = attribute(&f.image, &map, &base.source);
            for (layer, out) in input.layers.iter().zip(&mut frames) {
                out.push(pick(&origin, &layer.image, &base.canvas)?);
            }
        }
        return Ok(LayeredTween {
            composite: t,
            frames,
        });
    }
    // Fix the feature pixels from the real composite, then run on the
    // provenance sprite with exactly those pixels as its mask.
    let (raw, threshold) = crate::lines::extract::dark_mask(&base.source, &base.features)?;
    let mask_pixels = raw
        .iter()
        .map(|&d| if d { [0, 0, 0, 255] } else { TRANSPARENT })
        .collect();
    let mask = Sprite::from_pixels(base.source.width(), base.source.height(), mask_pixels)
        .ok_or_else(|| Error::Internal("mask size".into()))?;
    let mut prov = base.clone();
    prov.source = provenance_sprite(&base.source)?;
    prov.features = FeatureSource::Mask(mask);
    let mut t = tween_guided(&prov, guides, progress, Some(&base.source))?;
    t.features.threshold = threshold;
    let frames = input
        .layers
        .iter()
        .map(|l| {
            t.frames
                .iter()
                .map(|f| resolve(&f.image, &l.image))
                .collect::<Result<Vec<_>>>()
        })
        .collect::<Result<Vec<_>>>()?;
    for f in &mut t.frames {
        f.image = resolve(&f.image, &base.source)?;
    }
    if let Some(seq) = &mut t.lines {
        for fl in &mut seq.frames {
            for line in &mut fl.lines {
                resolve_line(line, &base.source);
            }
        }
    }
    Ok(LayeredTween {
        composite: t,
        frames,
    })
}

/// Writes a layered tween into `out_dir` (created complete by one rename):
/// the composite as `frame_NNNN.png` and `preview.gif`, each layer's
/// frames as `<layer>/frame_NNNN.png`, and `result.json` listing both.
pub fn write_layered(
    out: super::Out<'_>,
    input: &LayeredInput,
    tween: &LayeredTween,
    progress: Progress<'_>,
) -> Result<()> {
    let layers: Vec<LayerFrames<'_>> = input
        .layers
        .iter()
        .zip(&tween.frames)
        .map(|(layer, frames)| LayerFrames {
            name: &layer.name,
            role: layer.role,
            frames,
        })
        .collect();
    write_output(
        out,
        &input.base.canvas,
        input.base.method,
        &tween.composite,
        &layers,
        progress,
    )
}
