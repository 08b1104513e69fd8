//! Demonstration files in HDF5 (Minari, D4RL): `Ok` or an error, never a panic or an abort.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = sam_data::Demonstrations::from_hdf5_bytes(
        data.to_vec(),
        "<fuzz>",
        &sam_data::LoadOptions::default(),
    );
});
