//! The VTK reader on a .vtk file (legacy ascii/binary, or XML with
//! inline, base64, appended and zlib-compressed data): a surface, a tet
//! mesh, or a refusal.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    masque_fuzz::with_file("vtk", data, |p| {
        if let Some(m) = masque_fuzz::refused(masque::io::read_surface(p)) {
            masque_fuzz::check_surface(&m);
        }
        if let Some(m) = masque_fuzz::refused(masque::io::read_tet_mesh(p)) {
            masque_fuzz::check_tets(&m);
        }
    });
});
