//! The reference renderer on analytic volumes whose iso-surfaces are known.

use firsthit_core::{
    Camera, Hit, IsoSet, Sample, Volume,
    glam::{DAffine3, DMat3, DVec3, Vec3},
};
use firsthit_intersect::{Crossing, Fast, Intersector, Segment};
use firsthit_octree::MinMaxOctree;
use firsthit_phantom::analytic;
use firsthit_pipeline::{CellBased, Frame, NoProgress, Optimisations, Reference, Renderer};
use firsthit_raster::Hull;
use firsthit_tests::{config, quantile, roots};
use firsthit_traversal::AmanatidesWoo;
use proptest::prelude::*;
use proptest::test_runner::{TestCaseError, TestRunner};

fn reference() -> Reference<AmanatidesWoo, Fast> {
    Reference::new(AmanatidesWoo, Fast::default())
}

fn render<R: Renderer, T: Sample>(r: &R, v: &Volume<T>, iso: &[f32], cam: &Camera) -> Frame {
    let iso = IsoSet::new(iso).unwrap_or_else(|e| panic!("{e}"));
    r.render(v, &iso, cam, &NoProgress)
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The world-space sphere `centre`, `radius` sampled as the distance field
/// `radius - |world(p) - centre|` on a grid placed by `affine`.
fn world_sphere(dims: [usize; 3], affine: DAffine3, centre: DVec3, radius: f64) -> Volume<f32> {
    let mut data = Vec::with_capacity(dims.iter().product());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let w = affine.transform_point3(DVec3::new(i as f64, j as f64, k as f64));
                data.push((radius - (w - centre).length()) as f32);
            }
        }
    }
    Volume::new(dims, data, affine).unwrap_or_else(|e| panic!("{e}"))
}

/// The trilinear interpolant of `v` at index point `p` in f64 (independent of the crate's).
fn sample64(v: &Volume<f32>, p: DVec3) -> f64 {
    let d = v.dims();
    let mut c = [0usize; 3];
    let mut l = [0f64; 3];
    for a in 0..3 {
        let x = p[a].clamp(0.0, (d[a] - 1) as f64);
        c[a] = (x.floor() as usize).min(d[a] - 2);
        l[a] = x - c[a] as f64;
    }
    let corners = v.cell_corners([c[0] as u32, c[1] as u32, c[2] as u32]);
    firsthit_tests::trilinear64(&corners, l)
}

/// What the analytic sphere says about one pixel's world ray.
struct Truth {
    /// Distance from the sphere's centre to the ray's line, in world mm.
    miss_distance: f64,
    /// The first (eye outside) or only (eye inside) crossing of the true sphere.
    t_sphere: Option<f64>,
}

fn sphere_truth(eye: DVec3, dir: DVec3, centre: DVec3, radius: f64) -> Truth {
    let oc = eye - centre;
    let b = oc.dot(dir);
    let c = oc.length_squared() - radius * radius;
    let disc = b * b - c;
    let miss_distance = (oc - dir * b).length();
    let t_sphere = (disc >= 0.0).then(|| {
        let s = disc.sqrt();
        if c > 0.0 { -b - s } else { -b + s }
    });
    Truth {
        miss_distance,
        t_sphere: t_sphere.filter(|&t| t > 0.0),
    }
}

/// A pinhole camera written down independently of `firsthit_core::Camera`: the oracle's
/// rays come from here, so a mistake in the renderer's camera (aspect, basis, pixel
/// centres) shows up as a mismatch.
#[derive(Debug, Clone, Copy)]
struct Pinhole {
    eye: DVec3,
    look_at: DVec3,
    up: DVec3,
    fov: f64,
    width: u32,
    height: u32,
}

impl Pinhole {
    fn camera(&self) -> Option<Camera> {
        Camera::new(
            self.eye,
            self.look_at,
            self.up,
            self.fov,
            self.width,
            self.height,
        )
        .ok()
    }

