//! Fuzz target hf_model_config: the body `bodies::hf_model_config` in tests/fuzz/bodies.rs, which
//! the smoke fuzzing of tests/smoke_fuzz.rs also runs on stable in CI.
#![no_main]

#[path = "../bodies.rs"]
mod bodies;

libfuzzer_sys::fuzz_target!(|data: &[u8]| bodies::hf_model_config(data));
