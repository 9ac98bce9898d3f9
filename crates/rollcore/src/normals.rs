//! Standard normal draws for the kernels' noise, on lanes: Philox4x32-10 computed for
//! eight lanes at once, and the normal quantile of Wichura's Algorithm AS 241 (PPND16,
//! Applied Statistics 37, 1988), accurate to about 1 part in 10¹⁶.
//!
//! White noise takes two normals per step, a Markov sea up to eight and a digital
//! controller's measurement noise two per control period, so their cost decides these
//! options' speed. The counter-based streams are those of [`Stream`] (the long layout,
//! [`Stream::block_pair`], or the short one, [`Stream::uniform_pair`]), computed here
//! with plain integer loops over eight lanes, written so that the compiler vectorizes
//! them with the kernel's instruction set (on AVX2, `vpmuludq` does four lanes'
//! 32 × 32 → 64-bit products at once); the quantile's central rational function
//! (|p − ½| ≤ 0.425, 85 % of the draws) runs on every lane at once and only the lanes in
//! the tails take the logarithm, one by one.
//! Every lane's numbers are those of the scalar [`normal_quantile_as241`] of its own
//! stream's uniforms, so they depend on neither the lane width nor the batch.
//!
//! (The parameter draws of a study use [`crate::normal_quantile`], Acklam's
//! approximation refined by a Halley step; both are exact to the last bits or so, and the
//! tests compare them.)

// AS 241's coefficients as published (20 digits); the compiler rounds each to its f64.
#![allow(clippy::excessive_precision)]

use crate::lane::Lane;
use crate::rng::{M0, M1, Purpose, W0, W1};
use crate::sample::SampleKey;

/// AS 241's split points and shifts.
const SPLIT1: f64 = 0.425;
const SPLIT2: f64 = 5.0;
const CONST1: f64 = 0.180625;
const CONST2: f64 = 1.6;

/// Φ⁻¹(p) for |p − ½| ≤ 0.425, from q = p − ½ (AS 241's first rational function).
#[inline(always)]
fn central(q: f64) -> f64 {
    let r = CONST1 - q * q;
    q * (((((((2.509_080_928_730_122_672_7e3 * r + 3.343_057_558_358_812_810_5e4) * r
        + 6.726_577_092_700_870_085_3e4)
        * r
        + 4.592_195_393_154_987_145_7e4)
        * r
        + 1.373_169_376_550_946_112_5e4)
        * r
        + 1.971_590_950_306_551_442_7e3)
        * r
        + 1.331_416_678_917_843_774_5e2)
        * r
        + 3.387_132_872_796_366_608_0)
        / (((((((5.226_495_278_852_854_561_0e3 * r + 2.872_908_573_572_194_267_4e4) * r
            + 3.930_789_580_009_271_061_0e4)
            * r
            + 2.121_379_430_158_659_586_7e4)
            * r
            + 5.394_196_021_424_751_107_7e3)
            * r
            + 6.871_870_074_920_579_083_0e2)
            * r
            + 4.231_333_070_160_091_125_2e1)
            * r
            + 1.0)
}