    /// The unit world direction through the centre of pixel (x, y), row 0 at the top.
    fn dir(&self, x: u32, y: u32) -> DVec3 {
        let f = (self.look_at - self.eye).normalize();
        let r = f.cross(self.up).normalize();
        let u = r.cross(f);
        let half_h = (self.fov.to_radians() / 2.0).tan();
        let half_w = half_h * f64::from(self.width) / f64::from(self.height);
        let sx = ((f64::from(x) + 0.5) / f64::from(self.width) * 2.0 - 1.0) * half_w;
        let sy = (1.0 - (f64::from(y) + 0.5) / f64::from(self.height) * 2.0) * half_h;
        (f + r * sx + u * sy).normalize()
    }
}

/// How a frame compares with the analytic sphere and the true crossing of the trilinear
/// field, pixel by pixel.
#[derive(Debug, Default)]
struct SphereReport {
    /// Depth errors against the trilinear field's first crossing, in voxels (smallest spacing).
    errors: Vec<f64>,
    /// Angles in degrees between rendered normals and the sphere's, at the hit points.
    normal_degrees: Vec<f64>,
    /// Mask disagreements outside the grazing band.
    mismatches: Vec<String>,
    /// Pixels whose ray passes within the grazing band of the silhouette (not compared).
    grazing: usize,
}

fn compare_with_sphere(
    v: &Volume<f32>,
    frame: &Frame,
    pin: &Pinhole,
    centre: DVec3,
    radius: f64,
    band: f64,
) -> SphereReport {
    let w2v = v.world_to_voxel();
    let voxel = v.spacing().min_element();
    let mut out = SphereReport::default();
    assert_eq!(
        (frame.hits.width(), frame.hits.height()),
        (pin.width, pin.height)
    );
    for y in 0..pin.height {
        for x in 0..pin.width {
            let dir = pin.dir(x, y);
            let truth = sphere_truth(pin.eye, dir, centre, radius);
            let hit: Option<&Hit> = frame.hits.get(x, y).as_ref();
            if (truth.miss_distance - radius).abs() < band {
                out.grazing += 1;
                continue;
            }
            let Some(ts) = truth.t_sphere else {
                if let Some(h) = hit {
                    out.mismatches.push(format!(
                        "pixel {x},{y}: hit at {} but the ray misses the sphere",
                        h.t
                    ));
                }
                continue;
            };
            // The true crossing of the trilinear field, near the sphere's.
            let f = |t: f64| sample64(v, w2v.transform_point3(pin.eye + dir * t));
            let rs = roots(f, (ts - 2.0 * voxel).max(0.0), ts + 2.0 * voxel, 800);
            let (Some(h), Some(&t_true)) = (hit, rs.first()) else {
                out.mismatches.push(format!(
                    "pixel {x},{y}: sphere at {ts}, render {:?}, trilinear roots {rs:?}",
                    hit.map(|h| h.t)
                ));
                continue;
            };
            out.errors.push((f64::from(h.t) - t_true).abs() / voxel);
            // The sphere's normal at the hit, facing the viewer.
            let radial = (pin.eye + dir * f64::from(h.t) - centre).normalize();
            let facing = if radial.dot(dir) > 0.0 {
                -radial
            } else {
                radial
            };
            let cos = h.normal.as_dvec3().dot(facing).clamp(-1.0, 1.0);
            out.normal_degrees.push(cos.acos().to_degrees());
        }
    }
    out
}

fn views(centre: DVec3) -> Vec<(&'static str, Pinhole)> {
    let pin = |offset: DVec3, up: DVec3, fov, width, height| Pinhole {
        eye: centre + offset,
        look_at: centre,
        up,
        fov,
        width,
        height,
    };
    vec![
        (
            "front, 160x96",
            pin(DVec3::new(0.0, -90.0, 0.0), DVec3::Z, 40.0, 160, 96),
        ),
        (
            "oblique, 96x160",
            pin(DVec3::new(51.0, -47.0, 38.0), DVec3::Z, 45.0, 96, 160),
        ),
        (
            "axis-parallel down z",
            pin(DVec3::new(0.0, 0.0, 95.0), DVec3::Y, 40.0, 128, 128),
        ),
        (
            "wide 170 degrees, close",
            pin(DVec3::new(-14.0, -15.0, 5.0), DVec3::Z, 170.0, 200, 120),
        ),
    ]
}

