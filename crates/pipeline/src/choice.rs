//! Renderers and stages by name: the one place a CLI flag becomes a monomorphised renderer.

use crate::{CellBased, Frame, Optimisations, Progress, Reference, RenderError, Renderer};
use firsthit_core::{AnyVolume, Camera, IsoSet, with_volume};
use firsthit_intersect::Intersector;
use firsthit_intersect::{Exact, Fast, Trivial};
use firsthit_octree::{
    DEFAULT_MACRO_CELL, MACRO_CELL_SIZES, MinMaxOctree, OctreeError, edges_for_spacing,
};
use firsthit_raster::Hull;
use firsthit_traversal::AmanatidesWoo;
use std::{fmt, str::FromStr};

/// Which renderer draws the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RendererKind {
    /// The conventional ray caster ([`Reference`]).
    Reference,
    /// The cell-based ray caster ([`CellBased`]).
    #[default]
    Cell,
}

/// Which ray/iso-surface intersection method is used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntersectionKind {
    /// [`Trivial`]: the centre of any boundary cell.
    Trivial,
    /// [`Fast`] with this many interpolations.
    Fast(u8),
    /// [`Exact`]: the first root of the cubic along the ray.
    Exact,
}

impl Default for IntersectionKind {
    fn default() -> Self {
        IntersectionKind::Fast(2)
    }
}

impl fmt::Display for IntersectionKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IntersectionKind::Trivial => f.write_str("trivial"),
            IntersectionKind::Fast(k) => write!(f, "fast:{k}"),
            IntersectionKind::Exact => f.write_str("exact"),
        }
    }
}

impl FromStr for IntersectionKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (name, arg) = s.split_once(':').map_or((s, None), |(n, a)| (n, Some(a)));
        match (name, arg) {
            ("trivial", None) => Ok(IntersectionKind::Trivial),
            ("exact", None) => Ok(IntersectionKind::Exact),
            ("fast", None) => Ok(IntersectionKind::Fast(2)),
            ("fast", Some(k)) => match k.parse::<u8>() {
                Ok(k @ 1..=64) => Ok(IntersectionKind::Fast(k)),
                _ => Err(format!(
                    "fast:{k}: the number of interpolations must be 1..=64"
                )),
            },
            _ => Err(format!(
                "{s}: unknown intersection method (known: trivial, fast, fast:K, exact)"
            )),
        }
    }
}

impl fmt::Display for RendererKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            RendererKind::Reference => "reference",
            RendererKind::Cell => "cell",
        })
    }
}

impl FromStr for RendererKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "reference" => Ok(RendererKind::Reference),
            "cell" => Ok(RendererKind::Cell),
            _ => Err(format!("{s}: unknown renderer (known: cell, reference)")),
        }
    }
}

/// A named combination of stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Choice {
    /// The renderer.
    pub renderer: RendererKind,
    /// Its intersection method.
    pub intersection: IntersectionKind,
    /// The cell-based renderer's macro-cell edge, in cells, along the finest-spaced axis (an
    /// axis with k times coarser voxels, k a power of two, gets 1/k of it: `edges_for_spacing`).
    pub macro_cell: u32,
    /// Whether the cell-based renderer trims macro-cells to their boundary cells.
    pub trim: bool,
    /// The cell-based renderer's further optimisations.
    pub opt: Optimisations,
}

impl Default for Choice {
    fn default() -> Self {
        Choice {
            renderer: RendererKind::default(),
            intersection: IntersectionKind::default(),
            macro_cell: DEFAULT_MACRO_CELL,
            trim: true,
            opt: Optimisations::default(),
        }
    }
}

/// The per-volume part of a [`Choice`]: the octree the cell-based renderer needs (built once
/// per volume and macro-cell size, whatever the thresholds), or nothing.
pub fn prepare(choice: Choice, volume: &AnyVolume) -> Result<Option<MinMaxOctree>, RenderError> {
    if choice.renderer != RendererKind::Cell {
        return Ok(None);
    }
    if !MACRO_CELL_SIZES.contains(&choice.macro_cell) {
        return Err(RenderError::MacroCellSize {
            size: choice.macro_cell,
        });
    }
    // Fewer cells along axes with thick slices, so that macro-cells are about cubic in mm.
    let edges =
        with_volume!(volume, v => edges_for_spacing(choice.macro_cell, v.spacing().to_array()));
    let tree = with_volume!(volume, v => MinMaxOctree::build_with_edges(v, edges));
    tree.map(Some).map_err(|e| match e {
        OctreeError::MacroCellSize(n) => RenderError::MacroCellSize { size: n },
        OctreeError::NoCells(dims) => RenderError::NoCells { dims },
    })
}

/// Renders `volume` with the stages `choice` names: the enum is matched here, once per frame,
/// and each arm runs fully monomorphised code. Builds the octree when the renderer needs one.
pub fn render(
    choice: Choice,
    volume: &AnyVolume,
    iso: &IsoSet,
    camera: &Camera,
    progress: &dyn Progress,
) -> Result<Frame, RenderError> {
    let octree = prepare(choice, volume)?;
    render_prepared(choice, volume, octree.as_ref(), iso, camera, progress)
}

/// [`render`] with the octree from [`prepare`] (for the cell-based renderer; built here if
/// `None`).
pub fn render_prepared(
    choice: Choice,
    volume: &AnyVolume,
    octree: Option<&MinMaxOctree>,
    iso: &IsoSet,
    camera: &Camera,
    progress: &dyn Progress,
) -> Result<Frame, RenderError> {
    match choice.intersection {
        IntersectionKind::Trivial => run(choice, volume, octree, iso, camera, progress, Trivial),
        IntersectionKind::Fast(k) => {
            run(choice, volume, octree, iso, camera, progress, Fast::new(k))
        }
        IntersectionKind::Exact => run(choice, volume, octree, iso, camera, progress, Exact),
    }
}

fn run<I: Intersector + Sync + Copy>(
    choice: Choice,
    volume: &AnyVolume,
    octree: Option<&MinMaxOctree>,
    iso: &IsoSet,
    camera: &Camera,
    progress: &dyn Progress,
    intersector: I,
) -> Result<Frame, RenderError> {
    match choice.renderer {
        RendererKind::Reference => {
            let r = Reference::new(AmanatidesWoo, intersector);
            with_volume!(volume, v => r.render(v, iso, camera, progress))
        }
        RendererKind::Cell => {
            let built;
            let tree = match octree {
                Some(t) => t,
                None => {
                    built = prepare(choice, volume)?.ok_or(RenderError::NoCells {
                        dims: volume.dims(),
                    })?;
                    &built
                }
            };
            let r = CellBased {
                macro_cells: tree,
                raster: Hull,
                walk: AmanatidesWoo,
                intersector,
                trim: choice.trim,
                opt: choice.opt,
            };
            with_volume!(volume, v => r.render(v, iso, camera, progress))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        assert_eq!(
            "fast".parse::<IntersectionKind>(),
            Ok(IntersectionKind::Fast(2))
        );
        assert_eq!(
            "fast:4".parse::<IntersectionKind>(),
            Ok(IntersectionKind::Fast(4))
        );
        assert!("fast:0".parse::<IntersectionKind>().is_err());
        assert!("exactish".parse::<IntersectionKind>().is_err());
        assert_eq!(IntersectionKind::Fast(3).to_string(), "fast:3");
        assert_eq!(
            "reference".parse::<RendererKind>(),
            Ok(RendererKind::Reference)
        );
    }
}
