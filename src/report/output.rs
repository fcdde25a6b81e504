//! The `detect` output document of the contract (`docs/contract.md`), as JSON or CSV.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::fsutil::write_atomic;
use crate::grasp::{SuctionGrasp, TwoFingerGrasp};
use crate::sim::Hand;

/// The frame description every output carries.
pub const FRAME: &str = "camera: x right, y down, z forward";

/// Image size block of the output.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImageSize {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

/// One `detect` result: header fields and the ranked grasps (`G` is the hand's grasp type).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectOutput<G> {
    /// `two-finger` or `suction`.
    pub hand: String,
    /// Always `m`.
    pub units: String,
    /// Always [`FRAME`].
    pub frame: String,
    /// Input image size.
    pub image: ImageSize,
    /// Wall time of workspace + estimator, milliseconds.
    pub elapsed_ms: f64,
    /// Grasps sorted by rank (1 = best).
    pub grasps: Vec<G>,
}

impl<G> DetectOutput<G> {
    /// An output document for `hand`.
    pub fn new(hand: Hand, width: usize, height: usize, elapsed_ms: f64, grasps: Vec<G>) -> Self {
        DetectOutput {
            hand: hand.name().to_string(),
            units: "m".into(),
            frame: FRAME.into(),
            image: ImageSize { width, height },
            elapsed_ms: (elapsed_ms * 1000.0).round() / 1000.0,
            grasps,
        }
    }
}

/// A grasp type that can be written as one CSV row.
pub trait CsvRow {
    /// Column names.
    fn header() -> &'static [&'static str];
    /// Values in header order.
    fn row(&self) -> Vec<String>;
}

fn f(x: f64) -> String {
    format!("{x:.6}")
}

impl CsvRow for TwoFingerGrasp {
    fn header() -> &'static [&'static str] {
        &[
            "rank",
            "u",
            "v",
            "x",
            "y",
            "z",
            "score",
            "angle",
            "opening_width",
            "convex_height",
            "linearity",
            "object_width",
            "z_top",
            "proximity_part",
            "height_part",
            "linearity_part",
            "exposure_part",
            "centrality_part",
            "levelness_part",
            "approach_x",
            "approach_y",
            "approach_z",
        ]
    }
    fn row(&self) -> Vec<String> {
        let p = &self.score_parts;
        let mut r = vec![self.rank.to_string()];
        r.extend(
            [
                self.u,
                self.v,
                self.position[0],
                self.position[1],
                self.position[2],
                self.score,
                self.angle,
                self.opening_width,
                self.convex_height,
                self.linearity,
                self.object_width,
                self.z_top,
                p.proximity,
                p.height,
                p.linearity,
                p.exposure,
                p.centrality,
                p.levelness,
            ]
            .map(f),
        );
        r.extend(self.approach_dir().map(f));
        r
    }
}

impl CsvRow for SuctionGrasp {
    fn header() -> &'static [&'static str] {
        &[
            "rank",
            "u",
            "v",
            "x",
            "y",
            "z",
            "score",
            "approach_x",
            "approach_y",
            "approach_z",
            "region",
            "area",
            "centroid_distance",
            "normal_variance",
            "approach_angle",
            "depth_below_top",
            "edge_distance",
        ]
    }
    fn row(&self) -> Vec<String> {
        let mut r = vec![self.rank.to_string()];
        r.extend(
            [self.u, self.v, self.position[0], self.position[1], self.position[2], self.score]
                .map(f)
                .into_iter()
                .chain(self.approach.map(f)),
        );
        r.push(self.region.to_string());
        r.extend(
            [
                self.area,
                self.centroid_distance,
                self.normal_variance,
                self.approach_angle,
                self.depth_below_top,
                self.edge_distance,
            ]
            .map(f),
        );
        r
    }
}

/// Serialises `out` as pretty JSON.
pub fn to_json<G: Serialize>(out: &DetectOutput<G>) -> String {
    serde_json::to_string_pretty(out).expect("grasps serialise")
}

/// Serialises the grasps of `out` as CSV (header + one row per grasp).
pub fn to_csv<G: CsvRow>(out: &DetectOutput<G>) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let csv_err = |e: csv::Error| Error::Usage(format!("cannot write CSV: {e}"));
    w.write_record(G::header()).map_err(csv_err)?;
    for g in &out.grasps {
        w.write_record(g.row()).map_err(csv_err)?;
    }
    w.into_inner().map_err(|e| Error::Usage(format!("cannot write CSV: {e}")))
}

/// Writes `out` to `path`, as CSV when the extension is `.csv`, else JSON; atomically.
pub fn write_output<G: Serialize + CsvRow>(out: &DetectOutput<G>, path: &Path) -> Result<()> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let bytes = match ext.as_deref() {
        Some("csv") => to_csv(out)?,
        Some("json") => (to_json(out) + "\n").into_bytes(),
        _ => {
            return Err(Error::param(
                "output",
                format!("{}: unknown extension; expected .json or .csv", path.display()),
            ))
        }
    };
    write_atomic(path, &bytes)
}

/// Reads a `detect` JSON document (any hand) back; the hand is checked against `expected`.
pub fn read_output<G: for<'de> Deserialize<'de>>(path: &Path, expected: Hand) -> Result<DetectOutput<G>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let out: DetectOutput<G> =
        serde_json::from_str(&text).map_err(|e| Error::format(path, format!("not a grasptune detect JSON: {e}")))?;
    if out.hand != expected.name() {
        return Err(Error::format(path, format!("grasps are for hand `{}`, expected `{}`", out.hand, expected)));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn suction() -> SuctionGrasp {
        SuctionGrasp {
            rank: 1,
            u: 1.0,
            v: 2.0,
            position: [0.0, 0.0, 0.8],
            score: 3.0,
            approach: [0.0, 0.0, 1.0],
            region: 4,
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
    fn json_has_the_contract_header_and_round_trips() {
        let out = DetectOutput::new(Hand::Suction, 640, 480, 4.12345, vec![suction()]);
        let json = to_json(&out);
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["hand"], "suction");
        assert_eq!(v["units"], "m");
        assert_eq!(v["frame"], FRAME);
        assert_eq!(v["image"]["width"], 640);
        assert_eq!(v["grasps"][0]["approach"][2], 1.0);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("g.json");
        write_output(&out, &path).unwrap();
        let back: DetectOutput<SuctionGrasp> = read_output(&path, Hand::Suction).unwrap();
        assert_eq!(back.grasps, out.grasps);
        assert!(read_output::<SuctionGrasp>(&path, Hand::TwoFinger).is_err());
    }

    #[test]
    fn csv_rows_match_the_header() {
        let out = DetectOutput::new(Hand::Suction, 640, 480, 1.0, vec![suction(), suction()]);
        let text = String::from_utf8(to_csv(&out).unwrap()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(lines[0].split(',').count(), lines[1].split(',').count());
    }

    #[test]
    fn unknown_output_extension_is_refused_and_nothing_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("g.txt");
        let out = DetectOutput::new(Hand::Suction, 640, 480, 1.0, vec![suction()]);
        assert!(write_output(&out, &path).unwrap_err().to_string().contains("parameter `output`"));
        assert!(!path.exists());
    }
}