#[test]
fn reference_depth_on_the_sphere_is_within_a_fiftieth_of_a_voxel() {
    let centre = Vec3::new(31.3, 32.1, 30.7);
    let radius = 20.0;
    let v = analytic::sphere([64, 64, 64], centre, radius);
    let mut all = Vec::new();
    let mut angles = Vec::new();
    for (name, pin) in views(centre.as_dvec3()) {
        let frame = render(&reference(), &v, &[0.0], &pin.camera().unwrap());
        let mut r =
            compare_with_sphere(&v, &frame, &pin, centre.as_dvec3(), f64::from(radius), 0.1);
        let n = r.mismatches.len();
        assert!(
            n == 0,
            "{name}: {n} mask mismatches, e.g. {:?}",
            &r.mismatches[..3.min(n)]
        );
        eprintln!(
            "sphere {name}: {} hit pixels, {} grazing, depth error median {:.1e}, p99 {:.1e}, max {:.1e} voxel; normal error p99 {:.2} deg",
            r.errors.len(),
            r.grazing,
            quantile(&mut r.errors, 0.5),
            quantile(&mut r.errors, 0.99),
            quantile(&mut r.errors, 1.0),
            quantile(&mut r.normal_degrees, 0.99),
        );
        all.extend(r.errors);
        angles.extend(r.normal_degrees);
    }
    let (median, p99) = (quantile(&mut all, 0.5), quantile(&mut all, 0.99));
    let worst = quantile(&mut all, 1.0);
    let worst_angle = quantile(&mut angles, 1.0);
    eprintln!(
        "sphere, all views: {} pixels, median {median:.1e}, p99 {p99:.1e}, max {worst:.1e} voxel, normals within {worst_angle:.2} deg",
        all.len()
    );
    // Every pixel, not a share of them (the worst is about 1e-3 voxel, at grazing rays).
    assert!(
        worst < 0.02,
        "depth error up to {worst} voxel (median {median}, p99 {p99})"
    );
    assert!(
        worst_angle < 0.5,
        "a normal is {worst_angle} degrees off the sphere's"
    );
}

#[test]
fn eye_inside_the_sphere_sees_its_inside() {
    let centre = Vec3::new(20.0, 21.0, 19.5);
    let v = analytic::sphere([41, 41, 41], centre, 15.0);
    let c = centre.as_dvec3();
    let pin = Pinhole {
        eye: c + DVec3::new(3.0, -2.0, 1.0),
        look_at: c + DVec3::new(3.0, 10.0, 1.0),
        up: DVec3::Z,
        fov: 120.0,
        width: 96,
        height: 64,
    };
    let frame = render(&reference(), &v, &[0.0], &pin.camera().unwrap());
    assert_eq!(
        frame.stats.pixels_hit,
        96 * 64,
        "every ray from inside must leave the sphere"
    );
    let mut r = compare_with_sphere(&v, &frame, &pin, c, 15.0, 0.1);
    assert!(r.mismatches.is_empty(), "{:?}", r.mismatches);
    let worst = quantile(&mut r.errors, 1.0);
    assert!(worst < 0.02, "depth error up to {worst} voxel");
    // From inside, the normal faces the eye: inwards.
    assert!(
        quantile(&mut r.normal_degrees, 1.0) < 2.0,
        "normal off by {}",
        quantile(&mut r.normal_degrees, 1.0)
    );
}

