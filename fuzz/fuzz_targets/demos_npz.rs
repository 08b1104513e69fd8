//! Demonstration files (npz, every layout): `Ok` or an error, never a panic or an abort.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = sam_data::Demonstrations::from_reader(
        std::io::Cursor::new(data),
        "<fuzz>",
        &sam_data::LoadOptions::default(),
    );
});
