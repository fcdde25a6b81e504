//! Writes the shipped example parts' meshes into `parts/` (run from the repository root):
//!
//! ```text
//! cargo run --release --example make_parts
//! ```
//!
//! - `hex_nut_m16.stl` (binary STL, mm): an ISO 4032 M16 nut, 24 mm across flats, 14.8 mm thick,
//!   a plain 16 mm bore (no thread), each hexagon side split in 8 so that it pairs with a 48-gon bore;
//! - `ring.obj` (OBJ, mm): a flat ring (a thick washer), 40 mm outside, 28 mm inside, 8 mm high;
//! - `bracket.ply` (ASCII PLY, m): an L bracket of 3 mm sheet, 40 x 30 mm legs, 25 mm wide;
//! - `quirky_block.stl` (ASCII STL, mm): a 30 x 20 x 10 mm block whose facet normals all point
//!   inward, against the (correct, counter-clockwise) winding: exporters that write normals
//!   carelessly do this, and grasptune goes by the winding;
//! - `spur_gear_m2_z24.stl` (binary STL, mm): a spur gear of module 2 with 24 teeth (52 mm over
//!   the tips, 43 mm at the root), 10 mm face width, a 14 mm bore, trapezoid teeth: every tooth
//!   gap is a concavity, so V-HACD uses all of its 32 hulls (the simulator's costliest example).
//!
//! Each mesh is checked closed with grasptune's own loader before it is written.

use std::fmt::Write as _;
use std::path::Path;

use grasptune::sim::mesh::Mesh;

/// A prism of height `h` (z from 0 to h) over the polygon `outer` (counter-clockwise), with an
/// optional bore `inner` (counter-clockwise, as many points as `outer`, each paired with the outer
/// point at the same index). Without a bore, the caps are fans from `outer[0]` (which must see
/// every other vertex, as in an L).
fn prism(outer: &[[f64; 2]], inner: Option<&[[f64; 2]]>, h: f64) -> Mesh {
    let n = outer.len() as u32;
    let mut vertices = Vec::new();
    let ring = |pts: &[[f64; 2]], z: f64, v: &mut Vec<[f64; 3]>| v.extend(pts.iter().map(|p| [p[0], p[1], z]));
    ring(outer, 0.0, &mut vertices); // 0..n: outer bottom
    ring(outer, h, &mut vertices); // n..2n: outer top
    let mut t = Vec::new();
    let (ob, ot) = (0, n);
    for i in 0..n {
        let j = (i + 1) % n;
        // Outer wall, seen from outside: bottom i, bottom j, top j, top i.
        t.push([ob + i, ob + j, ot + j]);
        t.push([ob + i, ot + j, ot + i]);
    }
    match inner {
        Some(inner) => {
            assert_eq!(inner.len(), outer.len());
            ring(inner, 0.0, &mut vertices); // 2n..3n: inner bottom
            ring(inner, h, &mut vertices); // 3n..4n: inner top
            let (ib, it) = (2 * n, 3 * n);
            for i in 0..n {
                let j = (i + 1) % n;
                // Bore wall, seen from the axis: reversed.
                t.push([ib + i, it + j, ib + j]);
                t.push([ib + i, it + i, it + j]);
                // Top annulus (normal +z) and bottom annulus (normal -z).
                t.push([ot + i, ot + j, it + j]);
                t.push([ot + i, it + j, it + i]);
                t.push([ob + i, ib + j, ob + j]);
                t.push([ob + i, ib + i, ib + j]);
            }
        }
        None => {
            for i in 1..n - 1 {
                t.push([ot, ot + i, ot + i + 1]);
                t.push([ob, ob + i + 1, ob + i]);
            }
        }
    }
    Mesh { vertices, triangles: t }
}

fn circle(r: f64, n: usize, phase: f64) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let a = phase + std::f64::consts::TAU * i as f64 / n as f64;
            [r * a.cos(), r * a.sin()]
        })
        .collect()
}

/// A regular hexagon of `across_flats`, each side split into `split` segments.
fn hexagon(across_flats: f64, split: usize) -> Vec<[f64; 2]> {
    let r = across_flats / 3f64.sqrt(); // corner radius
    let corners = circle(r, 6, 0.0);
    let mut pts = Vec::new();
    for k in 0..6 {
        let (a, b) = (corners[k], corners[(k + 1) % 6]);
        for s in 0..split {
            let f = s as f64 / split as f64;
            pts.push([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]);
        }
    }
    pts
}

