//! The lane abstraction: the hot loop is written once for any SIMD width.
//!
//! A [`Lane`] is `f64` (one sample) or a SIMD vector of `f64` such as simba's
//! `WideF64x4` (four samples advanced together). Every operation the kernel uses is an
//! IEEE-754 lane-wise operation (add, mul, div, sqrt, min, max, abs, select) with no
//! fused multiply-add, so all lane types give bit-identical results for the same sample.

use simba::simd::SimdRealField;

/// A SIMD (or scalar) lane of `f64` values, one per Monte Carlo sample.
pub trait Lane: SimdRealField<Element = f64> + Copy + Send + Sync + 'static {
    /// Builds a lane from per-lane values; `f(i)` gives lane `i`.
    #[inline]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        let mut v = Self::splat(0.0);
        for i in 0..Self::LANES {
            v.replace(i, f(i));
        }
        v
    }

    /// Applies a scalar function lane by lane (used only off the per-step path).
    #[inline]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Self::from_fn(|i| f(self.extract(i)))
    }
}

impl<T> Lane for T where T: SimdRealField<Element = f64> + Copy + Send + Sync + 'static {}

/// The 4-wide lane type (AVX2 registers when the target has them).
pub type F64x4 = simba::simd::WideF64x4;