/// Φ⁻¹(p) for |p − ½| > 0.425 (AS 241's tails), q = p − ½.
fn tail(p: f64, q: f64) -> f64 {
    let r = libm::sqrt(-libm::log(if q < 0.0 { p } else { 1.0 - p }));
    let x = if r <= SPLIT2 {
        let r = r - CONST2;
        (((((((7.745_450_142_783_414_076_40e-4 * r + 2.272_384_498_926_918_458_33e-2) * r
            + 2.417_807_251_774_506_117_70e-1)
            * r
            + 1.270_458_252_452_368_382_58)
            * r
            + 3.647_848_324_763_204_605_04)
            * r
            + 5.769_497_221_460_691_405_50)
            * r
            + 4.630_337_846_156_545_295_90)
            * r
            + 1.423_437_110_749_683_577_34)
            / (((((((1.050_750_071_644_416_843_24e-9 * r + 5.475_938_084_995_344_946_00e-4)
                * r
                + 1.519_866_656_361_645_719_66e-2)
                * r
                + 1.481_039_764_274_800_745_90e-1)
                * r
                + 6.897_673_349_851_000_045_50e-1)
                * r
                + 1.676_384_830_183_803_849_40)
                * r
                + 2.053_191_626_637_758_821_87)
                * r
                + 1.0)
    } else {
        let r = r - SPLIT2;
        (((((((2.010_334_399_292_288_132_65e-7 * r + 2.711_555_568_743_487_578_15e-5) * r
            + 1.242_660_947_388_078_438_60e-3)
            * r
            + 2.653_218_952_657_612_309_30e-2)
            * r
            + 2.965_605_718_285_048_912_30e-1)
            * r
            + 1.784_826_539_917_291_335_80)
            * r
            + 5.463_784_911_164_114_369_90)
            * r
            + 6.657_904_643_501_103_777_20)
            / (((((((2.044_263_103_389_939_785_64e-15 * r + 1.421_511_758_316_445_888_70e-7)
                * r
                + 1.846_318_317_510_054_681_80e-5)
                * r
                + 7.868_691_311_456_132_591_00e-4)
                * r
                + 1.487_536_129_085_061_485_25e-2)
                * r
                + 1.369_298_809_227_358_053_10e-1)
                * r
                + 5.998_322_065_558_879_376_90e-1)
                * r
                + 1.0)
    };
    if q < 0.0 { -x } else { x }
}

/// The standard normal quantile Φ⁻¹(p) for p in (0, 1) by AS 241 (PPND16), to about
/// 10⁻¹⁶ relative: the function behind the kernels' noise.
pub fn normal_quantile_as241(p: f64) -> f64 {
    let q = p - 0.5;
    if q.abs() <= SPLIT1 {
        central(q)
    } else {
        tail(p, q)
    }
}

/// Eight lanes' Philox4x32-10 blocks (the scalar [`crate::philox4x32_10`], lane-wise).
///
/// The words are held in 64-bit lanes whose upper halves are don't-care: each multiply
/// masks its operand to 32 bits, the pattern x86's `pmuludq` computes, so AVX2 does the
/// round's 32 × 32 → 64-bit products four lanes to an instruction (on `u32` lanes the
/// compiler left them scalar). Additions and xors carry nothing downwards, and the
/// output keeps the low halves, so the bits are those of the scalar function.
#[inline(always)]
fn philox8(c: [[u32; 8]; 4], key: [[u32; 8]; 2]) -> [[u32; 8]; 4] {
    const LOW: u64 = 0xFFFF_FFFF;
    let wide = |words: [u32; 8]| words.map(u64::from);
    let [mut c0, mut c1, mut c2, mut c3] = c.map(wide);
    let [mut k0, mut k1] = key.map(wide);
    for round in 0..10 {
        if round > 0 {
            for i in 0..8 {
                k0[i] = k0[i].wrapping_add(u64::from(W0));
                k1[i] = k1[i].wrapping_add(u64::from(W1));
            }
        }
        for i in 0..8 {
            let p0 = u64::from(M0) * (c0[i] & LOW);
            let p1 = u64::from(M1) * (c2[i] & LOW);
            let n0 = (p1 >> 32) ^ c1[i] ^ k0[i];
            let n2 = (p0 >> 32) ^ c3[i] ^ k1[i];
            c0[i] = n0;
            c1[i] = p1;
            c2[i] = n2;
            c3[i] = p0;
        }
    }
    [c0, c1, c2, c3].map(|words| words.map(|w| w as u32))
}

/// The open-unit uniform of a 64-bit word ([`crate::rng`]'s `open_unit`) through Φ⁻¹,
/// for eight words: the central branch on every lane, the tails lane by lane.
#[inline(always)]
fn normals8(lo: [u32; 8], hi: [u32; 8]) -> [f64; 8] {
    let scale = 1.0 / (1u64 << 52) as f64;
    let mut p = [0.0; 8];
    let mut z = [0.0; 8];
    let mut tails = 0u32;
    for i in 0..8 {
        let w = u64::from(lo[i]) | (u64::from(hi[i]) << 32);
        p[i] = ((w >> 12) as f64 + 0.5) * scale;
        let q = p[i] - 0.5;
        z[i] = central(q);
        tails |= u32::from(q.abs() > SPLIT1);
    }
    if tails != 0 {
        for i in 0..8 {
            let q = p[i] - 0.5;
            if q.abs() > SPLIT1 {
                z[i] = tail(p[i], q);
            }
        }
    }
    z
}

