//! How long a simulated frame takes per object type: a pile of 20 objects dropped into the default
//! bin (physics), rendered at 640x480 and passed through the default sensor model. Prints a table of
//! medians over seeds (`cargo bench --bench synth`; `SYNTH_SEEDS=N` for more seeds). Under
//! `cargo test --benches` it only checks that one small frame can be made.

use std::time::Instant;

use grasptune::sim::{render, BinSpec, ObjectKind, Pile, SensorModel};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() {
    let bin = BinSpec::default();
    let sensor = SensorModel::default();
    if !std::env::args().any(|a| a == "--bench") {
        let pile = Pile::generate(ObjectKind::Nugget, 3, &bin, 1).expect("pile");
        assert!(pile.observe(&sensor, 1).depth.valid_count() > 0);
        return;
    }
    let seeds: u64 = std::env::var("SYNTH_SEEDS").ok().and_then(|s| s.parse().ok()).unwrap_or(5);
    println!("20 objects, 640x480, medians over {seeds} seeds (ms)");
    println!(
        "{:>13} {:>8} {:>8} {:>8} {:>8} {:>7} {:>7}",
        "type", "pile", "render", "sensor", "total", "in bin", "valid%"
    );
    for kind in ObjectKind::ALL {
        let (mut pile_t, mut render_t, mut sensor_t, mut total_t, mut kept, mut valid) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for seed in 1..=seeds {
            let t0 = Instant::now();
            let pile = Pile::generate(kind, 20, &bin, seed).expect("pile");
            let t1 = Instant::now();
            let truth = render(&pile.scene, &pile.camera);
            let t2 = Instant::now();
            let depth = sensor.apply(&pile.scene, &pile.camera, &truth, seed);
            let t3 = Instant::now();
            pile_t.push((t1 - t0).as_secs_f64() * 1e3);
            render_t.push((t2 - t1).as_secs_f64() * 1e3);
            sensor_t.push((t3 - t2).as_secs_f64() * 1e3);
            total_t.push((t3 - t0).as_secs_f64() * 1e3);
            kept.push(pile.object_ids().len() as f64);
            valid.push(100.0 * depth.valid_count() as f64 / depth.data().len() as f64);
        }
        println!(
            "{:>13} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>7.1} {:>7.1}",
            kind.name(),
            median(pile_t),
            median(render_t),
            median(sensor_t),
            median(total_t),
            median(kept),
            median(valid)
        );
    }
}
