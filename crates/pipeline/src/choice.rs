//! Renderers and stages by name: the one place a CLI flag becomes a monomorphised renderer.

use crate::{Frame, Progress, Reference, RenderError, Renderer};
use firsthit_core::{AnyVolume, Camera, IsoSet, with_volume};
use firsthit_intersect::{Exact, Fast, Trivial};
use firsthit_traversal::AmanatidesWoo;
use std::{fmt, str::FromStr};

/// Which renderer draws the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RendererKind {
    /// The conventional ray caster ([`Reference`]).
    #[default]
    Reference,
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
        })
    }
}

impl FromStr for RendererKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "reference" => Ok(RendererKind::Reference),
            _ => Err(format!("{s}: unknown renderer (known: reference)")),
        }
    }
}

/// A named combination of stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Choice {
    /// The renderer.
    pub renderer: RendererKind,
    /// Its intersection method.
    pub intersection: IntersectionKind,
}

/// Renders `volume` with the stages `choice` names: the enum is matched here, once per frame,
/// and each arm runs fully monomorphised code.
pub fn render(
    choice: Choice,
    volume: &AnyVolume,
    iso: &IsoSet,
    camera: &Camera,
    progress: &dyn Progress,
) -> Result<Frame, RenderError> {
    match (choice.renderer, choice.intersection) {
        (RendererKind::Reference, IntersectionKind::Trivial) => {
            let r = Reference::new(AmanatidesWoo, Trivial);
            with_volume!(volume, v => r.render(v, iso, camera, progress))
        }
        (RendererKind::Reference, IntersectionKind::Fast(k)) => {
            let r = Reference::new(AmanatidesWoo, Fast::new(k));
            with_volume!(volume, v => r.render(v, iso, camera, progress))
        }
        (RendererKind::Reference, IntersectionKind::Exact) => {
            let r = Reference::new(AmanatidesWoo, Exact);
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
