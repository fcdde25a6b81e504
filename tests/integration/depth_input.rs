//! Depth input end to end: file readers (round trips and bad input), intrinsics formats, the real
//! ARC frames, and the workspace (floor removal, background subtraction, ROI / mask / depth range)
//! on rendered scenes whose answer is known.

use std::path::{Path, PathBuf};

use grasptune::depth::{
    intrinsics_from_flags, ransac_plane, read_depth, read_intrinsics, read_mask, write_depth_npy, write_depth_pfm,
    write_depth_png16, DepthMap, FloorRemoval, Intrinsics, Mask, ReadOptions, Workspace,
};
use grasptune::sim::{render, Camera, Scene};
use grasptune::Error;
use ndarray::{Array2, Array3};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

// ---------------------------------------------------------------- helpers

fn data_dir() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/arc-robot-vision");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("SKIP: {} is absent; the real-frame test does not run", dir.display());
        None
    }
}

/// An asymmetric 12x10 map (no two rows or columns alike) with a few holes, in metres.
fn sample_depth() -> DepthMap {
    let (w, h) = (12, 10);
    let data = (0..w * h)
        .map(|i| if i % 17 == 3 { f32::NAN } else { 0.5 + (i as f32) * 0.003 + ((i % w) as f32) * 0.0001 })
        .collect();
    DepthMap::new(w, h, data).unwrap()
}

fn opts(scale: f64) -> ReadOptions {
    ReadOptions { depth_scale: scale, ..Default::default() }
}

fn assert_same_depth(a: &DepthMap, b: &DepthMap, tol: f32) {
    assert_eq!((a.width(), a.height()), (b.width(), b.height()));
    for (i, (x, y)) in a.data().iter().zip(b.data()).enumerate() {
        assert_eq!(x.is_nan(), y.is_nan(), "hole mismatch at {i}: {x} vs {y}");
        if !x.is_nan() {
            assert!((x - y).abs() <= tol, "sample {i}: {x} vs {y}");
        }
    }
}

fn write_png_u16(path: &Path, w: u32, h: u32, raw: Vec<u16>) {
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(w, h, raw).unwrap().save(path).unwrap();
}

/// A raw `.npy` file with any descriptor and shape (for dtypes / byte orders the writer has not).
fn write_raw_npy(path: &Path, descr: &str, shape: &str, fortran: bool, data: &[u8]) {
    let dict = format!(
        "{{'descr': '{descr}', 'fortran_order': {}, 'shape': {shape}, }}",
        if fortran { "True" } else { "False" }
    );
    let mut header = dict.into_bytes();
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(b' ');
    }
    header.push(b'\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend((header.len() as u16).to_le_bytes());
    bytes.extend(header);
    bytes.extend(data);
    std::fs::write(path, bytes).unwrap();
}

fn err_text<T: std::fmt::Debug>(r: grasptune::Result<T>) -> String {
    r.expect_err("expected an error").to_string()
}

// ---------------------------------------------------------------- round trips

#[test]
fn png16_round_trip_is_exact_to_the_quantisation_step() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("d.png");
    let d = sample_depth();
    write_depth_png16(&p, &d, 0.0001).unwrap();
    let back = read_depth(&p, &opts(0.0001)).unwrap();
    assert_same_depth(&d, &back, 0.00005 + 1e-7);
    // Written with the image crate directly: the raw units come back times the scale, 0 = hole.
    let q = dir.path().join("raw.png");
    let raw: Vec<u16> = (0..120).map(|i| if i == 7 { 0 } else { 1000 + i }).collect();
    write_png_u16(&q, 12, 10, raw.clone());
    let back = read_depth(&q, &opts(0.001)).unwrap();
    assert!(back.at(7, 0).is_nan());
    assert_eq!(back.at(3, 2), ((1000 + 27) as f64 * 0.001) as f32);
}

#[test]
fn png16_writer_refuses_depths_outside_the_16_bit_range() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("d.png");
    let d = DepthMap::filled(8, 8, 70.0).unwrap();
    let e = err_text(write_depth_png16(&p, &d, 0.001));
    assert!(e.contains("65535"), "{e}");
    assert!(!p.exists(), "no partial file");
}

