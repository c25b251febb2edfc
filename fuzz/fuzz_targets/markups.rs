//! Slicer's markups JSON and fiducial lists, MeshLab's picked points: the
//! same bytes through each parser; named, finite points or a refusal.
#![no_main]
use libfuzzer_sys::fuzz_target;
use masque::io::landmarks::{parse_fcsv, parse_mrk_json, parse_pp};

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    for parse in [parse_mrk_json, parse_fcsv, parse_pp] {
        match parse(&text) {
            Ok(l) => {
                assert!(!l.is_empty());
                for m in &l {
                    assert!(!m.name.is_empty());
                    assert!(m.point.coords.iter().all(|x| x.is_finite()));
                }
            }
            Err(e) => assert!(!e.trim().is_empty(), "an empty error message"),
        }
    }
});
