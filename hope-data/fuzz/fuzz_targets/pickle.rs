//! Fuzzes the pickle reader: any input must give a value or an error, never a panic, a hang or
//! a huge allocation. Run with `cargo xtask fuzz pickle --seconds N`.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(value) = hope_data::pickle::from_slice(data) {
        // Reading a decoded meta dict must not panic either.
        let _ = hope_data::ho3d::meta::Meta::from_value(&value);
    }
});