#[test]
fn npy_round_trips_f32_f64_u16_and_h_w_1() {
    let dir = tempfile::tempdir().unwrap();
    let d = sample_depth();
    let p = dir.path().join("d.npy");
    write_depth_npy(&p, &d).unwrap();
    assert_same_depth(&d, &read_depth(&p, &ReadOptions::default()).unwrap(), 0.0);

    let a64 = Array2::from_shape_fn((10, 12), |(v, u)| d.at(u, v) as f64);
    let p64 = dir.path().join("d64.npy");
    ndarray_npy::write_npy(&p64, &a64).unwrap();
    assert_same_depth(&d, &read_depth(&p64, &ReadOptions::default()).unwrap(), 0.0);

    let a3 = Array3::from_shape_fn((10, 12, 1), |(v, u, _)| d.at(u, v));
    let p3 = dir.path().join("d3.npy");
    ndarray_npy::write_npy(&p3, &a3).unwrap();
    assert_same_depth(&d, &read_depth(&p3, &ReadOptions::default()).unwrap(), 0.0);

    let au = Array2::from_shape_fn((10, 12), |(v, u)| (v * 12 + u) as u16 * 10);
    let pu = dir.path().join("du.npy");
    ndarray_npy::write_npy(&pu, &au).unwrap();
    let back = read_depth(&pu, &opts(0.001)).unwrap();
    assert!(back.at(0, 0).is_nan(), "0 = no reading");
    assert!((back.at(5, 3) - 0.41).abs() < 1e-6, "{}", back.at(5, 3));
}

#[test]
fn npy_big_endian_and_fortran_order_are_read_in_image_order() {
    let dir = tempfile::tempdir().unwrap();
    let d = sample_depth();
    let be: Vec<u8> = d.data().iter().flat_map(|z| z.to_be_bytes()).collect();
    let p = dir.path().join("be.npy");
    write_raw_npy(&p, ">f4", "(10, 12)", false, &be);
    assert_same_depth(&d, &read_depth(&p, &ReadOptions::default()).unwrap(), 0.0);
    // Fortran order: column after column.
    let mut col_major = Vec::new();
    for u in 0..12 {
        for v in 0..10 {
            col_major.extend(d.at(u, v).to_le_bytes());
        }
    }
    let pf = dir.path().join("f.npy");
    write_raw_npy(&pf, "<f4", "(10, 12)", true, &col_major);
    assert_same_depth(&d, &read_depth(&pf, &ReadOptions::default()).unwrap(), 0.0);
}

#[test]
fn pfm_rows_are_flipped_and_both_byte_orders_read() {
    let dir = tempfile::tempdir().unwrap();
    let d = sample_depth();
    let p = dir.path().join("d.pfm");
    write_depth_pfm(&p, &d).unwrap();
    assert_same_depth(&d, &read_depth(&p, &ReadOptions::default()).unwrap(), 0.0);
    // Hand-made big-endian PFM (positive scale): the first stored row is the image's bottom row.
    let (w, h) = (9usize, 8usize);
    let mut bytes = format!("Pf\n{w} {h}\n1.0\n").into_bytes();
    for file_row in 0..h {
        for u in 0..w {
            bytes.extend((1.0 + file_row as f32 * 0.1 + u as f32 * 0.001).to_be_bytes());
        }
    }
    let q = dir.path().join("be.pfm");
    std::fs::write(&q, bytes).unwrap();
    let back = read_depth(&q, &ReadOptions::default()).unwrap();
    assert!((back.at(0, h - 1) - 1.0).abs() < 1e-6, "bottom image row = first stored row");
    assert!((back.at(2, 0) - (1.0 + 0.7 + 0.002)).abs() < 1e-6, "{}", back.at(2, 0));
}

#[test]
fn tiff_f32_and_u16_round_trip() {
    use tiff::encoder::{colortype, TiffEncoder};
    let dir = tempfile::tempdir().unwrap();
    let d = sample_depth();
    let p = dir.path().join("d.tiff");
    // NaN and 0 in a float TIFF both mean no reading.
    let mut data = d.data().to_vec();
    data[1] = 0.0;
    let mut expected = d.data().to_vec();
    expected[1] = f32::NAN;
    TiffEncoder::new(std::fs::File::create(&p).unwrap())
        .unwrap()
        .write_image::<colortype::Gray32Float>(12, 10, &data)
        .unwrap();
    assert_same_depth(
        &DepthMap::new(12, 10, expected).unwrap(),
        &read_depth(&p, &ReadOptions::default()).unwrap(),
        0.0,
    );

    let raw: Vec<u16> = (0..120).map(|i| i as u16 * 3).collect();
    let q = dir.path().join("u.tif");
    TiffEncoder::new(std::fs::File::create(&q).unwrap())
        .unwrap()
        .write_image::<colortype::Gray16>(12, 10, &raw)
        .unwrap();
    let back = read_depth(&q, &opts(0.01)).unwrap();
    assert!(back.at(0, 0).is_nan());
    assert!((back.at(1, 1) - 0.39).abs() < 1e-6);

    let r = dir.path().join("rgb.tif");
    TiffEncoder::new(std::fs::File::create(&r).unwrap())
        .unwrap()
        .write_image::<colortype::RGB8>(12, 10, &[7u8; 360])
        .unwrap();
    let e = err_text(read_depth(&r, &ReadOptions::default()));
    assert!(e.contains("rgb.tif") && e.contains("single-channel"), "{e}");
}

