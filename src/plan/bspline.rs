//! Clamped B-splines in time: the trajectory's representation.
//!
//! A degree-5 clamped B-spline with knots in seconds *is* a piecewise Bézier curve (one quintic
//! segment per knot span, [`Spline::bezier_segments`] converts) whose joints are C⁴ by
//! construction. Optimising its de Boor points instead of per-segment Bézier points removes every
//! continuity equality from the refinement QP, leaving only the boxes; each span still lies in the
//! convex hull of its six de Boor points, which is what the safety boxes rely on.

use nalgebra::{Point2, Vector2};

/// Quintic: snap (4th derivative) is continuous and piecewise linear, so ∫‖snap‖² is finite and
/// exact under 4-point Gauss–Legendre quadrature.
pub const DEGREE: usize = 5;
const D: usize = DEGREE;

/// Knot vector of a clamped spline: `D + 1` knots at 0 and at the end, span boundaries between.
#[derive(Debug, Clone, PartialEq)]
pub struct Knots {
    u: Vec<f64>,
}

/// Basis rows at one time: `rows[r][a]` is the weight of control point `first + a` in the r-th
/// time derivative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Basis {
    pub first: usize,
    pub rows: [[f64; D + 1]; D + 1],
}

impl Knots {
    /// Knots for spans of the given durations (seconds, all > 0).
    pub fn from_durations(durations: &[f64]) -> Knots {
        debug_assert!(durations.iter().all(|&d| d > 0.0), "span durations must be positive");
        let mut u = vec![0.0; D + 1];
        let mut t = 0.0;
        for &d in &durations[..durations.len() - 1] {
            t += d;
            u.push(t);
        }
        t += durations[durations.len() - 1];
        u.extend(std::iter::repeat_n(t, D + 1));
        Knots { u }
    }

    pub fn spans(&self) -> usize {
        self.u.len() - 2 * D - 1
    }

    /// Control points a spline on these knots has.
    pub fn points(&self) -> usize {
        self.spans() + D
    }

    pub fn duration(&self) -> f64 {
        self.u[self.u.len() - 1]
    }

    pub fn span_start(&self, span: usize) -> f64 {
        self.u[D + span]
    }

    pub fn span_duration(&self, span: usize) -> f64 {
        self.u[D + span + 1] - self.u[D + span]
    }

    /// The span containing `t` (the last span for `t` at or past the end).
    pub fn span_at(&self, t: f64) -> usize {
        let inner = &self.u[D + 1..self.u.len() - D - 1];
        inner.partition_point(|&k| k <= t)
    }

    /// All derivative rows (orders 0..=D) of the basis at `t` in `span`.
    pub fn basis(&self, span: usize, t: f64) -> Basis {
        self.basis_to(span, t, D)
    }

    /// Derivative rows of orders 0..=`max_order` (the rest stay zero): the hot loops need
    /// at most snap, and the rows cost O(order · D) each.
    ///
    /// Values come from the Cox–de Boor triangle; the r-th derivative is the degree-(D−r) spline
    /// whose control points are scaled differences of the original ones, and its weights are
    /// pushed back through those differences onto the original control points.
    pub fn basis_to(&self, span: usize, t: f64, max_order: usize) -> Basis {
        let u = &self.u;
        let i = D + span;
        // tri[p][a] = N_{i−p+a, p}(t), the non-zero basis functions of degree p.
        let mut tri = [[0.0f64; D + 1]; D + 1];
        tri[0][0] = 1.0;
        for p in 1..=D {
            for a in 0..=p {
                let l = i + a - p;
                let mut value = 0.0;
                if a >= 1 {
                    let den = u[l + p] - u[l];
                    if den > 0.0 {
                        value += (t - u[l]) / den * tri[p - 1][a - 1];
                    }
                }
                if a < p {
                    let den = u[l + p + 1] - u[l + 1];
                    if den > 0.0 {
                        value += (u[l + p + 1] - t) / den * tri[p - 1][a];
                    }
                }
                tri[p][a] = value;
            }
        }
        let mut rows = [[0.0f64; D + 1]; D + 1];
        for (r, row) in rows.iter_mut().enumerate().take(max_order + 1) {
            // Weights on the r-th difference points Q⁽ʳ⁾_{i−D+a}, a in 0..=D−r.
            let mut w = [0.0f64; D + 1];
            w[..=D - r].copy_from_slice(&tri[D - r][..=D - r]);
            for level in (1..=r).rev() {
                // Q⁽ˡ⁾_j = (D−l+1)/(u[j+D+1] − u[j+l]) · (Q⁽ˡ⁻¹⁾_{j+1} − Q⁽ˡ⁻¹⁾_j)
                let mut next = [0.0f64; D + 1];
                for a in 0..=D - level {
                    let j = i - D + a;
                    let alpha = (D - level + 1) as f64 / (u[j + D + 1] - u[j + level]);
                    next[a] -= alpha * w[a];
                    next[a + 1] += alpha * w[a];
                }
                w = next;
            }
            *row = w;
        }
        Basis { first: span, rows }
    }
}

