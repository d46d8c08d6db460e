//! The cameras of a fly-through (`render --fly-through ... --frames N`): the eye moves at
//! constant speed along a polyline of waypoints and looks a fixed distance ahead along it.

use crate::args::usage;
use anyhow::Result;
use firsthit_core::{
    Camera, MAX_CAMERA_DISTANCE,
    glam::{DQuat, DVec3},
};

/// `frames` cameras along the polyline `points` (at least two; the first and last frames sit
/// on its ends, the others evenly spaced by arc length), each looking towards the point
/// `ahead` mm further along the path (past the end, on along the direction of the path's last
/// `ahead` mm; where that point is the eye itself, as at the tip of a path that turns back,
/// along the leg the eye is on), with image `up`, `fov` and size `w` x `h`. Legs of zero
/// length are skipped; a path of zero length, or a point beyond the cameras' reach, is
/// refused. Without an `up`, [`default_up`]'s, which is returned beside them.
///
/// `carried`: the image up is `up` at the first frame only and is carried along the path
/// after that (each frame's the last one's turned as the view turned: a rotation-minimising
/// frame, as for a centre line that turns every way, where no one up clears every view);
/// without an `up`, [`default_up`]'s for the first leg and view alone.
#[allow(clippy::too_many_arguments)]
pub fn flight(
    points: &[DVec3],
    frames: u32,
    ahead: f64,
    up: Option<DVec3>,
    fov: f64,
    (w, h): (u32, u32),
    label: &str,
    carried: bool,
) -> Result<(Vec<Camera>, Option<DVec3>)> {
    if let Some(p) = points
        .iter()
        .find(|p| p.abs().max_element() > MAX_CAMERA_DISTANCE)
    {
        return Err(usage(format!(
            "{label}: point {:?} mm is farther than {MAX_CAMERA_DISTANCE} mm",
            p.to_array()
        )));
    }
    if up.is_some_and(|u| u.length_squared() == 0.0) {
        return Err(usage("--up 0,0,0: an image up needs a direction"));
    }
    let legs: Vec<(DVec3, DVec3)> = points
        .windows(2)
        .map(|p| (p[0], p[1]))
        .filter(|(a, b)| a.distance(*b) > 0.0)
        .collect();
    let total: f64 = legs.iter().map(|(a, b)| a.distance(*b)).sum();
    let (Some(&(first, _)), Some(&(_, end))) = (legs.first(), legs.last()) else {
        return Err(usage(format!(
            "{label}: the path has no length (its points are all the --eye)"
        )));
    };
    // The point at arc length `s` in 0..=total, and the direction of the leg it lies on (the
    // later leg at a vertex).
    let on_path = |s: f64| -> (DVec3, DVec3) {
        let mut left = s.max(0.0);
        for (i, &(a, b)) in legs.iter().enumerate() {
            let len = a.distance(b);
            if left < len || i + 1 == legs.len() {
                return (a + (b - a) * (left.min(len) / len), (b - a) / len);
            }
            left -= len;
        }
        (end, (end - first).normalize())
    };
    // Past the end: on along the path's last `ahead` mm (not a last leg that may be tiny).
    let beyond = {
        let back = on_path(total - ahead.min(total)).0;
        let d = end - back;
        if d.length() > 0.0 {
            d.normalize()
        } else {
            on_path(total).1
        }
    };
    let at = |s: f64| {
        if s <= total {
            on_path(s).0
        } else {
            end + beyond * (s - total)
        }
    };
    let arc = |i: u32| {
        if frames == 1 {
            0.0
        } else {
            total * f64::from(i) / f64::from(frames - 1)
        }
    };
    // The eye and view at arc length `s`.
    let look = |s: f64| {
        let eye = at(s);
        // Scaled by its largest component first: a look-ahead of 1e300 mm must not
        // overflow the length.
        let towards = at(s + ahead) - eye;
        let scale = towards.abs().max_element();
        let forward = if scale.is_finite() && scale > 1e-9 * ahead.clamp(1.0, 1e9) {
            (towards / scale).normalize()
        } else {
            on_path(s).1
        };
        (eye, forward)
    };
    let views: Vec<(DVec3, DVec3)> = (0..frames).map(|i| look(arc(i))).collect();
    let given = up.is_some();
    let judged = if carried { 1 } else { usize::MAX };
    let up = match up {
        Some(up) => up,
        None => default_up(
            &legs
                .iter()
                .take(judged)
                .map(|(a, b)| *b - *a)
                .collect::<Vec<_>>(),
            &views.iter().take(judged).map(|v| v.1).collect::<Vec<_>>(),
        )
        .ok_or_else(|| {
            usage(format!(
                "{label}: the path looks within {UP_CLEARANCE_DEGREES} degrees of superior \
                 (0,0,1), anterior (0,-1,0) and left (1,0,0) alike, so none of them serves \
                 as the image's up for every frame: give an --up across the path"
            ))
        })?,
    };
    let chosen = (!given).then_some(up);
    // Carried: along views every CARRY_STEP mm of the path (at most CARRY_STEPS of them,
    // whatever the frames), each turning the last one's up as the view turned; a frame's up
    // is that of the view before it, turned to the frame's.
    let steps = ((total / CARRY_STEP).ceil() as usize).clamp(1, CARRY_STEPS);
    let step = total / steps as f64;
    let (mut carry, mut last_view, mut done) = (up, views[0].1, 0usize);
    let mut cameras: Vec<Camera> = Vec::with_capacity(views.len());
    for (i, &(eye, forward)) in views.iter().enumerate() {
        let up = if carried && i > 0 {
            while done < steps && (done + 1) as f64 * step <= arc(i as u32) {
                done += 1;
                let view = look(done as f64 * step).1;
                carry = DQuat::from_rotation_arc(last_view, view) * carry;
                last_view = view;
            }
            DQuat::from_rotation_arc(last_view, forward) * carry
        } else {
            up
        };
        let camera = Camera::new(eye, eye + forward, up, fov, w, h).map_err(|e| {
            let e = match e {
                // --up is what to change.
                firsthit_core::Error::Camera { field: "up", value } if given => {
                    format!("--up {value} (give an --up across the path)")
                }
                e => e.to_string(),
            };
            usage(format!(
                "{label}: frame {i} (eye {:?} mm): {e}",
                eye.to_array()
            ))
        })?;
        if carried && i == 0 {
            // Squared to the first view by the camera.
            carry = camera.up();
        }
        cameras.push(camera);
    }
    Ok((cameras, chosen))
}

