//! Part files (`--part PART.toml`): a mesh box is the same box as the primitive (render, mass,
//! verdicts), piles of every shipped part come to rest in the bin, the same seed gives the same
//! bytes, and bad part files and meshes are refused in one line naming the file.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use grasptune::depth::Intrinsics;
use grasptune::grasp::{ScoreParts, SuctionGrasp, TwoFingerGrasp};
use grasptune::sim::judge::{judge_suction, judge_two_finger, JudgeParams};
use grasptune::sim::mesh::{box_mesh, Mesh};
use grasptune::sim::{render, BinSpec, Body, Camera, ObjectKind, ObjectProps, Part, Pile, Scene};
use parry3d::math::{Pose, Vector};
use rand::SeedableRng;

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_grasptune")).args(args).output().expect("the binary runs")
}

fn parts_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("parts")
}

/// `mesh` written as an ASCII STL (mm) with a part file beside it; returns the part file.
fn write_part(dir: &Path, name: &str, mesh: &Mesh, extra: &str) -> PathBuf {
    let mut stl = String::from("solid t\n");
    for t in &mesh.triangles {
        stl.push_str("facet normal 0 0 0\nouter loop\n");
        for i in t {
            let v = mesh.vertices[*i as usize];
            stl.push_str(&format!("vertex {} {} {}\n", v[0], v[1], v[2]));
        }
        stl.push_str("endloop\nendfacet\n");
    }
    stl.push_str("endsolid t\n");
    std::fs::write(dir.join(format!("{name}.stl")), stl).unwrap();
    let toml = format!(
        "name = \"{name}\"\nmesh = \"{name}.stl\"\nmesh_units = \"mm\"\nfriction = 0.5\nhand = \"two-finger\"\nobjects_per_pile = 3\n{extra}"
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, toml).unwrap();
    p
}

fn camera() -> Camera {
    Camera::looking_down(Intrinsics::new(320, 240, 300.0, 300.0, 159.5, 119.5).unwrap(), 0.8)
}

fn two_finger(cam: &Camera, at: [f32; 3], closing: [f32; 3], opening: f64) -> TwoFingerGrasp {
    let p = cam.world_to_camera(Vector::from(at));
    let d = cam.pose.rotation.inverse() * Vector::from(closing);
    let k = cam.intrinsics;
    let angle = (d.y as f64 * k.fy).atan2(d.x as f64 * k.fx).rem_euclid(std::f64::consts::PI);
    let [u, v] = k.project([p.x as f64, p.y as f64, p.z as f64]);
    TwoFingerGrasp {
        rank: 1,
        u,
        v,
        position: [p.x as f64, p.y as f64, p.z as f64],
        score: 1.0,
        angle,
        opening_width: opening,
        convex_height: 0.02,
        linearity: 1.0,
        object_width: 0.0,
        z_top: 0.0,
        score_parts: ScoreParts::default(),
        approach: None,
        closing: None,
        position_world: None,
        approach_world: None,
        closing_world: None,
    }
}

fn suction(cam: &Camera, at: [f32; 3]) -> SuctionGrasp {
    let p = cam.world_to_camera(Vector::from(at));
    let a = cam.pose.rotation.inverse() * Vector::new(0.0, 0.0, -1.0);
    let [u, v] = cam.intrinsics.project([p.x as f64, p.y as f64, p.z as f64]);
    SuctionGrasp {
        rank: 1,
        u,
        v,
        position: [p.x as f64, p.y as f64, p.z as f64],
        score: 3.0,
        approach: [a.x as f64, a.y as f64, a.z as f64],
        region: 1,
        area: 0.001,
        centroid_distance: 0.0,
        normal_variance: 0.0,
        approach_angle: 0.0,
        depth_below_top: 0.0,
        edge_distance: 0.0,
        position_world: None,
        approach_world: None,
    }
}

