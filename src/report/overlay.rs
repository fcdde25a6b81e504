//! Overlay PNGs: the colourised depth with the grasps drawn on it, as a robotics engineer checks them.
//!
//! Two-finger: each grasp's two finger footprints (left red, right blue, as in the paper's Fig. 3) and
//! the closing line (green), with its rank. Suction: the flat regions (one colour each), the cup circle
//! and the approach direction, with the rank.

use std::path::Path;
use std::sync::OnceLock;

use ab_glyph::{FontRef, PxScale};
use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_hollow_circle_mut, draw_line_segment_mut, draw_polygon_mut, draw_text_mut};
use imageproc::point::Point;

use super::colormap::colorize;
use crate::depth::{DepthMap, Intrinsics, Mask};
use crate::error::{Error, Result};
use crate::fsutil::write_atomic;
use crate::grasp::{SuctionGrasp, TwoFingerGrasp};

const LEFT: Rgb<u8> = Rgb([230, 40, 40]);
const RIGHT: Rgb<u8> = Rgb([40, 90, 255]);
const LINE: Rgb<u8> = Rgb([40, 230, 60]);
const LABEL: Rgb<u8> = Rgb([255, 255, 255]);

fn font() -> &'static FontRef<'static> {
    static FONT: OnceLock<FontRef<'static>> = OnceLock::new();
    FONT.get_or_init(|| {
        FontRef::try_from_slice(include_bytes!("../../assets/fonts/DejaVuSansMono.ttf")).expect("shipped font parses")
    })
}

/// Draws `text` with a dark outline so that it reads on any colour.
fn label(img: &mut RgbImage, x: f64, y: f64, text: &str, size: f32) {
    let (x, y) = (x.round() as i32, y.round() as i32);
    for (dx, dy) in [(-1, 0), (1, 0), (0, -1), (0, 1)] {
        draw_text_mut(img, Rgb([0, 0, 0]), x + dx, y + dy, PxScale::from(size), font(), text);
    }
    draw_text_mut(img, LABEL, x, y, PxScale::from(size), font(), text);
}

/// A filled rectangle centred at `c`, `along` pixels long in direction `d` and `across` pixels wide.
fn rect(img: &mut RgbImage, c: (f64, f64), d: (f64, f64), along: f64, across: f64, color: Rgb<u8>) {
    let n = (-d.1, d.0);
    let (a, b) = (along.max(1.5) / 2.0, across.max(1.5) / 2.0);
    let corners = [(a, b), (-a, b), (-a, -b), (a, -b)]
        .map(|(s, t)| Point::new((c.0 + s * d.0 + t * n.0).round() as i32, (c.1 + s * d.1 + t * n.1).round() as i32));
    if corners.windows(2).all(|w| w[0] == w[1]) || corners[0] == corners[3] {
        img.put_pixel_checked(c.0, c.1, color);
        return;
    }
    draw_polygon_mut(img, &corners, color);
}

trait PutChecked {
    fn put_pixel_checked(&mut self, x: f64, y: f64, color: Rgb<u8>);
}

impl PutChecked for RgbImage {
    fn put_pixel_checked(&mut self, x: f64, y: f64, color: Rgb<u8>) {
        let (x, y) = (x.round(), y.round());
        if x >= 0.0 && y >= 0.0 && (x as u32) < self.width() && (y as u32) < self.height() {
            self.put_pixel(x as u32, y as u32, color);
        }
    }
}

/// The finger geometry an overlay draws (metres).
#[derive(Clone, Copy, Debug)]
pub struct FingerShape {
    /// Finger extent across the closing line.
    pub width: f64,
    /// Finger extent along the closing line.
    pub thickness: f64,
}

