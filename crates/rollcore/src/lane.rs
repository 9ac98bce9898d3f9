//! The lane abstraction: the hot loop is written once for any SIMD width.
//!
//! A [`Lane`] is `f64` (one sample) or [`F64s<N>`], N samples advanced together. Its
//! operations are lane-wise IEEE-754 add, sub, mul, div, min, max, abs, compare and
//! select, and fused multiply-add only where written ([`Lane::mul_add`], never by
//! contraction), so every lane type gives the same bits for the same sample. `F64s<N>`
//! is a plain array whose loops LLVM turns into the widest vectors of the function it is
//! inlined into: the dispatcher in [`crate::kernel::Isa`] compiles the kernel once per
//! instruction set and picks one at run time.

// Indexed loops over the lanes are the form LLVM vectorizes most reliably.
#![allow(clippy::needless_range_loop)]

use std::fmt::Debug;
use std::ops::{
    Add, AddAssign, BitAnd, BitOr, Div, DivAssign, Mul, MulAssign, Neg, Not, Sub, SubAssign,
};

/// A per-lane boolean.
pub trait Mask:
    Copy + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self> + Send + Sync
{
    /// Lane `i`.
    fn test(self, i: usize) -> bool;
    /// True if any lane is set.
    fn any(self) -> bool;
    /// Every lane set to `v`.
    fn splat(v: bool) -> Self;
    /// Builds a mask from per-lane values; `f(i)` gives lane `i`.
    fn from_fn(f: impl FnMut(usize) -> bool) -> Self;
}

/// A SIMD (or scalar) lane of `f64` values, one per Monte Carlo sample.
pub trait Lane:
    Copy
    + Debug
    + PartialEq
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
{
    /// The lane-wise boolean.
    type Mask: Mask;
    /// Number of samples in a lane.
    const LANES: usize;
    /// All lanes equal to `v`.
    fn splat(v: f64) -> Self;
    /// Lane `i`.
    fn extract(&self, i: usize) -> f64;
    /// Sets lane `i`.
    fn replace(&mut self, i: usize, v: f64);
    /// Lane-wise `if self < o { self } else { o }` (x86 `minpd` semantics).
    fn simd_min(self, o: Self) -> Self;
    /// Lane-wise `if self > o { self } else { o }` (x86 `maxpd` semantics).
    fn simd_max(self, o: Self) -> Self;
    /// Lane-wise |x| (clears the sign bit).
    fn simd_abs(self) -> Self;
    /// Lane-wise √x (IEEE, correctly rounded: the same bits on every instruction set).
    fn simd_sqrt(self) -> Self;
    /// Lane-wise `<`.
    fn simd_lt(self, o: Self) -> Self::Mask;
    /// Lane-wise `<=`.
    fn simd_le(self, o: Self) -> Self::Mask;
    /// Lane-wise `>`.
    fn simd_gt(self, o: Self) -> Self::Mask;
    /// Lane-wise `>=`.
    fn simd_ge(self, o: Self) -> Self::Mask;
    /// Lane-wise `if m { self } else { other }`.
    fn select(self, m: Self::Mask, other: Self) -> Self;
    /// Lane-wise `self · a + b` rounded once (IEEE-754 fusedMultiplyAdd): the FMA
    /// instruction where the instruction set has it ([`crate::Isa::Avx2`] and
    /// [`crate::Isa::Avx512`] require it), libm's correctly rounded `fma` elsewhere, so
    /// the same bits on every instruction set.
    fn mul_add(self, a: Self, b: Self) -> Self;

    /// Lane-wise table lookup: lane i reads row `self[i]` of `rows` (`self` holds whole
    /// numbers; a row index beyond the table reads its last row, a negative or NaN one
    /// its first). An exact copy, so every instruction set gives the same bits.
    fn gather<const K: usize>(self, rows: &[[f64; K]]) -> [Self; K];

    /// Builds a lane from per-lane values; `f(i)` gives lane `i`.
    #[inline]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        let mut v = Self::splat(0.0);
        for i in 0..Self::LANES {
            v.replace(i, f(i));
        }
        v
    }
}

