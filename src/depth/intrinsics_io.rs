//! Reading camera intrinsics, whatever the file's format (detected from the content, not the name):
//!
//! - the project's JSON `{"width", "height", "fx", "fy", "cx", "cy"}`;
//! - ROS CameraInfo YAML: `width`/`height` (or the calibration files' `image_width`/`image_height`)
//!   and `camera_matrix: {rows: 3, cols: 3, data: [9 values, row-major]}`, or ROS 2's flat `k:` / `K:`;
//! - Open3D JSON: `{"width", "height", "intrinsic_matrix": [9 values, COLUMN-major]}`;
//! - a plain 3x3 K matrix text file (9 whitespace-separated numbers, row-major) without a size, as in
//!   the ARC data; the size then comes from the depth image.
//!
//! A K matrix must have the pinhole form `[fx 0 cx; 0 fy cy; 0 0 1]`: a bottom row other than
//! `0 0 1` is refused (it is how a transposed matrix shows itself), and so is a non-zero skew, which
//! the rest of the crate does not model. Where the file has a size and the image size is known they
//! must agree.

use std::path::Path;

use serde_json::Value;

use super::intrinsics::Intrinsics;
use crate::error::{Error, Result};

/// Intrinsics files are a few hundred bytes; anything far larger is the wrong file.
const MAX_FILE_BYTES: u64 = 1 << 20;

/// Reads intrinsics from `path` (format detected from the content). `image_size` = (width, height)
/// of the depth image, when known: it supplies the size for a bare K matrix and is checked against
/// the size stored in the other formats.
pub fn read_intrinsics(path: &Path, image_size: Option<(usize, usize)>) -> Result<Intrinsics> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.len() > MAX_FILE_BYTES {
        return Err(Error::format(path, format!("{} bytes is far too large for an intrinsics file", meta.len())));
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let text =
        String::from_utf8(bytes).map_err(|_| Error::format(path, "not a text file; expected camera intrinsics"))?;
    parse_intrinsics(path, &text, image_size)
}

/// [`read_intrinsics`] on text already in memory; `path` only names the source in errors.
pub fn parse_intrinsics(path: &Path, text: &str, image_size: Option<(usize, usize)>) -> Result<Intrinsics> {
    if text.trim().is_empty() {
        return Err(Error::format(path, "empty file; expected camera intrinsics"));
    }
    let (k, size) = if let Some(numbers) = all_numbers(text) {
        if numbers.len() != 9 {
            return Err(Error::format(
                path,
                format!("a K matrix text file needs 9 numbers (3x3, row-major), found {}", numbers.len()),
            ));
        }
        (to_matrix(&numbers, false), None)
    } else {
        let value = parse_structured(path, text)?;
        from_structured(path, &value)?
    };
    let (fx, fy, cx, cy) = pinhole_from_matrix(path, &k)?;
    let (width, height) = match (size, image_size) {
        (Some(file), Some(image)) if file != image => {
            return Err(Error::SizeMismatch {
                what: format!("intrinsics {} vs depth image", path.display()),
                expected: format!("{}x{}", image.0, image.1),
                got: format!("{}x{}", file.0, file.1),
            })
        }
        (Some(s), _) | (None, Some(s)) => s,
        (None, None) => {
            return Err(Error::format(
                path,
                "a bare K matrix has no image size; it must be read together with the depth image",
            ))
        }
    };
    Intrinsics::new(width, height, fx, fy, cx, cy).map_err(|e| Error::format(path, e.to_string()))
}

/// Intrinsics from the four numbers (the CLI's `--fx/--fy/--cx/--cy`) and the depth image's size;
/// every one is required (no guessed principal point), and the missing ones are named
/// (`intrinsics.fx`, ...: [`Error::MissingParameters`]).
pub fn intrinsics_from_flags(
    fx: Option<f64>,
    fy: Option<f64>,
    cx: Option<f64>,
    cy: Option<f64>,
    image_size: (usize, usize),
) -> Result<Intrinsics> {
    let missing: Vec<String> =
        [("intrinsics.fx", fx), ("intrinsics.fy", fy), ("intrinsics.cx", cx), ("intrinsics.cy", cy)]
            .iter()
            .filter(|(_, v)| v.is_none())
            .map(|(n, _)| n.to_string())
            .collect();
    if !missing.is_empty() {
        return Err(Error::MissingParameters {
            names: missing,
            reason: "no intrinsics: give an intrinsics file or all of fx, fy, cx, cy".into(),
        });
    }
    let (fx, fy, cx, cy) = (fx.unwrap(), fy.unwrap(), cx.unwrap(), cy.unwrap());
    for (name, v) in [("intrinsics.fx", fx), ("intrinsics.fy", fy)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::param(name, format!("focal length must be finite and > 0, got {v}")));
        }
    }
    for (name, v) in [("intrinsics.cx", cx), ("intrinsics.cy", cy)] {
        if !v.is_finite() {
            return Err(Error::param(name, format!("principal point must be finite, got {v}")));
        }
    }
    Intrinsics::new(image_size.0, image_size.1, fx, fy, cx, cy)
}

