//! `rollcli validate`: checks a study file and prints its size without running it.

use rollcore::{DEFAULT_SAMPLES_IN_FLIGHT, memory_estimate};

use crate::cli::ValidateArgs;
use crate::commands::sweep::output_dir;
use crate::config;
use crate::failure::Failure;
use crate::{outdir, preflight};

/// Runs `rollcli validate`.
pub fn run(a: ValidateArgs) -> Result<(), Failure> {
    let study = config::load(&a.study.config, &a.study.set)?;
    let trajectories = a.trajectories || study.spec().output.trajectories;
    let samples = a.samples || study.spec().output.samples;
    config::check_memory(&a.study.config, &study, trajectories)?;
    // What `sweep` checks before its first sample, in the same words.
    let out = output_dir(&a.study.config, a.output.as_ref())?;
    outdir::survey(&out)?;
    preflight::check_mcap(&a.study.config, &study, trajectories)?;
    preflight::check_writable(&out)?;
    let size = preflight::estimate(
        &study,
        study.n_cells(),
        samples,
        trajectories.then_some(study.n_cells()),
    );
    let warning = preflight::check_space(&out, &size)?;
    let total = study.n_cells() as f64 * study.samples_per_cell() as f64;
    let mem = memory_estimate(&study, DEFAULT_SAMPLES_IN_FLIGHT, trajectories);
    let (in_flight, mib) = (mem.samples_in_flight, mem.bytes / (1024.0 * 1024.0));
    println!("{}: valid", a.study.config.display());
    println!("cells:              {}", study.n_cells());
    println!("  gain sets:        {}", study.gain_sets().len());
    for axis in study.axes() {
        println!(
            "  {:<17} {} values",
            format!("{}:", axis.key),
            axis.values.len()
        );
    }
    println!(
        "samples per cell:   {} ({:?} design)",
        study.samples_per_cell(),
        study.spec().design
    );
    println!(
        "sampled parameters: {}",
        if study.dims().is_empty() {
            "none".to_string()
        } else {
            study.dims().join(", ")
        }
    );
    println!("total samples:      {total}");
    println!("steps per sample:   {}", study.run_steps());
    println!("total sample-steps: {:.4e}", study.sample_steps());
    println!("memory needed:      about {mib:.1} MiB ({in_flight} samples in flight)");
    let free = preflight::free_bytes(&out).map_or(String::new(), |f| {
        format!("; {} free", preflight::bytes_text(f))
    });
    println!(
        "output size:        about {} into {}{free}",
        preflight::bytes_text(size.total()),
        out.display()
    );
    if let Some(w) = warning {
        eprintln!("warning: {w}");
    }
    Ok(())
}
