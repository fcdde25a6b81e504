//! Speed of the two-finger estimator: a cluttered bin of ~20 nugget / potato sized boxes and cylinders,
//! rendered at 640 x 480 and 1280 x 1024 with the same field of view, default parameters (12
//! directions), and the same frame with 1, 5 and 20 supported opening widths (the time must stay flat:
//! pairing is done once, snapping is a lookup). Also the real ARC frame when `../shared/data` exists,
//! and the frames dominated by one large flat area (`scenes/flat.rs`: empty floor, a lid, two
//! touching discs; no workspace) at both sizes.
//!
//! Run: `cargo bench --bench two_finger`.

use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use grasptune::depth::{DepthMap, Intrinsics, Mask};
use grasptune::hand::TwoFingerHand;
use grasptune::sim::{render, Camera, Scene};
use grasptune::two_finger::{detect, TwoFingerParams};
use rand::{Rng, SeedableRng};

#[path = "scenes/flat.rs"]
mod flat;

const HEIGHT: f32 = 0.8;

/// ~20 objects at seeded random poses on the floor, inside a 0.3 m square.
fn cluttered_scene(seed: u64) -> Scene {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut scene = Scene::new().with_floor();
    for id in 1..=20u32 {
        let xy = [rng.random_range(-0.15..0.15f32), rng.random_range(-0.15..0.15f32)];
        let yaw = rng.random_range(0.0..180.0f32);
        scene = if id % 2 == 0 {
            let size = [rng.random_range(0.03..0.06), rng.random_range(0.03..0.07), rng.random_range(0.02..0.04)];
            scene.with_box_on_floor(id, xy, size, yaw)
        } else {
            scene.with_lying_cylinder(id, xy, rng.random_range(0.012..0.025), rng.random_range(0.04..0.09), yaw)
        };
    }
    scene
}

/// Intrinsics with the horizontal field of view of 640 px at fx = 600.
fn intrinsics(width: usize, height: usize) -> Intrinsics {
    let f = 600.0 * width as f64 / 640.0;
    Intrinsics::new(width, height, f, f, (width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0).unwrap()
}

fn frame(width: usize, height: usize) -> (DepthMap, Intrinsics, Mask) {
    let k = intrinsics(width, height);
    let depth = render(&cluttered_scene(42), &Camera::looking_down(k, HEIGHT)).depth;
    let objects = depth.data().iter().map(|&z| z < HEIGHT - 0.005).collect();
    let mask = Mask::new(width, height, objects).unwrap();
    (depth, k, mask)
}

fn arc_frame() -> Option<(DepthMap, Intrinsics, Mask)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/arc-robot-vision/parallel-jaw");
    let read = |name: &str| -> Option<DepthMap> {
        let img = image::ImageReader::open(dir.join(name)).ok()?.decode().ok()?.into_luma16();
        let data = img.as_raw().iter().map(|&d| if d == 0 { f32::NAN } else { d as f32 * 1e-4 }).collect();
        DepthMap::new(img.width() as usize, img.height() as usize, data).ok()
    };
    let (depth, background) = (read("input-0.depth.png")?, read("background-0.depth.png")?);
    let k = Intrinsics::new(depth.width(), depth.height(), 619.87, 619.87, 314.24, 238.91).ok()?;
    let fg = depth.data().iter().zip(background.data()).map(|(&z, &b)| z < b - 0.02).collect();
    let mask = Mask::new(depth.width(), depth.height(), fg).ok()?;
    Some((depth, k, mask))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median wall time of each stage over a few runs (TWO_FINGER_STAGE_RUNS=N, default 31): where the
/// time goes, next to criterion's totals. No mask = no workspace (the flat frames).
fn print_stage_medians(depth: &DepthMap, k: &Intrinsics, mask: Option<&Mask>, params: &TwoFingerParams) {
    let count = std::env::var("TWO_FINGER_STAGE_RUNS").ok().and_then(|n| n.parse().ok()).unwrap_or(31usize).max(1);
    let mut totals = Vec::new();
    let runs: Vec<_> = (0..count)
        .map(|_| {
            let start = std::time::Instant::now();
            let timings = detect(depth, k, mask, params).unwrap().timings;
            totals.push(start.elapsed().as_secs_f64() * 1e3);
            timings
        })
        .collect();
    let mut line = format!("  call median {:.2} ms; stage medians (ms):", median(totals));
    for i in 0..runs[0].named().len() {
        let t: Vec<f64> = runs.iter().map(|r| r.named()[i].1.as_secs_f64() * 1e3).collect();
        line += &format!(" {} {:.2}", runs[0].named()[i].0, median(t));
    }
    eprintln!("{line}");
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("two_finger");
    group.measurement_time(Duration::from_secs(3)).sample_size(20).warm_up_time(Duration::from_secs(1));
    let params = TwoFingerParams::default();

    for (w, h) in [(640, 480), (1280, 1024)] {
        let (depth, k, mask) = frame(w, h);
        let found = detect(&depth, &k, Some(&mask), &params).unwrap();
        eprintln!("{w}x{h}: {} grasps, working {:?}", found.grasps.len(), found.working);
        print_stage_medians(&depth, &k, Some(&mask), &params);
        group.bench_function(BenchmarkId::new("cluttered", format!("{w}x{h}")), |b| {
            b.iter(|| detect(&depth, &k, Some(&mask), &params).unwrap())
        });
    }

    let (depth, k, mask) = frame(1280, 1024);
    for n in [1usize, 5, 20] {
        let widths = (1..=n).map(|i| 0.01 + 0.075 * i as f64 / n as f64).collect();
        let p =
            TwoFingerParams { hand: TwoFingerHand { opening_widths: widths, ..params.hand.clone() }, ..params.clone() };
        group.bench_function(BenchmarkId::new("opening_widths_1280x1024", n), |b| {
            b.iter(|| detect(&depth, &k, Some(&mask), &p).unwrap())
        });
    }

    if let Some((depth, k, mask)) = arc_frame() {
        eprintln!("arc_parallel_jaw_input0:");
        print_stage_medians(&depth, &k, Some(&mask), &params);
        group.bench_function("arc_parallel_jaw_input0", |b| {
            b.iter(|| detect(&depth, &k, Some(&mask), &params).unwrap())
        });
    } else {
        eprintln!("SKIPPED arc frame: ../shared/data is absent");
    }
    group.finish();
}

/// The flat frames: one large flat region each, no workspace.
fn bench_flat(c: &mut Criterion) {
    let mut group = c.benchmark_group("two_finger_flat");
    group.measurement_time(Duration::from_secs(3)).sample_size(20).warm_up_time(Duration::from_secs(1));
    let params = TwoFingerParams::default();
    for (name, scene) in flat::flat_scenes() {
        for (w, h) in [(640, 480), (1280, 1024)] {
            let (depth, k) = flat::flat_frame(&scene, w, h);
            let found = detect(&depth, &k, None, &params).unwrap();
            eprintln!("{name}_{w}x{h}: {} grasps, working {:?}", found.grasps.len(), found.working);
            print_stage_medians(&depth, &k, None, &params);
            group.bench_function(format!("{name}_{w}x{h}"), |b| b.iter(|| detect(&depth, &k, None, &params).unwrap()));
        }
    }
    group.finish();
}

criterion_group!(benches, bench, bench_flat);
criterion_main!(benches);