/// All whitespace-separated tokens as numbers, or `None` when any token is not a number (then
/// the file is JSON / YAML, or garbage).
fn all_numbers(text: &str) -> Option<Vec<f64>> {
    text.split_whitespace().map(|t| t.parse::<f64>().ok()).collect()
}

/// JSON first (strict and fast), then YAML; the error names both attempts.
fn parse_structured(path: &Path, text: &str) -> Result<Value> {
    let json_err = match serde_json::from_str::<Value>(text) {
        Ok(v) => return Ok(v),
        Err(e) => e,
    };
    match serde_saphyr::from_str::<Value>(text) {
        Ok(v) if v.is_object() => Ok(v),
        Ok(_) => Err(Error::format(path, "not camera intrinsics: expected a JSON/YAML mapping or a 3x3 K matrix")),
        Err(yaml_err) => {
            let first_line = |s: String| s.lines().next().unwrap_or("").to_string();
            Err(Error::format(
                path,
                format!(
                    "not camera intrinsics: not a 3x3 K matrix, not JSON ({}), not YAML ({})",
                    first_line(json_err.to_string()),
                    first_line(yaml_err.to_string())
                ),
            ))
        }
    }
}

type Matrix3 = [[f64; 3]; 3];

/// A 3x3 matrix from 9 numbers, row-major or column-major.
fn to_matrix(v: &[f64], column_major: bool) -> Matrix3 {
    let mut m = [[0.0; 3]; 3];
    for (r, row) in m.iter_mut().enumerate() {
        for (c, x) in row.iter_mut().enumerate() {
            *x = if column_major { v[c * 3 + r] } else { v[r * 3 + c] };
        }
    }
    m
}

/// The K matrix and (when stored) the image size from a parsed JSON / YAML document.
fn from_structured(path: &Path, v: &Value) -> Result<(Matrix3, Option<(usize, usize)>)> {
    let obj = v
        .as_object()
        .ok_or_else(|| Error::format(path, "not camera intrinsics: expected a mapping at the top level"))?;
    let size = read_size(path, obj)?;
    if obj.contains_key("fx") {
        let get = |k: &str| {
            obj.get(k)
                .and_then(Value::as_f64)
                .ok_or_else(|| Error::format(path, format!("intrinsics JSON: `{k}` missing or not a number")))
        };
        let (fx, fy, cx, cy) = (get("fx")?, get("fy")?, get("cx")?, get("cy")?);
        let size = size.ok_or_else(|| Error::format(path, "intrinsics JSON: `width` and `height` are required"))?;
        return Ok(([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], Some(size)));
    }
    if let Some(m) = obj.get("intrinsic_matrix") {
        // Open3D's PinholeCameraIntrinsic JSON stores K column-major.
        return Ok((to_matrix(&nine_numbers(path, m, "intrinsic_matrix")?, true), size));
    }
    if let Some(cm) = obj.get("camera_matrix") {
        let data = cm.get("data").unwrap_or(cm);
        for (key, want) in [("rows", 3), ("cols", 3)] {
            if let Some(n) = cm.get(key) {
                if n.as_u64() != Some(want) {
                    return Err(Error::format(path, format!("camera_matrix.{key} is {n}, expected {want}")));
                }
            }
        }
        return Ok((to_matrix(&nine_numbers(path, data, "camera_matrix.data")?, false), size));
    }
    for key in ["k", "K"] {
        if let Some(m) = obj.get(key) {
            return Ok((to_matrix(&nine_numbers(path, m, key)?, false), size));
        }
    }
    Err(Error::format(
        path,
        "not camera intrinsics: expected keys fx/fy/cx/cy, intrinsic_matrix (Open3D), camera_matrix or k (ROS)",
    ))
}

