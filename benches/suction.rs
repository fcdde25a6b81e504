//! Suction detection speed on a cluttered scene: 15 seeded boxes and plates of various sizes and tilts
//! seen from 0.8 m, at 640x480 and 1280x1024 (the same horizontal field of view), and at three window
//! sizes (the cost per pixel must not depend on them: integral images). Then the frames dominated by
//! one large flat area (`scenes/flat.rs`: empty floor, a lid, two touching discs; no workspace) at
//! both sizes: issue 26 asks for at most twice the clutter's time.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hash::{DefaultHasher, Hash, Hasher};
use std::hint::black_box;
use std::time::Duration;

use grasptune::depth::{DepthMap, Intrinsics, Mask};
#[path = "scenes/clutter.rs"]
mod clutter;
#[path = "scenes/flat.rs"]
mod flat;

use clutter::cluttered_scene;
use grasptune::sim::{render, Camera};
use grasptune::suction::{detect, SuctionDetection, SuctionParams};

struct Frame {
    depth: DepthMap,
    intrinsics: Intrinsics,
    /// None = every pixel with a reading (no workspace).
    objects: Option<Mask>,
}

fn frame(width: usize, height: usize, focal: f64) -> Frame {
    let k =
        Intrinsics::new(width, height, focal, focal, (width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0).unwrap();
    let r = render(&cluttered_scene(7), &Camera::looking_down(k, 0.8));
    let objects = r.depth.data().iter().map(|&z| !z.is_nan() && z < 0.795).collect();
    let objects = Mask::new(width, height, objects).unwrap();
    Frame { depth: r.depth, intrinsics: k, objects: Some(objects) }
}

fn flat_frames() -> Vec<(String, Frame)> {
    let mut frames = Vec::new();
    for (name, scene) in flat::flat_scenes() {
        for (w, h) in [(640, 480), (1280, 1024)] {
            let (depth, intrinsics) = flat::flat_frame(&scene, w, h);
            frames.push((format!("{name}_{w}x{h}"), Frame { depth, intrinsics, objects: None }));
        }
    }
    frames
}

/// CPU time of this process so far (every thread), or None where it cannot be read.
fn process_cpu_time() -> Option<Duration> {
    #[cfg(unix)]
    {
        let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: clock_gettime only writes the timespec it is given.
        let ok = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) } == 0;
        ok.then(|| Duration::new(t.tv_sec as u64, t.tv_nsec as u32))
    }
    #[cfg(not(unix))]
    None
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median wall time of each stage over a few runs: where the time goes, next to criterion's totals.
/// Also the median CPU time per call (all threads: with RAYON_NUM_THREADS=1 it is the single-thread
/// cost, which a loaded machine disturbs far less than the wall time) and a digest of the results, to
/// check that a speed-up changed no grasp and no region.
fn print_stage_medians(f: &Frame, params: &SuctionParams) {
    // SUCTION_STAGE_RUNS=N changes the count.
    let count = std::env::var("SUCTION_STAGE_RUNS").ok().and_then(|n| n.parse().ok()).unwrap_or(101usize).max(1);
    let (mut totals, mut cpu) = (Vec::new(), Vec::new());
    let digest = result_digest(&detect(&f.depth, &f.intrinsics, f.objects.as_ref(), params).unwrap());
    let runs: Vec<_> = (0..count)
        .map(|_| {
            let (start, cpu_start) = (std::time::Instant::now(), process_cpu_time());
            // The result is dropped inside the timed span: freeing it is part of a call's cost.
            let timings = detect(&f.depth, &f.intrinsics, f.objects.as_ref(), params).unwrap().timings;
            totals.push(start.elapsed().as_secs_f64() * 1e3);
            if let (Some(a), Some(b)) = (cpu_start, process_cpu_time()) {
                cpu.push((b - a).as_secs_f64() * 1e3);
            }
            timings
        })
        .collect();
    let mut line = format!("  call median {:.2} ms", median(totals));
    if !cpu.is_empty() {
        line += &format!(", cpu {:.2} ms", median(cpu));
    }
    line += "; stage medians (ms):";
    for k in 0..runs[0].named().len() {
        let t: Vec<f64> = runs.iter().map(|r| r.named()[k].1.as_secs_f64() * 1e3).collect();
        line += &format!(" {} {:.2}", runs[0].named()[k].0, median(t));
    }
    eprintln!("{line}\n  result digest {digest:016x} (grasp pixels, scores, regions, region image)");
}

/// A hash of what a speed-up must not change: each grasp's pixel, score and region, and the region
/// image (the floats behind them may move in the last bits).
fn result_digest(det: &SuctionDetection) -> u64 {
    let mut h = DefaultHasher::new();
    for g in &det.grasps {
        (g.u.to_bits(), g.v.to_bits(), g.score.to_bits(), g.region).hash(&mut h);
    }
    det.regions.hash(&mut h);
    det.flat.hash(&mut h);
    h.finish()
}

fn bench_suction(c: &mut Criterion) {
    let frames = [("640x480", frame(640, 480, 600.0)), ("1280x1024", frame(1280, 1024, 1200.0))];
    let mut group = c.benchmark_group("suction_detect");
    group.measurement_time(Duration::from_secs(3)).sample_size(20).warm_up_time(Duration::from_secs(1));
    for (name, f) in &frames {
        let params = SuctionParams::default();
        let det = detect(&f.depth, &f.intrinsics, f.objects.as_ref(), &params).unwrap();
        eprintln!(
            "{name}: {} regions, {} grasps, working {}x{} (scale {})",
            det.region_count,
            det.grasps.len(),
            det.working.width,
            det.working.height,
            det.working.scale
        );
        if let Some(g) = det.grasps.first() {
            eprintln!("  top grasp: u {:.1} v {:.1} score {} region {}", g.u, g.v, g.score, g.region);
        }
        print_stage_medians(f, &params);
        group.bench_function(BenchmarkId::new("default", name), |b| {
            b.iter(|| detect(black_box(&f.depth), &f.intrinsics, f.objects.as_ref(), &params).unwrap())
        });
    }
    // Window sizes at 1280x1024: the cost must stay flat.
    let f = &frames[1].1;
    for window in [0.006, 0.012, 0.024] {
        let params = SuctionParams { normal_window: window, variance_window: window, ..Default::default() };
        eprintln!("1280x1024, windows {window} m:");
        print_stage_medians(f, &params);
        group.bench_function(BenchmarkId::new("1280x1024_window_m", window), |b| {
            b.iter(|| detect(black_box(&f.depth), &f.intrinsics, f.objects.as_ref(), &params).unwrap())
        });
    }
    group.finish();
}

/// The flat frames: one large flat region each, no workspace.
fn bench_flat(c: &mut Criterion) {
    let mut group = c.benchmark_group("suction_flat");
    group.measurement_time(Duration::from_secs(3)).sample_size(20).warm_up_time(Duration::from_secs(1));
    let params = SuctionParams::default();
    for (name, f) in &flat_frames() {
        let det = detect(&f.depth, &f.intrinsics, f.objects.as_ref(), &params).unwrap();
        eprintln!(
            "{name}: {} regions, {} grasps, working {}x{}",
            det.region_count,
            det.grasps.len(),
            det.working.width,
            det.working.height
        );
        print_stage_medians(f, &params);
        group.bench_function(name.as_str(), |b| {
            b.iter(|| detect(black_box(&f.depth), &f.intrinsics, f.objects.as_ref(), &params).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, bench_suction, bench_flat);
criterion_main!(benches);
