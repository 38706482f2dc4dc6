//! The stages of one tween, in the order [`super::tween_guided`] runs
//! them (the pipeline's module doc tells the story):
//!
//! 1. [`prepare`]: feature lines, mesh, and every line point, junction and
//!    attachment embedded in the mesh (barycentric coordinates);
//! 2. [`motion`]: the deformed mesh of every frame (ARAP keyframes and
//!    interpolation), then [`match_locked`]: the lines of the frames fixed
//!    by hand, matched to the source's;
//! 3. [`rasterize`]: every frame (`nearest`, `rotsprite`, `cleanedge`) or every frame's
//!    lines (`bresenham`, `optimized`, `downsample`);
//! 4. [`optimize`]: the feature-aware optimization of the lines
//!    (`optimized` only);
//! 5. [`fill`]: the colours between the lines ([`crate::fill`]), once per
//!    tween;
//! 6. [`assemble`]: the frames, the locked frames' lines put back, the
//!    [`Tween`].

use std::time::Instant;

use super::{
    Frame, Guide, KeyPose, LockReport, Method, Progress, ProgressReport, Timings, Tween,
    TweenInput, locked,
};
use crate::arap::{Affine, AffinePath, Deformation, Deformer, Interpolator};
use crate::error::{Error, Result};
use crate::fill::{
    Attachment, Fill, FrameFill, Steady, SteadyFrame, attachments, same_colour, steady_blinks,
};
use crate::geom::{Pixel, Point};
use crate::lines::FeatureSet;
use crate::mesh::{Bary, Mesh, MeshParams};
use crate::raster::bresenham::{
    RasterLine, collapse_folds, polyline_path_indices, rasterize_lines,
};
use crate::raster::cleanedge::cleanedge;
use crate::raster::downsample::downsample_lines;
use crate::raster::nearest::nearest;
use crate::raster::rotsprite::rotsprite;
use crate::raster::warp::inverse_map;
use crate::raster::{FrameLines, LineSequence, Sprite};

pub(super) fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1000.0
}

/// Reports a stage to the run's [`Progress`] callback.
pub(super) struct Reporter<'a> {
    pub progress: Progress<'a>,
    pub frames_total: usize,
}

impl Reporter<'_> {
    /// `true` to go on.
    pub fn ask(&self, stage: &'static str, frames_done: usize) -> bool {
        (self.progress)(&ProgressReport {
            stage,
            frames_done,
            frames_total: self.frames_total,
        })
    }

    /// [`Error::Cancelled`] when the callback cancels.
    pub fn report(&self, stage: &'static str, frames_done: usize) -> Result<()> {
        if self.ask(stage, frames_done) {
            Ok(())
        } else {
            Err(Error::Cancelled)
        }
    }
}

/// Stage 1's result: the source's features and mesh, and what every frame
/// is rebuilt from.
pub(super) struct Prepared {
    pub features: FeatureSet,
    pub mesh: Mesh,
    /// The mesh vertex of each anchor.
    pub anchor_vertices: Vec<usize>,
    /// Each polyline point of each line, embedded in the mesh.
    pub line_barys: Vec<Vec<Bary>>,
    /// Each junction's pixel centre, embedded.
    pub junction_barys: Vec<Bary>,
    /// [`polyline_path_indices`] of the features.
    pub path_indices: Vec<Vec<usize>>,
    /// Line ends that touch a dark area ([`crate::fill::attach`]).
    pub attached: Vec<Attachment>,
    /// Each attachment's dark-area pixel centre, embedded.
    pub attached_barys: Vec<Bary>,
}