#[test]
fn format_is_detected_from_content_not_extension() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("actually_npy.png");
    write_depth_npy(&p, &sample_depth()).unwrap();
    assert_same_depth(&sample_depth(), &read_depth(&p, &ReadOptions::default()).unwrap(), 0.0);
}

// ---------------------------------------------------------------- bad input

#[test]
fn truncated_png_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("full.png");
    write_png_u16(&p, 64, 48, (0..64 * 48).map(|i| (i * 7 % 60000) as u16 + 1).collect());
    let bytes = std::fs::read(&p).unwrap();
    let q = dir.path().join("half.png");
    std::fs::write(&q, &bytes[..bytes.len() / 2]).unwrap();
    let e = err_text(read_depth(&q, &ReadOptions::default()));
    assert!(e.contains("half.png"), "{e}");
    let r = dir.path().join("header_only.png");
    std::fs::write(&r, &bytes[..20]).unwrap();
    assert!(err_text(read_depth(&r, &ReadOptions::default())).contains("truncated"));
}

#[test]
fn eight_bit_rgb_png_is_refused_with_what_it_is() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("color.png");
    image::RgbImage::new(16, 16).save(&p).unwrap();
    let e = err_text(read_depth(&p, &ReadOptions::default()));
    assert!(e.contains("color.png") && e.contains("8-bit RGB PNG; expected a 16-bit single-channel depth PNG"), "{e}");
    let q = dir.path().join("gray8.png");
    image::GrayImage::new(16, 16).save(&q).unwrap();
    assert!(err_text(read_depth(&q, &ReadOptions::default())).contains("8-bit grayscale"));
}

#[test]
fn text_empty_and_tiny_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("notes.png");
    std::fs::write(&t, "this is not a depth image\n").unwrap();
    let e = err_text(read_depth(&t, &ReadOptions::default()));
    assert!(e.contains("notes.png") && e.contains("text file"), "{e}");
    let empty = dir.path().join("empty.npy");
    std::fs::write(&empty, b"").unwrap();
    assert!(err_text(read_depth(&empty, &ReadOptions::default())).contains("empty file"));
    let one = dir.path().join("one.png");
    write_png_u16(&one, 1, 1, vec![500]);
    let e = err_text(read_depth(&one, &ReadOptions::default()));
    assert!(e.contains("1x1") && e.contains("too small"), "{e}");
    let missing = dir.path().join("missing.png");
    assert!(err_text(read_depth(&missing, &ReadOptions::default())).contains("missing.png"));
}

#[test]
fn png_header_announcing_ten_billion_pixels_is_refused_before_decoding() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("huge.png");
    let mut b = b"\x89PNG\r\n\x1a\n".to_vec();
    b.extend(13u32.to_be_bytes());
    b.extend(b"IHDR");
    b.extend(100_000u32.to_be_bytes());
    b.extend(100_000u32.to_be_bytes());
    b.extend([16, 0, 0, 0, 0]);
    b.extend([0, 0, 0, 0]); // CRC, never reached
    std::fs::write(&p, b).unwrap();
    let t = std::time::Instant::now();
    let r = read_depth(&p, &ReadOptions::default());
    assert!(matches!(r, Err(Error::TooLarge { width: 100_000, height: 100_000, .. })), "{r:?}");
    assert!(t.elapsed().as_secs_f64() < 1.0);
}

