//! `pixtween inspect SPRITE.png --out overlay.png`: why a sprite animates
//! the way it does.

use std::path::PathBuf;

use crate::error::{Error, Result};
use crate::lines::{FeatureSet, FeatureSource};
use crate::mesh::{Mesh, MeshParams};
use crate::protocol::Limits;
use crate::raster::io::{read_png, write_png_atomic};

#[derive(Debug, clap::Args)]
pub struct InspectArgs {
    /// The sprite (PNG).
    pub sprite: PathBuf,
    /// Where to write the overlay PNG (replaced atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Outline threshold: pixels with R, G and B at or below it are outline
    /// (default: automatic).
    #[arg(long, conflicts_with = "mask")]
    pub threshold: Option<u8>,
    /// A mask image: its opaque pixels are the outline pixels.
    #[arg(long)]
    pub mask: Option<PathBuf>,
}

/// The text summary printed by `inspect`.
pub fn summary(features: &FeatureSet, mesh: &Mesh) -> String {
    let closed = features.lines.iter().filter(|l| l.closed).count();
    let ends = features
        .lines
        .iter()
        .filter(|l| !l.closed)
        .map(|l| usize::from(l.start_junction.is_none()) + usize::from(l.end_junction.is_none()))
        .sum::<usize>();
    let threshold = features
        .threshold
        .map_or_else(|| "mask".to_string(), |t| t.to_string());
    let feature_pixels = features.feature_mask.iter().filter(|b| **b).count();
    format!(
        "threshold: {threshold}\nfeature pixels: {feature_pixels}\nlines: {} ({} open, {closed} closed loops)\njunctions: {}\nends: {ends}\nmesh: {} vertices, {} triangles\n",
        features.lines.len(),
        features.lines.len() - closed,
        features.junctions.len(),
        mesh.vertices.len(),
        mesh.triangles.len()
    )
}

/// Why [`FeatureSource::Auto`] chose its pixels: the dark cluster, then
/// what the structure pass ([`crate::lines::structure`]) added and dropped.
pub fn auto_summary(sprite: &crate::raster::Sprite) -> String {
    let (t, mask, st) = crate::lines::extract::auto_mask(sprite);
    let style = if t.is_some() {
        "near-black outline (dark cluster kept, structure adds lines that do not touch it)"
    } else {
        "coloured lines (structure only)"
    };
    let dark = t.map_or(0, |t| {
        crate::lines::extract::threshold_mask(sprite, t)
            .iter()
            .filter(|b| **b)
            .count()
    });
    let raw = mask.iter().filter(|b| **b).count();
    format!(
        "style: {style}\ndark cluster: {} ({dark} pixels)\nstructure (thin runs darker than both sides, lines.structure): {} thin dark pixels, {} on the silhouette boundary (of {}, {} in the dark cluster), {} more taken as the silhouette's ring of coloured line art (darker than the interior it borders, or one-pixel strands); dropped: {} dithering, {} staircase fillers (L corners lighter than both arms), {} specks (groups < {}), {} touching the dark cluster's lines, {} of a small detail's colour (used by <= {} pixels), {} that would make a 2x2 block; added: {}\nraw feature pixels: {raw} in {} colours (before cleaning)\n",
        t.map_or_else(|| "none".to_string(), |t| format!("max(R, G, B) <= {t}")),
        st.candidates,
        st.ring,
        st.boundary,
        st.boundary_dark,
        st.ring_added,
        st.dither,
        st.fillers,
        st.specks,
        crate::lines::structure::MIN_GROUP,
        st.touching,
        st.details,
        crate::lines::structure::DETAIL_PIXELS,
        st.blocks,
        st.added,
        st.colours
    )
}

pub fn run(args: &InspectArgs) -> Result<i32> {
    let limits = Limits::default();
    let sprite = read_png(&args.sprite, &limits)?;
    if sprite.opaque_count() == 0 {
        return Err(Error::image(
            &args.sprite,
            "the sprite is fully transparent",
        ));
    }
    let source = match (&args.mask, args.threshold) {
        (Some(path), _) => {
            let mask = read_png(path, &limits)?;
            if (mask.width(), mask.height()) != (sprite.width(), sprite.height()) {
                return Err(Error::image(path, "the mask must have the sprite's size"));
            }
            FeatureSource::Mask(mask)
        }
        (None, Some(t)) => FeatureSource::Threshold(t),
        (None, None) => FeatureSource::Auto,
    };
    let features = crate::lines::extract(&sprite, &source)?;
    if source == FeatureSource::Auto {
        out!("{}", auto_summary(&sprite));
    }
    let built = crate::mesh::build(&sprite, &[], &MeshParams::default())?;
    let img = crate::raster::overlay::overlay(&sprite, &features, &built.mesh);
    write_png_atomic(&args.out, &img)?;
    out!("{}", summary(&features, &built.mesh));
    outln!("overlay: {}", args.out.display());
    Ok(0)
}
