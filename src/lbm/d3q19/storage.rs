//! How the D3Q19 lattice stores its populations: f32, or 16-bit IEEE half precision as
//! Lehmann et al. 2022 (Phys. Rev. E 106:015308, their "FP16S") store them: the populations
//! shifted by their weights (as this solver always stores them) and scaled by 2¹⁵ before
//! rounding to nearest-even, so that the small shifted values use half precision's normal
//! range (up to 65504: |f − w| < 2) instead of its subnormals. The arithmetic stays f32; only
//! memory is 16-bit, which halves the bytes a memory-bound step moves.

use half::f16;
use half::slice::HalfFloatSliceExt;
use serde::{Deserialize, Serialize};

/// `[field] storage`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Storage {
    #[default]
    F32,
    /// IEEE binary16, shifted and scaled (Lehmann et al. 2022's FP16S); D3Q19 on the CPU only.
    F16,
}

impl Storage {
    pub fn is_f32(&self) -> bool {
        *self == Storage::F32
    }

    /// Bytes per stored population.
    pub const fn bytes(self) -> usize {
        match self {
            Storage::F32 => 4,
            Storage::F16 => 2,
        }
    }
}

/// 2¹⁵: a power of two, so scaling is exact and only the rounding to 16 bits loses anything.
const SCALE: f32 = 32768.0;

/// The longest run `store_run` converts at once (the kernel's tile).
pub(super) const MAX_RUN: usize = 16;

/// A stored population: loads to and stores from the f32 the kernel computes in. Runs of up
/// to [`MAX_RUN`] convert together (half's F16C path where the CPU has it); both paths round to
/// nearest-even, so results do not depend on the CPU.
pub(super) trait Population: Copy + Default + Send + Sync + 'static {
    fn load(self) -> f32;
    fn store(value: f32) -> Self;
    fn load_run(from: &[Self], to: &mut [f32]);
    fn store_run(from: &[f32], to: &mut [Self]);
}

impl Population for f32 {
    #[inline(always)]
    fn load(self) -> f32 {
        self
    }

    #[inline(always)]
    fn store(value: f32) -> f32 {
        value
    }

    #[inline(always)]
    fn load_run(from: &[f32], to: &mut [f32]) {
        to.copy_from_slice(from);
    }

    #[inline(always)]
    fn store_run(from: &[f32], to: &mut [f32]) {
        to.copy_from_slice(from);
    }
}

impl Population for f16 {
    #[inline(always)]
    fn load(self) -> f32 {
        self.to_f32() * (1.0 / SCALE)
    }

    #[inline(always)]
    fn store(value: f32) -> f16 {
        f16::from_f32(value * SCALE)
    }

    #[inline(always)]
    fn load_run(from: &[f16], to: &mut [f32]) {
        from.convert_to_f32_slice(to);
        to.iter_mut().for_each(|v| *v *= 1.0 / SCALE);
    }

    #[inline(always)]
    fn store_run(from: &[f32], to: &mut [f16]) {
        let mut scaled = [0.0f32; MAX_RUN];
        let scaled = &mut scaled[..from.len()];
        scaled.iter_mut().zip(from).for_each(|(s, v)| *s = v * SCALE);
        to.convert_from_f32_slice(scaled);
    }
}

/// The lattice's populations in their storage.
#[derive(Debug, Clone)]
pub(super) enum Slots {
    F32(Vec<f32>),
    F16(Vec<f16>),
}

impl Slots {
    pub(super) fn zeroed(storage: Storage, len: usize) -> Slots {
        match storage {
            Storage::F32 => Slots::F32(vec![0.0; len]),
            Storage::F16 => Slots::F16(vec![f16::ZERO; len]),
        }
    }

    pub(super) fn get(&self, k: usize) -> f32 {
        match self {
            Slots::F32(f) => f[k],
            Slots::F16(f) => f[k].load(),
        }
    }

    pub(super) fn set(&mut self, k: usize, value: f32) {
        match self {
            Slots::F32(f) => f[k] = value,
            Slots::F16(f) => f[k] = Population::store(value),
        }
    }

    #[cfg(test)]
    pub(super) fn bits(&self) -> Vec<u32> {
        match self {
            Slots::F32(f) => f.iter().map(|v| v.to_bits()).collect(),
            Slots::F16(f) => f.iter().map(|v| v.to_bits() as u32).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs and single values round the same way, to the nearest half step of the scaled
    /// value: relative error at most 2⁻¹¹ in the normal range.
    #[test]
    fn runs_and_values_round_alike_to_half_precision() {
        let values: Vec<f32> = (0..MAX_RUN).map(|i| (i as f32 - 7.3) * 1.37e-3 + if i == 3 { 0.3 } else { 0.0 }).collect();
        let mut stored = [f16::ZERO; MAX_RUN];
        f16::store_run(&values, &mut stored);
        let mut loaded = [0.0f32; MAX_RUN];
        f16::load_run(&stored, &mut loaded);
        for (i, &v) in values.iter().enumerate() {
            assert_eq!(stored[i], <f16 as Population>::store(v), "value {i}");
            assert_eq!(loaded[i], stored[i].load());
            assert!((loaded[i] - v).abs() <= v.abs() * 2f32.powi(-11), "{v} → {}", loaded[i]);
        }
        // Scaled, 10⁻⁶ is a normal half (0.033 > 6.1·10⁻⁵): 11 significant bits, not a subnormal's few.
        let small = <f16 as Population>::store(1e-6).load();
        assert!((small - 1e-6).abs() < 1e-6 * 2f32.powi(-11), "{small}");
    }
}
