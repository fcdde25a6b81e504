//! Standard test functions with their spaces, for tests, benchmarks and examples.
//! All are minimised.

use std::hash::{Hash, Hasher};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::space::{Params, SearchSpace};

/// A test function over a named space.
#[derive(Clone, Debug)]
pub struct TestFunction {
    /// Short name.
    pub name: &'static str,
    /// Its space.
    pub space: SearchSpace,
    /// The global minimum (of the noise-free function).
    pub optimum: f64,
    f: fn(&Params) -> f64,
}

impl TestFunction {
    /// Evaluates at `params`.
    pub fn eval(&self, params: &Params) -> f64 {
        (self.f)(params)
    }
}

fn xs(p: &Params, n: usize) -> Vec<f64> {
    (0..n).map(|i| p.get_f64(&format!("x{i}")).unwrap_or(0.0)).collect()
}

fn box_space(n: usize, low: f64, high: f64) -> SearchSpace {
    (0..n).try_fold(SearchSpace::new(), |s, i| s.with_float(&format!("x{i}"), low, high)).expect("valid constant space")
}

/// Branin on x0 in [-5, 10], x1 in [0, 15]; minimum 0.397887 (three global minima).
pub fn branin() -> TestFunction {
    let space = SearchSpace::new()
        .with_float("x0", -5.0, 10.0)
        .and_then(|s| s.with_float("x1", 0.0, 15.0))
        .expect("valid constant space");
    TestFunction {
        name: "branin",
        space,
        optimum: 0.397_887,
        f: |p| {
            let x = xs(p, 2);
            branin_value(x[0], x[1])
        },
    }
}

/// Branin's formula.
pub fn branin_value(x1: f64, x2: f64) -> f64 {
    use std::f64::consts::PI;
    let b = 5.1 / (4.0 * PI * PI);
    let c = 5.0 / PI;
    let t = 1.0 / (8.0 * PI);
    (x2 - b * x1 * x1 + c * x1 - 6.0).powi(2) + 10.0 * (1.0 - t) * x1.cos() + 10.0
}

/// Rosenbrock in 4 dimensions on [-2, 2]^4; minimum 0 at (1, 1, 1, 1).
pub fn rosenbrock4() -> TestFunction {
    TestFunction {
        name: "rosenbrock4",
        space: box_space(4, -2.0, 2.0),
        optimum: 0.0,
        f: |p| rosenbrock_value(&xs(p, 4)),
    }
}

/// Rosenbrock's formula.
pub fn rosenbrock_value(x: &[f64]) -> f64 {
    x.windows(2).map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2)).sum()
}

/// Hartmann-6 on [0, 1]^6; minimum -3.32237.
pub fn hartmann6() -> TestFunction {
    TestFunction {
        name: "hartmann6",
        space: box_space(6, 0.0, 1.0),
        optimum: -3.322_37,
        f: |p| hartmann6_value(&xs(p, 6)),
    }
}

/// Hartmann-6's formula.
pub fn hartmann6_value(x: &[f64]) -> f64 {
    const ALPHA: [f64; 4] = [1.0, 1.2, 3.0, 3.2];
    const A: [[f64; 6]; 4] = [
        [10.0, 3.0, 17.0, 3.5, 1.7, 8.0],
        [0.05, 10.0, 17.0, 0.1, 8.0, 14.0],
        [3.0, 3.5, 1.7, 10.0, 17.0, 8.0],
        [17.0, 8.0, 0.05, 10.0, 0.1, 14.0],
    ];
    const P: [[f64; 6]; 4] = [
        [0.1312, 0.1696, 0.5569, 0.0124, 0.8283, 0.5886],
        [0.2329, 0.4135, 0.8307, 0.3736, 0.1004, 0.9991],
        [0.2348, 0.1451, 0.3522, 0.2883, 0.3047, 0.6650],
        [0.4047, 0.8828, 0.8732, 0.5743, 0.1091, 0.0381],
    ];
    -(0..4)
        .map(|i| {
            let s: f64 = (0..6).map(|j| A[i][j] * (x[j] - P[i][j]).powi(2)).sum();
            ALPHA[i] * (-s).exp()
        })
        .sum::<f64>()
}

/// A 4-D sphere on [-5, 5]^4 with Gaussian noise of sd 0.5; the noise is a deterministic
/// function of the parameters, so runs are reproducible. Noise-free minimum 0.
pub fn noisy_sphere() -> TestFunction {
    TestFunction {
        name: "noisy_sphere",
        space: box_space(4, -5.0, 5.0),
        optimum: 0.0,
        f: |p| {
            let x = xs(p, 4);
            let mut h = std::collections::hash_map::DefaultHasher::new();
            for v in &x {
                v.to_bits().hash(&mut h);
            }
            let mut rng = ChaCha8Rng::seed_from_u64(h.finish());
            let z: f64 = StandardNormal.sample(&mut rng);
            x.iter().map(|v| v * v).sum::<f64>() + 0.5 * z
        },
    }
}

/// A mixed space: a float, a log-float, an integer and a categorical; minimum 0 at
/// x = 1, lr = 0.01, n = 3, kind = "b".
pub fn mixed() -> TestFunction {
    let space = SearchSpace::new()
        .with_float("x", -5.0, 5.0)
        .and_then(|s| s.with_float_log("lr", 1e-4, 1.0))
        .and_then(|s| s.with_int("n", 0, 10))
        .and_then(|s| s.with_categorical("kind", &["a", "b", "c"]))
        .expect("valid constant space");
    TestFunction {
        name: "mixed",
        space,
        optimum: 0.0,
        f: |p| {
            let x = p.get_f64("x").unwrap_or(0.0);
            let lr = p.get_f64("lr").unwrap_or(1.0);
            let n = p.get_i64("n").unwrap_or(0) as f64;
            let k = match p.get_str("kind").unwrap_or("a") {
                "a" => 1.0,
                "b" => 0.0,
                _ => 2.0,
            };
            (x - 1.0).powi(2) + (lr.log10() + 2.0).powi(2) + 0.5 * (n - 3.0).powi(2) + k
        },
    }
}
