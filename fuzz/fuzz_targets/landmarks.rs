//! The landmark CSV reader: named points or a refusal.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    masque_fuzz::with_file("csv", data, |p| {
        if let Some(l) = masque_fuzz::refused(masque::io::landmarks::read_csv(p)) {
            for m in &l {
                assert!(m.point.coords.iter().all(|x| x.is_finite()));
            }
        }
    });
});
