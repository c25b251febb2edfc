//! The stl surface reader: any bytes give a surface or a refusal.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    masque_fuzz::with_file("stl", data, |p| {
        if let Some(m) = masque_fuzz::refused(masque::io::read_surface(p)) {
            masque_fuzz::check_surface(&m);
        }
    });
});