/// Stage 1: extract the feature lines ([`crate::lines`]), build the mesh
/// with the anchors as vertices ([`crate::mesh`]) and embed every line
/// point, junction and attachment in it.
pub(super) fn prepare(
    input: &TweenInput,
    report: &Reporter<'_>,
    timings: &mut Timings,
) -> Result<Prepared> {
    report.report("extract", 0)?;
    let t = Instant::now();
    let features = crate::lines::extract(&input.source, &input.features)?;
    timings.extract = ms(t);

    report.report("mesh", 0)?;
    let t = Instant::now();
    let built = crate::mesh::build(&input.source, &input.anchors, &MeshParams::default())?;
    let mesh = built.mesh;
    let locator = mesh.locator();
    let line_barys: Vec<Vec<Bary>> = features
        .lines
        .iter()
        .map(|l| locator.locate_all(&l.polyline))
        .collect::<Option<_>>()
        .ok_or_else(|| Error::Internal("a feature line lies outside the mesh".into()))?;
    let junction_points: Vec<Point> = features
        .junctions
        .iter()
        .map(|j| j.pixel.center())
        .collect();
    let junction_barys = locator
        .locate_all(&junction_points)
        .ok_or_else(|| Error::Internal("a junction lies outside the mesh".into()))?;
    let path_indices = polyline_path_indices(&features);
    let attached = attachments(&features);
    let attached_points: Vec<Point> = attached.iter().map(|a| a.area_pixel.center()).collect();
    let attached_barys = locator
        .locate_all(&attached_points)
        .ok_or_else(|| Error::Internal("a dark area lies outside the mesh".into()))?;
    timings.mesh = ms(t);
    Ok(Prepared {
        features,
        mesh,
        anchor_vertices: built.required_vertices,
        line_barys,
        junction_barys,
        path_indices,
        attached,
        attached_barys,
    })
}

/// The deformed mesh of every frame from the first keyframe to the last.
pub(super) struct Motion {
    /// `(frame number, is keyframe, vertex positions)`.
    pub shapes: Vec<(u32, bool, Vec<Point>)>,
}

/// Stage 2: each keyframe pose by ARAP deformation, the frames between by
/// ARAP interpolation ([`crate::arap`]).
///
/// With [`Deformation::Stretch`] the keyframes and in-betweens are those of
/// [`stretch_motion`]; [`Deformation::Rigid`] runs the rigid solver alone.
pub(super) fn motion(
    prepared: &Prepared,
    keys: &[KeyPose],
    deformation: Deformation,
    report: &Reporter<'_>,
    timings: &mut Timings,
) -> Result<Motion> {
    report.report("deform", 0)?;
    let t = Instant::now();
    let motion = match deformation {
        Deformation::Rigid => solve_motion(&prepared.mesh, &prepared.anchor_vertices, keys)?,
        Deformation::Stretch => stretch_motion(&prepared.mesh, &prepared.anchor_vertices, keys)?,
    };
    timings.deform = ms(t);
    Ok(motion)
}

fn solve_motion(mesh: &Mesh, anchor_vertices: &[usize], keys: &[KeyPose]) -> Result<Motion> {
    let deformer = Deformer::new(mesh, anchor_vertices)?;
    let key_shapes: Vec<Vec<Point>> = keys.iter().map(|k| deformer.deform(&k.pose)).collect();
    let interp = Interpolator::new(mesh, &key_shapes, anchor_vertices)?;
    let mut shapes = Vec::new();
    for (k, key) in keys.iter().enumerate() {
        shapes.push((key.frame, true, key_shapes[k].clone()));
        if let Some(next) = keys.get(k + 1) {
            let span = f64::from(next.frame - key.frame);
            for f in key.frame + 1..next.frame {
                let s = next.easing.apply(f64::from(f - key.frame) / span);
                shapes.push((f, false, interp.at(k, s)));
            }
        }
    }
    Ok(Motion { shapes })
}