impl Basis {
    /// The `order`-th derivative of the curve through `points` at this time.
    pub fn eval(&self, order: usize, points: &[Point2<f64>]) -> Vector2<f64> {
        self.rows[order].iter().zip(&points[self.first..=self.first + D]).map(|(w, p)| p.coords * *w).sum()
    }
}

/// A clamped quintic spline in time.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    pub knots: Knots,
    pub points: Vec<Point2<f64>>,
}

impl Spline {
    pub fn new(knots: Knots, points: Vec<Point2<f64>>) -> Spline {
        assert_eq!(knots.points(), points.len(), "a spline needs spans + degree control points");
        Spline { knots, points }
    }

    /// Derivatives of orders 0..=4 (position … snap) at `t`.
    pub fn derivatives(&self, t: f64) -> [Vector2<f64>; 5] {
        let t = t.clamp(0.0, self.knots.duration());
        let basis = self.knots.basis(self.knots.span_at(t), t);
        std::array::from_fn(|r| basis.eval(r, &self.points))
    }

    /// The Bézier control points of each span on its local parameter s ∈ [0, 1]
    /// (t = start + s·Δ): what other tools expect of a "piecewise Bézier trajectory".
    pub fn bezier_segments(&self) -> Vec<[Point2<f64>; D + 1]> {
        (0..self.knots.spans())
            .map(|k| {
                let t0 = self.knots.span_start(k);
                let dt = self.knots.span_duration(k);
                let basis = self.knots.basis(k, t0);
                // d^r/ds^r at s = 0 is D!/(D−r)! · Σ_l (−1)^{r−l} C(r,l) b_l; solve for b_r in order.
                let mut b = [Point2::origin(); D + 1];
                for r in 0..=D {
                    let ds = basis.eval(r, &self.points) * dt.powi(r as i32) / falling(D, r);
                    let known: Vector2<f64> = (0..r).map(|l| b[l].coords * (binomial(r, l) * if (r - l) % 2 == 0 { 1.0 } else { -1.0 })).sum();
                    b[r] = Point2::from(ds - known);
                }
                b
            })
            .collect()
    }
}

impl Spline {
    /// The same curve with one more knot at `t` inside span `span` (Boehm's insertion): one
    /// more control point and the span split in two, so later optimisation has local freedom there.
    pub fn insert_knot(&self, span: usize, t: f64) -> Spline {
        let u = &self.knots.u;
        let i = D + span;
        debug_assert!(u[i] < t && t < u[i + 1]);
        let mut points = Vec::with_capacity(self.points.len() + 1);
        points.extend_from_slice(&self.points[..=i - D]);
        for j in i - D + 1..=i {
            let alpha = (t - u[j]) / (u[j + D] - u[j]);
            points.push(self.points[j - 1] + (self.points[j] - self.points[j - 1]) * alpha);
        }
        points.extend_from_slice(&self.points[i..]);
        let mut knots = u.clone();
        knots.insert(i + 1, t);
        Spline::new(Knots { u: knots }, points)
    }

    pub fn durations(&self) -> Vec<f64> {
        (0..self.knots.spans()).map(|k| self.knots.span_duration(k)).collect()
    }
}

/// n·(n−1)·…·(n−r+1)
fn falling(n: usize, r: usize) -> f64 {
    (n - r + 1..=n).map(|k| k as f64).product()
}

fn binomial(n: usize, k: usize) -> f64 {
    falling(n, k) / falling(k, k)
}

/// Gauss–Legendre nodes and weights on [0, 1], 4 points (exact to degree 7).
pub const GAUSS4: [(f64, f64); 4] = [
    (0.069_431_844_202_973_71, 0.173_927_422_568_726_93),
    (0.330_009_478_207_571_87, 0.326_072_577_431_273_07),
    (0.669_990_521_792_428_1, 0.326_072_577_431_273_07),
    (0.930_568_155_797_026_3, 0.173_927_422_568_726_93),
];