/// `width`/`height` (or ROS calibration files' `image_width`/`image_height`), both or neither.
fn read_size(path: &Path, obj: &serde_json::Map<String, Value>) -> Result<Option<(usize, usize)>> {
    let get = |names: [&str; 2]| -> Result<Option<usize>> {
        for n in names {
            if let Some(v) = obj.get(n) {
                return v.as_u64().filter(|&x| x > 0).map(|x| Some(x as usize)).ok_or_else(|| {
                    Error::format(path, format!("intrinsics: `{n}` must be a positive integer, got {v}"))
                });
            }
        }
        Ok(None)
    };
    match (get(["width", "image_width"])?, get(["height", "image_height"])?) {
        (Some(w), Some(h)) => Ok(Some((w, h))),
        (None, None) => Ok(None),
        _ => Err(Error::format(path, "intrinsics: only one of width / height is given")),
    }
}

fn nine_numbers(path: &Path, v: &Value, what: &str) -> Result<Vec<f64>> {
    let nums: Option<Vec<f64>> = v.as_array().map(|a| a.iter().map(Value::as_f64).collect()).unwrap_or(None);
    match nums {
        Some(n) if n.len() == 9 => Ok(n),
        Some(n) => Err(Error::format(path, format!("`{what}` has {} numbers, expected 9 (3x3)", n.len()))),
        None => Err(Error::format(path, format!("`{what}` must be a list of 9 numbers"))),
    }
}

/// (fx, fy, cx, cy) of a pinhole K, refusing transposed, skewed or projective matrices.
fn pinhole_from_matrix(path: &Path, k: &Matrix3) -> Result<(f64, f64, f64, f64)> {
    let tol = 1e-6;
    if k.iter().flatten().any(|x| !x.is_finite()) {
        return Err(Error::format(path, "K matrix has non-finite entries"));
    }
    if k[2][0].abs() > tol || k[2][1].abs() > tol || (k[2][2] - 1.0).abs() > tol {
        return Err(Error::format(
            path,
            format!(
                "K matrix bottom row is [{} {} {}], expected [0 0 1] (is the matrix transposed?)",
                k[2][0], k[2][1], k[2][2]
            ),
        ));
    }
    if k[1][0].abs() > tol {
        return Err(Error::format(path, format!("K[1][0] is {}, expected 0", k[1][0])));
    }
    if k[0][1].abs() > tol * k[0][0].abs().max(1.0) {
        return Err(Error::format(path, format!("K matrix has skew {}; only zero skew is supported", k[0][1])));
    }
    Ok((k[0][0], k[1][1], k[0][2], k[1][2]))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("k.txt")
    }

    #[test]
    fn bare_k_matrix_takes_the_image_size() {
        let k = parse_intrinsics(p(), "600 0 320\n0 601 240\n0 0 1\n", Some((640, 480))).unwrap();
        assert_eq!((k.width, k.height, k.fx, k.fy, k.cx, k.cy), (640, 480, 600.0, 601.0, 320.0, 240.0));
        let err = parse_intrinsics(p(), "600 0 320 0 601 240 0 0 1", None).unwrap_err().to_string();
        assert!(err.contains("k.txt") && err.contains("no image size"), "{err}");
    }

    #[test]
    fn transposed_k_matrix_is_refused() {
        let err = parse_intrinsics(p(), "600 0 0 0 601 0 320 240 1", Some((640, 480))).unwrap_err().to_string();
        assert!(err.contains("transposed"), "{err}");
    }

    #[test]
    fn ros1_calibration_yaml_with_image_width_is_read() {
        let yaml = "image_width: 640\nimage_height: 480\ncamera_name: cam\ncamera_matrix:\n  rows: 3\n  cols: 3\n  \
                    data: [500.0, 0.0, 319.5, 0.0, 501.0, 239.5, 0.0, 0.0, 1.0]\ndistortion_model: plumb_bob\n";
        let k = parse_intrinsics(p(), yaml, Some((640, 480))).unwrap();
        assert_eq!((k.fx, k.fy, k.cx, k.cy), (500.0, 501.0, 319.5, 239.5));
    }

    #[test]
    fn flags_need_all_four_values() {
        let err = intrinsics_from_flags(Some(500.0), None, Some(1.0), None, (64, 48)).unwrap_err().to_string();
        assert!(err.contains("`intrinsics.fy`, `intrinsics.cy`"), "{err}");
        let k = intrinsics_from_flags(Some(500.0), Some(500.0), Some(31.5), Some(23.5), (64, 48)).unwrap();
        assert_eq!(k.width, 64);
        assert!(intrinsics_from_flags(Some(-1.0), Some(500.0), Some(1.0), Some(1.0), (64, 48)).is_err());
    }
}