/// Stage 2 with `"deformation": "stretch"` ([`crate::arap::stretch`]):
/// each keyframe's global affine map `M_k` is fitted to its anchors, the
/// targets are pulled back by `M_k⁻¹` and solved rigidly, and `M_k` is
/// applied to the result; the pulled-back keyframes are interpolated
/// rigidly and the maps by [`AffinePath`] (log-space stretch), frame by
/// frame at the same eased fraction.
fn stretch_motion(mesh: &Mesh, anchor_vertices: &[usize], keys: &[KeyPose]) -> Result<Motion> {
    let deformer = Deformer::new(mesh, anchor_vertices)?;
    let rest: Vec<Point> = anchor_vertices
        .iter()
        .filter_map(|&v| mesh.vertices.get(v).copied())
        .collect();
    let maps: Vec<Affine> = keys.iter().map(|k| Affine::fit(&rest, &k.pose)).collect();
    let pulled: Vec<Vec<Point>> = keys
        .iter()
        .zip(&maps)
        .map(|(k, m)| {
            let back = m.inverse().unwrap_or(Affine::IDENTITY);
            let targets: Vec<Point> = k.pose.iter().map(|p| back.apply(*p)).collect();
            deformer.deform(&targets)
        })
        .collect();
    let interp = Interpolator::new(mesh, &pulled, anchor_vertices)?;
    let centre = crate::geom::centroid(&rest).unwrap_or(Point::ORIGIN);
    let path = AffinePath::new(&maps, centre);
    let mut shapes = Vec::new();
    for (k, key) in keys.iter().enumerate() {
        let shape = pulled[k].iter().map(|p| maps[k].apply(*p)).collect();
        shapes.push((key.frame, true, shape));
        if let Some(next) = keys.get(k + 1) {
            let span = f64::from(next.frame - key.frame);
            for f in key.frame + 1..next.frame {
                let s = next.easing.apply(f64::from(f - key.frame) / span);
                let map = path.at(k, s);
                let shape = interp.at(k, s).into_iter().map(|p| map.apply(p)).collect();
                shapes.push((f, false, shape));
            }
        }
    }
    Ok(Motion { shapes })
}