/// Value of a Bézier curve of any degree at s (de Casteljau).
pub fn bezier_point(control: &[Point2<f64>], s: f64) -> Point2<f64> {
    let mut pts = control.to_vec();
    for level in 1..pts.len() {
        for k in 0..pts.len() - level {
            pts[k] = pts[k] + (pts[k + 1] - pts[k]) * s;
        }
    }
    pts[0]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spline() -> Spline {
        let knots = Knots::from_durations(&[0.7, 0.4, 1.1, 0.5]);
        let points = (0..knots.points()).map(|k| Point2::new(k as f64 * 0.3, ((k * 7) % 5) as f64 * 0.2)).collect();
        Spline::new(knots, points)
    }

    /// Partition of unity (order 0) and zero-sum derivative rows: constant curves stay put.
    #[test]
    fn basis_rows_sum_to_one_and_zero() {
        let s = spline();
        for q in 0..50 {
            let t = s.knots.duration() * q as f64 / 49.0;
            let basis = s.knots.basis(s.knots.span_at(t), t);
            assert!((basis.rows[0].iter().sum::<f64>() - 1.0).abs() < 1e-12);
            for r in 1..=D {
                let sum: f64 = basis.rows[r].iter().sum();
                assert!(sum.abs() < 1e-9 * basis.rows[r].iter().map(|w| w.abs()).sum::<f64>().max(1.0), "order {r}: {sum}");
            }
        }
    }

    /// Analytic derivatives against central finite differences of the position.
    #[test]
    fn derivatives_match_finite_differences() {
        let s = spline();
        let h = 1e-4;
        for &t in &[0.2, 0.69, 0.9, 1.3, 2.0, 2.5] {
            let d = s.derivatives(t);
            for (order, exact) in d.iter().enumerate().skip(1) {
                let fd = |t: f64| s.derivatives(t)[order - 1];
                let approx = (fd(t + h) - fd(t - h)) / (2.0 * h);
                let err = (approx - exact).norm();
                assert!(err < 1e-4 * exact.norm().max(1.0), "order {order} at t={t}: {err}");
            }
        }
    }

    /// Clamped ends interpolate the end points; the end velocity is D·(P₁−P₀)/Δ₀.
    #[test]
    fn clamped_ends() {
        let s = spline();
        let start = s.derivatives(0.0);
        assert!((start[0] - s.points[0].coords).norm() < 1e-12);
        assert!((start[1] - (s.points[1] - s.points[0]) * (D as f64 / 0.7)).norm() < 1e-9);
        let end = s.derivatives(s.knots.duration());
        assert!((end[0] - s.points.last().unwrap().coords).norm() < 1e-12);
    }

    #[test]
    fn bezier_segments_reproduce_the_spline() {
        let s = spline();
        let segments = s.bezier_segments();
        assert_eq!(segments.len(), 4);
        for (k, seg) in segments.iter().enumerate() {
            for q in 0..=10 {
                let u = q as f64 / 10.0;
                let t = s.knots.span_start(k) + u * s.knots.span_duration(k);
                let err = (bezier_point(seg, u) - Point2::from(s.derivatives(t)[0])).norm();
                assert!(err < 1e-10, "span {k} s={u}: {err}");
            }
        }
        // C⁰ joints: each segment ends where the next begins.
        for w in segments.windows(2) {
            assert!((w[0][D] - w[1][0]).norm() < 1e-10);
        }
    }

    #[test]
    fn knot_insertion_keeps_the_curve() {
        let s = spline();
        let t_new = 1.5;
        let refined = s.insert_knot(s.knots.span_at(t_new), t_new);
        assert_eq!(refined.points.len(), s.points.len() + 1);
        assert_eq!(refined.knots.spans(), s.knots.spans() + 1);
        for q in 0..=60 {
            let t = s.knots.duration() * q as f64 / 60.0;
            for order in 0..=4 {
                let err = (refined.derivatives(t)[order] - s.derivatives(t)[order]).norm();
                assert!(err < 1e-8 * (1.0 + s.derivatives(t)[order].norm()), "order {order} at t={t}: {err}");
            }
        }
    }

    #[test]
    fn gauss_legendre_is_exact_to_degree_seven() {
        for p in 0..=7 {
            let integral: f64 = GAUSS4.iter().map(|(x, w)| w * x.powi(p)).sum();
            assert!((integral - 1.0 / (p as f64 + 1.0)).abs() < 1e-14, "x^{p}");
        }
    }
}