/// How far apart along the path a carried up is turned with the view, mm.
const CARRY_STEP: f64 = 0.25;
/// The most turns a carried up makes along a path (a longer path turns it further apart).
const CARRY_STEPS: usize = 20_000;

/// The least angle at which a fly-through may look past its default up (15 degrees): nearer,
/// the image turns fast about the view as the path bends past it.
const UP_CLEARANCE_DEGREES: f64 = 15.0;

/// The image up of a fly-through given none, the same for every frame (so that the image
/// does not jump between them): on a path whose every leg runs within 45 degrees of the
/// body's axis (down the aorta, the trachea), anterior (`0,-1,0`, LPS: the patient's front
/// at the top, as in the demo's angioscopy), else superior (`0,0,1`); where that one comes
/// within [`UP_CLEARANCE_DEGREES`] of a leg or of a frame's view, the other, then left
/// (`1,0,0`). Decided on the legs, not on which frames `--frames` samples, but for the
/// clearance. `None` if none of the three clears them all.
pub fn default_up(legs: &[DVec3], views: &[DVec3]) -> Option<DVec3> {
    let unit = |d: &[DVec3]| {
        d.iter()
            .filter_map(|d| d.try_normalize())
            .collect::<Vec<_>>()
    };
    let (legs, views) = (unit(legs), unit(views));
    let along_axis = legs
        .iter()
        .all(|d| d.dot(DVec3::Z).abs() >= 45f64.to_radians().cos());
    let order = if along_axis {
        [DVec3::NEG_Y, DVec3::Z, DVec3::X]
    } else {
        [DVec3::Z, DVec3::NEG_Y, DVec3::X]
    };
    let limit = UP_CLEARANCE_DEGREES.to_radians().cos();
    order
        .into_iter()
        .find(|up| legs.iter().chain(&views).all(|d| d.dot(*up).abs() < limit))
}

/// `v` rotated by `degrees` about `axis` (right-handed; any length but zero: scaled by its
/// largest component first, so that a huge or tiny `up` neither overflows nor underflows).
pub fn rotate(v: DVec3, axis: DVec3, degrees: f64) -> DVec3 {
    let axis = (axis / axis.abs().max_element()).normalize();
    DQuat::from_axis_angle(axis, degrees.to_radians()) * v
}

