//! Instruction-set dispatch: each kernel compiled once per instruction set, chosen at run
//! time.
//!
//! [`Isa::detect`] picks the widest instruction set the CPU has; every choice gives the
//! same bits (the kernels fuse a multiply and an add only where they say so, with
//! [`crate::lane::Lane::mul_add`], rounded once on every path, and what they compute lane
//! by lane depends on that lane's value alone), so results do not depend on the machine.
//! A portable binary needs no `-C target-cpu`.

use serde::{Deserialize, Serialize};

use crate::kernel::{Kernel, PathEnd, PathSpec, SampleMetrics, Score};
use crate::lane::F64s;
use crate::sample::{SampleParams, SimSettings};

/// An instruction set the kernel is compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Isa {
    /// One sample at a time, `f64` lanes (the reference path).
    Scalar,
    /// The target's baseline vectors (SSE2 on x86-64), 8 samples per lane group.
    Baseline,
    /// AVX2 with FMA, 16 samples per lane group (four registers: enough independent
    /// work to hide the latency of the RK4 stages).
    Avx2,
    /// AVX-512F (with FMA, as every AVX-512 CPU has), 16 samples per lane group.
    Avx512,
}

impl Isa {
    /// Every instruction set, narrowest first.
    pub const ALL: [Isa; 4] = [Isa::Scalar, Isa::Baseline, Isa::Avx2, Isa::Avx512];

    /// Whether this CPU can run it.
    pub fn is_available(self) -> bool {
        match self {
            Isa::Scalar | Isa::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The widest instruction set this CPU has.
    pub fn detect() -> Isa {
        Isa::ALL
            .into_iter()
            .rev()
            .find(|i| i.is_available())
            .unwrap_or(Isa::Scalar)
    }

    /// Samples advanced together.
    pub fn lanes(self) -> usize {
        match self {
            Isa::Scalar => 1,
            Isa::Baseline => 8,
            Isa::Avx2 => 16,
            Isa::Avx512 => 16,
        }
    }

    /// Lower-case name, as in `--isa`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Baseline => "baseline",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }
}

/// Runs `params` on `kernel` with instruction set `isa` (falls back to [`Isa::Baseline`]
/// if the CPU lacks it); one [`SampleMetrics`] per sample, identical for every `isa`.
pub(crate) fn run(
    isa: Isa,
    kernel: Kernel,
    sim: &SimSettings,
    params: &[SampleParams],
) -> Vec<SampleMetrics> {
    match isa {
        Isa::Scalar => kernel.run::<f64>(sim, params),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU has AVX-512F and FMA (checked just now).
        Isa::Avx512 if isa.is_available() => unsafe { avx512(kernel, sim, params) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU has AVX2 and FMA (checked just now).
        Isa::Avx2 if isa.is_available() => unsafe { avx2(kernel, sim, params) },
        _ => kernel.run::<F64s<8>>(sim, params),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn avx2(kernel: Kernel, sim: &SimSettings, params: &[SampleParams]) -> Vec<SampleMetrics> {
    kernel.run::<F64s<16>>(sim, params)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn avx512(kernel: Kernel, sim: &SimSettings, params: &[SampleParams]) -> Vec<SampleMetrics> {
    kernel.run::<F64s<16>>(sim, params)
}

/// Splitting's paths on instruction set `isa` (see [`crate::kernel::run_paths`]).
pub(crate) fn run_paths(
    isa: Isa,
    sim: &SimSettings,
    score: Score,
    params: &[SampleParams],
    specs: &[PathSpec<'_>],
) -> Vec<(SampleMetrics, PathEnd)> {
    match isa {
        Isa::Scalar => paths_on::<f64>(sim, score, params, specs),
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 if isa.is_available() => unsafe { paths_avx512(sim, score, params, specs) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 if isa.is_available() => unsafe { paths_avx2(sim, score, params, specs) },
        _ => paths_on::<F64s<8>>(sim, score, params, specs),
    }
}

#[inline(always)]
fn paths_on<L: crate::lane::Lane>(
    sim: &SimSettings,
    score: Score,
    params: &[SampleParams],
    specs: &[PathSpec<'_>],
) -> Vec<(SampleMetrics, PathEnd)> {
    let mut out = Vec::with_capacity(params.len());
    for (p, s) in params.chunks(L::LANES).zip(specs.chunks(L::LANES)) {
        out.extend(crate::kernel::detailed::run_paths::<L, _>(
            sim,
            score,
            p,
            s,
            &mut crate::kernel::NoObserver,
        ));
    }
    out
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn paths_avx2(
    sim: &SimSettings,
    score: Score,
    params: &[SampleParams],
    specs: &[PathSpec<'_>],
) -> Vec<(SampleMetrics, PathEnd)> {
    paths_on::<F64s<16>>(sim, score, params, specs)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn paths_avx512(
    sim: &SimSettings,
    score: Score,
    params: &[SampleParams],
    specs: &[PathSpec<'_>],
) -> Vec<(SampleMetrics, PathEnd)> {
    paths_on::<F64s<16>>(sim, score, params, specs)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// 37 samples (every lane width's tail) mixing ramps, estimate errors, saturation and
    /// capsizes.
    pub(crate) fn mixed_batch() -> Vec<SampleParams> {
        (0..37)
            .map(|i| {
                let mut p = SampleParams::paper_case(
                    0.3 + 0.05 * i as f64,
                    0.8 + 0.5 * i as f64,
                    0.1 * i as f64,
                );
                p.actuator.omega_max = 0.05 + 0.01 * i as f64;
                p.wave.ramp_time = if i % 3 == 0 { 0.5 } else { 0.0 };
                p.estimate = p.wave;
                p.estimate.amplitude = p.wave.amplitude * if i % 5 == 0 { 0.9 } else { 1.0 };
                if i % 4 == 1 {
                    // A weak actuator near resonance: saturates, and capsizes.
                    p.actuator.omega_max = 0.01;
                    p.wave.omega = 0.9;
                    p.wave.amplitude = 1.0;
                    p.estimate = p.wave;
                }
                p
            })
            .collect()
    }

    #[test]
    fn every_available_instruction_set_gives_the_scalar_bits() {
        let sim = SimSettings::new(1e-3, 10.0);
        let params = mixed_batch();
        let reference = Kernel::Paper.run_on(Isa::Scalar, &sim, &params);
        assert!(
            reference.iter().any(|m| m.capsized)
                && reference.iter().any(|m| m.saturated_fraction > 0.0)
        );
        for isa in Isa::ALL.into_iter().filter(|i| i.is_available()) {
            assert_eq!(
                Kernel::Paper.run_on(isa, &sim, &params),
                reference,
                "{isa:?}"
            );
        }
    }
}
