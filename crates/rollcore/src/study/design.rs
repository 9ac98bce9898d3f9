//! Sampling designs: the uniforms behind a cell's drawn parameters, as independent
//! draws, a Latin hypercube or Owen-scrambled Sobol points.

use crate::rng::{Purpose, Stream};
use crate::study::spec::Design;

/// The uniforms in (0, 1) behind `d` sampled dimensions of the `n` samples of `cell`,
/// `n × d` row-major, laid out by `design`. They depend only on (seed, cell, sample,
/// dimension), never on scheduling.
#[cfg(test)]
pub(crate) fn uniforms(design: Design, seed: u64, cell: u64, n: usize, d: usize) -> Vec<f64> {
    uniforms_range(design, seed, cell, n, d, 0..n)
}

/// The rows `range` of [`uniforms`]: the same numbers, without computing the others
/// (except a Latin hypercube's permutations, which span all `n`).
pub(crate) fn uniforms_range(
    design: Design,
    seed: u64,
    cell: u64,
    n: usize,
    d: usize,
    range: std::ops::Range<usize>,
) -> Vec<f64> {
    let m = range.len();
    let mut u = vec![0.0; m * d];
    match design {
        Design::Random => {
            for (r, j) in range.enumerate() {
                let s = Stream::new(seed, cell, j as u32, Purpose::Draws);
                for k in 0..d {
                    u[r * d + k] = s.uniform(k as u32);
                }
            }
        }
        Design::Latin => {
            for k in 0..d {
                let perm = permutation(
                    n,
                    Stream::new(seed, cell, k as u32, Purpose::LatinPermutation),
                );
                for (r, j) in range.clone().enumerate() {
                    let jitter =
                        Stream::new(seed, cell, j as u32, Purpose::Draws).uniform(k as u32);
                    u[r * d + k] = (perm[j] as f64 + jitter) / n as f64;
                }
            }
        }
        Design::Sobol => {
            let scramble = Stream::new(seed, cell, 0, Purpose::SobolScramble).word(0) as u32;
            for (r, j) in range.enumerate() {
                let s = Stream::new(seed, cell, j as u32, Purpose::Draws);
                for k in 0..d {
                    // 24 bits of scrambled Sobol, completed to full precision by a
                    // uniform jitter within the point's 2^-24 stratum.
                    let p = f64::from(sobol_burley::sample(j as u32, k as u32, scramble));
                    u[r * d + k] = p + s.uniform(k as u32) * (1.0 / (1u64 << 24) as f64);
                }
            }
        }
    }
    u
}

/// A uniformly random permutation of 0..n (Fisher–Yates on a keyed stream).
fn permutation(n: usize, s: Stream) -> Vec<u32> {
    let mut p: Vec<u32> = (0..n as u32).collect();
    for i in (1..n).rev() {
        // Multiply-shift maps 64 random bits to 0..=i with bias < 2^-32 for n < 2^32.
        let j = ((u128::from(s.word(i as u32)) * (i as u128 + 1)) >> 64) as usize;
        p.swap(i, j);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_depend_only_on_seed_cell_and_sample() {
        let a = uniforms(Design::Random, 7, 3, 8, 2);
        let b = uniforms(Design::Random, 7, 3, 16, 2);
        assert_eq!(a[..], b[..16]);
        assert_ne!(a, uniforms(Design::Random, 7, 4, 8, 2));
    }

    #[test]
    fn latin_hypercube_puts_one_sample_in_each_stratum_of_each_dimension() {
        let u = uniforms(Design::Latin, 7, 5, 50, 2);
        for k in 0..2 {
            let mut strata: Vec<usize> = (0..50).map(|j| (u[j * 2 + k] * 50.0) as usize).collect();
            strata.sort_unstable();
            assert_eq!(strata, (0..50).collect::<Vec<_>>());
        }
    }

    #[test]
    fn sobol_points_are_stratified_in_each_dimension() {
        // A (t, m, s)-net in base 2: 64 points put one in each interval of width 1/64.
        let u = uniforms(Design::Sobol, 7, 2, 64, 2);
        for k in 0..2 {
            let mut strata: Vec<usize> = (0..64).map(|j| (u[j * 2 + k] * 64.0) as usize).collect();
            strata.sort_unstable();
            assert_eq!(strata, (0..64).collect::<Vec<_>>());
        }
        assert!(u.iter().all(|&x| x > 0.0 && x < 1.0));
    }

    #[test]
    fn a_range_of_rows_is_those_rows_of_the_whole() {
        for design in [Design::Random, Design::Latin, Design::Sobol] {
            let all = uniforms(design, 7, 3, 40, 3);
            let part = uniforms_range(design, 7, 3, 40, 3, 13..29);
            assert_eq!(part[..], all[13 * 3..29 * 3], "{design:?}");
        }
    }

    #[test]
    fn latin_permutation_is_a_permutation() {
        let mut p = permutation(1000, Stream::new(1, 2, 3, Purpose::LatinPermutation));
        p.sort_unstable();
        assert_eq!(p, (0..1000).collect::<Vec<_>>());
    }
}
