//! Sample efficiency and overhead of every sampler on standard functions.
//!
//! Run: `cargo run -p grasptune-tuner --release --example sample_efficiency [sampler ...]`
//!
//! Prints, per function and sampler, the median over 10 seeds of the best value found after
//! 25, 50, 100 and 200 trials (minimisation), then the sampler overhead per trial over a
//! 500-trial run on Hartmann-6 (objective cost is negligible there, so it is all sampler).

use std::time::Instant;

use grasptune_tuner::testfns::{branin, hartmann6, rosenbrock4, TestFunction};
use grasptune_tuner::{sampler_by_name, Study, SAMPLER_NAMES};
use rayon::prelude::*;

const CHECKPOINTS: [usize; 4] = [25, 50, 100, 200];
const SEEDS: u64 = 10;

fn best_curve(f: &TestFunction, sampler: &str, seed: u64) -> Vec<f64> {
    let mut study =
        Study::new(f.space.clone()).with_sampler(sampler_by_name(sampler).expect("known sampler")).with_seed(seed);
    study.optimize(|p| f.eval(p), 200, 1).expect("optimisation runs");
    let mut best = f64::INFINITY;
    let mut curve = Vec::new();
    for t in study.trials() {
        best = best.min(t.value().unwrap_or(f64::INFINITY));
        curve.push(best);
    }
    CHECKPOINTS.iter().map(|&c| curve[c - 1]).collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let overhead_only = args.first().is_some_and(|a| a == "--overhead-only");
    if overhead_only {
        args.remove(0);
    }
    let samplers: Vec<&str> =
        if args.is_empty() { SAMPLER_NAMES.to_vec() } else { args.iter().map(|s| s.as_str()).collect() };
    let fns = if overhead_only { vec![] } else { vec![hartmann6(), branin(), rosenbrock4()] };
    println!("Median over {SEEDS} seeds of the best value after N trials (minimisation)\n");
    for f in &fns {
        println!("{} (optimum {})", f.name, f.optimum);
        println!("| {:<12} | {:>9} | {:>9} | {:>9} | {:>9} |", "sampler", "25", "50", "100", "200");
        println!("|{:-<14}|{:->11}|{:->11}|{:->11}|{:->11}|", "", "", "", "", "");
        for s in &samplers {
            let curves: Vec<Vec<f64>> = (0..SEEDS).into_par_iter().map(|seed| best_curve(f, s, seed)).collect();
            let med: Vec<f64> = (0..CHECKPOINTS.len()).map(|i| median(curves.iter().map(|c| c[i]).collect())).collect();
            println!("| {:<12} | {:>9.4} | {:>9.4} | {:>9.4} | {:>9.4} |", s, med[0], med[1], med[2], med[3]);
        }
        println!();
    }
    println!("Sampler overhead per trial on hartmann6, one thread: mean over a 500-trial run,");
    println!("and mean of the asks for trials 450..500 (history of ~450-500 trials)");
    println!("| {:<12} | {:>12} | {:>16} |", "sampler", "ms / trial", "ms / ask @ 500");
    println!("|{:-<14}|{:->14}|{:->18}|", "", "", "");
    let f = hartmann6();
    for s in &samplers {
        let mut study =
            Study::new(f.space.clone()).with_sampler(sampler_by_name(s).expect("known sampler")).with_seed(1);
        let start = Instant::now();
        study.optimize(|p| f.eval(p), 450, 1).expect("runs");
        let mut ask_time = 0.0;
        for _ in 450..500 {
            let t0 = Instant::now();
            let t = study.ask().expect("ask");
            ask_time += t0.elapsed().as_secs_f64();
            let v = f.eval(&t.params);
            study.tell(t.id, grasptune_tuner::TrialOutcome::complete(v)).expect("tell");
        }
        let ms = start.elapsed().as_secs_f64() * 1e3 / 500.0;
        println!("| {:<12} | {:>12.3} | {:>16.3} |", s, ms, ask_time * 1e3 / 50.0);
    }
}