/// The normal draws of a batch's lanes for one long-layout purpose: block b of every
/// lane's stream (seed, cell, sample, purpose) gives two standard normals.
pub(crate) struct NormalLanes {
    cell: Vec<u32>,
    /// The short layout's cell bits above 32, in place in the counter's second word (0 in
    /// the long layout, whose cells are below 2^32).
    cell_high: Vec<u32>,
    sample: Vec<u32>,
    key: Vec<[u32; 2]>,
    /// Each lane's branch of its stream, in place in the counter's second word.
    branch: Vec<u32>,
    purpose: u32,
    long: bool,
}

impl NormalLanes {
    /// The streams of `keys` (one per lane) for `purpose` (a long-layout one).
    pub(crate) fn new(keys: &[SampleKey], purpose: Purpose) -> Self {
        debug_assert!(purpose.is_long() && keys.iter().all(|k| k.cell < 1 << 32));
        Self::with_layout(keys, purpose, true)
    }

    /// The streams of `keys` for `purpose` (a short-layout one): block k < 2^24 gives the
    /// normals of [`crate::Stream::uniform_pair`]`(k)`, whose counter is the long layout's
    /// with the cell's high bits where the long layout puts the block's.
    pub(crate) fn short(keys: &[SampleKey], purpose: Purpose) -> Self {
        debug_assert!(!purpose.is_long());
        Self::with_layout(keys, purpose, false)
    }

    fn with_layout(keys: &[SampleKey], purpose: Purpose, long: bool) -> Self {
        Self {
            cell: keys.iter().map(|k| k.cell as u32).collect(),
            cell_high: keys
                .iter()
                .map(|k| if long { 0 } else { (k.cell >> 32) as u32 })
                .collect(),
            sample: keys.iter().map(|k| k.sample).collect(),
            key: keys
                .iter()
                .map(|k| [k.seed as u32, (k.seed >> 32) as u32])
                .collect(),
            branch: vec![0; keys.len()],
            purpose: (purpose as u32) << 24,
            long,
        }
    }

    /// Draws lane `lane`'s numbers from now on from branch `branch` of its stream
    /// ([`crate::Stream::branch`]; 0 is the stream itself).
    pub(crate) fn set_branch(&mut self, lane: usize, branch: u32) {
        debug_assert!(branch < 1 << 24);
        self.branch[lane] = branch << 8;
    }