/// The `frames` cameras of a turntable (`render --turntable N`): the first at `eye`, each
/// next one's eye turned 360 / `frames` degrees further about `up` through `look_at` (to the
/// right, as `view`'s `orbit` turns it), so that the last frame leads back to the first;
/// `up`, the field of view and the size kept. Refused where a camera cannot be made (`up`
/// along the view: then along every frame's; an eye beyond the cameras' reach).
pub fn turntable(
    eye: DVec3,
    look_at: DVec3,
    up: DVec3,
    fov: f64,
    (w, h): (u32, u32),
    frames: u32,
) -> Result<Vec<Camera>, firsthit_core::Error> {
    (0..frames)
        .map(|k| {
            let eye = if k == 0 {
                eye
            } else {
                let degrees = 360.0 * f64::from(k) / f64::from(frames);
                look_at + rotate(eye - look_at, up, degrees)
            };
            Camera::new(eye, look_at, up, fov, w, h)
        })
        .collect()
}

/// The eye and the point looked at of a turntable's default view: the centre of the
/// volume's world bounding box (of its voxel centres) looked at from in front (anterior, -y,
/// made square to `up`), as the default view looks at it, but from far enough that the box
/// fits the picture at every angle of the turn about `up`: its distance from the axis and its
/// reach along it are what the picture must hold, however the box has turned. `None` where
/// `up` is zero or along the front view's axis (y), which a turn about it never leaves.
pub fn turntable_eye(
    volume: &firsthit_core::AnyVolume,
    fov: f64,
    up: DVec3,
    size: (u32, u32),
) -> Option<(DVec3, DVec3)> {
    turntable_eye_of(
        &firsthit_pipeline::experiments::corners(volume),
        fov,
        up,
        size,
    )
}

/// [`turntable_eye`] for the box `corners` span (a label map's groups').
pub fn turntable_eye_of(
    corners: &[DVec3],
    fov: f64,
    up: DVec3,
    (w, h): (u32, u32),
) -> Option<(DVec3, DVec3)> {
    let (lo, hi) = corners
        .iter()
        .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &p| {
            (lo.min(p), hi.max(p))
        });
    let centre = (lo + hi) * 0.5;
    let (axis, front) = turntable_axes(up)?;
    let (mut radius, mut reach) = (0.0_f64, 0.0_f64);
    for p in corners {
        let along = (*p - centre).dot(axis);
        reach = reach.max(along.abs());
        radius = radius.max((*p - centre - axis * along).length());
    }
    let tan_y = (fov.to_radians() * 0.5).tan();
    let tan_x = tan_y * f64::from(w) / f64::from(h);
    // As the front view's margin: 4 % around the box's near face.
    let distance = (reach / tan_y).max(radius / tan_x) * 1.04 + radius;
    Some((centre + front * distance, centre))
}

/// The axis of a turntable about `up` (unit) and the direction from the point looked at to
/// the default view's eye (anterior, -y, made square to it); `None` where `up` is zero, not
/// finite or along y, which the turn would look along.
pub fn turntable_axes(up: DVec3) -> Option<(DVec3, DVec3)> {
    if up.abs().max_element() == 0.0 || !up.is_finite() {
        return None;
    }
    let axis = (up / up.abs().max_element()).normalize();
    let front = DVec3::NEG_Y - axis * axis.dot(DVec3::NEG_Y);
    // A camera's own limit on an up along the view.
    (front.length() > 1e-9).then(|| (axis, front.normalize()))
}

