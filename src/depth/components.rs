//! Connected-component labelling on a row-major grid (an image, a working grid), for any rule of
//! which samples belong and which neighbours join: flat-area masks (suction) and smooth depth
//! surfaces (two-finger exposure) are both this one flood.

/// 4-connected components of a `width x height` grid: sample `i` is labelled when `member(i)`, and
/// two 4-neighbours `i`, `q` (both members) share a component when `joins(i, q)`. Labels are 1.. in
/// raster order of each component's first sample (0 = not a member); returns them and how many
/// there are.
pub fn label_4_connected(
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