/// Draws two-finger grasps over the colourised depth. Grasps are drawn worst first so that rank 1
/// ends on top.
pub fn two_finger_overlay(
    depth: &DepthMap,
    k: &Intrinsics,
    objects: Option<&Mask>,
    grasps: &[TwoFingerGrasp],
    finger: FingerShape,
) -> RgbImage {
    let mut img = colorize(depth, objects);
    let size = label_size(&img);
    for g in grasps.iter().rev() {
        let z = g.position[2];
        let d = (g.angle.cos(), g.angle.sin());
        let half_open = k.metres_to_pixels(g.opening_width / 2.0, z);
        let along = k.metres_to_pixels(finger.thickness, z);
        let across = k.metres_to_pixels(finger.width, z);
        let left = (g.u - d.0 * (half_open + along / 2.0), g.v - d.1 * (half_open + along / 2.0));
        let right = (g.u + d.0 * (half_open + along / 2.0), g.v + d.1 * (half_open + along / 2.0));
        draw_line_segment_mut(&mut img, (left.0 as f32, left.1 as f32), (right.0 as f32, right.1 as f32), LINE);
        rect(&mut img, left, d, along, across, LEFT);
        rect(&mut img, right, d, along, across, RIGHT);
        // A tilted hand: a line from the centre toward where it comes from (80 mm of its
        // approach, projected), as suction draws its tool; an untilted one has none.
        let a = g.approach_dir();
        if a[2] < 1.0 - 1e-9 {
            let back = [g.position[0] - a[0] * 0.08, g.position[1] - a[1] * 0.08, g.position[2] - a[2] * 0.08];
            if back[2] > 1e-3 {
                let [bu, bv] = k.project(back);
                draw_line_segment_mut(&mut img, (g.u as f32, g.v as f32), (bu as f32, bv as f32), LABEL);
            }
        }
        label(&mut img, right.0 + 3.0, right.1 - size as f64 / 2.0, &g.rank.to_string(), size);
    }
    img
}

/// A distinct, stable colour per region label (golden-angle hues).
pub fn region_color(label: u32) -> Rgb<u8> {
    let hue = (label as f64 * 137.508) % 360.0;
    let (s, v) = (0.75, 0.95);
    let c = v * s;
    let x = c * (1.0 - ((hue / 60.0) % 2.0 - 1.0).abs());
    let (r, g, b) = match (hue / 60.0) as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    Rgb([((r + m) * 255.0) as u8, ((g + m) * 255.0) as u8, ((b + m) * 255.0) as u8])
}

/// Draws suction grasps over the colourised depth: regions tinted (one colour each), the cup circle,
/// the approach (a line from the contact toward where the tool comes from) and the rank.
pub fn suction_overlay(
    depth: &DepthMap,
    k: &Intrinsics,
    objects: Option<&Mask>,
    regions: &[u32],
    grasps: &[SuctionGrasp],
    cup_radius: f64,
) -> RgbImage {
    let mut img = colorize(depth, objects);
    if regions.len() == depth.width() * depth.height() {
        for (i, &r) in regions.iter().enumerate() {
            if r != 0 {
                let (u, v) = ((i % depth.width()) as u32, (i / depth.width()) as u32);
                let p = img.get_pixel_mut(u, v);
                let c = region_color(r);
                *p = Rgb([(p[0] / 2) + c[0] / 2, (p[1] / 2) + c[1] / 2, (p[2] / 2) + c[2] / 2]);
            }
        }
    }
    let size = label_size(&img);
    for g in grasps.iter().rev() {
        let z = g.position[2];
        let r = k.metres_to_pixels(cup_radius, z).max(2.0) as i32;
        let c = (g.u.round() as i32, g.v.round() as i32);
        for dr in 0..2 {
            draw_hollow_circle_mut(&mut img, c, r + dr, if g.rank == 1 { LINE } else { LABEL });
        }
        // The tool comes from -approach: draw 4 cup radii of that direction, projected.
        let back = [
            g.position[0] - g.approach[0] * 4.0 * cup_radius,
            g.position[1] - g.approach[1] * 4.0 * cup_radius,
            g.position[2] - g.approach[2] * 4.0 * cup_radius,
        ];
        if back[2] > 1e-3 {
            let [bu, bv] = k.project(back);
            draw_line_segment_mut(&mut img, (g.u as f32, g.v as f32), (bu as f32, bv as f32), LEFT);
        }
        label(&mut img, g.u + r as f64 + 2.0, g.v - size as f64 / 2.0, &g.rank.to_string(), size);
    }
    img
}