#[test]
fn a_mesh_box_renders_weighs_and_is_judged_like_the_primitive_box() {
    let dir = tempfile::tempdir().unwrap();
    let size = [40.0, 60.0, 30.0]; // mm
    let part = Part::load(&write_part(dir.path(), "box", &box_mesh(size), "density = 1000\n")).unwrap();
    let volume = 0.04 * 0.06 * 0.03;
    assert!((part.volume - volume).abs() < 1e-3 * volume, "{}", part.volume);
    assert!((part.mass - 1000.0 * volume).abs() < 0.01 * 1000.0 * volume, "mass {}", part.mass);
    let model = part.make_object(&mut rand_chacha::ChaCha8Rng::seed_from_u64(1));
    // Mass and inertia from the mesh match the solid cuboid's within 1 %.
    let mp = model.props.mass_properties.expect("a mesh part carries its mesh's mass properties");
    let cuboid = parry3d::shape::SharedShape::cuboid(0.02, 0.03, 0.015).mass_properties(1000.0);
    assert!((mp.mass() - cuboid.mass()).abs() < 0.01 * cuboid.mass());
    let (a, b) = (mp.principal_inertia(), cuboid.principal_inertia());
    let (mut a, mut b) = ([a.x, a.y, a.z], [b.x, b.y, b.z]);
    a.sort_by(f32::total_cmp);
    b.sort_by(f32::total_cmp);
    for i in 0..3 {
        assert!((a[i] - b[i]).abs() < 0.01 * b[i], "inertia {a:?} vs {b:?}");
    }
    // The same box as a body: the mesh seen by the camera, the hulls for contacts.
    let pose = Pose::from_parts(Vector::new(0.01, -0.02, 0.015), parry3d::math::Rotation::from_rotation_z(0.4));
    let props = ObjectProps { kind: None, ..model.props.clone() };
    let mut mesh_scene = Scene::new().with_floor();
    let render_shape = model.desc.render_shape().unwrap();
    assert!(render_shape.is_some());
    mesh_scene.bodies.push(Body {
        id: 1,
        shape: model.shape.clone(),
        pose,
        props: Some(props.clone()),
        render: render_shape,
    });
    let mut prim_scene =
        Scene::new().with_floor().with_box_on_floor(1, [0.01, -0.02], [0.04, 0.06, 0.03], 0.4f32.to_degrees());
    prim_scene.bodies[1].props = Some(ObjectProps { mass_properties: None, ..props });
    let cam = camera();
    let (rm, rp) = (render(&mesh_scene, &cam), render(&prim_scene, &cam));
    let mut compared = 0;
    for i in 0..rm.instance.len() {
        if rm.instance[i] == 1 && rp.instance[i] == 1 {
            let (zm, zp) = (rm.depth.data()[i], rp.depth.data()[i]);
            assert!((zm - zp).abs() < 1e-4, "pixel {i}: mesh {zm} vs primitive {zp}");
            compared += 1;
        }
    }
    let differ = rm.instance.iter().zip(&rp.instance).filter(|(a, b)| a != b).count();
    assert!(compared > 300 && differ <= 2, "{compared} pixels compared, {differ} differ in instance");
    // Hand-made grasps get the same verdicts on both.
    let p = JudgeParams::default();
    let (x, y) = ([0.4f32.cos(), 0.4f32.sin(), 0.0], [-0.4f32.sin(), 0.4f32.cos(), 0.0]);
    let grasps = [
        two_finger(&cam, [0.01, -0.02, 0.02], x, 0.06),  // across the 40 mm side
        two_finger(&cam, [0.01, -0.02, 0.02], y, 0.085), // across 60 mm at full stroke
        two_finger(&cam, [0.01, -0.02, 0.02], y, 0.05),  // too narrow: collides
        two_finger(&cam, [0.2, 0.1, 0.01], x, 0.06),     // beside it: missed
    ];
    for (i, g) in grasps.iter().enumerate() {
        let (vm, vp) = (judge_two_finger(g, &mesh_scene, &cam, &p), judge_two_finger(g, &prim_scene, &cam, &p));
        assert_eq!(vm, vp, "two-finger grasp {i}");
    }
    let mut successes = 0;
    for at in [[0.01, -0.02, 0.03], [0.025, -0.04, 0.03], [0.2, 0.1, 0.0]] {
        let g = suction(&cam, at);
        let (vm, vp) = (judge_suction(&g, &mesh_scene, &cam, &p), judge_suction(&g, &prim_scene, &cam, &p));
        assert_eq!(vm, vp, "suction at {at:?}");
        successes += vm.success as usize;
    }
    assert!(successes >= 1, "the centred cup holds");
}

