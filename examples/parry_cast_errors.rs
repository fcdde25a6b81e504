//! How far parry's GJK shape casts are from the exact ones of `grasptune::sim::sweep`, on the
//! judge's own kind of query: a finger (a box, 8 x 10 x 40 mm) moved straight at a nugget's hull, a
//! potato's hull, a capsule or a box, from 8 cm back, along random directions passing near it.
//!
//! ```text
//! cargo run --release --example parry_cast_errors -- [casts per target, default 8000]
//! ```
//!
//! Prints, per target, the casts both hit with their toi differences (median, 99th percentile,
//! largest, how many differ by more than 0.1 mm), and the casts where parry reports a contact the
//! exact cast does not (a finger passing beside the object) or misses one it has. The exact casts
//! are checked against independent references in `sweep`'s tests (a separating-axis sweep for
//! boxes, vertex and edge pairs for hulls, closed forms for balls).

use grasptune::sim::sweep::{self, Rounded};
use grasptune::sim::{make_object, ObjectKind};
use parry3d::math::{Pose, Rotation, Vector};
use parry3d::query::{cast_shapes, ShapeCastOptions};
use parry3d::shape::{Cuboid, SharedShape};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Makes a new instance of a target shape.
type MakeShape = Box<dyn Fn(&mut ChaCha8Rng) -> SharedShape>;

fn main() {
    let casts: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(8000);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let finger = Cuboid::new(Vector::new(0.004, 0.005, 0.020));
    let targets: [(&str, MakeShape); 4] = [
        ("nugget hull", Box::new(|rng: &mut ChaCha8Rng| make_object(ObjectKind::Nugget, rng).shape)),
        ("potato hull", Box::new(|rng: &mut ChaCha8Rng| make_object(ObjectKind::Potato, rng).shape)),
        ("capsule 120 x 8 mm", Box::new(|_: &mut ChaCha8Rng| SharedShape::capsule_z(0.06, 0.004))),
        ("box 60 x 40 x 20 mm", Box::new(|_: &mut ChaCha8Rng| SharedShape::cuboid(0.03, 0.02, 0.01))),
    ];
    println!("| target | casts | both hit | toi error median / p99 / max (mm) | off > 0.1 mm | parry hits, exact misses | parry misses, exact hits |");
    println!("|---|---|---|---|---|---|---|");
    for (name, make) in &targets {
        let (mut errors, mut phantom, mut missed) = (Vec::new(), 0, 0);
        let mut shape = make(&mut rng);
        for k in 0..casts {
            if k % 200 == 0 {
                shape = make(&mut rng);
            }
            let random_rotation = |rng: &mut ChaCha8Rng| {
                Rotation::from_scaled_axis(Vector::new(
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-2.0..2.0),
                ))
            };
            let target_pose = Pose::from_parts(Vector::new(0.1, -0.05, 0.3), random_rotation(&mut rng));
            let finger_rotation = random_rotation(&mut rng);
            let dir = finger_rotation * Vector::X;
            let offset = Vector::new(
                rng.random_range(-0.03..0.03),
                rng.random_range(-0.03..0.03),
                rng.random_range(-0.03..0.03),
            );
            let finger_pose = Pose::from_parts(target_pose.translation + offset - dir * 0.08, finger_rotation);
            let options = ShapeCastOptions::with_max_time_of_impact(0.2);
            let parry = cast_shapes(&finger_pose, dir, &finger, &target_pose, Vector::ZERO, shape.as_ref(), options)
                .expect("parry casts boxes at these shapes")
                .map(|h| h.time_of_impact);
            let moving = sweep::convex_parts(&finger, &finger_pose).expect("a box has parts");
            let fixed = sweep::convex_parts(shape.as_ref(), &target_pose).expect("the targets have parts");
            let exact: Option<f32> = moving
                .iter()
                .flat_map(|m| fixed.iter().map(move |f| (m, f)))
                .filter_map(|(m, f): (&Rounded, &Rounded)| sweep::cast(m, dir, f, 0.2).expect("not flat"))
                .map(|s| s.toi)
                .min_by(f32::total_cmp);
            match (parry, exact) {
                (Some(p), Some(e)) => errors.push((p - e).abs()),
                (Some(_), None) => phantom += 1,
                (None, Some(_)) => missed += 1,
                (None, None) => {}
            }
        }
        errors.sort_by(f32::total_cmp);
        let at = |q: f64| errors.get(((errors.len().max(1) - 1) as f64 * q) as usize).map_or(f32::NAN, |e| e * 1000.0);
        let off = errors.iter().filter(|e| **e > 1e-4).count();
        println!(
            "| {name} | {casts} | {} | {:.3} / {:.2} / {:.1} | {off} | {phantom} | {missed} |",
            errors.len(),
            at(0.5),
            at(0.99),
            at(1.0)
        );
    }
}