impl Mask for bool {
    #[inline(always)]
    fn test(self, _: usize) -> bool {
        self
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn splat(v: bool) -> Self {
        v
    }
    #[inline]
    fn from_fn(mut f: impl FnMut(usize) -> bool) -> Self {
        f(0)
    }
}

impl Lane for f64 {
    type Mask = bool;
    const LANES: usize = 1;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn extract(&self, _: usize) -> f64 {
        *self
    }
    #[inline(always)]
    fn replace(&mut self, _: usize, v: f64) {
        *self = v;
    }
    #[inline(always)]
    fn simd_min(self, o: Self) -> Self {
        if self < o { self } else { o }
    }
    #[inline(always)]
    fn simd_max(self, o: Self) -> Self {
        if self > o { self } else { o }
    }
    #[inline(always)]
    fn simd_abs(self) -> Self {
        self.abs()
    }
    #[inline(always)]
    fn simd_sqrt(self) -> Self {
        self.sqrt()
    }
    #[inline(always)]
    fn simd_lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn simd_le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn simd_gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn simd_ge(self, o: Self) -> bool {
        self >= o
    }
    #[inline(always)]
    fn select(self, m: bool, other: Self) -> Self {
        if m { self } else { other }
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
    #[inline(always)]
    fn gather<const K: usize>(self, rows: &[[f64; K]]) -> [Self; K] {
        rows[row_index(self, rows.len())]
    }
}

/// The row `x` (a whole number) of a table of `len` rows, clamped into it: `as usize`
/// saturates, so a negative or NaN `x` reads row 0.
#[inline(always)]
fn row_index(x: f64, len: usize) -> usize {
    (x as usize).min(len - 1)
}

/// N samples side by side; LLVM vectorizes its lane loops for the target at hand.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub struct F64s<const N: usize>(pub [f64; N]);

/// The mask of [`F64s<N>`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bools<const N: usize>(pub [bool; N]);

macro_rules! lanewise {
    ($t:ident, $tr:ident, $f:ident, $op:tt, $tra:ident, $fa:ident) => {
        impl<const N: usize> $tr for $t<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut r = self.0;
                for i in 0..N {
                    r[i] = self.0[i] $op o.0[i];
                }
                $t(r)
            }
        }
        impl<const N: usize> $tra for $t<N> {
            #[inline(always)]
            fn $fa(&mut self, o: Self) {
                *self = *self $op o;
            }
        }
    };
}

lanewise!(F64s, Add, add, +, AddAssign, add_assign);
lanewise!(F64s, Sub, sub, -, SubAssign, sub_assign);
lanewise!(F64s, Mul, mul, *, MulAssign, mul_assign);
lanewise!(F64s, Div, div, /, DivAssign, div_assign);

impl<const N: usize> Neg for F64s<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let mut r = self.0;
        for x in &mut r {
            *x = -*x;
        }
        F64s(r)
    }
}

macro_rules! maskwise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const N: usize> $tr for Bools<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut r = self.0;
                for i in 0..N {
                    r[i] = self.0[i] $op o.0[i];
                }
                Bools(r)
            }
        }
    };
}

maskwise!(BitAnd, bitand, &);
maskwise!(BitOr, bitor, |);

impl<const N: usize> Not for Bools<N> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        let mut r = self.0;
        for x in &mut r {
            *x = !*x;
        }
        Bools(r)
    }
}

impl<const N: usize> Mask for Bools<N> {
    #[inline(always)]
    fn test(self, i: usize) -> bool {
        self.0[i]
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().fold(false, |a, &b| a | b)
    }
    #[inline(always)]
    fn splat(v: bool) -> Self {
        Bools([v; N])
    }
    #[inline]
    fn from_fn(f: impl FnMut(usize) -> bool) -> Self {
        Bools(std::array::from_fn(f))
    }
}

macro_rules! compare {
    ($f:ident, $op:tt) => {
        #[inline(always)]
        fn $f(self, o: Self) -> Bools<N> {
            let mut r = [false; N];
            for i in 0..N {
                r[i] = self.0[i] $op o.0[i];
            }
            Bools(r)
        }
    };
}