/// Stage 2, locked frames ([`super::locked`]): each guide's lines
/// re-extracted from its pixels and matched to the source's lines as
/// deformed into that frame. Returns, per frame, its fixed lines (`None`
/// for a frame not locked) and one report per guide.
pub(super) fn match_locked(
    input: &TweenInput,
    prepared: &Prepared,
    motion: &Motion,
    guides: &[Guide<'_>],
    first_frame: u32,
) -> Result<(Vec<Option<FrameLines>>, Vec<LockReport>)> {
    let offset = input.canvas.offset();
    let features = &prepared.features;
    let closed: Vec<bool> = features.lines.iter().map(|l| l.closed).collect();
    let mut fixed: Vec<Option<FrameLines>> = vec![None; motion.shapes.len()];
    let mut locked_reports = Vec::with_capacity(guides.len());
    for g in guides {
        let n = (g.frame - first_frame) as usize;
        let Some((_, _, shape)) = motion.shapes.get(n) else {
            return Err(Error::Internal(format!(
                "locked frame {} has no shape",
                g.frame
            )));
        };
        let (references, junctions) = deformed_polylines(
            &prepared.mesh,
            shape,
            &prepared.line_barys,
            &prepared.junction_barys,
            offset,
        );
        let rule = match &g.features {
            Some(f) => f.clone(),
            None => locked::locked_feature_source(&input.source, features, g.image),
        };
        let (mask, _) = crate::lines::extract::dark_mask(g.image, &rule)?;
        let matched = locked::match_lines(
            &mask,
            g.image.width(),
            g.image.height(),
            &references,
            &closed,
        );
        let (lines, unmatched_lines) = locked::locked_lines(g.image, matched);
        fixed[n] = Some(FrameLines {
            lines,
            references,
            junctions: crate::raster::bresenham::junction_pixels(&junctions),
        });
        locked_reports.push(LockReport {
            frame: g.frame,
            layer: g.layer.clone(),
            unmatched_lines,
        });
    }
    Ok((fixed, locked_reports))
}

/// What a frame is made of, from stage 3 on.
pub(super) enum Rasterized {
    /// `nearest`, `rotsprite`, `cleanedge`: whole frames, every pixel sampled.
    Frames(Vec<Sprite>),
    /// `bresenham` (and `optimized` before stage 4): the Bresenham lines.
    Lines(LineSequence),
    /// `downsample`: the thinned lines of every frame.
    Thinned(Vec<Vec<RasterLine>>),
    /// `optimized` after stage 4.
    Optimized {
        lines: LineSequence,
        initial: LineSequence,
        trace: crate::optimize::Trace,
    },
}

/// The inverse map of every frame ([`inverse_map`]), in frame order.
pub(super) fn inverse_maps(
    mesh: &Mesh,
    motion: &Motion,
    input: &TweenInput,
) -> Vec<Vec<Option<Point>>> {
    motion
        .shapes
        .iter()
        .map(|(_, _, shape)| inverse_map(mesh, shape, &input.canvas))
        .collect()
}

/// Stage 3: rasterize every frame by the method ([`crate::raster`]).
pub(super) fn rasterize(
    input: &TweenInput,
    prepared: &Prepared,
    motion: &Motion,
    maps: &[Vec<Option<Point>>],
    report: &Reporter<'_>,
) -> Result<Rasterized> {
    Ok(match input.method {
        Method::Nearest => Rasterized::Frames(
            maps.iter()
                .map(|map| nearest(&input.source, map, &input.canvas))
                .collect(),
        ),
        Method::Rotsprite => Rasterized::Frames(
            maps.iter()
                .map(|map| rotsprite(&input.source, map, &input.canvas))
                .collect(),
        ),
        Method::Cleanedge => Rasterized::Frames(
            maps.iter()
                .map(|map| cleanedge(&input.source, map, &input.canvas))
                .collect(),
        ),
        Method::Bresenham | Method::Optimized => {
            let mut sequence = LineSequence {
                frames: Vec::with_capacity(motion.shapes.len()),
            };
            for (done, (_, _, shape)) in motion.shapes.iter().enumerate() {
                report.report("raster", done)?;
                sequence.frames.push(frame_lines(input, prepared, shape));
            }
            Rasterized::Lines(sequence)
        }
        Method::Downsample => {
            let mut thinned = Vec::with_capacity(motion.shapes.len());
            for (done, (_, _, shape)) in motion.shapes.iter().enumerate() {
                report.report("raster", done)?;
                let f = frame_lines(input, prepared, shape);
                thinned.push(downsample_lines(
                    &prepared.features,
                    &f.references,
                    &f.lines,
                    &f.junctions,
                ));
            }
            Rasterized::Thinned(thinned)
        }
    })
}

/// Stage 4: with method `optimized`, the feature-aware optimization of the
/// Bresenham lines ([`crate::optimize`]), the locked frames' lines fixed,
/// then the faults of the structure check it left repaired in every other
/// frame ([`crate::raster::legalize`]); any other method passes through.
pub(super) fn optimize(
    input: &TweenInput,
    prepared: &Prepared,
    rasterized: Rasterized,
    fixed: &[Option<FrameLines>],
    report: &Reporter<'_>,
    timings: &mut Timings,
) -> Result<Rasterized> {
    let sequence = match rasterized {
        Rasterized::Lines(sequence) if input.method == Method::Optimized => sequence,
        other => return Ok(other),
    };
    report.report("optimize", 0)?;
    let t = Instant::now();
    let options = crate::optimize::Options {
        weights: input.weights,
        threads: None,
        keep_reach: input.deformation == crate::arap::Deformation::Stretch,
    };
    let frame_progress = |done: usize| report.ask("optimize", done);
    let (mut optimized, trace) = crate::optimize::optimize_sequence_locked(
        &sequence,
        &prepared.features,
        &options,
        fixed,
        &frame_progress,
    )?;
    if options.keep_reach {
        trim_corners(&mut optimized, prepared, fixed);
    }
    for (n, f) in optimized.frames.iter_mut().enumerate() {
        if !matches!(fixed.get(n), Some(Some(_))) {
            crate::raster::legalize::legalize(
                &mut f.lines,
                &prepared.features,
                &mut f.junctions,
                &f.references,
            );
        }
    }
    timings.optimize = ms(t);
    Ok(Rasterized::Optimized {
        lines: optimized,
        initial: sequence,
        trace,
    })
}

/// Under `"deformation": "stretch"`: the L corners the optimizer left in
/// the lines of every frame that is not locked, cut
/// ([`crate::optimize::corners`]).
fn trim_corners(sequence: &mut LineSequence, prepared: &Prepared, fixed: &[Option<FrameLines>]) {
    let topology = crate::optimize::Topology::new(&prepared.features);
    for (n, frame) in sequence.frames.iter_mut().enumerate() {
        if !matches!(fixed.get(n), Some(Some(_))) {
            crate::optimize::corners::trim_corners(frame, &topology);
        }
    }
}

/// Stage 5's result: the coloured frames, and the lines drawn into them.
pub(super) struct Filled {
    pub images: Vec<Sprite>,
    /// Methods `bresenham` and `optimized`.
    pub lines: Option<LineSequence>,
    /// Method `optimized`.
    pub trace: Option<crate::optimize::Trace>,
}

/// Stage 5: the colours between the lines of every frame, by
/// [`Fill::frame`] (the one call of the fill stage; module doc of
/// [`crate::fill`]), and with `optimized` the fill's one-frame blinks held
/// still, frame by frame in order ([`steady_blinks`]). Frames of `nearest` and `rotsprite` are already
/// coloured and pass through. A locked frame of `optimized` is filled with
/// its initial lines: its image is replaced by the caller, and this way
/// it only holds source colours (a layered run decodes them).
///
/// `colours`: when the tween runs on a layered run's provenance sprite
/// ([`super::layers`]), the composite whose colours the provenance colours
/// stand for, so that the blinks are judged on the colours shown.
pub(super) fn fill(
    input: &TweenInput,
    prepared: &Prepared,
    (motion, maps): (&Motion, &[Vec<Option<Point>>]),
    rasterized: Rasterized,
    fixed: &[Option<FrameLines>],
    colours: Option<&Sprite>,
) -> Filled {
    let details =
        crate::fill::details::details(colours.unwrap_or(&input.source), &prepared.features);
    let mut fill = Fill {
        source: &input.source,
        features: &prepared.features,
        canvas: &input.canvas,
        attachments: &prepared.attached,
        details: &details,
        shown: colours,
        connect: None,
        shortest_attachments: input.deformation == Deformation::Stretch,
    };
    let connect = crate::fill::connect::Connect::new(&input.source, &prepared.features, &|c| {
        fill.shown_colour(c)
    });
    fill.connect = Some(&connect);
    let offset = input.canvas.offset();
    let frame = |n: usize, lines: &[RasterLine], initial: Option<&[RasterLine]>| {
        let targets = match motion.shapes.get(n) {
            Some((_, _, shape)) => {
                moved_pixels(&prepared.mesh, shape, &prepared.attached_barys, offset)
            }
            None => Vec::new(),
        };
        fill.frame(&FrameFill {
            map: maps.get(n).map_or(&[], |m| m.as_slice()),
            lines,
            initial,
            attachment_targets: &targets,
        })
    };
    match rasterized {
        Rasterized::Frames(images) => Filled {
            images,
            lines: None,
            trace: None,
        },
        Rasterized::Lines(sequence) => Filled {
            images: (sequence.frames.iter().enumerate())
                .map(|(n, f)| frame(n, &f.lines, None))
                .collect(),
            lines: Some(sequence),
            trace: None,
        },
        Rasterized::Thinned(thinned) => Filled {
            images: (thinned.iter().enumerate())
                .map(|(n, lines)| frame(n, lines, None))
                .collect(),
            lines: None,
            trace: None,
        },
        Rasterized::Optimized {
            mut lines,
            initial,
            trace,
        } => {
            // The moved lines keep the runs of their initial raster in the
            // line colours used by at most a dozen source pixels (issue 16).
            let small: Vec<crate::raster::Rgba> = (connect.detail_colours.iter())
                .filter(|c| connect.colours.binary_search(c).is_ok())
                .copied()
                .collect();
            for (n, (f, first)) in lines.frames.iter_mut().zip(&initial.frames).enumerate() {
                if matches!(fixed.get(n), Some(Some(_))) {
                    continue;
                }
                let lines = f.lines.iter_mut().zip(&first.lines);
                for ((l, r), feature) in lines.zip(&prepared.features.lines) {
                    l.colours = crate::raster::bresenham::keep_colour_runs(
                        l,
                        r,
                        feature.closed,
                        &|c| fill.shown_colour(c),
                        &|c| small.binary_search(&c).is_ok(),
                    );
                }
            }
            let drawn = |n: usize| {
                let first = initial.frames.get(n);
                match (fixed.get(n), first) {
                    (Some(Some(_)), Some(first)) => first,
                    _ => &lines.frames[n],
                }
            };
            let mut images: Vec<Sprite> = (0..lines.frames.len())
                .map(|n| {
                    let first = initial.frames.get(n);
                    frame(n, &drawn(n).lines, first.map(|s| s.lines.as_slice()))
                })
                .collect();
            let info: Vec<SteadyFrame<'_>> = (0..lines.frames.len())
                .map(|n| SteadyFrame {
                    map: maps.get(n).map_or(&[], |m| m.as_slice()),
                    lines: &drawn(n).lines,
                    free: !motion.shapes.get(n).is_none_or(|s| s.1)
                        && !matches!(fixed.get(n), Some(Some(_))),
                })
                .collect();
            let shown = |c: crate::raster::Rgba| match colours {
                None => same_colour(c),
                Some(real) => super::layers::decode(c)
                    .and_then(|i| real.pixels().get(i).copied())
                    .map_or(crate::raster::TRANSPARENT, same_colour),
            };
            steady_blinks(
                &mut images,
                &info,
                (&input.source, &prepared.features),
                &Steady {
                    keep_outline_blocks: input.deformation == Deformation::Stretch,
                    ..Steady::default()
                },
                &shown,
            );
            // The steady fill can cut a line the repair had kept whole:
            // the repair again (issue 16).
            for (img, f) in images.iter_mut().zip(&info) {
                if f.free {
                    connect.keep_lines_whole(img, f.lines, Some(f.map), &|v| fill.shown_colour(v));
                }
            }
            Filled {
                images,
                lines: Some(lines),
                trace: Some(trace),
            }
        }
    }
}

/// Stage 6: the frames in order, each locked frame's lines replaced by the
/// ones found in it (its image is replaced by [`super::tween_locked`] or
/// the layered run), and the [`Tween`].
pub(super) fn assemble(
    prepared: Prepared,
    motion: Motion,
    filled: Filled,
    fixed: Vec<Option<FrameLines>>,
    locked: Vec<LockReport>,
    timings: Timings,
) -> Tween {
    let Filled {
        images,
        mut lines,
        trace,
    } = filled;
    if let Some(sequence) = &mut lines {
        for (f, l) in sequence.frames.iter_mut().zip(fixed) {
            if let Some(l) = l {
                *f = l;
            }
        }
    }
    let frames = (motion.shapes.iter().zip(images))
        .map(|((frame, keyframe, _), image)| Frame {
            frame: *frame,
            keyframe: *keyframe,
            image,
        })
        .collect();
    Tween {
        frames,
        features: prepared.features,
        mesh: prepared.mesh,
        timings,
        lines,
        optimize_trace: trace,
        shapes: motion.shapes.into_iter().map(|(_, _, s)| s).collect(),
        locked,
    }
}

/// The Bresenham lines of one frame with their references (methods
/// `bresenham`, `optimized`, and `downsample` before thinning). With
/// `"deformation": "stretch"` the folds a shrink or squash made are
/// dropped ([`collapse_folds`]) and lines it brought side by side are
/// merged ([`crate::raster::collapse`]).
fn frame_lines(input: &TweenInput, prepared: &Prepared, shape: &[Point]) -> FrameLines {
    let (polylines, junctions) = deformed_polylines(
        &prepared.mesh,
        shape,
        &prepared.line_barys,
        &prepared.junction_barys,
        input.canvas.offset(),
    );
    let mut lines = rasterize_lines(
        &input.source,
        &prepared.features,
        &prepared.path_indices,
        &polylines,
        &junctions,
    );
    let junctions = crate::raster::bresenham::junction_pixels(&junctions);
    if input.deformation == Deformation::Stretch {
        collapse_folds(&mut lines, &prepared.features, &junctions);
        crate::raster::collapse::merge_collapsed(&mut lines, &prepared.features, &junctions);
    }
    FrameLines {
        lines,
        references: polylines,
        junctions,
    }
}

/// The canvas pixels where embedded source points land in a frame.
fn moved_pixels(
    mesh: &Mesh,
    shape: &[Point],
    barys: &[Bary],
    offset: crate::geom::Vector,
) -> Vec<Pixel> {
    barys
        .iter()
        .map(|b| (mesh.eval(shape, b) + offset).to_pixel())
        .collect()
}

/// Deformed polylines of every line and deformed junction centres, in canvas
/// coordinates.
fn deformed_polylines(
    mesh: &Mesh,
    shape: &[Point],
    line_barys: &[Vec<Bary>],
    junction_barys: &[Bary],
    offset: crate::geom::Vector,
) -> (Vec<Vec<Point>>, Vec<Point>) {
    let polylines = line_barys
        .iter()
        .map(|bs| bs.iter().map(|b| mesh.eval(shape, b) + offset).collect())
        .collect();
    let junctions = junction_barys
        .iter()
        .map(|b| mesh.eval(shape, b) + offset)
        .collect();
    (polylines, junctions)
}
