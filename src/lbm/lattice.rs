//! The D2Q9 velocity set.

/// Lattice velocities; opposite pairs are (1,3), (2,4), (5,7), (6,8).
pub const C: [(i32, i32); 9] = [(0, 0), (1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1)];
pub const W: [f32; 9] = [4.0 / 9.0, 1.0 / 9.0, 1.0 / 9.0, 1.0 / 9.0, 1.0 / 9.0, 1.0 / 36.0, 1.0 / 36.0, 1.0 / 36.0, 1.0 / 36.0];
pub const OPPOSITE: [usize; 9] = [0, 3, 4, 1, 2, 7, 8, 5, 6];

/// Second-order equilibrium of direction `q` at density `rho` and velocity `(ux, uy)`, minus
/// the rest weight `W[q]`. Populations are stored shifted by `W[q]` so that f32 keeps its
/// precision for the small deviations that carry the flow.
#[inline(always)]
pub fn shifted_equilibrium(q: usize, rho: f32, ux: f32, uy: f32) -> f32 {
    let cu = C[q].0 as f32 * ux + C[q].1 as f32 * uy;
    W[q] * ((rho - 1.0) + rho * (3.0 * cu + 4.5 * cu * cu - 1.5 * (ux * ux + uy * uy)))
}

/// Density and velocity of a set of shifted populations.
#[inline(always)]
pub fn moments(h: &[f32; 9]) -> (f32, f32, f32) {
    let rho = 1.0 + h.iter().sum::<f32>();
    let jx = h[1] - h[3] + h[5] - h[6] - h[7] + h[8];
    let jy = h[2] - h[4] + h[5] + h[6] - h[7] - h[8];
    (rho, jx / rho, jy / rho)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equilibrium_reproduces_its_moments() {
        let (rho, ux, uy) = (1.03, 0.07, -0.04);
        let f: [f32; 9] = std::array::from_fn(|q| shifted_equilibrium(q, rho, ux, uy));
        let (r, x, y) = moments(&f);
        assert!((r - rho).abs() < 1e-6 && (x - ux).abs() < 1e-6 && (y - uy).abs() < 1e-6);
        for q in 0..9 {
            assert_eq!(C[OPPOSITE[q]], (-C[q].0, -C[q].1));
        }
        assert!((W.iter().sum::<f32>() - 1.0).abs() < 1e-7);
    }
}
