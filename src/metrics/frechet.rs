//! Discrete Fréchet distance between polylines (Eiter & Mannila 1994), with index-uniform downsampling for
//! long logs and an error bound for what the downsampling may have changed.
//!
//! Fréchet, unlike Hausdorff, respects the order along both curves ("dog and leash"), so a flight that
//! doubles back is not mistaken for one that follows the path.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Default cap on points per curve for [`frechet_with_limit`]: 2000 × 2000 distance evaluations is a few
/// milliseconds, and at 100 Hz a 20 s flight fits without any downsampling.
pub const DEFAULT_FRECHET_MAX_POINTS: usize = 2000;

/// Discrete Fréchet distance: the smallest, over monotone couplings of the vertex sequences (both start at
/// vertex 0, each step advances one or both, both end at the last vertex), of the largest coupled vertex
/// distance. Recurrence c(i,j) = max(‖aᵢ − bⱼ‖, min(c(i−1,j), c(i−1,j−1), c(i,j−1))), evaluated row by row
/// keeping two rows over the shorter curve: O(n·m) time, O(min(n, m)) memory. It is symmetric, so swapping
/// the curves to put the shorter one in the rows changes nothing. `None` if either curve is empty.
///
/// It is an upper bound on the continuous Fréchet distance and approaches it as both curves are sampled
/// densely; on coarse polylines it over-reports (vertices are matched to vertices, never to segment interiors).
pub fn discrete_frechet(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> Option<f64> {
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let (long, short) = if a.len() >= b.len() { (a, b) } else { (b, a) };
    let m = short.len();
    let mut prev = vec![0.0; m];
    let mut cur = vec![0.0; m];
    for (i, p) in long.iter().enumerate() {
        for j in 0..m {
            let d = (p - short[j]).norm();
            cur[j] = match (i, j) {
                (0, 0) => d,
                (0, _) => d.max(cur[j - 1]),
                (_, 0) => d.max(prev[0]),
                _ => d.max(prev[j].min(prev[j - 1]).min(cur[j - 1])),
            };
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    Some(prev[m - 1])
}

/// Indices kept by [`downsample`]: `round(k·(n−1)/(m−1))` for k = 0..m−1 with m = max(max_points, 2), so the
/// first and last samples are always kept and the gaps differ by at most one index. All indices if n ≤ m.
pub fn downsample_indices(n: usize, max_points: usize) -> Vec<usize> {
    let m = max_points.max(2);
    if n <= m {
        return (0..n).collect();
    }
    // Integer rounding; the stride (n−1)/(m−1) > 1, so the indices strictly increase.
    (0..m).map(|k| (k * (n - 1) + (m - 1) / 2) / (m - 1)).collect()
}

/// Uniform-in-index subsequence of at most `max(max_points, 2)` points, keeping the first and last.
///
/// What it can change: the discrete Fréchet distance satisfies the triangle inequality, so if A′ ⊂ A and
/// B′ ⊂ B are the downsampled curves, |d(A′, B′) − d(A, B)| ≤ d(A, A′) + d(B, B′). It can move the result in
/// *either* direction: coarser vertices usually raise it (see [`discrete_frechet`]), but dropping a spike
/// can lower it. d(A, A′) itself is at most the largest distance of a dropped point from the kept points
/// bracketing it — at most half the arc length of one gap, i.e. about stride/2 × the largest step length.
/// [`downsample_gap_bound`] computes a tight version of that bound from the data.
pub fn downsample(points: &[Vector3<f64>], max_points: usize) -> Vec<Vector3<f64>> {
    downsample_indices(points.len(), max_points).into_iter().map(|i| points[i]).collect()
}

/// An upper bound on d(A, A′) for A′ = `downsample(A, max_points)`, from an explicit coupling: within each
/// gap between kept indices i_k < i_{k+1}, the dropped points up to some split s are coupled with a_{i_k}
/// and the rest with a_{i_{k+1}}; the best split is taken per gap. 0 when nothing is dropped.
pub fn downsample_gap_bound(points: &[Vector3<f64>], max_points: usize) -> f64 {
    let idx = downsample_indices(points.len(), max_points);
    let mut bound = 0.0f64;
    for w in idx.windows(2) {
        let (lo, hi) = (w[0], w[1]);
        if hi - lo < 2 {
            continue;
        }
        // suffix[s] = max over i in [s, hi] of ‖a_i − a_hi‖.
        let gap = &points[lo..=hi];
        let mut suffix = vec![0.0f64; gap.len() + 1];
        for s in (0..gap.len()).rev() {
            suffix[s] = suffix[s + 1].max((gap[s] - gap[gap.len() - 1]).norm());
        }
        let mut prefix = 0.0f64; // max over [0, s] of distance to the left kept point
        let mut best = f64::INFINITY;
        for s in 0..gap.len() - 1 {
            prefix = prefix.max((gap[s] - gap[0]).norm());
            best = best.min(prefix.max(suffix[s + 1]));
        }
        bound = bound.max(best);
    }
    bound
}

/// A Fréchet distance computed on possibly downsampled curves: the exact discrete Fréchet distance of the
/// full curves lies in `[distance − bound, distance + bound]`; `bound` is 0 when neither was downsampled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrechetEstimate {
    pub distance: f64,
    pub bound: f64,
}

/// Discrete Fréchet distance after downsampling each curve to at most `max_points`
/// ([`DEFAULT_FRECHET_MAX_POINTS`] is the usual choice), with the triangle-inequality bound
/// `downsample_gap_bound(a) + downsample_gap_bound(b)`. `None` if either curve is empty.
pub fn frechet_with_limit(a: &[Vector3<f64>], b: &[Vector3<f64>], max_points: usize) -> Option<FrechetEstimate> {
    let distance = discrete_frechet(&downsample(a, max_points), &downsample(b, max_points))?;
    Some(FrechetEstimate { distance, bound: downsample_gap_bound(a, max_points) + downsample_gap_bound(b, max_points) })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn xs(x: &[f64]) -> Vec<Vector3<f64>> {
        x.iter().map(|&x| Vector3::new(x, 0.0, 0.0)).collect()
    }

    fn xy(p: &[(f64, f64)]) -> Vec<Vector3<f64>> {
        p.iter().map(|&(x, y)| Vector3::new(x, y, 0.0)).collect()
    }

    #[test]
    fn parallel_lines_are_their_offset_apart() {
        let a = xy(&[(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)]);
        let b = xy(&[(0.0, 1.0), (1.0, 1.0), (2.0, 1.0)]);
        assert_eq!(discrete_frechet(&a, &b), Some(1.0));
    }

    #[test]
    fn vertex_matching_by_hand() {
        // a's middle vertex (1,0) must be coupled with (0,0) or (2,0): 1.
        assert_eq!(discrete_frechet(&xs(&[0.0, 1.0, 2.0]), &xs(&[0.0, 2.0])), Some(1.0));
        assert_eq!(discrete_frechet(&xs(&[0.0, 2.0]), &xs(&[0.0, 1.0, 2.0])), Some(1.0)); // symmetric
        // A tent (0,0)→(1,1)→(2,0) against the chord (0,0)→(2,0): apex is √2 from either chord vertex.
        let d = discrete_frechet(&xy(&[(0.0, 0.0), (1.0, 1.0), (2.0, 0.0)]), &xy(&[(0.0, 0.0), (2.0, 0.0)])).unwrap();
        assert!((d - 2f64.sqrt()).abs() < 1e-15);
        // Endpoints are always coupled: two single points 3-4-5 apart.
        assert_eq!(discrete_frechet(&xy(&[(0.0, 0.0)]), &xy(&[(3.0, 4.0)])), Some(5.0));
        assert_eq!(discrete_frechet(&[], &xs(&[0.0])), None);
    }

    #[test]
    fn order_matters_unlike_hausdorff() {
        // Same vertex sets {0, 1} (Hausdorff 0), but a goes 0,1,0,1 and b goes 0,0,1,1: after a reaches 1
        // on b's 1s it must come back to 0 while b can't go back → 1.
        assert_eq!(discrete_frechet(&xs(&[0.0, 1.0, 0.0, 1.0]), &xs(&[0.0, 0.0, 1.0, 1.0])), Some(1.0));
    }

    #[test]
    fn downsample_indices_keep_ends() {
        assert_eq!(downsample_indices(11, 3), vec![0, 5, 10]);
        assert_eq!(downsample_indices(10, 4), vec![0, 3, 6, 9]); // stride 9/3 = 3
        assert_eq!(downsample_indices(5, 10), vec![0, 1, 2, 3, 4]);
        assert_eq!(downsample_indices(5, 1), vec![0, 4]); // at least first and last
        assert_eq!(downsample_indices(7, 4), vec![0, 2, 4, 6]);
    }

    #[test]
    fn downsampled_parallel_lines_and_bound() {
        // 101 points x = 0, 0.1, …, 10 and the same line 1 m off: exact distance 1, still 1 on every 10th.
        let a: Vec<_> = (0..=100).map(|i| Vector3::new(i as f64 * 0.1, 0.0, 0.0)).collect();
        let b: Vec<_> = a.iter().map(|p| p + Vector3::new(0.0, 1.0, 0.0)).collect();
        assert_eq!(discrete_frechet(&a, &b), Some(1.0));
        let est = frechet_with_limit(&a, &b, 11).unwrap();
        assert!((est.distance - 1.0).abs() < 1e-12);
        // Each 1 m gap holds 11 points 0.1 apart; the best split couples 0..0.5 m with the left kept point and
        // 0.6..1 m with the right one → 0.5 m per curve, 1.0 in total.
        assert!((est.bound - 1.0).abs() < 1e-9, "{est:?}");
        let full = frechet_with_limit(&a, &b, DEFAULT_FRECHET_MAX_POINTS).unwrap();
        assert_eq!(full, FrechetEstimate { distance: 1.0, bound: 0.0 });
    }

    #[test]
    fn downsampling_can_lower_the_distance_within_the_bound() {
        // A has a 3 m spike at index 1 that B lacks: exact distance 3 (the spike's nearest B vertex is (1,0)).
        let a = xy(&[(0.0, 0.0), (1.0, 3.0), (2.0, 0.0), (3.0, 0.0), (4.0, 0.0)]);
        let b = xs(&[0.0, 1.0, 2.0, 3.0, 4.0]);
        assert_eq!(discrete_frechet(&a, &b), Some(3.0));
        // Keeping indices 0, 2, 4 drops the spike: both become (0,0),(2,0),(4,0) → 0.
        let est = frechet_with_limit(&a, &b, 3).unwrap();
        assert_eq!(est.distance, 0.0);
        // Bound: A's spike is √(1+9) = √10 from both kept neighbours; B's dropped (1,0) and (3,0) are 1 from
        // theirs → √10 + 1 ≈ 4.162 ≥ |0 − 3|.
        assert!((est.bound - (10f64.sqrt() + 1.0)).abs() < 1e-12, "{est:?}");
    }
}