impl<const N: usize> Lane for F64s<N> {
    type Mask = Bools<N>;
    const LANES: usize = N;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        F64s([v; N])
    }
    #[inline(always)]
    fn extract(&self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn replace(&mut self, i: usize, v: f64) {
        self.0[i] = v;
    }
    #[inline(always)]
    fn simd_min(self, o: Self) -> Self {
        let mut r = self.0;
        for i in 0..N {
            r[i] = if self.0[i] < o.0[i] {
                self.0[i]
            } else {
                o.0[i]
            };
        }
        F64s(r)
    }
    #[inline(always)]
    fn simd_max(self, o: Self) -> Self {
        let mut r = self.0;
        for i in 0..N {
            r[i] = if self.0[i] > o.0[i] {
                self.0[i]
            } else {
                o.0[i]
            };
        }
        F64s(r)
    }
    #[inline(always)]
    fn simd_abs(self) -> Self {
        let mut r = self.0;
        for x in &mut r {
            *x = x.abs();
        }
        F64s(r)
    }
    #[inline(always)]
    fn simd_sqrt(self) -> Self {
        let mut r = self.0;
        for x in &mut r {
            *x = x.sqrt();
        }
        F64s(r)
    }
    compare!(simd_lt, <);
    compare!(simd_le, <=);
    compare!(simd_gt, >);
    compare!(simd_ge, >=);
    #[inline(always)]
    fn select(self, m: Bools<N>, other: Self) -> Self {
        let mut r = self.0;
        for i in 0..N {
            r[i] = if m.0[i] { self.0[i] } else { other.0[i] };
        }
        F64s(r)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        let mut r = self.0;
        for i in 0..N {
            r[i] = f64::mul_add(self.0[i], a.0[i], b.0[i]);
        }
        F64s(r)
    }
    #[inline(always)]
    fn gather<const K: usize>(self, rows: &[[f64; K]]) -> [Self; K] {
        let mut out = [F64s([0.0; N]); K];
        for i in 0..N {
            let row = &rows[row_index(self.0[i], rows.len())];
            for k in 0..K {
                out[k].0[i] = row[k];
            }
        }
        out
    }
}

/// Four samples per lane.
pub type F64x4 = F64s<4>;
/// Eight samples per lane.
pub type F64x8 = F64s<8>;

#[cfg(test)]
mod tests {
    use super::*;

    /// a = 1 + 2⁻²⁷ squared is 1 + 2⁻²⁶ + 2⁻⁵⁴. Rounded alone the product loses the
    /// 2⁻⁵⁴ (a quarter of the unit in the last place at 1), so a·a − (1 + 2⁻²⁶) is 0
    /// unfused and exactly 2⁻⁵⁴ fused. The other lanes take values of every sign and
    /// magnitude, compared with `f64::mul_add` (libm's correctly rounded fma).
    fn operands<const N: usize>() -> (F64s<N>, F64s<N>, F64s<N>) {
        let a = 1.0 + 2f64.powi(-27);
        let lane = |i: usize, k: f64| {
            let x = (i as f64 + k) * 0.618_033_988_749_894_9;
            (x - x.floor() - 0.5) * 10f64.powi(i as i32 % 7 - 3)
        };
        (
            F64s(std::array::from_fn(
                |i| if i == 0 { a } else { lane(i, 0.1) },
            )),
            F64s(std::array::from_fn(
                |i| if i == 0 { a } else { lane(i, 0.2) },
            )),
            F64s(std::array::from_fn(|i| {
                if i == 0 {
                    -(1.0 + 2f64.powi(-26))
                } else {
                    lane(i, 0.3)
                }
            })),
        )
    }

    fn check<const N: usize>(got: F64s<N>, (a, b, c): (F64s<N>, F64s<N>, F64s<N>), what: &str) {
        assert_eq!(got.0[0], 2f64.powi(-54), "{what}: not fused");
        assert_eq!(
            (a * b + c).0[0],
            0.0,
            "{what}: the unfused form must differ"
        );
        for i in 0..N {
            assert_eq!(
                got.0[i].to_bits(),
                f64::mul_add(a.0[i], b.0[i], c.0[i]).to_bits(),
                "{what}: lane {i}"
            );
        }
    }

    #[test]
    fn mul_add_rounds_once_on_every_lane_type() {
        let (a, b, c) = operands::<1>();
        assert_eq!(Lane::mul_add(a.0[0], b.0[0], c.0[0]), 2f64.powi(-54));
        let ops = operands::<8>();
        check(ops.0.mul_add(ops.1, ops.2), ops, "F64s<8>");
        let ops = operands::<16>();
        check(ops.0.mul_add(ops.1, ops.2), ops, "F64s<16>");
    }

    /// The FMA instruction itself, as the AVX2 and AVX-512 kernels are compiled.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn mul_add_with_fma(ops: (F64s<16>, F64s<16>, F64s<16>)) -> F64s<16> {
        ops.0.mul_add(ops.1, ops.2)
    }

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn mul_add_gives_the_same_bits_with_the_fma_instruction() {
        if !crate::Isa::Avx2.is_available() {
            eprintln!("skipped: this CPU has no AVX2 with FMA");
            return;
        }
        let ops = operands::<16>();
        // SAFETY: the CPU has AVX2 and FMA (checked just now).
        check(unsafe { mul_add_with_fma(ops) }, ops, "AVX2 + FMA");
    }
}
