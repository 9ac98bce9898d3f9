//! `rollcli`: Monte Carlo robustness studies of an unbalanced-mass roll stabilizer.
//!
//! Exit codes: 0 success, 1 runtime failure (I/O, disk full), 2 bad input (usage, study
//! file, an output directory that cannot be used; nothing is written), 128 + the
//! signal's number when stopped by SIGINT (130), SIGTERM (143) or SIGHUP (129): no final
//! file, the checkpoint kept for `--resume`.
//!
//! `cli.rs` holds the command line; each subcommand is one file of `commands/`.

mod checkpoint;
mod cli;
mod commands;
mod config;
mod failure;
mod outdir;
mod output;
mod preflight;
mod progress;
mod shell;
mod signals;

use std::process::ExitCode;

use clap::Parser;

use crate::cli::{Cli, Command};
use crate::failure::Failure;

fn main() -> ExitCode {
    // Like any Unix filter, end quietly when a reader such as `head` closes the pipe,
    // instead of panicking on the next write (Rust ignores SIGPIPE by default).
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let result = match Cli::parse().command {
        Command::Sweep(a) => commands::sweep::run(a),
        Command::Merge(a) => commands::merge::run(&a),
        Command::Simulate(a) => commands::simulate::run(a),
        Command::Validate(a) => commands::validate::run(a),
        Command::Report(a) => commands::report::run(&a),
    };
    // Every message is tidied: control characters escaped, no line longer than a
    // terminal can take in (a path or value quoted from the input may be huge).
    let say =
        |e: &anyhow::Error| eprintln!("error: {}", rollcore::studyfile::tidy(&format!("{e:#}")));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(e)) => {
            say(&e);
            ExitCode::from(2)
        }
        Err(Failure::Runtime(e)) => {
            say(&e);
            ExitCode::from(1)
        }
        Err(Failure::Interrupted(sig)) => {
            eprintln!("interrupted by {}", signals::name(sig));
            ExitCode::from((128 + sig).clamp(0, 255) as u8)
        }
    }
}
