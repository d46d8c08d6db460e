use super::*;
use proptest::prelude::*;

/// A volume of `dims` voxels at `spacing` (origin at voxel 0), 300 where `inside(world)`
/// holds and 0 elsewhere, thresholded at 150 (so the lumen is class 1).
fn tube(dims: [usize; 3], spacing: DVec3, inside: impl Fn(DVec3) -> bool) -> (Volume<i16>, IsoSet) {
    let mut data = Vec::with_capacity(dims.iter().product());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let p = as_dvec([i, j, k]) * spacing;
                data.push(if inside(p) { 300 } else { 0 });
            }
        }
    }
    let volume = Volume::with_spacing(dims, data, spacing, DVec3::ZERO).unwrap();
    (volume, IsoSet::new(&[150.0]).unwrap())
}

/// The squared distance transform by brute force: to the nearest voxel outside the mask.
fn brute_distances(dims: [usize; 3], mask: &[bool], spacing: DVec3) -> Vec<f64> {
    let at = |l: usize| as_dvec([l % dims[0], l / dims[0] % dims[1], l / (dims[0] * dims[1])]);
    (0..mask.len())
        .map(|l| {
            (0..mask.len())
                .filter(|&o| !mask[o])
                .map(|o| ((at(l) - at(o)) * spacing).length_squared())
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

fn fill_of(dims: [usize; 3], mask: &[bool], start: [usize; 3]) -> Fill {
    let idx = |v: [usize; 3]| v[0] + dims[0] * (v[1] + dims[1] * v[2]);
    Fill::from(dims, start, &|v| mask[idx(v)])
}

/// The voxels face-connected to `start` in `mask`, by a plain breadth-first search.
fn brute_component(dims: [usize; 3], mask: &[bool], start: [usize; 3]) -> Vec<bool> {
    let idx = |v: [usize; 3]| v[0] + dims[0] * (v[1] + dims[1] * v[2]);
    let mut seen = vec![false; mask.len()];
    let mut queue = std::collections::VecDeque::new();
    if mask[idx(start)] {
        seen[idx(start)] = true;
        queue.push_back(start);
    }
    while let Some(v) = queue.pop_front() {
        for a in 0..3 {
            for step in [-1i64, 1] {
                let c = v[a] as i64 + step;
                if c < 0 || c >= dims[a] as i64 {
                    continue;
                }
                let mut n = v;
                n[a] = c as usize;
                if mask[idx(n)] && !seen[idx(n)] {
                    seen[idx(n)] = true;
                    queue.push_back(n);
                }
            }
        }
    }
    seen
}

fn grid() -> impl Strategy<Value = ([usize; 3], Vec<bool>, [usize; 3])> {
    (1usize..7, 1usize..7, 1usize..7).prop_flat_map(|(x, y, z)| {
        (
            Just([x, y, z]),
            proptest::collection::vec(proptest::bool::weighted(0.7), x * y * z),
            (0..x, 0..y, 0..z).prop_map(|(i, j, k)| [i, j, k]),
        )
    })
}

proptest! {
    /// The separable transform over a component's box is the brute-force one over the whole
    /// volume, on any mask and spacings, the volume's border no wall; the margin beyond the
    /// volume is no lumen (0).
    #[test]
    fn distances_are_those_of_brute_force(
        (dims, mask, start) in grid(),
        spacing in (0.2f64..3.0, 0.2f64..3.0, 0.2f64..3.0),
    ) {
        let spacing = DVec3::new(spacing.0, spacing.1, spacing.2);
        // The component of `start` (if it is in the mask) in its own box; every other voxel
        // of the volume is wall.
        let fill = fill_of(dims, &mask, start);
        prop_assume!(fill.count > 0);
        let component = brute_component(dims, &mask, start);
        let boxed = Boxed::new(dims, &fill);
        let got = boxed.distances(&fill, spacing);
        let want = brute_distances(dims, &component, spacing);
        for (l, &w) in want.iter().enumerate() {
            let v = [l % dims[0], l / dims[0] % dims[1], l / (dims[0] * dims[1])];
            if !(0..3).all(|a| boxed.lo[a] <= v[a] as i64 && (v[a] as i64) < boxed.lo[a] + boxed.dims[a] as i64) {
                prop_assert!(!component[l], "lumen voxel {:?} out of the box", v);
                continue;
            }
            let g = got[boxed.local(v)];
            prop_assert_eq!(boxed.global(boxed.local(v)), Some(v));
            if !component[l] {
                prop_assert_eq!(g, 0.0);
            } else if w.is_infinite() {
                prop_assert!(g.is_infinite(), "voxel {l}: {g} for no wall");
            } else {
                prop_assert!((f64::from(g) - w).abs() <= 1e-5 * w.max(1.0), "voxel {l}: {g} against {w}");
            }
        }
        for (l, &g) in got.iter().enumerate() {
            if boxed.global(l).is_none() {
                prop_assert_eq!(g, 0.0, "margin voxel {}", l);
            }
        }
    }

    /// The run-by-run fill finds the face-connected component a breadth-first search does,
    /// and its box.
    #[test]
    fn the_fill_is_the_connected_component((dims, mask, start) in grid()) {
        let fill = fill_of(dims, &mask, start);
        let want = brute_component(dims, &mask, start);
        let mut count = 0;
        for (l, &w) in want.iter().enumerate() {
            let v = [l % dims[0], l / dims[0] % dims[1], l / (dims[0] * dims[1])];
            prop_assert_eq!(fill.contains(v), w, "voxel {:?}", v);
            if w {
                count += 1;
                for (a, &c) in v.iter().enumerate() {
                    prop_assert!(fill.lo[a] <= c && c <= fill.hi[a]);
                }
            }
        }
        prop_assert_eq!(fill.count, count);
    }
}

/// In a straight tube at anisotropic spacing, from an eye near the wall: the way keeps to
/// the axis (within half the coarsest spacing) once a radius from its ends.
#[test]
fn a_straight_tube_is_followed_along_its_axis() {
    let spacing = DVec3::new(0.7, 0.9, 1.6);
    let axis = |z: f64| DVec3::new(12.0, 13.0, z);
    let (volume, iso) = tube([36, 30, 40], spacing, |p| {
        (p - axis(p.z)).truncate().length() < 6.0
    });
    let eye = DVec3::new(16.0, 15.0, 4.0);
    let end = DVec3::new(9.0, 11.0, 58.0);
    let c = centreline(&volume, &iso, &[eye, end]).unwrap();
    assert_eq!(c.class, 1);
    assert_eq!(c.points[0], eye);
    assert_eq!(*c.points.last().unwrap(), end);
    let mut checked = 0;
    for p in &c.points {
        if p.z > 14.0 && p.z < 48.0 {
            let off = (*p - axis(p.z)).truncate().length();
            assert!(off < 0.8, "{p:?} is {off} mm off the axis");
            checked += 1;
        }
    }
    assert!(checked > 15, "{checked} points checked");
    // Narrowest where it starts, near the wall: the eye's voxel is 1.66 mm from the nearest
    // voxel outside (16.1, 15.3 against the axis at 12, 13 and a radius of 6).
    let (narrow, at) = c.narrowest.unwrap();
    assert!((narrow - 1.664).abs() < 1e-3, "{:?}", c.narrowest);
    assert!(at.distance(eye) < 1.0, "{:?}", c.narrowest);
}

/// A tube bent through a quarter circle of radius 30 mm: the way stays within a voxel of its
/// centre line away from the ends, and its length is the centre line's within 3 %.
#[test]
fn a_bent_tube_is_followed_round_its_bend() {
    let centre = DVec3::new(4.0, 4.0, 10.0);
    let radius = 30.0;
    let on_arc = |p: DVec3| {
        let d = (p - centre).truncate();
        d.x >= 0.0 && d.y >= 0.0
    };
    let off_arc = |p: DVec3| {
        let d = (p - centre).truncate();
        ((d.length() - radius).powi(2) + (p.z - centre.z).powi(2)).sqrt()
    };
    let (volume, iso) = tube([44, 44, 21], DVec3::ONE, |p| on_arc(p) && off_arc(p) < 5.0);
    let eye = centre + DVec3::new(radius, 1.0, 0.0);
    let end = centre + DVec3::new(1.0, radius, 0.0);
    let c = centreline(&volume, &iso, &[eye, end]).unwrap();
    let mut checked = 0;
    for p in &c.points {
        let d = (*p - centre).truncate();
        // Away from the ends (the arc's first and last 6 mm).
        if d.x > 6.0 && d.y > 6.0 {
            assert!(off_arc(*p) < 1.0, "{p:?} is {} mm off the arc", off_arc(*p));
            checked += 1;
        }
    }
    assert!(checked > 20, "{checked} points checked");
    let arc = std::f64::consts::FRAC_PI_2 * radius;
    // The ends lie 1 mm short of the arc's ends: the way is about 2 mm shorter.
    let want = arc - 2.0;
    assert!(
        (c.length() - want).abs() < 0.03 * want,
        "{} mm against {want} mm",
        c.length()
    );
}

/// A waypoint in the lumen passes through it: a U of two legs and a bridge, from one leg to
/// the other through a waypoint on the bridge, not the direct way.
#[test]
fn waypoints_are_passed_in_turn() {
    let (volume, iso) = tube([40, 16, 40], DVec3::ONE, |p| {
        let legs = (p.x - 8.0).abs() < 3.0 || (p.x - 30.0).abs() < 3.0;
        let bridge = (p.z - 34.0).abs() < 3.0 && (8.0..=30.0).contains(&p.x);
        let base = (p.z - 6.0).abs() < 3.0 && (8.0..=30.0).contains(&p.x);
        (p.y - 8.0).abs() < 3.0 && p.z > 2.0 && p.z < 38.0 && (legs || bridge || base)
    });
    let eye = DVec3::new(8.0, 8.0, 20.0);
    let end = DVec3::new(30.0, 8.0, 20.0);
    let over = DVec3::new(19.0, 8.0, 34.0);
    let direct = centreline(&volume, &iso, &[eye, end]).unwrap();
    let via = centreline(&volume, &iso, &[eye, over, end]).unwrap();
    let top = |c: &Centreline| c.points.iter().map(|p| p.z).fold(f64::MIN, f64::max);
    let bottom = |c: &Centreline| c.points.iter().map(|p| p.z).fold(f64::MAX, f64::min);
    // Both ways are the same length by symmetry; the waypoint chooses the bridge.
    assert!(
        top(&via) > 33.0 && bottom(&via) > 15.0,
        "{}..{}",
        bottom(&via),
        top(&via)
    );
    assert!(
        (bottom(&direct) < 7.0) != (top(&direct) > 33.0),
        "one way or the other"
    );
    assert!(via.points.iter().any(|p| p.distance(over) < 1.0));
    assert_eq!(via.moved, vec![0.0, 0.0, 0.0]);
}

/// What cannot be followed is refused, naming the point and why.
#[test]
fn points_outside_the_lumen_are_refused() {
    let (volume, iso) = tube([30, 30, 20], DVec3::ONE, |p| {
        (p.truncate() - DVec3::new(8.0, 8.0, 0.0).truncate()).length() < 4.0
            || (p.truncate() - DVec3::new(22.0, 22.0, 0.0).truncate()).length() < 4.0
    });
    let eye = DVec3::new(8.0, 8.0, 2.0);
    let e = centreline(&volume, &iso, &[eye, DVec3::new(22.0, 22.0, 16.0)]).unwrap_err();
    assert!(
        matches!(
            e,
            LumenError::NotConnected {
                point: 1,
                separate: true,
                ..
            }
        ),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "waypoint 1 22,22,16 mm (value 300) is not in the eye's lumen (the voxels of values 150 and above connected to the eye's): it is in another region of such values, cut off from the eye's"
    );
    let e = centreline(&volume, &iso, &[eye, DVec3::new(15.0, 15.0, 10.0)]).unwrap_err();
    assert!(
        matches!(
            e,
            LumenError::NotConnected {
                separate: false,
                ..
            }
        ),
        "{e:?}"
    );
    // Within three voxels of the lumen is near enough.
    let c = centreline(&volume, &iso, &[eye, DVec3::new(8.0, 14.0, 16.0)]).unwrap();
    assert_eq!(c.moved.len(), 2);
    assert!((c.moved[1] - 3.0).abs() < 1e-9, "{:?}", c.moved);
    let e = centreline(&volume, &iso, &[eye, DVec3::new(8.0, 8.0, 19.5)]).unwrap_err();
    assert!(matches!(e, LumenError::Outside { point: 1, .. }), "{e:?}");
    let e = centreline(&volume, &iso, &[DVec3::new(f64::NAN, 0.0, 0.0)]).unwrap_err();
    assert!(matches!(e, LumenError::Outside { point: 0, .. }), "{e:?}");
    // The outside of the tubes is a lumen too (class 0), cut in two by nothing.
    let c = centreline(
        &volume,
        &iso,
        &[DVec3::new(1.0, 28.0, 10.0), DVec3::new(28.0, 1.0, 10.0)],
    )
    .unwrap();
    assert_eq!(c.class, 0);
    assert_eq!(class_range(&iso, 0), "below 150");
}

#[test]
fn class_ranges_are_named() {
    let iso = IsoSet::new(&[150.0, 1100.5]).unwrap();
    assert_eq!(class_range(&iso, 0), "below 150");
    assert_eq!(class_range(&iso, 1), "150 to 1100.5");
    assert_eq!(class_range(&iso, 2), "1100.5 and above");
}

/// Checks the way from the first of `picks` (fractions of the grid) through the others on
/// a volume of 300 where `mask` holds, 0 elsewhere, at `spacing` with x sheared along z: an
/// error, or a way from the eye whose every point lies in the eye's class, whose segments
/// (but the first and last, from and to a given point) stay in it, and whose steps are short.
fn check_way(
    dims: [usize; 3],
    mask: &[bool],
    spacing: (f64, f64, f64),
    shear: f64,
    picks: &[(f64, f64, f64)],
) -> Result<(), TestCaseError> {
    let data: Vec<i16> = mask.iter().map(|&m| if m { 300 } else { 0 }).collect();
    let mut affine =
        firsthit_core::glam::DAffine3::from_scale(DVec3::new(spacing.0, spacing.1, spacing.2));
    affine.matrix3.z_axis.x = shear * spacing.2;
    affine.translation = DVec3::new(-3.0, 7.0, 1.5);
    let Ok(volume) = Volume::new(dims, data, affine) else {
        return Ok(());
    };
    let iso = IsoSet::new(&[150.0]).unwrap();
    let hi = as_dvec(dims) - DVec3::ONE;
    let points: Vec<DVec3> = picks
        .iter()
        .map(|&(a, b, c)| affine.transform_point3(DVec3::new(a, b, c) * hi))
        .collect();
    match centreline(&volume, &iso, &points) {
        Err(e) => {
            let text = e.to_string();
            prop_assert!(!text.is_empty());
            if !volume.has_cells() {
                prop_assert!(matches!(e, LumenError::Outside { .. }), "{e:?}");
            }
        }
        Ok(way) => {
            prop_assert_eq!(way.points[0], points[0]);
            prop_assert_eq!(way.moved.len(), points.len());
            let to_index = volume.world_to_voxel();
            for p in &way.points {
                let q = to_index.transform_point3(*p);
                prop_assert_eq!(iso.class(volume.sample(q.as_vec3())), way.class, "{:?}", q);
            }
            // A step of the way is at most a few voxel diagonals (smoothing moves a
            // point by less than that from its voxel).
            let diagonal = (affine.matrix3 * DVec3::ONE)
                .length()
                .max((affine.matrix3 * DVec3::new(1.0, 1.0, -1.0)).length());
            for w in way.points.windows(2) {
                prop_assert!(w[0].distance(w[1]) <= 4.0 * diagonal, "{:?}", w);
            }
            prop_assert!(way.length().is_finite());
            prop_assert!(
                way.narrowest.is_none_or(|n| n.0 > 0.0),
                "{:?}",
                way.narrowest
            );
            // Every segment but the first and last (from and to a given point) in the
            // lumen's class, sampled finely.
            let n = way.points.len();
            for (i, w) in way.points.windows(2).enumerate() {
                if i == 0 || i + 2 == n {
                    continue;
                }
                let (a, b) = (
                    to_index.transform_point3(w[0]),
                    to_index.transform_point3(w[1]),
                );
                for t in 0..=16 {
                    let q = a + (b - a) * (f64::from(t) / 16.0);
                    prop_assert_eq!(
                        iso.class(volume.sample(q.as_vec3())),
                        way.class,
                        "segment {} at {:?}",
                        i,
                        q
                    );
                }
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// Any small volume, spacing, shear and points within it: [`check_way`].
    #[test]
    fn any_way_found_stays_in_the_lumen(
        (dims, mask, _) in grid(),
        spacing in (0.3f64..3.0, 0.3f64..3.0, 0.3f64..3.0),
        shear in -0.4f64..0.4,
        picks in proptest::collection::vec((0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0), 1..4),
    ) {
        check_way(dims, &mask, spacing, shear, &picks)?;
    }
}

/// Found by `any_way_found_stays_in_the_lumen` (a bug in the code): a smoothed point was
/// kept when its segments' samples, a quarter voxel apart, were in the class, but the
/// segment dipped out between two of them, across a face of two lumen corners and two
/// others. Now a smoothed point's segments must lie in cells wholly of the class.
#[test]
fn regression_a_smoothed_segment_dipping_out_between_samples() {
    let mask = [
        false, false, false, false, false, false, false, false, true, true, true, true, true,
        false, false, true, false, true, true, true,
    ];
    check_way(
        [2, 2, 5],
        &mask,
        (2.523903771777977, 2.6939003814128593, 1.7755834204586092),
        -0.13303123945091366,
        &[
            (0.11340866568282455, 0.519494394214672, 0.8506026070193816),
            (0.6908910935303814, 0.2494422100124115, 0.9629615304499518),
        ],
    )
    .unwrap();
}

/// A wall one voxel thick along a diagonal (a dissection's flap) is not jumped: the way from
/// one side to the other goes round its end, where the two sides join (found by a review:
/// edge steps crossed it).
#[test]
fn a_thin_diagonal_wall_is_not_crossed() {
    let (volume, iso) = tube([40, 40, 5], DVec3::ONE, |p| {
        let (i, j, k) = (p.x as i64, p.y as i64, p.z as i64);
        let band = (1..=3).contains(&k) && (i - j).abs() <= 3 && (4..=66).contains(&(i + j));
        band && !(i == j && i + j <= 60)
    });
    let (eye, end) = (DVec3::new(17.0, 15.0, 2.0), DVec3::new(15.0, 17.0, 2.0));
    let c = centreline(&volume, &iso, &[eye, end]).unwrap();
    // Round the flap's end at i + j = 60 and back: at least 2 x 28 / sqrt(2) = 39.6 mm (the
    // way across is 2.8 mm).
    assert!(c.length() > 39.6, "{} mm", c.length());
    let to_index = volume.world_to_voxel();
    for w in c.points.windows(2) {
        for t in 0..=16 {
            let q = to_index.transform_point3(w[0] + (w[1] - w[0]) * (f64::from(t) / 16.0));
            assert_eq!(iso.class(volume.sample(q.as_vec3())), 1, "{w:?} at {q:?}");
        }
    }
}

/// Two tubes side by side with a one-voxel wall between: a waypoint in the other is refused
/// although lumen voxels of the eye's lie within reach of it (found by a review: it was
/// accepted, the way ending across the wall).
#[test]
fn a_waypoint_behind_a_thin_wall_is_refused() {
    let (volume, iso) = tube([30, 20, 10], DVec3::ONE, |p| {
        let (j, k) = (p.y as i64, p.z as i64);
        (3..=7).contains(&k) && ((3..=7).contains(&j) || (9..=13).contains(&j))
    });
    let eye = DVec3::new(5.0, 5.0, 5.0);
    for (at, separate) in [((25.0, 10.0, 5.0), true), ((25.0, 9.5, 5.0), true)] {
        let e = centreline(&volume, &iso, &[eye, DVec3::from(at)]).unwrap_err();
        assert!(
            matches!(e, LumenError::NotConnected { separate: s, .. } if s == separate),
            "{at:?}: {e:?}"
        );
    }
    // In the wall, next to the eye's tube only: moved into it (1 mm), not across.
    let (volume, iso) = tube([30, 20, 10], DVec3::ONE, |p| {
        let (j, k) = (p.y as i64, p.z as i64);
        (3..=7).contains(&k) && ((3..=7).contains(&j) || (10..=14).contains(&j))
    });
    let c = centreline(&volume, &iso, &[eye, DVec3::new(25.0, 8.0, 5.0)]).unwrap();
    assert_eq!(c.moved, vec![0.0, 1.0]);
    assert_eq!(*c.points.last().unwrap(), DVec3::new(25.0, 7.0, 5.0));
}

/// A waypoint out of the lumen whose nearest lumen voxel is the one the eye sits on makes a
/// way of no length: refused as such (found by a review: the fly-through said its points
/// were all the eye).
#[test]
fn a_waypoint_moved_onto_the_eye_is_refused() {
    let (volume, iso) = tube([16, 16, 5], DVec3::ONE, |p| {
        (p.truncate() - DVec3::new(8.0, 8.0, 0.0).truncate()).length() < 4.0
    });
    let eye = DVec3::new(11.0, 8.0, 2.0);
    let e = centreline(&volume, &iso, &[eye, DVec3::new(12.4, 8.0, 2.0)]).unwrap_err();
    assert_eq!(
        e,
        LumenError::NoLength {
            at: DVec3::new(11.0, 8.0, 2.0)
        }
    );
    // A waypoint on the eye, in the lumen: no way either.
    let e = centreline(&volume, &iso, &[eye, eye]).unwrap_err();
    assert!(matches!(e, LumenError::NoLength { .. }), "{e:?}");
    // NaN at the eye is no lumen.
    let mut data = vec![300f32; 16 * 16 * 5];
    data[8 + 16 * (8 + 16 * 2)] = f32::NAN;
    let volume = Volume::with_spacing([16, 16, 5], data, DVec3::ONE, DVec3::ZERO).unwrap();
    let e = centreline(&volume, &iso, &[DVec3::new(8.0, 8.0, 2.0), eye]).unwrap_err();
    assert!(matches!(e, LumenError::NotANumber { .. }), "{e:?}");
}

/// The cheapest way by Bellman-Ford: costs relaxed over every allowed step until none
/// changes.
fn brute_costs(search: &Search, a: usize) -> Vec<f32> {
    let mut cost = vec![f32::INFINITY; search.weight.len()];
    cost[a] = 0.0;
    loop {
        let mut changed = false;
        for l in 0..cost.len() {
            if search.weight[l] == 0.0 || cost[l].is_infinite() {
                continue;
            }
            for (off, length, block) in &search.steps {
                let Some(n) = l.checked_add_signed(*off).filter(|&n| n < cost.len()) else {
                    continue;
                };
                let blocked = block.iter().any(|&o| {
                    l.checked_add_signed(o)
                        .is_none_or(|b| b >= cost.len() || search.weight[b] == 0.0)
                });
                if search.weight[n] == 0.0 || blocked {
                    continue;
                }
                let c = cost[l] + length * 0.5 * (search.weight[l] + search.weight[n]);
                if c < cost[n] * (1.0 - 1e-6) {
                    cost[n] = c;
                    changed = true;
                }
            }
        }
        if !changed {
            return cost;
        }
    }
}

proptest! {
    /// The A* way's cost is the least any way of allowed steps has (Bellman-Ford), and every
    /// step of it is allowed.
    #[test]
    fn the_search_finds_the_cheapest_way(
        (dims, mask, start) in grid(),
        spacing in (0.3f64..3.0, 0.3f64..3.0, 0.3f64..3.0),
        pick in any::<prop::sample::Index>(),
        cap in 1.0f32..30.0,
    ) {
        let fill = fill_of(dims, &mask, start);
        prop_assume!(fill.count > 1);
        let members: Vec<[usize; 3]> = (0..mask.len())
            .map(|l| [l % dims[0], l / dims[0] % dims[1], l / (dims[0] * dims[1])])
            .filter(|&v| fill.contains(v))
            .collect();
        let goal = members[pick.index(members.len())];
        let spacing = DVec3::new(spacing.0, spacing.1, spacing.2);
        let boxed = Boxed::new(dims, &fill);
        let wall = boxed.distances(&fill, spacing);
        let mut search = Search::new(&boxed, DMat3::from_diagonal(spacing), wall, cap);
        let (a, b) = (boxed.local(start), boxed.local(goal));
        let way = search.path(a, b);
        prop_assert_eq!(way[0], a);
        prop_assert_eq!(*way.last().unwrap(), b);
        if search.open {
            // No wall: straight from one to the other.
            prop_assert_eq!(way.len(), if a == b { 1 } else { 2 });
            return Ok(());
        }
        let mut cost = 0.0f32;
        for w in way.windows(2) {
            let step = search.steps.iter().find(|s| w[0].checked_add_signed(s.0) == Some(w[1]));
            let Some((_, length, block)) = step else {
                return Err(TestCaseError::fail(format!("{w:?} is no step")));
            };
            prop_assert!(block.iter().all(|&o| search.weight[w[0].wrapping_add_signed(o)] > 0.0));
            cost += length * 0.5 * (search.weight[w[0]] + search.weight[w[1]]);
        }
        let best = brute_costs(&search, a)[b];
        prop_assert!((cost - best).abs() <= 1e-4 * best.max(1e-6), "{} against {}", cost, best);
    }
}

/// With no wall in the volume the way is straight from point to point, through each
/// waypoint (found by a review: smoothing pulled a lone waypoint onto the line past it).
#[test]
fn a_lumen_without_a_wall_is_flown_straight_through_the_waypoints() {
    let (volume, iso) = tube([3, 3, 3], DVec3::ONE, |_| true);
    let points = [
        DVec3::ZERO,
        DVec3::new(2.0, 0.0, 0.0),
        DVec3::new(2.0, 2.0, 2.0),
    ];
    let c = centreline(&volume, &iso, &points).unwrap();
    assert_eq!(c.points, points.to_vec());
    assert_eq!(c.narrowest, None);
    // And in a walled lumen the waypoint is passed exactly too.
    let (volume, iso) = tube([30, 30, 9], DVec3::ONE, |p| (p.z - 4.0).abs() < 3.5);
    let via = DVec3::new(25.0, 5.0, 4.0);
    let c = centreline(
        &volume,
        &iso,
        &[DVec3::new(5.0, 5.0, 4.0), via, DVec3::new(25.0, 25.0, 4.0)],
    )
    .unwrap();
    assert!(c.points.contains(&via), "{:?}", c.points);
}

/// A sheared grid whose columns nearly cancel still has its wall (found by a review: the
/// lumen was taken to have none, and the way went straight through it).
#[test]
fn a_sheared_lumen_keeps_its_wall() {
    let dims = [12, 12, 12];
    let mut data = Vec::new();
    for k in 0..12 {
        for j in 0..12 {
            for i in 0..12 {
                let d = as_dvec([i, j, k]) - DVec3::splat(5.5);
                data.push(if d.length() < 4.5 { 300i16 } else { 0 });
            }
        }
    }
    let affine = firsthit_core::glam::DAffine3::from_cols(
        DVec3::X,
        DVec3::Y,
        DVec3::new(-1.0, -1.0, 0.05),
        DVec3::ZERO,
    );
    let volume = Volume::new(dims, data, affine).unwrap();
    let iso = IsoSet::new(&[150.0]).unwrap();
    let (a, b) = (DVec3::new(3.5, 5.5, 5.5), DVec3::new(7.5, 5.5, 5.5));
    let c = centreline(
        &volume,
        &iso,
        &[affine.transform_point3(a), affine.transform_point3(b)],
    )
    .unwrap();
    assert!(c.narrowest.is_some(), "{c:?}");
}

/// Points exactly on a voxel plane, as far above a tube as below it, fare alike (found by a
/// review: the cell above was looked into from a point on its bottom face, not the one
/// below from a point on its top).
#[test]
fn points_on_a_voxel_plane_look_to_neither_side() {
    // Spacing 0.5 x 0.5 x 3: a point may be moved 1.5 mm; the tube fills slice 3 alone.
    let spacing = DVec3::new(0.5, 0.5, 3.0);
    let (volume, iso) = tube([40, 20, 7], spacing, |p| {
        (p.y - 5.0).abs() < 1.6 && (p.z - 9.0).abs() < 1.0
    });
    let eye = DVec3::new(2.0, 5.0, 9.0);
    for z in [6.0, 12.0] {
        let e = centreline(&volume, &iso, &[eye, DVec3::new(15.0, 5.0, z)]).unwrap_err();
        assert!(
            matches!(
                e,
                LumenError::NotConnected {
                    separate: false,
                    ..
                }
            ),
            "z {z}: {e:?}"
        );
    }
    // Between the planes (value 100), the tube's voxel a corner of the point's cell: moved
    // into it, 2 mm, beyond the 1.5 mm but from its own cell.
    for z in [7.0, 11.0] {
        let c = centreline(&volume, &iso, &[eye, DVec3::new(15.0, 5.0, z)]).unwrap();
        assert!((c.moved[1] - 2.0).abs() < 1e-12, "z {z}: {:?}", c.moved);
    }
}

proptest! {
    /// The radix heap pops what a binary heap pops, keys in the same order, for any pushes
    /// of keys at least the last popped, interleaved with pops; a key below it counts as it.
    #[test]
    fn the_radix_heap_pops_in_key_order(
        ops in proptest::collection::vec((any::<bool>(), 0u32..2000, any::<u32>()), 1..300),
    ) {
        let mut heap = RadixHeap::default();
        let mut reference = std::collections::BinaryHeap::new();
        let mut last = 0u32;
        for (i, &(pop, step, value)) in ops.iter().enumerate() {
            if pop {
                let want = reference.pop().map(|std::cmp::Reverse((k, _, _)): std::cmp::Reverse<(u32, usize, u32)>| k);
                let got = heap.pop();
                prop_assert_eq!(got.is_some(), want.is_some());
                if let Some(k) = want {
                    prop_assert_eq!(heap.last, k);
                    last = k;
                }
            } else {
                // Now and then a key below the last popped, as rounding may give.
                let key = if step % 7 == 0 { last.saturating_sub(step) } else { last + step };
                heap.push(key, value);
                reference.push(std::cmp::Reverse((key.max(last), i, value)));
            }
        }
        let mut keys = Vec::new();
        while heap.pop().is_some() {
            keys.push(heap.last);
        }
        let mut want = Vec::new();
        while let Some(std::cmp::Reverse((k, _, _))) = reference.pop() {
            want.push(k);
        }
        prop_assert_eq!(keys, want);
    }
}
