//! The VTK XML reader on a .vtp file (inline, base64, appended raw/base64
//! and zlib-compressed data): a surface or a refusal. (`read_tet_mesh`
//! refuses .vtp by its extension; the vtu target runs both readers.)
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    masque_fuzz::with_file("vtp", data, |p| {
        if let Some(m) = masque_fuzz::refused(masque::io::read_surface(p)) {
            masque_fuzz::check_surface(&m);
        }
    });
});