/// A spur gear's outline: `teeth` trapezoid teeth between `root` and `tip` radius, counter-clockwise,
/// four points per tooth (up the flank, the tip land, down the flank, then the root land to the next).
fn gear(teeth: usize, root: f64, tip: f64) -> Vec<[f64; 2]> {
    let pitch = std::f64::consts::TAU / teeth as f64;
    // Fractions of the pitch angle: the flank starts at 0, the tip land spans 0.17-0.43, the flank
    // ends at 0.6 (a tooth about half the pitch thick at mid-height), the root land fills the rest.
    let profile = [(0.0, root), (0.17, tip), (0.43, tip), (0.6, root)];
    (0..teeth)
        .flat_map(|k| profile.map(move |(f, r)| ((k as f64 + f) * pitch, r)))
        .map(|(a, r)| [r * a.cos(), r * a.sin()])
        .collect()
}

fn write_stl_binary(path: &Path, m: &Mesh) {
    let tris: Vec<stl_io::Triangle> = m
        .triangles
        .iter()
        .map(|t| {
            let v = t.map(|i| m.vertices[i as usize]);
            let n = normal(v);
            stl_io::Triangle {
                normal: stl_io::Normal::new(n.map(|c| c as f32)),
                vertices: v.map(|p| stl_io::Vertex::new(p.map(|c| c as f32))),
            }
        })
        .collect();
    let mut f = std::fs::File::create(path).unwrap();
    stl_io::write_stl(&mut f, tris.iter()).unwrap();
}

fn normal(v: [[f64; 3]; 3]) -> [f64; 3] {
    let (a, b) = (
        [v[1][0] - v[0][0], v[1][1] - v[0][1], v[1][2] - v[0][2]],
        [v[2][0] - v[0][0], v[2][1] - v[0][1], v[2][2] - v[0][2]],
    );
    let c = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let l = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
    c.map(|x| x / l)
}

fn main() {
    let dir = Path::new("parts");
    std::fs::create_dir_all(dir).unwrap();

    let nut = prism(&hexagon(24.0, 8), Some(&circle(8.0, 48, 0.0)), 14.8);
    nut.check().unwrap();
    write_stl_binary(&dir.join("hex_nut_m16.stl"), &nut);

    let ring = prism(&circle(20.0, 64, 0.0), Some(&circle(14.0, 64, 0.0)), 8.0);
    ring.check().unwrap();
    let mut obj = String::from("# grasptune example part: flat ring 40/28 x 8 mm (examples/make_parts.rs)\n");
    for v in &ring.vertices {
        writeln!(obj, "v {} {} {}", v[0], v[1], v[2]).unwrap();
    }
    for t in &ring.triangles {
        writeln!(obj, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1).unwrap();
    }
    std::fs::write(dir.join("ring.obj"), obj).unwrap();

    let l = [[0.0, 0.0], [0.040, 0.0], [0.040, 0.003], [0.003, 0.003], [0.003, 0.030], [0.0, 0.030]];
    let bracket = prism(&l, None, 0.025);
    bracket.check().unwrap();
    let mut ply = format!(
        "ply\nformat ascii 1.0\ncomment grasptune example part: L bracket (examples/make_parts.rs)\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        bracket.vertices.len(),
        bracket.triangles.len()
    );
    for v in &bracket.vertices {
        writeln!(ply, "{} {} {}", v[0], v[1], v[2]).unwrap();
    }
    for t in &bracket.triangles {
        writeln!(ply, "3 {} {} {}", t[0], t[1], t[2]).unwrap();
    }
    std::fs::write(dir.join("bracket.ply"), ply).unwrap();

    let block = grasptune::sim::mesh::box_mesh([30.0, 20.0, 10.0]);
    block.check().unwrap();
    let mut stl = String::from("solid quirky_block\n");
    for t in &block.triangles {
        let v = t.map(|i| block.vertices[i as usize]);
        let n = normal(v).map(|c| -c); // the quirk: every normal points inward
        writeln!(stl, "  facet normal {} {} {}\n    outer loop", n[0], n[1], n[2]).unwrap();
        for p in v {
            writeln!(stl, "      vertex {} {} {}", p[0], p[1], p[2]).unwrap();
        }
        stl.push_str("    endloop\n  endfacet\n");
    }
    stl.push_str("endsolid quirky_block\n");
    std::fs::write(dir.join("quirky_block.stl"), stl).unwrap();

    let outline = gear(24, 21.5, 26.0);
    let gear = prism(&outline, Some(&circle(7.0, outline.len(), 0.0)), 10.0);
    gear.check().unwrap();
    write_stl_binary(&dir.join("spur_gear_m2_z24.stl"), &gear);
    for name in ["hex_nut_m16.stl", "ring.obj", "bracket.ply", "quirky_block.stl", "spur_gear_m2_z24.stl"] {
        let m = Mesh::load(&dir.join(name)).unwrap();
        println!("parts/{name}: {} vertices, {} triangles", m.vertices.len(), m.triangles.len());
    }
}
