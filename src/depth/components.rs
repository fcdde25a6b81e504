//! Connected-component labelling on a row-major grid (an image, a working grid), for any rule of
//! which samples belong and which neighbours join: flat-area masks (suction) and smooth depth
//! surfaces (two-finger exposure) are both this one flood.

/// 4-connected components of a `width x height` grid: sample `i` is labelled when `member(i)`, and
/// two 4-neighbours `i`, `q` (both members) share a component when `joins(i, q)`. Labels are 1.. in
/// raster order of each component's first sample (0 = not a member); returns them and how many
/// there are.
pub(crate) fn label_4_connected(
    width: usize,
    height: usize,
    member: impl Fn(usize) -> bool,
    joins: impl Fn(usize, usize) -> bool,
) -> (Vec<u32>, u32) {
    let mut labels = vec![0u32; width * height];
    let mut stack: Vec<usize> = Vec::new();
    let mut next = 0u32;
    for start in 0..labels.len() {
        if labels[start] != 0 || !member(start) {
            continue;
        }
        next += 1;
        labels[start] = next;
        stack.push(start);
        while let Some(i) = stack.pop() {
            let (x, y) = (i % width, i / width);
            let neighbours = [
                (y > 0).then(|| i - width),
                (x > 0).then(|| i - 1),
                (x + 1 < width).then(|| i + 1),
                (y + 1 < height).then(|| i + width),
            ];
            for q in neighbours.into_iter().flatten() {
                if labels[q] == 0 && member(q) && joins(i, q) {
                    labels[q] = next;
                    stack.push(q);
                }
            }
        }
    }
    (labels, next)
}

/// [`label_4_connected`] of a binary grid: sample `i` is a member when `mask[i] == value`, and any two
/// member 4-neighbours join. The same labels (1.. in raster order of each component's first sample),
/// found by runs: each row's member runs are joined to the overlapping runs of the row above with a
/// union-find, then numbered in raster order. A row costs a scan and a merge of its runs instead of a
/// stack push and four neighbour tests per sample, which matters on large flat areas (one component
/// of a whole frame).
pub(crate) fn label_runs_4(mask: &[bool], width: usize, height: usize, value: bool) -> (Vec<u32>, u32) {
    assert_eq!(mask.len(), width * height, "label_runs_4: mask of another size than the grid");
    let mut labels = vec![0u32; width * height];
    // Runs in raster order: (row start index, first column, end column exclusive).
    let mut runs: Vec<(usize, u32, u32)> = Vec::new();
    let mut parent: Vec<u32> = Vec::new();
    fn find(parent: &mut [u32], mut r: u32) -> u32 {
        while parent[r as usize] != r {
            // Path halving keeps the trees flat.
            parent[r as usize] = parent[parent[r as usize] as usize];
            r = parent[r as usize];
        }
        r
    }
    let mut above = 0..0;
    for v in 0..height {
        let row = &mask[v * width..(v + 1) * width];
        let first = runs.len();
        let mut u = 0;
        while u < width {
            // Skip to the next member, then to its run's end.
            match row[u..].iter().position(|&m| m == value) {
                Some(s) => u += s,
                None => break,
            }
            let start = u;
            u += row[u..].iter().position(|&m| m != value).unwrap_or(width - u);
            let id = runs.len() as u32;
            runs.push((v * width, start as u32, u as u32));
            parent.push(id);
        }
        // Join this row's runs to the overlapping ones above (two sorted lists of intervals).
        let (mut a, mut b) = (above.start, first);
        while a < above.end && b < runs.len() {
            let (_, a0, a1) = runs[a];
            let (_, b0, b1) = runs[b];
            if a0 < b1 && b0 < a1 {
                let (ra, rb) = (find(&mut parent, a as u32), find(&mut parent, b as u32));
                if ra != rb {
                    let (lo, hi) = (ra.min(rb), ra.max(rb));
                    parent[hi as usize] = lo;
                }
            }
            // Advance the interval that ends first (both when they end together).
            if a1 <= b1 {
                a += 1;
            }
            if b1 <= a1 {
                b += 1;
            }
        }
        above = first..runs.len();
    }
    // Number the components in raster order of their first run (= of their first sample).
    let mut number = vec![0u32; runs.len()];
    let mut next = 0u32;
    for (r, &(base, u0, u1)) in runs.iter().enumerate() {
        let root = find(&mut parent, r as u32) as usize;
        if number[root] == 0 {
            next += 1;
            number[root] = next;
        }
        labels[base + u0 as usize..base + u1 as usize].fill(number[root]);
    }
    (labels, next)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn runs_label_like_the_flood(
            (w, h) in (1usize..40, 1usize..30),
            seed in any::<u64>(),
            density in 1u64..8,
            value in any::<bool>(),
        ) {
            let mut state = seed | 1;
            let mut next = move || { state ^= state << 13; state ^= state >> 7; state ^= state << 17; state };
            let mask: Vec<bool> = (0..w * h).map(|_| next() % 8 < density).collect();
            let fast = label_runs_4(&mask, w, h, value);
            let slow = label_4_connected(w, h, |i| mask[i] == value, |_, _| true);
            prop_assert_eq!(fast, slow);
        }
    }

    #[test]
    fn a_u_shape_is_one_component_numbered_at_its_first_pixel() {
        // Two prongs joined at the bottom: the right prong's run starts a provisional component that
        // the bottom row merges into the left one.
        let rows = ["#.#.#", "#.#.#", "###.#"];
        let mask: Vec<bool> = rows.iter().flat_map(|r| r.bytes().map(|b| b == b'#')).collect();
        let (labels, count) = label_runs_4(&mask, 5, 3, true);
        assert_eq!(count, 2);
        assert_eq!(labels, vec![1, 0, 1, 0, 2, 1, 0, 1, 0, 2, 1, 1, 1, 0, 2]);
    }
}