#[test]
fn piles_of_every_shipped_part_come_to_rest_in_the_bin_and_repeat_bit_for_bit() {
    let bin =
        BinSpec { intrinsics: Intrinsics::new(160, 120, 142.5, 142.5, 79.5, 59.5).unwrap(), ..BinSpec::default() };
    let mut files: Vec<_> = std::fs::read_dir(parts_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 5, "the shipped parts: {files:?}");
    for file in files {
        let name = file.file_stem().unwrap().to_string_lossy().into_owned();
        let part = Part::load(&file).unwrap();
        assert!(!part.hulls.is_empty() && part.hulls.len() <= 32, "{name}: {} hulls", part.hulls.len());
        let mut pile = Pile::generate_part(&part, 6, &bin, 11).unwrap();
        assert!(pile.objects.len() >= 5, "{name}: {} of 6 stayed in the bin", pile.objects.len());
        for b in pile.scene.bodies.iter().filter(|b| b.id != 0) {
            let aabb = grasptune::sim::pile::world_aabb(&b.shape, &b.pose);
            assert!(bin.contains(aabb.mins.into(), aabb.maxs.into(), 0.003), "{name}: object {} outside", b.id);
        }
        let again = Pile::generate_part(&part, 6, &bin, 11).unwrap();
        let poses = |p: &Pile| p.scene.bodies.iter().map(|b| format!("{:?}", b.pose)).collect::<Vec<_>>();
        assert_eq!(poses(&pile), poses(&again), "{name}: same seed, same pile");
        let before = poses(&pile);
        let report = pile.run_physics(0.5);
        let moved = before.iter().zip(poses(&pile)).filter(|(a, b)| **a != *b).count();
        assert!(report.at_rest, "{name}: still moving after 0.5 s more ({moved} bodies moved)");
        assert!(pile.kind.is_none() && pile.render().instance.iter().any(|&i| i >= 1 && i != u32::MAX));
    }
    let _ = ObjectKind::Nugget;
}

