//! The cameras of a fly-through (`render --fly-through ... --frames N`): the eye moves at
//! constant speed along a polyline of waypoints and looks a fixed distance ahead along it.

use crate::args::usage;
use anyhow::Result;
use firsthit_core::{Camera, glam::DVec3};

/// `frames` cameras along the polyline `points` (at least two; the first and last frames sit
/// on its ends, the others evenly spaced by arc length), each looking at the point `ahead`
/// mm further along the path (past the end, along the last leg), with image `up`, `fov` and
/// size `w` x `h`. Legs of zero length are skipped; a path of zero length is refused.
pub fn cameras(
    points: &[DVec3],
    frames: u32,
    ahead: f64,
    up: DVec3,
    fov: f64,
    (w, h): (u32, u32),
) -> Result<Vec<Camera>> {
    let legs: Vec<(DVec3, DVec3)> = points
        .windows(2)
        .map(|p| (p[0], p[1]))
        .filter(|(a, b)| a.distance(*b) > 0.0)
        .collect();
    let total: f64 = legs.iter().map(|(a, b)| a.distance(*b)).sum();
    let Some(&(_, last_end)) = legs.last() else {
        return Err(usage(
            "--fly-through: the path has no length (its points are all the --eye)",
        ));
    };
    let last_dir = {
        let (a, b) = legs[legs.len() - 1];
        (b - a).normalize()
    };
    // The point at arc length `s` (beyond the end, along the last leg).
    let at = |s: f64| {
        let mut left = s;
        for &(a, b) in &legs {
            let len = a.distance(b);
            if left <= len {
                return a + (b - a) * (left / len);
            }
            left -= len;
        }
        last_end + last_dir * left
    };
    (0..frames)
        .map(|i| {
            let s = if frames == 1 {
                0.0
            } else {
                total * f64::from(i) / f64::from(frames - 1)
            };
            let eye = at(s);
            Camera::new(eye, at(s + ahead), up, fov, w, h).map_err(|e| {
                usage(format!(
                    "--fly-through: frame {i} (eye {:?} mm): {e}",
                    eye.to_array()
                ))
            })
        })
        .collect()
}

/// `path` with the frame number `i` before its extension, zero-padded to `digits`:
/// `fly.png` -> `fly-007.png`.
pub fn numbered(path: &std::path::Path, i: usize, digits: usize) -> std::path::PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = match path.extension() {
        Some(ext) => format!("{stem}-{i:0digits$}.{}", ext.to_string_lossy()),
        None => format!("{stem}-{i:0digits$}"),
    };
    path.with_file_name(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(points: &[[f64; 3]], frames: u32) -> Vec<Camera> {
        let points: Vec<DVec3> = points.iter().map(|&p| DVec3::from(p)).collect();
        cameras(&points, frames, 10.0, DVec3::Z, 60.0, (8, 8)).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn frames_are_evenly_spaced_along_the_polyline_from_end_to_end() {
        // Legs of 30 and 40 mm (a right angle), and a zero-length leg in between.
        let c = path(
            &[
                [0.0, 0.0, 0.0],
                [30.0, 0.0, 0.0],
                [30.0, 0.0, 0.0],
                [30.0, 40.0, 0.0],
            ],
            8,
        );
        assert_eq!(c.len(), 8);
        assert!(c[0].eye().distance(DVec3::ZERO) < 1e-12);
        assert!(c[7].eye().distance(DVec3::new(30.0, 40.0, 0.0)) < 1e-9);
        // 70 mm in 7 steps: 10 mm apart along the path.
        assert!(c[2].eye().distance(DVec3::new(20.0, 0.0, 0.0)) < 1e-9);
        assert!(c[4].eye().distance(DVec3::new(30.0, 10.0, 0.0)) < 1e-9);
    }

    #[test]
    fn each_frame_looks_ahead_along_the_path() {
        let c = path(&[[0.0, 0.0, 0.0], [30.0, 0.0, 0.0], [30.0, 40.0, 0.0]], 8);
        // On the first leg, far from the corner: along +x.
        assert!(c[0].forward().distance(DVec3::X) < 1e-12);
        // 5 mm before the corner: towards the point 5 mm past it.
        let want = (DVec3::new(30.0, 5.0, 0.0) - DVec3::new(25.0, 0.0, 0.0)).normalize();
        let before = cameras(
            &[
                DVec3::ZERO,
                DVec3::new(30.0, 0.0, 0.0),
                DVec3::new(30.0, 40.0, 0.0),
            ],
            15,
            10.0,
            DVec3::Z,
            60.0,
            (8, 8),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        // 70 mm in 14 steps of 5 mm: frame 5 is at 25 mm.
        assert!(before[5].forward().distance(want) < 1e-9);
        // The last frame looks on along the last leg.
        assert!(c[7].forward().distance(DVec3::Y) < 1e-12);
    }

    #[test]
    fn a_path_without_length_or_along_up_is_refused_by_name() {
        let points = [DVec3::ONE, DVec3::ONE];
        let e = cameras(&points, 5, 10.0, DVec3::Z, 60.0, (8, 8)).expect_err("no length");
        assert!(e.to_string().contains("no length"), "{e}");
        let up = [DVec3::ZERO, DVec3::new(0.0, 0.0, 50.0)];
        let e = cameras(&up, 5, 10.0, DVec3::Z, 60.0, (8, 8)).expect_err("along up");
        assert!(e.to_string().contains("--fly-through: frame 0"), "{e}");
    }

    #[test]
    fn numbered_names_keep_folder_and_extension() {
        let p = std::path::Path::new("out/fly.png");
        assert_eq!(
            numbered(p, 7, 3),
            std::path::PathBuf::from("out/fly-007.png")
        );
        assert_eq!(
            numbered(std::path::Path::new("d"), 12, 2),
            std::path::PathBuf::from("d-12")
        );
    }
}