#[test]
fn other_headers_are_checked_against_the_pixel_limit() {
    let dir = tempfile::tempdir().unwrap();
    let small = ReadOptions { max_pixels: 100, ..Default::default() };
    let p = dir.path().join("d.npy");
    write_depth_npy(&p, &sample_depth()).unwrap();
    assert!(matches!(read_depth(&p, &small), Err(Error::TooLarge { .. })));
    let q = dir.path().join("big.pfm");
    std::fs::write(&q, b"Pf\n100000 100000\n-1.0\n\0\0\0\0").unwrap();
    assert!(matches!(read_depth(&q, &ReadOptions::default()), Err(Error::TooLarge { .. })));
    // A header announcing 2^60 NPY samples with no data behind it.
    let r = dir.path().join("big.npy");
    write_raw_npy(&r, "<f4", "(1073741824, 1073741824)", false, &[]);
    assert!(matches!(read_depth(&r, &ReadOptions::default()), Err(Error::TooLarge { .. })));
}

#[test]
fn npy_of_wrong_dtype_or_shape_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("int.npy");
    ndarray_npy::write_npy(&p, &Array2::<i32>::zeros((10, 10))).unwrap();
    let e = err_text(read_depth(&p, &ReadOptions::default()));
    assert!(e.contains("int.npy") && e.contains("<i4"), "{e}");
    let q = dir.path().join("cube.npy");
    ndarray_npy::write_npy(&q, &Array3::<f32>::zeros((2, 3, 4))).unwrap();
    let e = err_text(read_depth(&q, &ReadOptions::default()));
    assert!(e.contains("[2, 3, 4]"), "{e}");
    let t = dir.path().join("trunc.npy");
    write_raw_npy(&t, "<f4", "(10, 12)", false, &[0u8; 100]);
    assert!(err_text(read_depth(&t, &ReadOptions::default())).contains("trunc.npy"));
}

#[test]
fn bad_pfm_headers_and_depth_scales_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("nan.pfm");
    std::fs::write(&p, b"Pf\n8 8\nnan\n").unwrap();
    assert!(err_text(read_depth(&p, &ReadOptions::default())).contains("scale"));
    let q = dir.path().join("short.pfm");
    std::fs::write(&q, b"Pf\n8 8\n-1.0\n\0\0\0\0").unwrap();
    assert!(err_text(read_depth(&q, &ReadOptions::default())).contains("truncated"));
    let c = dir.path().join("color.pfm");
    std::fs::write(&c, b"PF\n8 8\n-1.0\n").unwrap();
    assert!(err_text(read_depth(&c, &ReadOptions::default())).contains("grayscale"));
    let d = dir.path().join("d.npy");
    write_depth_npy(&d, &sample_depth()).unwrap();
    for s in [0.0, -0.001, f64::NAN] {
        assert!(err_text(read_depth(&d, &opts(s))).contains("parameter `read.depth_scale`"));
    }
}

#[test]
fn mask_png_nonzero_is_selected_and_size_is_checked() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.png");
    let mut img = image::GrayImage::new(12, 10);
    img.put_pixel(3, 4, image::Luma([255]));
    img.put_pixel(11, 9, image::Luma([1]));
    img.save(&p).unwrap();
    let m = read_mask(&p, 12, 10).unwrap();
    assert_eq!(m.count(), 2);
    assert!(m.at(3, 4) && m.at(11, 9));
    assert!(matches!(read_mask(&p, 13, 10), Err(Error::SizeMismatch { .. })));
    let q = dir.path().join("m16.png");
    write_png_u16(&q, 12, 10, (0..120).map(|i| (i % 2) as u16 * 1000).collect());
    assert_eq!(read_mask(&q, 12, 10).unwrap().count(), 60);
    let r = dir.path().join("rgb.png");
    image::RgbImage::new(12, 10).save(&r).unwrap();
    assert!(err_text(read_mask(&r, 12, 10)).contains("RGB"));
}

// ---------------------------------------------------------------- intrinsics

#[test]
fn intrinsics_json_of_another_size_is_a_size_mismatch_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cam.json");
    std::fs::write(&p, r#"{"width": 640, "height": 480, "fx": 600, "fy": 600, "cx": 319.5, "cy": 239.5}"#).unwrap();
    let k = read_intrinsics(&p, Some((640, 480))).unwrap();
    assert_eq!((k.fx, k.cy), (600.0, 239.5));
    let r = read_intrinsics(&p, Some((320, 240)));
    assert!(matches!(r, Err(Error::SizeMismatch { ref what, .. }) if what.contains("cam.json")), "{r:?}");
}