#[test]
fn an_oblique_anisotropic_grid_gives_world_millimetre_depths_and_normals() {
    // Spacing 0.6 x 0.9 x 1.4 mm, rotated 25 degrees about an oblique axis, shifted: depths
    // must come out in world mm and normals must be mapped by the inverse-transposed affine.
    let m = DMat3::from_axis_angle(DVec3::new(0.3, -0.5, 0.8).normalize(), 25f64.to_radians())
        * DMat3::from_diagonal(DVec3::new(0.6, 0.9, 1.4));
    let affine = DAffine3::from_mat3_translation(m, DVec3::new(-20.0, 5.0, 3.0));
    let centre = affine.transform_point3(DVec3::new(30.0, 28.0, 20.0));
    let v = world_sphere([60, 56, 40], affine, centre, 14.0);
    let pin = Pinhole {
        eye: centre + DVec3::new(10.0, -80.0, 15.0),
        look_at: centre,
        up: DVec3::Z,
        fov: 30.0,
        width: 144,
        height: 112,
    };
    let frame = render(&reference(), &v, &[0.0], &pin.camera().unwrap());
    let mut r = compare_with_sphere(&v, &frame, &pin, centre, 14.0, 0.15);
    let n = r.mismatches.len();
    assert!(n == 0, "{n} mismatches: {:?}", &r.mismatches[..3.min(n)]);
    let median = quantile(&mut r.errors, 0.5);
    let worst = quantile(&mut r.errors, 1.0);
    let worst_angle = quantile(&mut r.normal_degrees, 1.0);
    eprintln!(
        "oblique anisotropic sphere: {} pixels, depth median {median:.1e}, max {worst:.1e} voxel, normals within {worst_angle:.2} deg",
        r.errors.len()
    );
    assert!(
        worst < 0.02,
        "depth error up to {worst} voxel (median {median})"
    );
    assert!(
        worst_angle < 1.0,
        "a normal is {worst_angle} degrees off the sphere's"
    );
    assert!(
        r.errors.len() > 2000,
        "the sphere covers only {} pixels",
        r.errors.len()
    );
}

#[test]
fn two_thresholds_from_inside_hit_the_nearer_one_in_its_colour() {
    // Eye at the centre (value 15, above both thresholds): moving out, the value falls, so
    // the first class change is at 5 (radius 10), threshold index 1.
    let centre = Vec3::splat(20.0);
    let v = analytic::sphere([41, 41, 41], centre, 15.0);
    let c = centre.as_dvec3();
    let cam = Camera::new(c, c + DVec3::Y, DVec3::Z, 90.0, 32, 32).unwrap();
    let frame = render(&reference(), &v, &[-5.0, 5.0], &cam);
    for h in frame.hits.pixels() {
        let h = h.unwrap_or_else(|| panic!("a ray from the centre escaped"));
        assert_eq!(h.iso, 1);
        assert!((h.t - 10.0).abs() < 0.05, "t = {}", h.t);
    }
    // The normal faces the eye at the centre: it points back along the ray.
    for (x, y) in [(0, 0), (16, 16), (31, 5)] {
        let h = frame.hits.get(x, y).unwrap();
        let back = -cam.pixel_dir(x, y).as_vec3();
        assert!(
            h.normal.dot(back) > 0.99,
            "pixel {x},{y}: normal {} vs {back}",
            h.normal
        );
    }
}

