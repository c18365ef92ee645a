//! Exact solution of a small box-constrained convex QP, min ½xᵀHx − bᵀx with lo ≤ x ≤ hi:
//! the control-point block of the trajectory refinement.
//!
//! A primal active-set method: every iterate is feasible, each step solves the free variables'
//! equality-constrained problem exactly (Cholesky), and it terminates when the free solution is
//! feasible and every bound's multiplier has the right sign — the KKT conditions, not a tolerance
//! on progress.

use nalgebra::{DMatrix, DVector};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    #[error("the QP Hessian is not positive definite on the free variables")]
    NotPositiveDefinite,
    #[error("the active-set QP did not terminate in {0} iterations")]
    NoConvergence(usize),
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum State {
    Free,
    Lower,
    Upper,
}

/// Solves the QP from the feasible start `x` (clamped into the box first). `h` must be
/// symmetric positive definite.
pub fn solve_box_qp(h: &DMatrix<f64>, b: &DVector<f64>, lo: &[f64], hi: &[f64], x: &mut DVector<f64>) -> Result<usize, QpError> {
    let n = b.len();
    let mut state = vec![State::Free; n];
    for k in 0..n {
        x[k] = x[k].clamp(lo[k], hi[k]);
        if x[k] <= lo[k] {
            state[k] = State::Lower;
        } else if x[k] >= hi[k] {
            state[k] = State::Upper;
        }
    }
    let max_iterations = 10 * n + 10;
    for iteration in 1..=max_iterations {
        let free: Vec<usize> = (0..n).filter(|&k| state[k] == State::Free).collect();
        if !free.is_empty() {
            // H_FF y = b_F − H_FB x_B
            let hff = DMatrix::from_fn(free.len(), free.len(), |r, c| h[(free[r], free[c])]);
            let rhs = DVector::from_fn(free.len(), |r, _| {
                b[free[r]] - (0..n).filter(|&c| state[c] != State::Free).map(|c| h[(free[r], c)] * x[c]).sum::<f64>()
            });
            let y = hff.cholesky().ok_or(QpError::NotPositiveDefinite)?.solve(&rhs);
            // Longest step towards y that stays in the box; the first bound hit joins the active set.
            let mut step = 1.0;
            let mut blocking = None;
            for (r, &k) in free.iter().enumerate() {
                let d = y[r] - x[k];
                let limit = if d > 0.0 {
                    (hi[k] - x[k]) / d
                } else if d < 0.0 {
                    (lo[k] - x[k]) / d
                } else {
                    f64::INFINITY
                };
                if limit < step {
                    step = limit;
                    blocking = Some((k, if d > 0.0 { State::Upper } else { State::Lower }));
                }
            }
            for (r, &k) in free.iter().enumerate() {
                x[k] += step * (y[r] - x[k]);
            }
            if let Some((k, bound)) = blocking {
                x[k] = if bound == State::Upper { hi[k] } else { lo[k] };
                state[k] = bound;
                continue;
            }
        }
        // At the free optimum: release the bound whose multiplier has the wrong sign the most.
        let gradient = h * &*x - b;
        let mut worst = (0.0, None);
        for k in 0..n {
            let violation = match state[k] {
                State::Lower => -gradient[k],
                State::Upper => gradient[k],
                State::Free => 0.0,
            };
            if violation > worst.0 {
                worst = (violation, Some(k));
            }
        }
        let scale = 1e-12 * (1.0 + b.amax());
        match worst {
            (v, Some(k)) if v > scale => state[k] = State::Free,
            _ => return Ok(iteration),
        }
    }
    Err(QpError::NoConvergence(max_iterations))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force over all 3ⁿ assignments of (free, lower, upper): the best feasible KKT point.
    fn brute_force(h: &DMatrix<f64>, b: &DVector<f64>, lo: &[f64], hi: &[f64]) -> DVector<f64> {
        let n = b.len();
        let objective = |x: &DVector<f64>| 0.5 * x.dot(&(h * x)) - b.dot(x);
        let mut best: Option<(f64, DVector<f64>)> = None;
        for code in 0..3usize.pow(n as u32) {
            let mut x = DVector::zeros(n);
            let mut free = Vec::new();
            let mut c = code;
            for k in 0..n {
                match c % 3 {
                    0 => free.push(k),
                    1 => x[k] = lo[k],
                    _ => x[k] = hi[k],
                }
                c /= 3;
            }
            if !free.is_empty() {
                let hff = DMatrix::from_fn(free.len(), free.len(), |r, c| h[(free[r], free[c])]);
                let rhs = DVector::from_fn(free.len(), |r, _| {
                    b[free[r]] - (0..n).filter(|c| !free.contains(c)).map(|c| h[(free[r], c)] * x[c]).sum::<f64>()
                });
                let y = hff.lu().solve(&rhs).unwrap();
                for (r, &k) in free.iter().enumerate() {
                    x[k] = y[r];
                }
            }
            if (0..n).all(|k| x[k] >= lo[k] - 1e-12 && x[k] <= hi[k] + 1e-12) {
                let f = objective(&x);
                if best.as_ref().is_none_or(|(g, _)| f < *g) {
                    best = Some((f, x));
                }
            }
        }
        best.unwrap().1
    }

    #[test]
    fn matches_brute_force_on_random_problems() {
        let mut lcg = crate::plan::Lcg(12345);
        let mut rand = || lcg.next() * 2.0 - 1.0;
        for n in 1..=6 {
            for _ in 0..30 {
                let a = DMatrix::from_fn(n, n, |_, _| rand());
                let h = &a * a.transpose() + DMatrix::identity(n, n) * 0.1;
                let b = DVector::from_fn(n, |_, _| 3.0 * rand());
                let lo: Vec<f64> = (0..n).map(|_| -0.5 + 0.4 * rand()).collect();
                let hi: Vec<f64> = lo.iter().map(|l| l + 0.2 + 0.5 * rand().abs()).collect();
                let mut x = DVector::from_fn(n, |_, _| rand());
                solve_box_qp(&h, &b, &lo, &hi, &mut x).unwrap();
                let expected = brute_force(&h, &b, &lo, &hi);
                assert!((&x - &expected).amax() < 1e-9, "n={n}: {x} vs {expected}");
            }
        }
    }

    #[test]
    fn interior_optimum_is_the_linear_solve() {
        let h = DMatrix::from_row_slice(2, 2, &[2.0, 0.5, 0.5, 1.0]);
        let b = DVector::from_row_slice(&[1.0, 0.5]);
        let mut x = DVector::zeros(2);
        solve_box_qp(&h, &b, &[-10.0, -10.0], &[10.0, 10.0], &mut x).unwrap();
        let exact = h.clone().lu().solve(&b).unwrap();
        assert!((x - exact).amax() < 1e-14);
    }
}