#[test]
fn synth_of_a_part_is_reproducible_and_carries_its_part_and_cell() {
    let dir = tempfile::tempdir().unwrap();
    let part = parts_dir().join("ring.toml");
    let cell = Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/paper.toml");
    for out in ["a", "b"] {
        let o = dir.path().join(out);
        let out = run(&[
            "synth",
            "--cell",
            cell.to_str().unwrap(),
            "--part",
            part.to_str().unwrap(),
            "--scenes",
            "1",
            "--objects",
            "3",
            "--seed",
            "4",
            "--out",
            o.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    for f in ["scenes/0000/depth.png", "scenes/0000/truth.json", "part.toml", "ring.obj", "cell.toml", "dataset.toml"] {
        let read = |out: &str| {
            let bytes = std::fs::read(dir.path().join(out).join(f)).unwrap();
            // dataset.toml records the command, whose --out differs.
            let out_dir = dir.path().join(out).to_string_lossy().into_owned();
            String::from_utf8_lossy(&bytes).replace(&out_dir, "OUT").into_bytes()
        };
        assert!(read("a") == read("b"), "{f} differs between two runs with the same seed");
    }
    assert_eq!(std::fs::read(dir.path().join("a/part.toml")).unwrap(), std::fs::read(&part).unwrap());
    // The dataset stands alone: eval reads it back with the part's mesh rendered.
    let a = dir.path().join("a");
    let out = run(&["eval", "--dataset", a.to_str().unwrap(), "--no-clearing"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_dataset_of_a_part_whose_mesh_is_in_another_folder_stands_alone() {
    // The part file names its mesh in a subfolder, or outside its own folder: the dataset's copy of
    // the part file must still find the copy of the mesh, once the originals are gone.
    let dir = tempfile::tempdir().unwrap();
    let ring = std::fs::read_to_string(parts_dir().join("ring.toml")).unwrap();
    let mesh = std::fs::read(parts_dir().join("ring.obj")).unwrap();
    for (case, mesh_key) in [("sub", "meshes/ring.obj"), ("outside", "../shared_meshes/ring.obj")] {
        let part_dir = dir.path().join(case).join("part");
        let mesh_path = part_dir.join(mesh_key);
        std::fs::create_dir_all(mesh_path.parent().unwrap()).unwrap();
        std::fs::write(&mesh_path, &mesh).unwrap();
        let text = ring.replace("mesh = \"ring.obj\"", &format!("mesh = \"{mesh_key}\""));
        assert_ne!(text, ring, "ring.toml names its mesh as `mesh = \"ring.obj\"`");
        std::fs::write(part_dir.join("ring.toml"), text).unwrap();
        let out = dir.path().join(case).join("data");
        let args = ["synth", "--part", "PART", "--scenes", "1", "--objects", "2", "--seed", "1", "--out", "OUT"];
        let part = part_dir.join("ring.toml");
        let args: Vec<&str> = args
            .iter()
            .map(|a| match *a {
                "PART" => part.to_str().unwrap(),
                "OUT" => out.to_str().unwrap(),
                a => a,
            })
            .collect();
        let o = run(&args);
        assert!(o.status.success(), "{case}: {}", String::from_utf8_lossy(&o.stderr));
        std::fs::remove_dir_all(dir.path().join(case).join("part")).unwrap();
        if case == "outside" {
            std::fs::remove_dir_all(dir.path().join(case).join("shared_meshes")).unwrap();
        }
        let o = run(&["eval", "--dataset", out.to_str().unwrap(), "--no-clearing"]);
        assert!(o.status.success(), "{case}: {}", String::from_utf8_lossy(&o.stderr));
    }
}

#[test]
fn bad_part_files_and_meshes_are_refused_in_one_line_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = box_mesh([30.0, 20.0, 10.0]);
    let mut open = good.clone();
    open.triangles.pop();
    let mut nan = good.clone();
    nan.vertices[2][0] = f64::NAN;
    let cases: Vec<(PathBuf, &str)> = vec![
        (write_part(d, "open", &open, "density = 1000\n"), "open.stl"),
        (write_part(d, "huge", &good.scaled(1000.0), "density = 1000\n"), "wrong units"),
        (write_part(d, "unknown", &good, "density = 1000\ncolour = 1\n"), "colour"),
        (write_part(d, "nomass", &good, ""), "mass"),
        (write_part(d, "both", &good, "density = 1000\nmass = 0.1\n"), "not both"),
        (write_part(d, "negative", &good, "mass = -1\n"), "mass"),
        (write_part(d, "nan", &nan, "density = 1000\n"), "nan.stl"),
    ];
    std::fs::write(d.join("empty.stl"), "solid e\nendsolid e\n").unwrap();
    std::fs::write(
        d.join("empty.toml"),
        "name = \"empty\"\nmesh = \"empty.stl\"\nmesh_units = \"mm\"\ndensity = 1\nfriction = 0.5\nhand = \"suction\"\nobjects_per_pile = 3\n",
    )
    .unwrap();
    std::fs::write(d.join("trunc.stl"), &std::fs::read(parts_dir().join("hex_nut_m16.stl")).unwrap()[..500]).unwrap();
    std::fs::write(
        d.join("trunc.toml"),
        "name = \"trunc\"\nmesh = \"trunc.stl\"\nmesh_units = \"mm\"\ndensity = 1\nfriction = 0.5\nhand = \"suction\"\nobjects_per_pile = 3\n",
    )
    .unwrap();
    let mut cases = cases;
    cases.push((d.join("empty.toml"), "empty.stl"));
    cases.push((d.join("trunc.toml"), "trunc.stl"));
    for (path, needle) in cases {
        let out = run(&["eval", "--part", path.to_str().unwrap(), "--scenes", "1"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && !stderr.contains("panicked"), "{}: {stderr}", path.display());
        assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
        assert!(stderr.contains(needle), "`{needle}` not in: {stderr}");
        assert!(out.stdout.is_empty());
    }
}
