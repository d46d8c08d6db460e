//! The paper's experiments (section 3) on the generated demo chest phantom, as `firsthit
//! bench` runs them, smaller: table 2 and the ablation on the angioscopy frame, figure 9's
//! sweep from outside, a 20-frame fly-through; 512x512, one thread.
//!
//!     cargo bench -p firsthit-pipeline --bench paper
//!
//! A benchmark, not a test: it asserts nothing and prints frame times, their ratios, and local
//! rays and ray steps per pixel, all measured in this one run.

use firsthit_core::{AnyVolume, Camera, IsoSet, glam::DVec3};
use firsthit_pipeline::experiments::{
    Bench, ablation_text, fly_through_text, front_view, sweep_text, table2_text,
};
use firsthit_pipeline::{Choice, prepare};

fn main() {
    // One thread, as the paper's single processor (and so that the ratio is per core).
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global();
    let layout = firsthit_phantom::chest_layout();
    let volume: AnyVolume = firsthit_phantom::chest().into();
    let choice = Choice::default();
    let Ok(Some(octree)) = prepare(choice, &volume) else {
        eprintln!("paper: the phantom has no cells");
        return;
    };
    let bench = Bench {
        volume: &volume,
        octree: &octree,
        choice,
        runs: 3,
    };
    let (w, h) = (512, 512);
    let camera = |eye: DVec3, at: DVec3| {
        Camera::new(eye, at, layout.angioscopy_up, 90.0, w, h).expect("a valid camera")
    };
    let inside = camera(layout.angioscopy_eye, layout.angioscopy_look_at);
    let iso = IsoSet::new(&layout.angioscopy_iso).expect("valid thresholds");
    let run = || -> Result<(), firsthit_pipeline::RenderError> {
        println!("paper benchmark: demo chest phantom, 512x512, 1 thread, release, median of 3\n");
        println!("table 2 (angioscopy frame)");
        print!("{}", table2_text(&bench.table2(&iso, &inside)?));
        println!("\neach optimisation off in turn");
        print!("{}", ablation_text(&bench.ablation(&iso, &inside)?));
        let dir = layout.angioscopy_look_at - layout.angioscopy_eye;
        let path: Vec<Camera> = (0..20)
            .map(|i| {
                let e = layout.angioscopy_eye - DVec3::Z * (4.0 * f64::from(i));
                camera(e, e + dir)
            })
            .collect();
        println!("\ntable 1 (fly-through, 20 frames, 4 mm apart)");
        print!("{}", fly_through_text(&bench.fly_through(&iso, &path)?));
        let outside = front_view(&volume, 30.0, DVec3::Z, w, h).expect("a valid camera");
        let isos: Vec<IsoSet> = [0.0, 200.0, 450.0, 700.0, 900.0, 1100.0]
            .iter()
            .map(|&t| IsoSet::new(&[t]).expect("a valid threshold"))
            .collect();
        println!("\nfigure 9 (from outside)");
        print!("{}", sweep_text(&bench.sweep(&isos, &outside)?));
        Ok(())
    };
    if let Err(e) = run() {
        eprintln!("paper: {e}");
    }
}