#[test]
fn the_volume_border_caps_a_body_it_cuts() {
    // A constant field above the threshold: from outside, every ray that meets the box hits
    // its face, lit by the face's normal.
    let v =
        Volume::with_spacing([8, 8, 8], vec![100i16; 512], DVec3::splat(2.0), DVec3::ZERO).unwrap();
    let cam = Camera::new(
        DVec3::new(7.0, -30.0, 7.0),
        DVec3::new(7.0, 0.0, 7.0),
        DVec3::Z,
        20.0,
        24,
        24,
    )
    .unwrap();
    let frame = render(&reference(), &v, &[50.0], &cam);
    let centre = frame
        .hits
        .get(12, 12)
        .unwrap_or_else(|| panic!("the centre ray missed the box"));
    let expected = 30.0 / cam.pixel_dir(12, 12).y;
    assert!(
        (f64::from(centre.t) - expected).abs() < 1e-4,
        "t = {}, expected {expected}",
        centre.t
    );
    assert!(
        (centre.normal - Vec3::new(0.0, -1.0, 0.0)).length() < 1e-5,
        "normal {}",
        centre.normal
    );
    assert!(
        frame.stats.ray_steps <= frame.stats.pixels_hit,
        "a cap is found in the first cell"
    );
}

#[test]
fn frames_are_identical_for_any_thread_count() {
    let v = analytic::struts([40, 40, 40], 7, 12, 0.4);
    let cam = Camera::new(
        DVec3::new(20.0, -45.0, 25.0),
        DVec3::splat(20.0),
        DVec3::Z,
        60.0,
        64,
        48,
    )
    .unwrap();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let three = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    let a = one.install(|| render(&reference(), &v, &[0.0], &cam));
    let b = three.install(|| render(&reference(), &v, &[0.0], &cam));
    assert_eq!(a.hits, b.hits);
    assert_eq!(
        (a.stats.rays, a.stats.ray_steps, a.stats.pixels_hit),
        (b.stats.rays, b.stats.ray_steps, b.stats.pixels_hit)
    );
    // The cell-based renderer splits the image into bands of rows by the thread count (two
    // per thread): the same image, the work a little different; with the split fixed, the
    // same work too.
    let tree = MinMaxOctree::build(&v, 4).unwrap();
    let cell = |bands: u32| CellBased {
        macro_cells: &tree,
        raster: Hull,
        walk: AmanatidesWoo,
        intersector: Fast::default(),
        trim: true,
        opt: Optimisations {
            bands,
            est_every_box: true,
            ..Optimisations::default()
        },
    };
    let c1 = one.install(|| render(&cell(0), &v, &[0.0], &cam));
    let c3 = three.install(|| render(&cell(0), &v, &[0.0], &cam));
    assert_eq!(c1.hits, a.hits);
    assert_eq!(c3.hits, a.hits);
    assert!(c1.stats.est_boxes > 0, "{:?}", c1.stats);
    let work = |f: &Frame| (f.stats.rays, f.stats.ray_steps, f.stats.est_dropped);
    let f1 = one.install(|| render(&cell(3), &v, &[0.0], &cam));
    let f3 = three.install(|| render(&cell(3), &v, &[0.0], &cam));
    assert_eq!(f1.hits, a.hits);
    assert_eq!(work(&f1), work(&f3));
}

/// Random cameras around, inside and along the axes of a random sphere, with random
/// (also non-square) image sizes.
fn camera_case() -> impl Strategy<Value = (Vec3, f32, Pinhole)> {
    let centre = prop::array::uniform3(18.0f32..22.0).prop_map(Vec3::from);
    let radius = 6.0f32..15.0;
    let placement = prop_oneof![
        // Outside, any direction, any distance.
        (prop::array::uniform3(-1.0f64..1.0), 30.0f64..120.0)
            .prop_map(|(d, r)| (DVec3::from(d).normalize_or(DVec3::X) * r, false)),
        // Outside along an axis (exact zero direction components through the centre).
        (0usize..6, 30.0f64..90.0).prop_map(|(a, r)| {
            let mut d = DVec3::ZERO;
            d[a % 3] = if a < 3 { r } else { -r };
            (d, true)
        }),
        // Inside the sphere.
        prop::array::uniform3(-4.0f64..4.0).prop_map(|d| (DVec3::from(d), false)),
    ];
    (
        centre,
        radius,
        placement,
        10.0f64..=170.0,
        prop::array::uniform3(-1.0f64..1.0),
        4u32..28,
        4u32..28,
    )
        .prop_filter_map(
            "a valid camera",
            |(c, r, (offset, axis), fov, up, width, height)| {
                let cd = c.as_dvec3();
                let up = if axis {
                    if offset.z != 0.0 { DVec3::Y } else { DVec3::Z }
                } else {
                    DVec3::from(up)
                };
                let look_at = if offset.length() < 5.0 {
                    cd + DVec3::new(0.3, 1.0, -0.2)
                } else {
                    cd
                };
                let pin = Pinhole {
                    eye: cd + offset,
                    look_at,
                    up,
                    fov,
                    width,
                    height,
                };
                pin.camera().map(|_| (c, r, pin))
            },
        )
}

