//! Analytic checks of the FEM core (release-mode numerics).
use masque::fem::verify;

#[test]
fn patch_test_reproduces_affine_field() {
    let e = verify::patch_test(5, 42).unwrap();
    assert!(e < 1e-10, "patch test error {e:e}");
}

#[test]
fn manufactured_solution_converges_at_optimal_rates() {
    let r: Vec<_> = [2, 4, 8, 16]
        .iter()
        .map(|&n| verify::manufactured_errors(n).unwrap())
        .collect();
    for w in r.windows(2) {
        let l2_rate = (w[0].1 / w[1].1).log2();
        let h1_rate = (w[0].2 / w[1].2).log2();
        eprintln!(
            "h {:.4} -> {:.4}: L2 rate {l2_rate:.3}, H1 rate {h1_rate:.3}",
            w[0].0, w[1].0
        );
    }
    let last = &r[r.len() - 2..];
    let l2_rate = (last[0].1 / last[1].1).log2();
    let h1_rate = (last[0].2 / last[1].2).log2();
    assert!(l2_rate >= 1.9, "L2 rate {l2_rate}");
    assert!(h1_rate >= 0.9, "H1 rate {h1_rate}");
}

#[test]
fn lame_sphere_error_is_small_and_decreases() {
    let coarse = verify::lame_sphere(3, 8).unwrap();
    let fine = verify::lame_sphere(4, 20).unwrap();
    eprintln!("{coarse:?}\n{fine:?}");
    assert!(fine.inner_rel_error < 0.01, "{fine:?}");
    assert!(fine.inner_rel_error < coarse.inner_rel_error);
    assert!(fine.max_rel_error < coarse.max_rel_error);
}