#[test]
fn k_text_file_needs_nine_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("k.txt");
    std::fs::write(&p, "600 0 320\n0 600 240\n0 0\n").unwrap();
    let e = err_text(read_intrinsics(&p, Some((640, 480))));
    assert!(e.contains("k.txt") && e.contains("found 8"), "{e}");
    let g = dir.path().join("garbage.txt");
    std::fs::write(&g, "hello: [unclosed\n{{{").unwrap();
    assert!(err_text(read_intrinsics(&g, Some((640, 480)))).contains("garbage.txt"));
}

#[test]
fn open3d_json_is_column_major() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("o3d.json");
    std::fs::write(
        &p,
        r#"{"width": 640, "height": 480, "intrinsic_matrix": [525.0, 0.0, 0.0, 0.0, 526.0, 0.0, 319.5, 239.5, 1.0]}"#,
    )
    .unwrap();
    let k = read_intrinsics(&p, None).unwrap();
    assert_eq!((k.width, k.height, k.fx, k.fy, k.cx, k.cy), (640, 480, 525.0, 526.0, 319.5, 239.5));
}

#[test]
fn ros_camera_info_yaml_both_styles() {
    let dir = tempfile::tempdir().unwrap();
    let ros1 = dir.path().join("ros1.yaml");
    std::fs::write(
        &ros1,
        "width: 320\nheight: 240\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [300.0, 0.0, 159.5, 0.0, 301.0, 119.5, 0.0, 0.0, 1.0]\n",
    )
    .unwrap();
    let k = read_intrinsics(&ros1, Some((320, 240))).unwrap();
    assert_eq!((k.fx, k.fy, k.cx, k.cy), (300.0, 301.0, 159.5, 119.5));
    let ros2 = dir.path().join("info.yaml");
    std::fs::write(
        &ros2,
        "header:\n  frame_id: camera\nheight: 240\nwidth: 320\ndistortion_model: plumb_bob\nd: [0.0, 0.0, 0.0, 0.0, 0.0]\n\
         k: [310.0, 0.0, 160.0, 0.0, 311.0, 120.0, 0.0, 0.0, 1.0]\n",
    )
    .unwrap();
    let k = read_intrinsics(&ros2, Some((320, 240))).unwrap();
    assert_eq!((k.fx, k.fy, k.cx, k.cy), (310.0, 311.0, 160.0, 120.0));
    assert!(matches!(read_intrinsics(&ros2, Some((640, 480))), Err(Error::SizeMismatch { .. })));
}

#[test]
fn intrinsics_from_flags_builds_the_image_size_in() {
    let k = intrinsics_from_flags(Some(500.0), Some(500.0), Some(159.5), Some(119.5), (320, 240)).unwrap();
    assert_eq!((k.width, k.height), (320, 240));
    let missing = intrinsics_from_flags(None, Some(1.0), Some(1.0), Some(1.0), (320, 240));
    assert!(
        matches!(&missing, Err(Error::MissingParameters { names, .. }) if names == &["intrinsics.fx"]),
        "{missing:?}"
    );
}

// ---------------------------------------------------------------- real ARC frames

#[test]
fn arc_suction_frame_reads_as_plausible_depth() {
    let Some(dir) = data_dir() else { return };
    let d = read_depth(&dir.join("suction/test-image.depth.png"), &opts(0.0001)).unwrap();
    assert_eq!((d.width(), d.height()), (640, 480));
    let k = read_intrinsics(&dir.join("suction/test-camera-intrinsics.txt"), Some((640, 480))).unwrap();
    assert!((k.fx - 616.52).abs() < 0.01 && (k.cx - 311.35).abs() < 0.01 && (k.cy - 231.09).abs() < 0.01, "{k:?}");
    let mut valid: Vec<f32> = d.data().iter().copied().filter(|z| !z.is_nan()).collect();
    valid.sort_by(f32::total_cmp);
    let median = valid[valid.len() / 2];
    let holes = 1.0 - valid.len() as f64 / (640.0 * 480.0);
    eprintln!("ARC suction frame: median depth {median:.3} m, {:.1}% no reading", holes * 100.0);
    assert!((0.4..1.2).contains(&median), "median {median}");
    assert!((0.15..0.45).contains(&holes), "hole fraction {holes}");
}