    /// The two normals of block `block` in every lane: Φ⁻¹ of the block's two uniforms
    /// (the same as [`normal_quantile_as241`] of [`crate::Stream::block_pair`], or of
    /// [`crate::Stream::uniform_pair`] in the short layout).
    #[inline(always)]
    pub(crate) fn pair<L: Lane>(&self, block: u64) -> (L, L) {
        debug_assert!(self.long || block < 1 << 24);
        let mut z1 = L::splat(0.0);
        let mut z2 = z1;
        let hi_block = (block >> 24) as u32;
        let lo_block = self.purpose | (block & 0xFF_FFFF) as u32;
        let last = L::LANES - 1;
        let mut base = 0;
        while base < L::LANES {
            let mut c0 = [0u32; 8];
            let mut c1 = [0u32; 8];
            let mut c2 = [0u32; 8];
            let mut k0 = [0u32; 8];
            let mut k1 = [0u32; 8];
            for i in 0..8 {
                let lane = (base + i).min(last);
                c0[i] = self.cell[lane];
                c1[i] = hi_block | self.cell_high[lane] | self.branch[lane];
                c2[i] = self.sample[lane];
                k0[i] = self.key[lane][0];
                k1[i] = self.key[lane][1];
            }
            let b = philox8([c0, c1, c2, [lo_block; 8]], [k0, k1]);
            let a = normals8(b[0], b[1]);
            let c = normals8(b[2], b[3]);
            for i in 0..8.min(L::LANES - base) {
                z1.replace(base + i, a[i]);
                z2.replace(base + i, c[i]);
            }
            base += 8;
        }
        (z1, z2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dist::normal_quantile;
    use crate::lane::F64s;
    use crate::rng::Stream;

    #[test]
    fn as241_matches_high_precision_references() {
        // Φ⁻¹ of the double nearest p, by mpmath at 40 digits (Φ inverted by
        // findroot): AS 241 claims 1e-16 relative; 4e-16 allows a few roundings of its
        // rational functions in double precision.
        for (p, x) in [
            (0.5, 0.0),
            (0.6, 0.253_347_103_135_799_741_32),
            (0.9, 1.281_551_565_544_600_593_5),
            (0.925, 1.439_531_470_938_456_229_1),
            (0.99, 2.326_347_874_040_840_767_6),
            (1e-3, -3.090_232_306_167_813_535_4),
            (1e-10, -6.361_340_902_404_056_199_1),
            (1e-16, -8.222_082_216_130_435_615_2),
        ] {
            let got = normal_quantile_as241(p);
            assert!(
                (got - x).abs() <= 4e-16 * x.abs().max(1.0),
                "p = {p}: {got} vs {x}"
            );
        }
    }

    #[test]
    fn as241_agrees_with_the_refined_acklam_quantile() {
        // Two independent methods, each exact to a few ulp: they agree to 1e-14 over
        // the whole open unit interval the streams draw from.
        for i in 1..4000 {
            let p = f64::from(i) / 4000.0;
            let (a, b) = (normal_quantile_as241(p), normal_quantile(p));
            assert!(
                (a - b).abs() <= 1e-14 * a.abs().max(1.0),
                "p = {p}: {a} vs {b}"
            );
        }
        for e in 1..16 {
            let p = 10f64.powi(-e);
            let (a, b) = (normal_quantile_as241(p), normal_quantile(p));
            assert!((a - b).abs() <= 1e-14 * a.abs(), "p = {p}: {a} vs {b}");
        }
    }

    #[test]
    fn eight_lane_philox_gives_the_scalar_blocks_for_any_words() {
        // Counters and keys with every bit pattern (a xorshift's words, and the extremes):
        // the 64-bit lanes' don't-care upper halves must never reach the low halves.
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut word = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 16) as u32
        };
        for trial in 0..500 {
            let mut c = [[0u32; 8]; 4];
            let mut k = [[0u32; 8]; 2];
            for (j, row) in c.iter_mut().chain(k.iter_mut()).enumerate() {
                for w in row.iter_mut() {
                    *w = match trial {
                        0 => 0,
                        1 => u32::MAX,
                        _ => word() ^ (j as u32),
                    };
                }
            }
            let lanes = philox8(c, k);
            for i in 0..8 {
                let scalar =
                    crate::philox4x32_10([c[0][i], c[1][i], c[2][i], c[3][i]], [k[0][i], k[1][i]]);
                let got = [lanes[0][i], lanes[1][i], lanes[2][i], lanes[3][i]];
                assert_eq!(got, scalar, "trial {trial}, lane {i}");
            }
        }
    }

    #[test]
    fn lanes_give_each_streams_own_normals() {
        // Lanes from different cells and samples, 1, 8 and 16 wide, against the scalar
        // stream and quantile, for blocks on both sides of 2^24.
        let keys: Vec<SampleKey> = (0..16)
            .map(|i| SampleKey {
                seed: 0x1234_5678_9abc,
                cell: 3 + i / 5,
                sample: 7 * i as u32,
            })
            .collect();
        let lanes = NormalLanes::new(&keys, Purpose::SeaNoise);
        for block in [0u64, 5, (1 << 24) + 3, 1 << 40] {
            let (a, b): (F64s<16>, F64s<16>) = lanes.pair(block);
            for (i, k) in keys.iter().enumerate() {
                let (u1, u2) =
                    Stream::new(k.seed, k.cell, k.sample, Purpose::SeaNoise).block_pair(block);
                assert_eq!(a.extract(i), normal_quantile_as241(u1), "lane {i}");
                assert_eq!(b.extract(i), normal_quantile_as241(u2), "lane {i}");
            }
            let one = NormalLanes::new(&keys[5..6], Purpose::SeaNoise);
            let (s, _): (f64, f64) = one.pair(block);
            assert_eq!(s, a.extract(5));
            let eight = NormalLanes::new(&keys[8..], Purpose::SeaNoise);
            let (e, _): (F64s<8>, F64s<8>) = eight.pair(block);
            assert_eq!(e.extract(3), a.extract(11));
        }
    }

