//! Config files (TOML and JSON, every config type, validated).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = sam_algos::fuzz::config(data);
});