fn check_sphere_case<R: Renderer>(
    r: &R,
    c: Vec3,
    radius: f32,
    pin: &Pinhole,
) -> Result<(), TestCaseError> {
    let v = analytic::sphere([41, 41, 41], c, radius);
    // An eye so near the surface that the trilinear field puts it on the other side than
    // the sphere does (found with seed 1007: 0.024 voxel inside): the sphere oracle cannot
    // say where its rays meet the field (`regression_eye_within_a_hair_of_the_sphere` checks
    // such a case against the field itself).
    let inside_sphere = (pin.eye - c.as_dvec3()).length() < f64::from(radius);
    let inside_field = sample64(&v, v.world_to_voxel().transform_point3(pin.eye)) >= 0.0;
    if inside_sphere != inside_field {
        return Err(TestCaseError::reject(
            "eye between the sphere and the field's surface",
        ));
    }
    let cam = pin.camera().ok_or_else(|| TestCaseError::fail("camera"))?;
    let frame = render(r, &v, &[0.0], &cam);
    let report = compare_with_sphere(&v, &frame, pin, c.as_dvec3(), f64::from(radius), 0.1);
    let n = report.mismatches.len();
    prop_assert!(
        n == 0,
        "{n} mask mismatches: {:?}",
        &report.mismatches[..2.min(n)]
    );
    // Measured over 1000 cases: worst 1.3e-2 voxel, p99 2e-3.
    let worst = report.errors.iter().copied().fold(0.0, f64::max);
    prop_assert!(worst < 0.05, "depth error {worst} voxel");
    let worst_angle = report.normal_degrees.iter().copied().fold(0.0, f64::max);
    prop_assert!(worst_angle < 2.0, "normal {worst_angle} degrees off");
    Ok(())
}

fn run_sphere_property<R: Renderer>(r: &R, cases: u32) -> Result<(), String> {
    let mut runner = TestRunner::new(config(cases));
    runner
        .run(&camera_case(), |(c, radius, pin)| {
            check_sphere_case(r, c, radius, &pin)
        })
        .map_err(|e| e.to_string())
}

/// Found by the sphere property with seed 1007 (a bug in the oracle, not the renderer): the
/// eye 0.024 voxel inside the sphere of radius 6.09, where the trilinear field is already
/// below 0. The renderer starts its rays outside, as the field says, and they meet the surface
/// at once; the oracle, from the true sphere, expected the far side 12 voxels away. The
/// property now leaves such eyes out; here the frame is held to the field itself: every hit
/// is the first root of the interpolated field along its ray.
#[test]
fn regression_eye_within_a_hair_of_the_sphere() {
    let c = Vec3::splat(18.0);
    let radius = 6.093_856_3f32;
    let pin = Pinhole {
        eye: DVec3::new(21.904196519453265, 15.431441653139894, 21.89270801097106),
        look_at: c.as_dvec3(),
        up: DVec3::new(0.0, 0.0, 0.7980616900159057),
        fov: 10.0,
        width: 4,
        height: 4,
    };
    let v = analytic::sphere([41, 41, 41], c, radius);
    let w2v = v.world_to_voxel();
    assert!((pin.eye - c.as_dvec3()).length() < f64::from(radius));
    assert!(sample64(&v, w2v.transform_point3(pin.eye)) < 0.0);
    let frame = render(&reference(), &v, &[0.0], &pin.camera().unwrap());
    assert_eq!(frame.stats.pixels_hit, 16);
    for y in 0..4 {
        for x in 0..4 {
            let dir = pin.dir(x, y);
            let f = |t: f64| sample64(&v, w2v.transform_point3(pin.eye + dir * t));
            let first = roots(f, 0.0, 30.0, 30_000)[0];
            let h = frame.hits.get(x, y).expect("a hit");
            assert!(
                (f64::from(h.t) - first).abs() < 1e-3,
                "pixel {x},{y}: hit at {}, the field's first root at {first}",
                h.t
            );
        }
    }
}

