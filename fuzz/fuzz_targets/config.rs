//! Fuzz target `config`: arbitrary bytes as a study file, through TOML parsing,
//! `Study::new` and (for tiny studies) one cell of `run_cells`. Must never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

include!("../harness.rs");

fuzz_target!(|data: &[u8]| {
    let _ = check_config(data);
});