#[test]
fn arc_parallel_jaw_background_subtraction_selects_a_plausible_fraction() {
    let Some(dir) = data_dir() else { return };
    for view in 0..2 {
        let pj = dir.join("parallel-jaw");
        let d = read_depth(&pj.join(format!("input-{view}.depth.png")), &opts(0.0001)).unwrap();
        let bg = read_depth(&pj.join(format!("background-{view}.depth.png")), &opts(0.0001)).unwrap();
        let k =
            read_intrinsics(&pj.join(format!("camera-{view}.intrinsics.txt")), Some((d.width(), d.height()))).unwrap();
        let ws = Workspace { background: Some(bg), background_threshold: 0.02, ..Default::default() };
        let m = ws.object_mask(&d, &k).unwrap();
        let frac = m.count() as f64 / (d.width() * d.height()) as f64;
        let with_floor = Workspace { floor: Some(FloorRemoval::new(0.01)), ..ws.clone() };
        let mf = with_floor.object_mask(&d, &k).unwrap();
        let frac_f = mf.count() as f64 / (d.width() * d.height()) as f64;
        let floor_only = Workspace { floor: Some(FloorRemoval::new(0.01)), ..Default::default() };
        let fit = floor_only.floor_plane(&d, &k).unwrap().unwrap();
        let frac_fo = floor_only.object_mask(&d, &k).unwrap().count() as f64 / (d.width() * d.height()) as f64;
        eprintln!(
            "parallel-jaw view {view}: object fraction {:.1}% (background 2 cm), {:.1}% (+ floor 1 cm), \
             {:.1}% (floor only; plane inliers {:.0}%, normal {:?})",
            frac * 100.0,
            frac_f * 100.0,
            frac_fo * 100.0,
            fit.inlier_fraction * 100.0,
            fit.plane.normal
        );
        // View 0 sees 4.7% and view 1 2.3% of the image as objects at 2 cm: the tote holds a few
        // small items; the bound guards against "nothing" and "everything".
        assert!((0.01..0.60).contains(&frac), "view {view}: {frac}");
        assert!(frac_f <= frac);
    }
}

// ---------------------------------------------------------------- workspace on rendered scenes

/// Pixels whose 5x5 neighbourhood holds one instance id only (at least 2 px from any outline).
fn interior(instance: &[u32], w: usize, h: usize) -> Vec<bool> {
    let mut out = vec![false; w * h];
    for v in 2..h - 2 {
        for u in 2..w - 2 {
            let id = instance[v * w + u];
            out[v * w + u] = (v - 2..=v + 2).all(|vv| (u - 2..=u + 2).all(|uu| instance[vv * w + uu] == id));
        }
    }
    out
}

fn tilted_box_scene() -> (Camera, grasptune::sim::Rendering) {
    let k = Intrinsics::new(320, 240, 300.0, 300.0, 159.5, 119.5).unwrap();
    let tilt = 30f32.to_radians();
    let eye = [0.0, -0.8 * tilt.sin(), 0.8 * tilt.cos()];
    let cam = Camera::looking_at(k, eye, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
    let scene = Scene::new().with_floor().with_box_on_floor(1, [0.02, 0.01], [0.12, 0.08, 0.06], 25.0);
    let r = render(&scene, &cam);
    (cam, r)
}

#[test]
fn floor_removal_keeps_exactly_the_box_on_a_floor_seen_at_30_degrees() {
    let (cam, r) = tilted_box_scene();
    let k = cam.intrinsics;
    let (w, h) = (k.width, k.height);
    let ws = Workspace { floor: Some(FloorRemoval::new(0.005)), ..Default::default() };
    let m = ws.object_mask(&r.depth, &k).unwrap();
    let inner = interior(&r.instance, w, h);
    let (mut agree, mut total) = (0usize, 0usize);
    for ((&inside, &selected), &id) in inner.iter().zip(m.data()).zip(&r.instance) {
        if inside {
            total += 1;
            agree += (selected == (id == 1)) as usize;
        }
    }
    let box_px = r.instance.iter().filter(|&&i| i == 1).count();
    assert!(box_px > 500, "box visible: {box_px} px");
    let rate = agree as f64 / total as f64;
    eprintln!("tilted floor: {:.2}% agreement over {total} interior pixels, box {box_px} px", rate * 100.0);
    assert!(rate > 0.95, "{rate}");

    // The plane is the floor: normal = world z seen from the camera, offset = camera height.
    let fit = ws.floor_plane(&r.depth, &k).unwrap().unwrap();
    let up_cam = cam.pose.rotation.inverse() * parry3d::math::Vector::new(0.0, 0.0, 1.0);
    let n = fit.plane.normal;
    let cos = n[0] * up_cam.x as f64 + n[1] * up_cam.y as f64 + n[2] * up_cam.z as f64;
    assert!(cos > (0.2f64).to_radians().cos(), "normal {n:?} vs {up_cam:?}");
    assert!((fit.plane.offset - 0.8 * 30f64.to_radians().cos()).abs() < 0.001, "{}", fit.plane.offset);

    // Deterministic for a seed.
    assert_eq!(ws.object_mask(&r.depth, &k).unwrap(), m);
}

#[test]
fn background_subtraction_gives_the_box_pixels_even_over_background_holes() {
    let k = Intrinsics::new(160, 120, 150.0, 150.0, 79.5, 59.5).unwrap();
    let cam = Camera::looking_down(k, 0.8);
    let empty = render(&Scene::new().with_floor(), &cam);
    let full = render(&Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.06, 0.1, 0.04], 10.0), &cam);
    // Holes in the background: one under the box, one on bare floor.
    let mut bg = empty.depth.data().to_vec();
    for v in 55..61 {
        for u in 75..81 {
            bg[v * 160 + u] = f32::NAN;
        }
    }
    for v in 10..14 {
        for u in 10..14 {
            bg[v * 160 + u] = f32::NAN;
        }
    }
    let bg = DepthMap::new(160, 120, bg).unwrap();
    let ws = Workspace { background: Some(bg), background_threshold: 0.01, ..Default::default() };
    let m = ws.object_mask(&full.depth, &k).unwrap();
    let truth: Vec<bool> = full.instance.iter().map(|&i| i == 1).collect();
    assert_eq!(m.data(), &truth[..]);
}

