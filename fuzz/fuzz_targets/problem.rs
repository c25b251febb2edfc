//! The solve problem (TOML): a checked problem or a refusal.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    masque_fuzz::with_file("toml", data, |p| {
        let _ = masque_fuzz::refused(masque::fem::problem::Problem::read(p));
    });
});
