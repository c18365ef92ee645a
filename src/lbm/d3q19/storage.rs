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
/// to [`MAX_RUN`] convert together: with `F16C` (only inside a function compiled with that
/// feature, see `kernel::collide_row_avx2`) by the CPU's conversion instructions inlined,
/// otherwise through `half`. Every path rounds to nearest-even, so results do not depend on
/// the CPU.
pub(super) trait Population: Copy + Default + Send + Sync + 'static {
    fn load(self) -> f32;
    fn store(value: f32) -> Self;
    fn load_run<const F16C: bool>(from: &[Self], to: &mut [f32]);
    fn store_run<const F16C: bool>(from: &[f32], to: &mut [Self]);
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
    fn load_run<const F16C: bool>(from: &[f32], to: &mut [f32]) {
        to.copy_from_slice(from);
    }

    #[inline(always)]
    fn store_run<const F16C: bool>(from: &[f32], to: &mut [f32]) {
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
    fn load_run<const F16C: bool>(from: &[f16], to: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        if F16C {
            // SAFETY: `F16C` is set only inside functions compiled with the feature, which
            // run only where the CPU has it (`Isa::detect`).
            return unsafe { f16c::load(from, to) };
        }
        from.convert_to_f32_slice(to);
        to.iter_mut().for_each(|v| *v *= 1.0 / SCALE);
    }

    #[inline(always)]
    fn store_run<const F16C: bool>(from: &[f32], to: &mut [f16]) {
        let mut scaled = [0.0f32; MAX_RUN];
        let scaled = &mut scaled[..from.len()];
        scaled.iter_mut().zip(from).for_each(|(s, v)| *s = v * SCALE);
        #[cfg(target_arch = "x86_64")]
        if F16C {
            // SAFETY: as in `load_run`.
            return unsafe { f16c::store(scaled, to) };
        }
        to.convert_from_f32_slice(scaled);
    }
}

/// Eight lanes at a time by VCVTPH2PS / VCVTPS2PH (round to nearest-even), a run's tail
/// through a padded lane group.
#[cfg(target_arch = "x86_64")]
mod f16c {
    use std::arch::x86_64::{
        __m128i, _MM_FROUND_TO_NEAREST_INT, _mm_loadu_si128, _mm_storeu_si128, _mm256_cvtph_ps, _mm256_cvtps_ph, _mm256_loadu_ps, _mm256_mul_ps,
        _mm256_set1_ps, _mm256_storeu_ps,
    };

    use half::f16;

    use super::SCALE;

    /// `to` ← `from` / 2¹⁵.
    ///
    /// # Safety
    /// The CPU has F16C and AVX; `to` is as long as `from`.
    #[inline(always)]
    pub(super) unsafe fn load(from: &[f16], to: &mut [f32]) {
        assert_eq!(from.len(), to.len());
        let lanes = |from: &[f16; 8], to: &mut [f32; 8]| unsafe {
            let wide = _mm256_cvtph_ps(_mm_loadu_si128(from.as_ptr() as *const __m128i));
            _mm256_storeu_ps(to.as_mut_ptr(), _mm256_mul_ps(wide, _mm256_set1_ps(1.0 / SCALE)));
        };
        let (mut from, mut to) = (from.chunks_exact(8), to.chunks_exact_mut(8));
        for (f, t) in (&mut from).zip(&mut to) {
            lanes(f.try_into().expect("8 lanes"), t.try_into().expect("8 lanes"));
        }
        let (f, t) = (from.remainder(), to.into_remainder());
        if !f.is_empty() {
            let (mut padded_from, mut padded_to) = ([f16::ZERO; 8], [0.0f32; 8]);
            padded_from[..f.len()].copy_from_slice(f);
            lanes(&padded_from, &mut padded_to);
            t.copy_from_slice(&padded_to[..t.len()]);
        }
    }

    /// `to` ← `from`, already scaled, rounded to nearest-even.
    ///
    /// # Safety
    /// As for [`load`].
    #[inline(always)]
    pub(super) unsafe fn store(from: &[f32], to: &mut [f16]) {
        assert_eq!(from.len(), to.len());
        let lanes = |from: &[f32; 8], to: &mut [f16; 8]| unsafe {
            let narrow = _mm256_cvtps_ph::<_MM_FROUND_TO_NEAREST_INT>(_mm256_loadu_ps(from.as_ptr()));
            _mm_storeu_si128(to.as_mut_ptr() as *mut __m128i, narrow);
        };
        let (mut from, mut to) = (from.chunks_exact(8), to.chunks_exact_mut(8));
        for (f, t) in (&mut from).zip(&mut to) {
            lanes(f.try_into().expect("8 lanes"), t.try_into().expect("8 lanes"));
        }
        let (f, t) = (from.remainder(), to.into_remainder());
        if !f.is_empty() {
            let (mut padded_from, mut padded_to) = ([0.0f32; 8], [f16::ZERO; 8]);
            padded_from[..f.len()].copy_from_slice(f);
            lanes(&padded_from, &mut padded_to);
            t.copy_from_slice(&padded_to[..t.len()]);
        }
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
        f16::store_run::<false>(&values, &mut stored);
        let mut loaded = [0.0f32; MAX_RUN];
        f16::load_run::<false>(&stored, &mut loaded);
        for (i, &v) in values.iter().enumerate() {
            assert_eq!(stored[i], <f16 as Population>::store(v), "value {i}");
            // half's software conversion, which `half` uses where the CPU has no F16C.
            assert_eq!(stored[i], f16::from_f32_const(v * SCALE), "value {i}");
            assert_eq!(loaded[i], stored[i].load());
            assert!((loaded[i] - v).abs() <= v.abs() * 2f32.powi(-11), "{v} → {}", loaded[i]);
        }
        // Scaled, 10⁻⁶ is a normal half (0.033 > 6.1·10⁻⁵): 11 significant bits, not a subnormal's few.
        let small = <f16 as Population>::store(1e-6).load();
        assert!((small - 1e-6).abs() < 1e-6 * 2f32.powi(-11), "{small}");
    }

    /// The inlined F16C conversions give the bits of `half`'s, on full lane groups and tails,
    /// for values across the populations' range and at rounding ties.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_cpus_conversions_give_halfs_bits() {
        if !std::arch::is_x86_feature_detected!("f16c") {
            return;
        }
        let mut values: Vec<f32> = (0..4096).map(|i| ((i as f32 * 0.618_034).fract() - 0.5) * 10f32.powi(i % 7 - 6)).collect();
        // A tie: halfway between two halves once scaled (1 + 2⁻¹¹, 1 + 3·2⁻¹¹).
        values.extend([(1.0 + 2f32.powi(-11)) / SCALE, (1.0 + 3.0 * 2f32.powi(-11)) / SCALE]);
        for run in values.chunks(13) {
            let (mut portable, mut hardware) = ([f16::ZERO; 13], [f16::ZERO; 13]);
            let n = run.len();
            f16::store_run::<false>(run, &mut portable[..n]);
            unsafe { store_with_f16c(run, &mut hardware[..n]) };
            assert_eq!(portable, hardware, "{run:?}");
            let (mut a, mut b) = ([0.0f32; 13], [0.0f32; 13]);
            f16::load_run::<false>(&portable[..n], &mut a[..n]);
            unsafe { load_with_f16c(&portable[..n], &mut b[..n]) };
            assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits));
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,f16c")]
    fn store_with_f16c(from: &[f32], to: &mut [f16]) {
        f16::store_run::<true>(from, to)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,f16c")]
    fn load_with_f16c(from: &[f16], to: &mut [f32]) {
        f16::load_run::<true>(from, to)
    }
}