#[test]
fn roi_mask_and_depth_range_select_only_their_pixels() {
    let (w, h) = (40, 30);
    let d =
        DepthMap::new(w, h, (0..w * h).map(|i| if i == 0 { f32::NAN } else { 0.5 + (i % w) as f32 * 0.01 }).collect())
            .unwrap();
    let k = Intrinsics::new(w, h, 30.0, 30.0, 19.5, 14.5).unwrap();
    let all = Workspace::default().object_mask(&d, &k).unwrap();
    assert_eq!(all.count(), w * h - 1, "everything with a reading");
    let roi = Workspace { roi: Some([5, 6, 15, 16]), ..Default::default() };
    let m = roi.object_mask(&d, &k).unwrap();
    assert_eq!(m.count(), 100);
    assert_eq!(m.bbox(), Some((5, 6, 15, 16)));
    let mut sel = Mask::filled(w, h, false);
    sel.set(7, 7, true);
    sel.set(30, 20, true);
    let masked = Workspace { roi: Some([5, 6, 15, 16]), mask: Some(sel), ..Default::default() };
    assert_eq!(masked.object_mask(&d, &k).unwrap().count(), 1);
    // Depth 0.5 + u * 0.01 in [0.6, 0.7] <=> u in 10..=20 (with float slack at the ends).
    let range = Workspace { min_depth: Some(0.595), max_depth: Some(0.705), ..Default::default() };
    let m = range.object_mask(&d, &k).unwrap();
    assert_eq!(m.count(), 11 * h);
    assert!((0..h).all(|v| m.at(10, v) && m.at(20, v) && !m.at(9, v) && !m.at(21, v)));
}

#[test]
fn workspace_size_mismatches_are_clear_errors() {
    let d = DepthMap::filled(40, 30, 0.8).unwrap();
    let k = Intrinsics::new(40, 30, 30.0, 30.0, 19.5, 14.5).unwrap();
    let ws = Workspace { mask: Some(Mask::filled(41, 30, true)), ..Default::default() };
    assert!(err_text(ws.object_mask(&d, &k)).contains("workspace.mask"));
    let ws = Workspace { background: Some(DepthMap::filled(40, 31, 0.9).unwrap()), ..Default::default() };
    assert!(err_text(ws.object_mask(&d, &k)).contains("workspace.background"));
    let ws = Workspace { roi: Some([0, 0, 41, 30]), ..Default::default() };
    assert!(err_text(ws.object_mask(&d, &k)).contains("parameter `workspace.roi`"));
    let k2 = Intrinsics::new(80, 60, 30.0, 30.0, 19.5, 14.5).unwrap();
    assert!(matches!(Workspace::default().object_mask(&d, &k2), Err(Error::SizeMismatch { .. })));
    let ws = Workspace { floor: Some(FloorRemoval::new(f32::NAN)), ..Default::default() };
    assert!(err_text(ws.object_mask(&d, &k)).contains("parameter `floor.threshold`"));
}