#[test]
fn reference_hit_mask_matches_the_silhouette_for_random_cameras() {
    if let Err(e) = run_sphere_property(&reference(), 1000) {
        panic!("{e}");
    }
}

/// Reports the cell's entry point instead of the crossing (a sloppy "trivial" method).
struct AtCellEntry;
impl Intersector for AtCellEntry {
    fn first_crossing(&self, seg: &Segment, iso: &IsoSet, class: u8) -> Option<Crossing> {
        Fast::default()
            .first_crossing(seg, iso, class)
            .map(|c| Crossing { s: 0.0, ..c })
    }
}

/// Starts every ray in the outside class, even with the eye inside the volume.
struct IgnoresTheEye;
impl Renderer for IgnoresTheEye {
    fn render<T: Sample>(
        &self,
        volume: &Volume<T>,
        iso: &IsoSet,
        camera: &Camera,
        progress: &dyn firsthit_pipeline::Progress,
    ) -> Result<Frame, firsthit_pipeline::RenderError> {
        // Move the eye out of the volume along its view direction's opposite: rays then start
        // outside and report the outer surface.
        let eye = camera.eye() - camera.forward() * 200.0;
        let cam = Camera::new(
            eye,
            eye + camera.forward(),
            camera.up(),
            camera.fov_y_degrees(),
            camera.width(),
            camera.height(),
        )
        .map_err(|_| firsthit_pipeline::RenderError::NoCells {
            dims: volume.dims(),
        })?;
        reference().render(volume, iso, &cam, progress)
    }
}

#[test]
fn the_sphere_properties_reject_planted_bugs() {
    let coarse = Reference::new(AmanatidesWoo, AtCellEntry);
    assert!(
        run_sphere_property(&coarse, 300).is_err(),
        "a renderer reporting cell entries passed"
    );
    assert!(
        run_sphere_property(&IgnoresTheEye, 300).is_err(),
        "a renderer ignoring the eye's class passed"
    );
}

/// Found by `fuzz/render`: a minute voxel spacing puts a nearby eye 1e11 voxels out, where
/// single-precision rays mean nothing. The frame is refused with an error, not rendered as
/// garbage or a panic.
#[test]
fn regression_eye_far_out_in_index_space_is_refused() {
    let v = Volume::with_spacing(
        [4, 4, 4],
        vec![0i16; 64],
        DVec3::new(1e-6, 1.0, 1.0),
        DVec3::ZERO,
    )
    .unwrap();
    let cam = Camera::new(
        DVec3::new(1e5, 2.0, 2.0),
        DVec3::new(0.0, 2.0, 2.0),
        DVec3::Z,
        30.0,
        4,
        4,
    )
    .unwrap();
    let iso = IsoSet::new(&[1.0]).unwrap();
    let err = reference().render(&v, &iso, &cam, &NoProgress).unwrap_err();
    assert!(
        matches!(err, firsthit_pipeline::RenderError::EyeOutOfRange { .. }),
        "{err}"
    );
    assert!(
        Camera::new(
            DVec3::new(0.0, -4.2e37, 0.0),
            DVec3::ZERO,
            DVec3::Z,
            30.0,
            4,
            4
        )
        .is_err()
    );
}