    #[test]
    fn the_short_layout_gives_each_streams_uniform_pairs_through_as241() {
        // Cells on both sides of 2^32 (the short layout keeps the high bits), lanes 1, 8
        // and 16 wide, blocks up to the layout's 2^24, and a branch.
        let keys: Vec<SampleKey> = (0..16)
            .map(|i| SampleKey {
                seed: 0xdead_beef_0042,
                cell: if i % 3 == 0 { (1 << 32) + 5 + i } else { i / 4 },
                sample: 11 * i as u32,
            })
            .collect();
        let mut lanes = NormalLanes::short(&keys, Purpose::Noise);
        lanes.set_branch(6, 12_345);
        for block in [0u32, 1, 999, (1 << 24) - 1] {
            let (a, b): (F64s<16>, F64s<16>) = lanes.pair(u64::from(block));
            for (i, k) in keys.iter().enumerate() {
                let s = Stream::new(k.seed, k.cell, k.sample, Purpose::Noise);
                let s = if i == 6 { s.branch(12_345) } else { s };
                let (u1, u2) = s.uniform_pair(block);
                assert_eq!(a.extract(i), normal_quantile_as241(u1), "lane {i}");
                assert_eq!(b.extract(i), normal_quantile_as241(u2), "lane {i}");
            }
            let (s, _): (f64, f64) =
                NormalLanes::short(&keys[3..4], Purpose::Noise).pair(u64::from(block));
            assert_eq!(s, a.extract(3));
            let (e, _): (F64s<8>, F64s<8>) =
                NormalLanes::short(&keys[8..], Purpose::Noise).pair(u64::from(block));
            assert_eq!(e.extract(1), a.extract(9));
        }
    }

    #[test]
    fn a_lane_on_a_branch_draws_its_streams_branch_and_the_others_are_untouched() {
        let keys: Vec<SampleKey> = (0..8)
            .map(|i| SampleKey {
                seed: 99,
                cell: 2,
                sample: i,
            })
            .collect();
        let plain = NormalLanes::new(&keys, Purpose::ForceNoise);
        let mut branched = NormalLanes::new(&keys, Purpose::ForceNoise);
        branched.set_branch(3, 77);
        branched.set_branch(5, (1 << 24) - 1);
        for block in [0u64, 9, (1 << 32) - 1] {
            let (p, _): (F64s<8>, F64s<8>) = plain.pair(block);
            let (b, b2): (F64s<8>, F64s<8>) = branched.pair(block);
            for (i, k) in keys.iter().enumerate() {
                let branch = match i {
                    3 => 77,
                    5 => (1 << 24) - 1,
                    _ => 0,
                };
                let s = Stream::new(k.seed, k.cell, k.sample, Purpose::ForceNoise).branch(branch);
                let (u1, u2) = s.block_pair(block);
                assert_eq!(b.extract(i), normal_quantile_as241(u1), "lane {i}");
                assert_eq!(b2.extract(i), normal_quantile_as241(u2), "lane {i}");
                assert_eq!(b.extract(i) == p.extract(i), branch == 0, "lane {i}");
            }
        }
        // A branch of the short layout differs from the stream and from other branches.
        let s = Stream::new(99, 2, 0, Purpose::Noise);
        let draws: Vec<(f64, f64)> = [0, 1, 2, 1 << 23]
            .iter()
            .map(|&b| s.branch(b).uniform_pair(4))
            .collect();
        for i in 0..draws.len() {
            for j in 0..i {
                assert_ne!(draws[i], draws[j]);
            }
        }
        assert_eq!(s.branch(0).uniform_pair(4), s.uniform_pair(4));
    }
}