// ---------------------------------------------------------------- RANSAC property

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn ransac_recovers_a_random_plane_among_40_percent_outliers(
        seed in any::<u64>(),
        theta in 0.0f64..50.0,
        phi in 0.0f64..360.0,
        d in 0.4f64..1.5,
    ) {
        let (t, p) = (theta.to_radians(), phi.to_radians());
        // Normal toward the camera: within 50 degrees of -z.
        let n = [t.sin() * p.cos(), t.sin() * p.sin(), -t.cos()];
        let e1 = { let a = [n[1], -n[0], 0.0]; let l = (a[0] * a[0] + a[1] * a[1]).sqrt();
                   if l < 1e-9 { [1.0, 0.0, 0.0] } else { [a[0] / l, a[1] / l, 0.0] } };
        let e2 = [n[1] * e1[2] - n[2] * e1[1], n[2] * e1[0] - n[0] * e1[2], n[0] * e1[1] - n[1] * e1[0]];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, 0.001).unwrap();
        let mut pts = Vec::new();
        for i in 0..2000 {
            if i % 5 < 2 {
                // 40% outliers, uniform in a box around the patch.
                pts.push([rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3), (d + rng.random_range(-0.3..0.3)) as f32]);
            } else {
                let (a, b, s) = (rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3), noise.sample(&mut rng));
                let q: Vec<f32> = (0..3).map(|j| (-d * n[j] + a * e1[j] + b * e2[j] + s * n[j]) as f32).collect();
                pts.push([q[0], q[1], q[2]]);
            }
        }
        let fit = ransac_plane(&pts, &FloorRemoval { threshold: 0.005, iterations: 200, seed }).unwrap();
        let cos = (0..3).map(|j| fit.plane.normal[j] * n[j]).sum::<f64>();
        prop_assert!(cos > 1f64.to_radians().cos(), "normal {:?} vs {:?}", fit.plane.normal, n);
        prop_assert!((fit.plane.offset - d).abs() < 0.002, "offset {} vs {}", fit.plane.offset, d);
    }
}

// ---------------------------------------------------------------- timing (run with --ignored --release)

#[test]
#[ignore = "timing report, run with: cargo test --release --test depth_input -- --ignored --nocapture"]
fn timing_read_and_object_mask() {
    fn median_ms(mut f: impl FnMut()) -> f64 {
        let mut t: Vec<f64> = (0..15)
            .map(|_| {
                let s = std::time::Instant::now();
                f();
                s.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    }
    if let Some(dir) = data_dir() {
        let p = dir.join("suction/test-image.depth.png");
        eprintln!("read_depth ARC 640x480 PNG: {:.2} ms", median_ms(|| drop(read_depth(&p, &opts(0.0001)).unwrap())));
        let d = read_depth(&p, &opts(0.0001)).unwrap();
        let bg = read_depth(&dir.join("suction/test-background.depth.png"), &opts(0.0001)).unwrap();
        let k = read_intrinsics(&dir.join("suction/test-camera-intrinsics.txt"), Some((640, 480))).unwrap();
        let ws = Workspace { floor: Some(FloorRemoval::new(0.01)), ..Default::default() };
        eprintln!("object_mask floor, ARC 640x480: {:.2} ms", median_ms(|| drop(ws.object_mask(&d, &k).unwrap())));
        let ws = Workspace { floor: Some(FloorRemoval::new(0.01)), background: Some(bg), ..Default::default() };
        eprintln!("object_mask floor+bg, ARC 640x480: {:.2} ms", median_ms(|| drop(ws.object_mask(&d, &k).unwrap())));
    }
    let k = Intrinsics::new(1280, 1024, 1100.0, 1100.0, 639.5, 511.5).unwrap();
    let cam = Camera::looking_at(k, [0.0, -0.4, 0.69], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
    let r = render(&Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.1, 0.1, 0.05], 10.0), &cam);
    let ws = Workspace { floor: Some(FloorRemoval::new(0.005)), ..Default::default() };
    eprintln!(
        "object_mask floor, rendered 1280x1024: {:.2} ms",
        median_ms(|| drop(ws.object_mask(&r.depth, &k).unwrap()))
    );
}