/// Writes `text` beside image point `(u, v)` (e.g. a judge's verdict next to a grasp's centre), in the
/// overlay's label style.
pub fn annotate(img: &mut RgbImage, u: f64, v: f64, text: &str) {
    let size = 0.8 * label_size(img);
    label(img, u + 4.0, v + 2.0, text, size);
}

fn label_size(img: &RgbImage) -> f32 {
    (img.height() as f32 / 32.0).clamp(10.0, 28.0)
}

/// Writes `img` as a PNG, atomically.
pub fn save_png(img: &RgbImage, path: &Path) -> Result<()> {
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| Error::format(path, format!("cannot encode PNG: {e}")))?;
    write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::ScoreParts;

    fn grasp(rank: usize, u: f64, v: f64, angle: f64) -> TwoFingerGrasp {
        TwoFingerGrasp {
            rank,
            u,
            v,
            position: [0.0, 0.0, 0.8],
            score: 1.0,
            angle,
            opening_width: 0.06,
            convex_height: 0.03,
            linearity: 1.0,
            object_width: 0.04,
            z_top: 0.76,
            score_parts: ScoreParts::default(),
            approach: None,
            closing: None,
            position_world: None,
            approach_world: None,
            closing_world: None,
        }
    }

    #[test]
    fn two_finger_overlay_draws_fingers_on_both_sides_of_the_centre() {
        let d = DepthMap::filled(200, 100, 0.8).unwrap();
        let k = Intrinsics::new(200, 100, 200.0, 200.0, 99.5, 49.5).unwrap();
        let img = two_finger_overlay(
            &d,
            &k,
            None,
            &[grasp(1, 100.0, 50.0, 0.0)],
            FingerShape { width: 0.02, thickness: 0.01 },
        );
        // Opening 60 mm at 0.8 m with f = 200 px: fingers centred 7.5 + 1.25 px left and right.
        assert_eq!(*img.get_pixel(91, 50), LEFT);
        assert_eq!(*img.get_pixel(109, 50), RIGHT);
        assert_eq!(*img.get_pixel(100, 50), LINE);
    }

    #[test]
    fn a_tilted_two_finger_grasp_shows_where_its_hand_comes_from() {
        let d = DepthMap::filled(200, 100, 0.8).unwrap();
        let k = Intrinsics::new(200, 100, 200.0, 200.0, 99.5, 49.5).unwrap();
        let finger = FingerShape { width: 0.02, thickness: 0.01 };
        let t = 30f64.to_radians();
        let tilted = TwoFingerGrasp { approach: Some([0.0, t.sin(), t.cos()]), ..grasp(1, 99.5, 49.5, 0.0) };
        // 80 mm back along the approach: (0, -0.04, 0.731) m, image v = 49.5 - 200 * 0.04 / 0.731
        // = 38.6: a line straight up from the centre.
        let img = two_finger_overlay(&d, &k, None, &[tilted], finger);
        let drawn = |img: &RgbImage| (98..=101).any(|u| *img.get_pixel(u, 41) == LABEL);
        assert!(drawn(&img));
        let straight = two_finger_overlay(&d, &k, None, &[grasp(1, 99.5, 49.5, 0.0)], finger);
        assert!(!drawn(&straight));
    }

    #[test]
    fn region_colours_are_distinct_for_neighbouring_labels() {
        assert_ne!(region_color(1), region_color(2));
        assert_ne!(region_color(2), region_color(3));
    }
}
