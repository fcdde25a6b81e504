//! Depth colourisation for overlays: the Turbo colour map (near = warm, far = cool), no reading = black.

use image::{Rgb, RgbImage};

use crate::depth::{DepthMap, Mask};

/// Google's Turbo colour map, polynomial approximation (max error ~ 1/255 per channel).
pub(super) fn turbo(t: f64) -> Rgb<u8> {
    let t = t.clamp(0.0, 1.0);
    let r =
        0.13572138 + t * (4.6153926 + t * (-42.66032258 + t * (132.13108234 + t * (-152.94239396 + t * 59.28637943))));
    let g = 0.09140261 + t * (2.19418839 + t * (4.84296658 + t * (-14.18503333 + t * (4.27729857 + t * 2.82956604))));
    let b =
        0.1066733 + t * (12.64194608 + t * (-60.58204836 + t * (110.36276771 + t * (-89.90310912 + t * 27.34824973))));
    let to_u8 = |x: f64| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    Rgb([to_u8(r), to_u8(g), to_u8(b)])
}

/// The depth range shown: the 2nd and 98th percentiles of the readings (robust to outliers),
/// or `None` when the map has no reading.
pub(super) fn display_range(depth: &DepthMap) -> Option<(f32, f32)> {
    let mut z: Vec<f32> = depth.data().iter().copied().filter(|z| !z.is_nan()).collect();
    if z.is_empty() {
        return None;
    }
    let n = z.len();
    let lo = *z.select_nth_unstable_by(n / 50, f32::total_cmp).1;
    let hi = *z.select_nth_unstable_by(n - 1 - n / 50, f32::total_cmp).1;
    Some((lo, if hi > lo { hi } else { lo + 1e-3 }))
}

/// Colourises `depth`: near = red, far = blue, no reading = black. Pixels outside `objects` (the
/// workspace) are drawn at a third of their brightness so that what the estimator may pick stands out.
pub(super) fn colorize(depth: &DepthMap, objects: Option<&Mask>) -> RgbImage {
    let (w, h) = (depth.width(), depth.height());
    let range = display_range(depth);
    RgbImage::from_fn(w as u32, h as u32, |u, v| {
        let z = depth.at(u as usize, v as usize);
        let Some((lo, hi)) = range else { return Rgb([0, 0, 0]) };
        if z.is_nan() {
            return Rgb([0, 0, 0]);
        }
        let c = turbo(1.0 - ((z - lo) / (hi - lo)) as f64);
        match objects {
            Some(m) if !m.at(u as usize, v as usize) => Rgb([c[0] / 3, c[1] / 3, c[2] / 3]),
            _ => c,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_reading_is_black_and_near_is_warmer_than_far() {
        let d = DepthMap::new(3, 1, vec![0.5, f32::NAN, 1.0]).unwrap();
        let img = colorize(&d, None);
        assert_eq!(img.get_pixel(1, 0), &Rgb([0, 0, 0]));
        let (near, far) = (img.get_pixel(0, 0), img.get_pixel(2, 0));
        assert!(near[0] > far[0] && near[2] <= far[2] + 40, "{near:?} {far:?}");
    }

    #[test]
    fn empty_map_colourises_black() {
        let d = DepthMap::new(2, 2, vec![f32::NAN; 4]).unwrap();
        assert!(colorize(&d, None).pixels().all(|p| p == &Rgb([0, 0, 0])));
    }
}