/// The digits of the frame numbers of a fly-through of `frames` frames: 3, more from 1001.
pub fn digits(frames: usize) -> usize {
    frames.saturating_sub(1).to_string().len().max(3)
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

    /// [`flight`]'s cameras, 8 x 8 pixels with a 60 degree field of view.
    fn cameras(
        points: &[DVec3],
        frames: u32,
        ahead: f64,
        up: Option<DVec3>,
    ) -> Result<Vec<Camera>> {
        flight(
            points,
            frames,
            ahead,
            up,
            60.0,
            (8, 8),
            "--fly-through",
            false,
        )
        .map(|(c, _)| c)
    }

    fn path(points: &[[f64; 3]], frames: u32) -> Vec<Camera> {
        let points: Vec<DVec3> = points.iter().map(|&p| DVec3::from(p)).collect();
        cameras(&points, frames, 10.0, Some(DVec3::Z)).unwrap_or_else(|e| panic!("{e}"))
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
            Some(DVec3::Z),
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
        let e = cameras(&points, 5, 10.0, Some(DVec3::Z)).expect_err("no length");
        assert!(e.to_string().contains("no length"), "{e}");
        let up = [DVec3::ZERO, DVec3::new(0.0, 0.0, 50.0)];
        let e = cameras(&up, 5, 10.0, Some(DVec3::Z)).expect_err("along up");
        assert!(e.to_string().contains("--fly-through: frame 0"), "{e}");
    }

    /// Found by a review (a bug in the code): `render --help`'s own fly-through example
    /// (a first leg straight down z) failed, the default up 0,0,1 parallel to the view. A
    /// fly-through given no --up now takes anterior where it runs along the body's axis,
    /// left where it also runs front to back.
    #[test]
    fn a_fly_through_along_the_body_axis_defaults_to_anterior_up() {
        let points = [
            DVec3::new(30.0, 38.0, 36.0),
            DVec3::new(30.0, 38.0, 0.0),
            DVec3::new(36.0, 30.0, -40.0),
        ];
        let c = cameras(&points, 80, 10.0, None).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            c.iter().all(|c| c.up().dot(DVec3::NEG_Y) > 0.9),
            "{:?}",
            c[0].up()
        );
        // Across the body: superior, as everywhere else.
        let across = [DVec3::ZERO, DVec3::new(40.0, 0.0, 5.0)];
        let c = cameras(&across, 4, 10.0, None).unwrap_or_else(|e| panic!("{e}"));
        assert!(c.iter().all(|c| c.up().dot(DVec3::Z) > 0.99));
        // Along z and then along y: left, for every frame.
        let both = [
            DVec3::ZERO,
            DVec3::new(0.0, 0.0, 40.0),
            DVec3::new(0.0, 40.0, 40.0),
        ];
        let c = cameras(&both, 20, 1.0, None).unwrap_or_else(|e| panic!("{e}"));
        assert!(c.iter().all(|c| c.up().dot(DVec3::X) > 0.99));
        // A short vertical dip in a horizontal path: anterior whatever the frames (the
        // legs decide, not the frames that happen to fall on the dip).
        let dip = [
            DVec3::new(-50.0, 0.0, 8.0),
            DVec3::new(0.0, 0.0, 8.0),
            DVec3::ZERO,
            DVec3::new(50.0, 0.0, 0.0),
        ];
        for frames in [3, 7, 40] {
            let c = cameras(&dip, frames, 10.0, None).unwrap_or_else(|e| panic!("{e}"));
            assert!(
                c.iter().all(|c| c.up().dot(DVec3::NEG_Y) > 0.99),
                "{frames}"
            );
        }
        // Steep, 14 and 16 degrees off vertical (down and back): anterior both (superior
        // would put posterior at the top, and the film would turn over between the two).
        for degrees in [14f64, 16.0] {
            let steep = [
                DVec3::ZERO,
                DVec3::new(0.0, degrees.to_radians().tan(), -1.0) * 30.0,
            ];
            let c = cameras(&steep, 5, 10.0, None).unwrap_or_else(|e| panic!("{e}"));
            assert!(
                c.iter().all(|c| c.up().dot(DVec3::NEG_Y) > 0.9),
                "{degrees}"
            );
        }
        // Shallow (60 degrees off vertical): superior.
        let shallow = [
            DVec3::ZERO,
            DVec3::new(0.0, 60f64.to_radians().tan(), -1.0) * 30.0,
        ];
        let c = cameras(&shallow, 5, 10.0, None).unwrap_or_else(|e| panic!("{e}"));
        assert!(c.iter().all(|c| c.up().z > 0.3));
        // Along z, y and x in turn: none of the three fits, --up asked for.
        let all = [
            DVec3::ZERO,
            DVec3::new(0.0, 0.0, 40.0),
            DVec3::new(0.0, 40.0, 40.0),
            DVec3::new(40.0, 40.0, 40.0),
        ];
        let e = cameras(&all, 20, 1.0, None).expect_err("along z, y and x");
        assert!(
            e.to_string().contains("give an --up across the path"),
            "{e}"
        );
    }

    #[test]
    fn a_path_that_turns_back_looks_along_its_legs() {
        // Out 40 mm and back: at the tip the point 10 mm ahead is the eye itself.
        let c = path(
            &[[-20.0, 0.0, 0.0], [20.0, 0.0, 0.0], [-20.0, 0.0, 0.0]],
            17,
        );
        // Frame 7 is 35 mm out, 5 mm before the tip: 10 mm ahead is 5 mm back from it, the eye.
        assert!(c[7].eye().distance(DVec3::new(15.0, 0.0, 0.0)) < 1e-9);
        assert!(
            c[7].forward().distance(DVec3::X) < 1e-12,
            "{}",
            c[7].forward()
        );
        // At the tip and after: back along -x.
        assert!(c[8].forward().distance(-DVec3::X) < 1e-12);
        assert!(c[16].forward().distance(-DVec3::X) < 1e-12);
    }

    #[test]
    fn past_the_end_a_frame_looks_along_the_last_stretch_not_a_tiny_last_leg() {
        let c = path(&[[0.0, 0.0, 0.0], [20.0, 0.0, 0.0], [20.0, 1e-6, 0.0]], 5);
        for (i, c) in c.iter().enumerate() {
            assert!(
                c.forward().distance(DVec3::X) < 1e-6,
                "frame {i}: {}",
                c.forward()
            );
        }
    }

    #[test]
    fn look_ahead_of_any_size_gives_a_direction() {
        let points = [DVec3::ZERO, DVec3::new(30.0, 0.0, 0.0)];
        for ahead in [1e-300, 1e-12, 1e8, 1e300] {
            let c = cameras(&points, 4, ahead, Some(DVec3::Z))
                .unwrap_or_else(|e| panic!("{ahead}: {e}"));
            assert!(
                c.iter().all(|c| c.forward().distance(DVec3::X) < 1e-12),
                "{ahead}"
            );
        }
    }

    #[test]
    fn points_beyond_reach_are_refused_before_they_overflow() {
        let points = [DVec3::new(-1e200, 0.0, 0.0), DVec3::new(1e200, 0.0, 0.0)];
        let e = cameras(&points, 4, 10.0, Some(DVec3::Z)).expect_err("1e200");
        assert!(e.to_string().contains("farther than"), "{e}");
        let e = cameras(&[DVec3::ZERO, DVec3::X], 4, 10.0, Some(DVec3::ZERO)).expect_err("up zero");
        assert!(e.to_string().contains("--up 0,0,0"), "{e}");
    }

    #[test]
    fn a_turntable_circles_the_look_at_point_once_about_up() {
        let (eye, look_at, up) = (
            DVec3::new(3.0, -40.0, 7.0),
            DVec3::new(1.0, 2.0, 5.0),
            DVec3::new(0.2, 0.1, 1.0),
        );
        let n = 12;
        let cams = turntable(eye, look_at, up, 40.0, (32, 24), n).unwrap();
        assert_eq!(cams.len(), n as usize);
        assert_eq!(cams[0].eye(), eye);
        let axis = up.normalize();
        let offset = |c: &Camera| c.eye() - look_at;
        let radial = |v: DVec3| v - axis * axis.dot(v);
        for (k, c) in cams.iter().enumerate() {
            // Every eye as far from the point looked at, as high along up, looking at it.
            assert!((offset(c).length() - offset(&cams[0]).length()).abs() < 1e-9);
            assert!((axis.dot(offset(c)) - axis.dot(offset(&cams[0]))).abs() < 1e-9);
            assert!(
                c.forward().dot(-offset(c).normalize()) > 1.0 - 1e-12,
                "frame {k}"
            );
            // Each a twelfth of a turn on from the last, and the last one on to the first.
            let next = &cams[(k + 1) % n as usize];
            let (a, b) = (radial(offset(c)), radial(offset(next)));
            let angle = a.angle_between(b).to_degrees();
            assert!((angle - 30.0).abs() < 1e-9, "frame {k}: {angle} degrees");
            // About up in the right-handed sense: the eye moves to the image's right.
            assert!(a.cross(b).dot(axis) > 0.0, "frame {k}");
            assert!((next.eye() - c.eye()).dot(c.right()) > 0.0, "frame {k}");
        }
        // Up along the view is refused, as for one camera.
        assert!(turntable(eye, look_at, look_at - eye, 40.0, (8, 8), 3).is_err());
    }

    #[test]
    fn the_default_turntable_view_holds_the_volume_at_every_angle() {
        use firsthit_core::{AnyVolume, Volume, glam::DAffine3, glam::DMat3};
        // An oblique, anisotropic, off-centre volume, and a wide picture and a tall one.
        let affine = DAffine3::from_mat3_translation(
            DMat3::from_rotation_z(0.4) * DMat3::from_diagonal(DVec3::new(0.7, 1.3, 2.5)),
            DVec3::new(-20.0, 35.0, 60.0),
        );
        let dims = [30, 12, 9];
        let volume: AnyVolume = Volume::new(dims, vec![0u8; 30 * 12 * 9], affine)
            .unwrap()
            .into();
        let corners: Vec<DVec3> = (0..8)
            .map(|c| {
                affine.transform_point3(DVec3::new(
                    if c & 1 == 0 { 0.0 } else { 29.0 },
                    if c & 2 == 0 { 0.0 } else { 11.0 },
                    if c & 4 == 0 { 0.0 } else { 8.0 },
                ))
            })
            .collect();
        for (up, size, fov) in [
            (DVec3::Z, (64, 32), 30.0),
            (DVec3::Z, (20, 60), 60.0),
            (DVec3::new(1.0, 0.0, 1.0), (40, 40), 25.0),
            (DVec3::NEG_X, (50, 30), 90.0),
        ] {
            let (eye, look_at) = turntable_eye(&volume, fov, up, size).unwrap();
            let cams = turntable(eye, look_at, up, fov, size, 72).unwrap();
            let tan_y = (fov.to_radians() / 2.0).tan();
            let tan_x = tan_y * f64::from(size.0) / f64::from(size.1);
            let mut widest: f64 = 0.0;
            for (k, c) in cams.iter().enumerate() {
                for p in &corners {
                    let d = *p - c.eye();
                    let z = d.dot(c.forward());
                    assert!(z > 0.0, "{up} frame {k}: a corner behind the eye");
                    let (x, y) = (d.dot(c.right()) / z / tan_x, d.dot(c.up()) / z / tan_y);
                    assert!(
                        x.abs() < 1.0 && y.abs() < 1.0,
                        "{up} {size:?} frame {k}: {x} {y}"
                    );
                    widest = widest.max(x.abs()).max(y.abs());
                }
            }
            // Not drawn back further than it needs: the box fills the picture's width or
            // height at some angle, but for the margin and the near face's reach.
            assert!(
                widest > 0.6,
                "{up} {size:?}: at most {widest} of the picture"
            );
        }
        assert!(turntable_eye(&volume, 30.0, DVec3::Y, (8, 8)).is_none());
        assert!(turntable_eye(&volume, 30.0, DVec3::ZERO, (8, 8)).is_none());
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

    /// A carried up turns with the view and never about it: on a path up, back, left and
    /// down (legs along every axis, so that no one up clears them), each frame's up is
    /// square to its view and turns by no more than the view does; on a bend in one plane it
    /// stays the plane's normal.
    #[test]
    fn a_carried_up_turns_with_the_view() {
        let arch = [
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 40.0],
            [0.0, 30.0, 40.0],
            [30.0, 30.0, 40.0],
            [30.0, 30.0, 0.0],
        ]
        .map(DVec3::from);
        assert!(
            cameras(&arch, 40, 10.0, None).is_err(),
            "no one up clears the arch"
        );
        let (path, chosen) =
            flight(&arch, 40, 10.0, None, 60.0, (8, 8), "--fly-through", true).unwrap();
        assert!(chosen.is_some());
        for w in path.windows(2) {
            let turn = w[0].forward().angle_between(w[1].forward());
            let roll = w[0].up().angle_between(w[1].up());
            assert!(
                roll <= turn + 1e-9,
                "up turned {roll} for a view turned {turn}"
            );
            assert!(w[1].up().dot(w[1].forward()).abs() < 1e-12);
        }
        let bend: Vec<DVec3> = (0..=20)
            .map(|i| {
                let a = std::f64::consts::FRAC_PI_2 * f64::from(i) / 20.0;
                DVec3::new(25.0 * a.cos(), 25.0 * a.sin(), 6.0)
            })
            .collect();
        let (path, _) = flight(
            &bend,
            9,
            3.0,
            Some(DVec3::Z),
            60.0,
            (8, 8),
            "--fly-through",
            true,
        )
        .unwrap();
        for c in &path {
            assert!(c.up().distance(DVec3::Z) < 1e-12, "{:?}", c.up());
        }
        // Carried along the path, not from frame to frame: the last frame's up hardly
        // depends on how many frames there are (found by a review: 4 to 5 degrees apart).
        let last_up = |frames: u32| {
            let (path, _) = flight(
                &arch,
                frames,
                10.0,
                None,
                60.0,
                (8, 8),
                "--fly-through",
                true,
            )
            .unwrap();
            path.last().unwrap().up()
        };
        let few = last_up(4);
        for frames in [7, 40, 256] {
            let degrees = few.angle_between(last_up(frames)).to_degrees();
            assert!(
                degrees < 0.2,
                "{frames} frames: {degrees} degrees from 4 frames'"
            );
        }
    }
}
