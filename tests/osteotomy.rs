//! Osteotomy: exact solutions, the sliding condition against an independent
//! penalty solve, sweeps against fresh solves, and the plan's checks.
use masque::fem::{self, Dirichlet, Elasticity, Material};
use masque::mesh::{generate, topology, TetMesh};
use masque::osteotomy::{Model, Plan, Sweep};
use nalgebra::{Matrix3, Point3, Rotation3, Vector3};
use std::path::Path;

/// A 10 × 10 × 20 box of tets, turned by `rot`; its bottom (z = 0) and top
/// (z = 20) faces, before turning, are bone (patch 1), the sides skin (2).
fn bar(rot: &Rotation3<f64>, cells: [usize; 3]) -> TetMesh {
    let mut m = generate::box_tets(Point3::origin(), Point3::new(10.0, 10.0, 20.0), cells);
    topology::label_boundary(&mut m, |c| {
        if c.iter().all(|p| p.z.abs() < 1e-9) || c.iter().all(|p| (p.z - 20.0).abs() < 1e-9) {
            1
        } else {
            2
        }
    });
    for p in &mut m.vertices {
        *p = rot * *p;
    }
    m
}

/// The same box with its wall x = 0 as bone (patch 1), the rest skin (2).
fn walled_bar(cells: [usize; 3]) -> TetMesh {
    let mut m = generate::box_tets(Point3::origin(), Point3::new(10.0, 10.0, 20.0), cells);
    topology::label_boundary(&mut m, |c| {
        if c.iter().all(|p| p.x.abs() < 1e-9) {
            1
        } else {
            2
        }
    });
    m
}

/// The connected piece (tet component) each node belongs to.
fn node_pieces(m: &TetMesh) -> Vec<usize> {
    let (comp, _) = topology::tet_components(m);
    let mut piece = vec![usize::MAX; m.vertices.len()];
    for (tet, &c) in m.tets.iter().zip(&comp) {
        tet.iter().for_each(|&v| piece[v] = c);
    }
    piece
}

fn plan(text: &str) -> Plan {
    Plan::from_toml(text, "plan.toml", Path::new(".")).unwrap()
}

fn v(a: Vector3<f64>) -> String {
    format!("[{}, {}, {}]", a.x, a.y, a.z)
}

/// ν = 0, top moved along the bar's axis, bottom fixed: the exact solution
/// is linear (u = δ z/L along the axis), which P1 reproduces to round-off,
/// in any orientation.
#[test]
fn axial_pull_of_a_bar_is_exact() {
    let rot = Rotation3::from_euler_angles(0.3, -0.5, 0.8);
    let mesh = bar(&rot, [2, 2, 4]);
    let axis = rot * Vector3::z();
    let p = plan(&format!(
        r#"
        [materials.default]
        E = 0.003
        nu = 0.0
        [[segment]]
        name = "top"
        select = {{ planes = [ {{ point = {}, normal = {} }} ] }}
        translate = {}
        "#,
        v(axis * 19.99),
        v(axis),
        v(axis * 2.0)
    ));
    let mut model = Model::new(&mesh, &p).unwrap();
    let u = model.solve(&p.segment).unwrap().displacement;
    for (x, ui) in mesh.vertices.iter().zip(&u) {
        let exact = axis * (2.0 * x.coords.dot(&axis) / 20.0);
        assert!((ui - exact).norm() < 1e-10, "{x}: {ui} vs {exact}");
    }
}

/// A weighted selection: the top follows half the segment's motion, so the
/// exact solution is half the full pull's.
#[test]
fn a_weighted_segment_moves_by_its_weight() {
    let mut mesh = bar(&Rotation3::identity(), [2, 2, 4]);
    let w: Vec<f64> = mesh
        .vertices
        .iter()
        .map(|p| if p.z > 19.99 { 0.5 } else { 0.0 })
        .collect();
    mesh.data
        .set_point(masque::mesh::DataArray::scalars("w", w));
    let p = plan(
        r#"
        [materials.default]
        E = 0.003
        nu = 0.0
        [[segment]]
        name = "top"
        select = { weight = "w" }
        translate = [0, 0, 2]
        "#,
    );
    let mut model = Model::new(&mesh, &p).unwrap();
    let u = model.solve(&p.segment).unwrap().displacement;
    for (x, ui) in mesh.vertices.iter().zip(&u) {
        let exact = Vector3::z() * (0.5 * 2.0 * x.z / 20.0);
        assert!((ui - exact).norm() < 1e-10, "{x}: {ui} vs {exact}");
    }
    // A weight outside [0, 1] is refused.
    let mut bad = mesh.clone();
    bad.data.set_point(masque::mesh::DataArray::scalars(
        "w",
        vec![1.5; mesh.vertices.len()],
    ));
    let e = Model::new(&bad, &p).err().unwrap().to_string();
    assert!(e.contains("outside [0, 1]"), "{e}");
}

/// Sliding, checked against an independent solve of the same problem in
/// global coordinates with the constraint n·u = n·g as a stiff penalty: the
/// two agree to the penalty's error. Part of the bottom slides; the top
/// moves obliquely and rotates; the mesh is turned so that no normal is
/// along an axis.
#[test]
fn sliding_agrees_with_a_penalty_solve() {
    let rot = Rotation3::from_euler_angles(0.4, 0.2, -0.7);
    let mesh = bar(&rot, [3, 3, 6]);
    let (ax, az) = (rot * Vector3::x(), rot * Vector3::z());
    let p = plan(&format!(
        r#"
        [materials.default]
        E = 0.003
        nu = 0.45
        [[segment]]
        name = "top"
        select = {{ planes = [ {{ point = {}, normal = {} }} ] }}
        translate = {}
        rotate = {{ angle = 4.0, axis = {}, pivot = {} }}
        [[sliding]]
        select = {{ planes = [ {{ point = {}, normal = {} }}, {{ point = {}, normal = {} }} ] }}
        "#,
        v(az * 19.99),
        v(az),
        v(ax * 1.0 + az * 1.5),
        v(ax),
        v(az * 20.0),
        v(ax * 4.9),
        v(ax),
        v(az * 0.01),
        v(-az)
    ));
    let mut model = Model::new(&mesh, &p).unwrap();
    let sliding: Vec<usize> = (0..mesh.vertices.len())
        .filter(|&i| model.frames.get(i).is_some())
        .collect();
    assert!(sliding.len() >= 8, "{} sliding nodes", sliding.len());
    let u = model.solve(&p.segment).unwrap().displacement;
    let g = model.bone_displacement(&p.segment);

    // Reference: penalty κ n nᵀ on the sliding nodes, full Dirichlet on the other bone nodes.
    let n = mesh.vertices.len();
    let lame = vec![Material::new(0.003, 0.45).unwrap().lame(); mesh.tets.len()];
    let mut fem = Elasticity::new(n, &mesh.tets).unwrap();
    let mut values = fem.assemble(&mesh.vertices, &lame, 0.0).unwrap();
    let diag_max = (0..3 * n)
        .map(|j| values[fem.pattern.col_ptr[j + 1] - 1])
        .fold(0.0, f64::max);
    let kappa = 1e8 * diag_max;
    let mut rhs = vec![0.0; 3 * n];
    let mut d = Dirichlet::new(n);
    let nz = -az; // the bottom's normal (sign does not matter for n nᵀ)
    for i in 0..n {
        if !model.bone[i] {
            continue;
        }
        if model.frames.get(i).is_some() {
            let nn: Matrix3<f64> = nz * nz.transpose();
            for r in 0..3 {
                for c in r..3 {
                    values[fem.pattern.position(i, r, i, c)] += kappa * nn[(r, c)];
                }
                rhs[3 * i + r] += kappa * nz[r] * nz.dot(&g[i]);
            }
        } else {
            d.set_node(i, g[i]);
        }
    }
    d.apply(&fem.pattern, &mut values, &mut rhs).unwrap();
    fem.factorize(&values).unwrap();
    fem.back_substitute(&mut rhs);
    let reference = fem::to_vectors(&rhs);
    let umax = u.iter().map(|x| x.norm()).fold(0.0, f64::max);
    let diff = u
        .iter()
        .zip(&reference)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(
        diff < 1e-6 * umax,
        "max difference {diff:e} (max |u| {umax})"
    );
    // The sliding nodes moved tangentially (the condition is not a clamp) and kept n·u = 0.
    let tangential = sliding
        .iter()
        .map(|&i| (u[i] - nz * nz.dot(&u[i])).norm())
        .fold(0.0, f64::max);
    assert!(tangential > 1e-3 * umax, "{tangential}");
    for &i in &sliding {
        assert!(
            nz.dot(&u[i]).abs() < 1e-12 * umax.max(1.0),
            "{}",
            nz.dot(&u[i])
        );
    }
}

/// A sweep reuses the factorisation; each value equals a fresh model's
/// solution, and translations act linearly.
#[test]
fn sweep_values_equal_fresh_solves() {
    let rot = Rotation3::identity();
    let mesh = bar(&rot, [2, 2, 4]);
    let p = plan(
        r#"
        [materials.default]
        E = 0.003
        nu = 0.45
        [[segment]]
        name = "top"
        select = { planes = [ { point = [0, 0, 19.99], normal = [0, 0, 1] } ] }
        translate = [0, 0, 0]
        "#,
    );
    let sweep = Sweep::parse("top.translate.y=0:3:1.5").unwrap();
    assert_eq!(sweep.values, vec![0.0, 1.5, 3.0]);
    let mut model = Model::new(&mesh, &p).unwrap();
    let mut last = Vec::new();
    for &x in &sweep.values {
        let segs = sweep.apply(&p.segment, x).unwrap();
        let u = model.solve(&segs).unwrap().displacement;
        let mut fresh_plan = plan(
            r#"
            [materials.default]
            E = 0.003
            nu = 0.45
            [[segment]]
            name = "top"
            select = { planes = [ { point = [0, 0, 19.99], normal = [0, 0, 1] } ] }
            "#,
        );
        fresh_plan.segment[0].translate = [0.0, x, 0.0];
        let fresh = Model::new(&mesh, &fresh_plan)
            .unwrap()
            .solve(&fresh_plan.segment)
            .unwrap()
            .displacement;
        let diff = u
            .iter()
            .zip(&fresh)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(diff < 1e-12 * (1.0 + x), "{x}: {diff:e}");
        last = u;
    }
    // Linearity: the 3 mm solution is twice the 1.5 mm one.
    let segs = sweep.apply(&p.segment, 1.5).unwrap();
    let half = model.solve(&segs).unwrap().displacement;
    let diff = last
        .iter()
        .zip(&half)
        .map(|(a, b)| (a - b * 2.0).norm())
        .fold(0.0, f64::max);
    assert!(diff < 1e-12, "{diff:e}");
}

/// The plan's checks: each names what is wrong.
#[test]
fn bad_plans_are_refused_with_their_reason() {
    let mesh = bar(&Rotation3::identity(), [2, 2, 4]);
    let head = "[materials.default]\nE = 0.003\nnu = 0.45\n";
    let err = |text: &str| -> String {
        match Plan::from_toml(&format!("{head}{text}"), "plan.toml", Path::new(".")) {
            Err(e) => e.to_string(),
            Ok(p) => match Model::new(&mesh, &p) {
                Err(e) => e.to_string(),
                Ok(_) => panic!("accepted: {text}"),
            },
        }
    };
    let e = err("[[segment]]\nname = \"a\"\nselect = { box = { min = [100, 100, 100], max = [200, 200, 200] } }\n");
    assert!(e.contains("no bone node"), "{e}");
    let e = err("[[segment]]\nname = \"a\"\nselect = { planes = [ { point = [0, 0, 19.99], normal = [0, 0, 1] } ] }\nrotate = { angle = 3, axis = [0, 0, 0] }\n");
    assert!(e.contains("zero length"), "{e}");
    let e = err(
        "[[segment]]\nname = \"a\"\nselect = { planes = [ { point = [0, 0, 19.99], normal = [0, 0, 1] } ] }\n\
         [[segment]]\nname = \"b\"\nselect = { planes = [ { point = [5, 0, 19.99], normal = [1, 0, 0] } ] }\n",
    );
    assert!(e.contains("overlaps segment 'a'"), "{e}");
    let e = err("[[segment]]\nname = \"a\"\nselect = { box = { min = [-1, -1, -1], max = [11, 11, 21] } }\n");
    assert!(e.contains("no bone stays fixed"), "{e}");
    let e = err("");
    assert!(e.contains("no [[segment]]"), "{e}");
    let seg = "[[segment]]\nname = \"a\"\nselect = { planes = [ { point = [0, 0, 19.99], normal = [0, 0, 1] } ] }\n";
    let e = err(&format!(
        "{seg}[[fissure]]\nname = \"oral\"\nplane = {{ point = [0, 0, 10], normal = [0, 0, 1] }}\nbox = {{ min = [50, 50, 50], max = [60, 60, 60] }}\n"
    ));
    assert!(e.contains("fissure[0] 'oral': no interior face"), "{e}");
    let e = err(&format!(
        "{seg}[[fissure]]\nname = \"oral\"\nplane = {{ point = [0, 0, 10], normal = [0, 0, 1] }}\nbox = {{ min = [0, 0, 0], max = [9, 9, 9] }}\npatch = 1\n"
    ));
    assert!(e.contains("is the skull patch"), "{e}");
    let e = Sweep::parse("translate.w=0:1:1").unwrap_err().to_string();
    assert!(e.contains("unknown parameter"), "{e}");
    // A mask without the bone label.
    let mut unlabelled = mesh.clone();
    unlabelled.face_patches.iter_mut().for_each(|p| *p = 2);
    let p = Plan::from_toml(
        &format!("{head}[[segment]]\nname = \"a\"\nselect = {{ planes = [ {{ point = [0, 0, 19.99], normal = [0, 0, 1] }} ] }}\n"),
        "plan.toml",
        Path::new("."),
    )
    .unwrap();
    let e = Model::new(&unlabelled, &p).err().unwrap().to_string();
    assert!(
        e.contains("no boundary faces labelled skull_patch = 1"),
        "{e}"
    );
}

/// A fissure across the whole bar (z = 10) whose bone is its side wall
/// x = 0: the upper half's bone moves, the lower half's stays. Opened, the
/// bar is two pieces each held by its own wall, so (ν = 0 or not) the
/// upper piece translates rigidly and the lower one does not move: exact.
/// The crack's two copies of each bone node at z = 10 go to their own
/// sides (the plane test z ≥ 10 alone would put both in the segment).
/// A mask opened already (the model's mesh) is not cut again.
#[test]
fn a_fissure_separates_the_tissue_exactly() {
    let mesh = walled_bar([2, 2, 4]);
    let n0 = mesh.vertices.len();
    let p = plan(
        r#"
        [materials.default]
        E = 0.003
        nu = 0.45
        [[segment]]
        name = "upper"
        select = { planes = [ { point = [0, 0, 10], normal = [0, 0, 1] } ] }
        translate = [0.5, 1, -2]
        [[fissure]]
        name = "slit"
        plane = { point = [0, 0, 10], normal = [0, 0, 1] }
        box = { min = [-1, -1, -1], max = [11, 11, 21] }
        "#,
    );
    let mut model = Model::new(&mesh, &p).unwrap();
    let opened = model.mesh.clone();
    // 2 × 2 cells × 2 triangles cut; the 9 nodes of z = 10 doubled.
    assert_eq!(model.fissure_faces, vec![8]);
    assert_eq!(opened.vertices.len(), n0 + 9);
    assert_eq!(topology::tet_components(&opened).1, 2);
    let walls = opened.face_patches.iter().filter(|&&q| q == 5).count();
    assert_eq!(walls, 16);
    let u = model.solve(&p.segment).unwrap().displacement;
    let t = Vector3::new(0.5, 1.0, -2.0);
    let piece = node_pieces(&opened);
    let top = piece[opened.tets[opened
        .tets
        .iter()
        .position(|tet| tet.iter().all(|&v| opened.vertices[v].z >= 10.0))
        .unwrap()][0]];
    for (i, ui) in u.iter().enumerate() {
        let exact = if piece[i] == top { t } else { Vector3::zeros() };
        assert!(
            (ui - exact).norm() < 1e-9,
            "node {i} at {}: {ui} vs {exact}",
            opened.vertices[i]
        );
    }
    // Opened already: not cut again, the same answer.
    let mut again = Model::new(&opened, &p).unwrap();
    assert_eq!(again.fissure_faces, vec![0]);
    assert_eq!(again.mesh.vertices.len(), opened.vertices.len());
    let u2 = again.solve(&p.segment).unwrap().displacement;
    let d = u
        .iter()
        .zip(&u2)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(d < 1e-12, "{d:e}");
}

/// A fissure ending inside the tissue: the nodes on its front keep one
/// copy, those behind it two; the boundary stays a closed manifold.
#[test]
fn a_partial_fissure_keeps_its_front_joined() {
    let mesh = generate::box_tets(Point3::origin(), Point3::new(10.0, 10.0, 20.0), [2, 2, 4]);
    let plane = |t: usize| {
        let c: Vector3<f64> = mesh.tets[t]
            .iter()
            .map(|&v| mesh.vertices[v].coords)
            .sum::<Vector3<f64>>()
            / 4.0;
        (c.x < 5.0).then_some(c.z > 10.0)
    };
    let cut = masque::mesh::crack::faces_between(&mesh, plane);
    assert_eq!(cut.len(), 4); // the x < 5 half of the plane z = 10
    let o = masque::mesh::crack::open(&mesh, &cut, 5).unwrap();
    // Doubled: the three nodes at x = 0 of z = 10 (on the outer wall); the
    // front x = 5 and beyond stay single.
    assert_eq!(o.mesh.vertices.len(), mesh.vertices.len() + 3);
    for (i, &p) in o.parent.iter().enumerate().skip(mesh.vertices.len()) {
        let x = mesh.vertices[p];
        assert!(
            x.x.abs() < 1e-12 && (x.z - 10.0).abs() < 1e-12,
            "copy {i} of {x}"
        );
    }
    // The walls are boundary faces (both sides of each opened face).
    assert_eq!(o.mesh.faces.len(), 2 * o.faces);
    assert_eq!(
        topology::boundary_faces(&o.mesh).len(),
        topology::boundary_faces(&mesh).len() + o.mesh.faces.len()
    );
    let b = topology::extract_boundary(&o.mesh);
    let topo = topology::surface_topology(&b.surface);
    assert!(
        topo.watertight && topo.manifold && topo.oriented,
        "{topo:?}"
    );
    // Still one sphere: a slit from the outside is a notch.
    assert_eq!(topo.euler_characteristic, 2);
    // An outer face is refused as a cut.
    let outer = topology::boundary_faces(&mesh)[0].nodes;
    let e = masque::mesh::crack::open(&mesh, &[outer], 5)
        .unwrap_err()
        .to_string();
    assert!(e.contains("on the boundary already"), "{e}");
}

/// A blended plane: across its band the weight is the quintic smoothstep
/// of t = d/blend + 1/2 (0 and 1 outside, ½ on the plane, s(t) + s(1 − t) = 1).
#[test]
fn a_blended_cut_fades_the_motion_smoothly() {
    let mesh = walled_bar([1, 1, 20]);
    let p = plan(
        r#"
        [materials.default]
        E = 0.003
        nu = 0.3
        [[segment]]
        name = "upper"
        select = { planes = [ { point = [0, 0, 10], normal = [0, 0, 1], blend = 4 } ] }
        translate = [0, 2, 0]
        "#,
    );
    let model = Model::new(&mesh, &p).unwrap();
    let s = |t: f64| t * t * t * (t * (6.0 * t - 15.0) + 10.0);
    for (i, x) in mesh.vertices.iter().enumerate() {
        let t = ((x.z - 10.0) / 4.0 + 0.5).clamp(0.0, 1.0);
        let w = if model.bone[i] { s(t) } else { 0.0 };
        assert!(
            (model.segments.weight[i] - w).abs() < 1e-14,
            "z = {}: {} vs {w}",
            x.z,
            model.segments.weight[i]
        );
    }
    let at = |z: f64| {
        let i = (0..mesh.vertices.len())
            .find(|&i| model.bone[i] && (mesh.vertices[i].z - z).abs() < 1e-9)
            .unwrap();
        model.segments.weight[i]
    };
    assert_eq!(at(7.0), 0.0);
    assert!((at(10.0) - 0.5).abs() < 1e-15);
    assert!((at(9.0) + at(11.0) - 1.0).abs() < 1e-14);
    assert_eq!(at(13.0), 1.0);
    let g = model.bone_displacement(&p.segment);
    let i = (0..mesh.vertices.len())
        .find(|&i| model.bone[i] && (mesh.vertices[i].z - 11.0).abs() < 1e-9)
        .unwrap();
    assert!((g[i].y - 2.0 * at(11.0)).abs() < 1e-14);
    // A negative width is refused.
    let e = Plan::from_toml(
        "[materials.default]\nE = 1\nnu = 0.3\n[[segment]]\nname = \"a\"\nselect = { planes = [ { point = [0, 0, 0], normal = [0, 0, 1], blend = -1 } ] }\n",
        "plan.toml",
        Path::new("."),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("blend must be a width"), "{e}");
}

/// A fissure whose plane (z = 11) runs through a layer of tets: the slit is
/// a staircase of faces, and the bone next to it goes with its tissue's side
/// (the record `fissure_side_slit`), not with the plane alone, on the mesh
/// and on its uniform refinement (which interpolates the record). Each
/// piece is held by its own wall, so the answer is exact on both.
#[test]
fn a_staircase_fissure_keeps_each_side_with_its_bone_under_refinement() {
    let mesh = walled_bar([2, 2, 4]);
    let p = plan(
        r#"
        [materials.default]
        E = 0.003
        nu = 0.45
        [[segment]]
        name = "upper"
        select = { planes = [ { point = [0, 0, 11], normal = [0, 0, 1] } ] }
        translate = [1, -0.5, 2]
        [[fissure]]
        name = "slit"
        plane = { point = [0, 0, 11], normal = [0, 0, 1] }
        box = { min = [-1, -1, -1], max = [11, 11, 21] }
        "#,
    );
    let model = Model::new(&mesh, &p).unwrap();
    let opened = model.mesh.clone();
    let fine = masque::mesh::refine::subdivide(&opened);
    let motion = p.segment[0].motion();
    for m in [&opened, &fine] {
        let mut model = Model::new(m, &p).unwrap();
        assert_eq!(model.fissure_faces, vec![0]);
        let u = model.solve(&p.segment).unwrap().displacement;
        assert_eq!(topology::tet_components(m).1, 2);
        let side = m.data.point("fissure_side_slit").unwrap();
        let piece = node_pieces(m);
        // The piece whose nodes are recorded above the slit.
        let up = piece[(0..m.vertices.len())
            .find(|&i| side.values.get_f64(i) > 0.5)
            .unwrap()];
        let mut some_below_plane = false;
        for (i, ui) in u.iter().enumerate() {
            let on_top = piece[i] == up;
            some_below_plane |= on_top && m.vertices[i].z < 11.0;
            let exact = if on_top {
                motion.displacement(&m.vertices[i])
            } else {
                Vector3::zeros()
            };
            assert!(
                (ui - exact).norm() < 1e-9,
                "node {i} at {}: {ui} vs {exact}",
                m.vertices[i]
            );
        }
        // The staircase dips below the plane: the plane alone would have split the upper piece's bone.
        assert!(some_below_plane);
    }
}

/// A node list, a label or a weight names the nodes the user had; a fissure
/// opened in the same run splits some of them into a copy on each side,
/// which those forms cannot tell apart (the old code moved one copy and
/// left the other: the lower lip followed the maxilla). They are refused
/// there; planes, which follow the fissure's sides, are not. Also refused:
/// a fissure whose walls would carry a label that means something else
/// (the fissure was then skipped as "open already"), and a blended
/// sliding region (it widened the region).
#[test]
fn selections_that_cannot_tell_a_slits_sides_apart_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut mesh = walled_bar([2, 2, 4]);
    let upper: Vec<usize> = (0..mesh.vertices.len())
        .filter(|&i| mesh.vertices[i].z >= 10.0 - 1e-9 && mesh.vertices[i].x.abs() < 1e-9)
        .collect();
    let list: Vec<String> = upper.iter().map(|i| i.to_string()).collect();
    std::fs::write(dir.path().join("upper.txt"), list.join(",")).unwrap();
    mesh.data.set_point(masque::mesh::DataArray::labels(
        "up",
        (0..mesh.vertices.len())
            .map(|i| i32::from(mesh.vertices[i].z >= 10.0 - 1e-9))
            .collect(),
    ));
    let head = "[materials.default]\nE = 0.003\nnu = 0.45\n";
    let slit = "[[fissure]]\nname = \"slit\"\nplane = { point = [0, 0, 10], normal = [0, 0, 1] }\nbox = { min = [-1, -1, -1], max = [11, 11, 21] }\n";
    let run = |select: &str, extra: &str| {
        let text = format!("{head}[[segment]]\nname = \"upper\"\nselect = {select}\ntranslate = [0, 1, 0]\n{extra}");
        Plan::from_toml(&text, "plan.toml", dir.path())
            .and_then(|p| Model::new(&mesh, &p).map(|_| ()))
            .map_err(|e| e.to_string())
    };
    for select in [
        "{ nodes = \"upper.txt\" }",
        "{ label = { name = \"up\", value = 1 } }",
    ] {
        let e = run(select, slit).unwrap_err();
        assert!(
            e.contains("splits it into a copy on each side"),
            "{select}: {e}"
        );
        // Without the fissure the same selection is fine.
        run(select, "").unwrap();
    }
    run(
        "{ planes = [ { point = [0, 0, 10], normal = [0, 0, 1] } ] }",
        slit,
    )
    .unwrap();
    let e = run(
        "{ planes = [ { point = [0, 0, 10], normal = [0, 0, 1] } ] }",
        &format!("{slit}patch = 4\n"),
    )
    .unwrap_err();
    assert!(e.contains("is the 'rim' label"), "{e}");
    let e = run(
        "{ planes = [ { point = [0, 0, 10], normal = [0, 0, 1] } ] }",
        "[[sliding]]\nselect = { planes = [ { point = [0, 0, 5], normal = [0, 0, -1], blend = 4 } ] }\n",
    )
    .unwrap_err();
    assert!(e.contains("takes whole nodes"), "{e}");
}

/// Landmarks say which surface they are on, and how far from it they lie:
/// a file without a surface column naming a landmark twice (a skull and a
/// face row) put the skull row on the skin; a landmark far off the mask was
/// snapped to the skin without a word.
#[test]
fn landmarks_off_their_surface_are_reported_and_ambiguous_files_refused() {
    use masque::io::landmarks::parse_csv;
    use masque::osteotomy::landmark_motions;
    let mesh = bar(&Rotation3::identity(), [2, 2, 4]);
    let p = plan(
        "[materials.default]\nE = 0.003\nnu = 0.45\n[[segment]]\nname = \"top\"\n\
         select = { planes = [ { point = [0, 0, 19.99], normal = [0, 0, 1] } ] }\ntranslate = [0, 0, 1]\n",
    );
    let mut model = Model::new(&mesh, &p).unwrap();
    let u = model.solve(&p.segment).unwrap().displacement;
    let g = model.bone_displacement(&p.segment);
    let on = parse_csv("name,x,y,z\nside,10,5,10\nfar,10,5,510\n").unwrap();
    let m = landmark_motions(&model, &on, &u, &g).unwrap();
    assert!(m[0].distance_to_skin < 1e-12, "{}", m[0].distance_to_skin);
    assert!(
        (m[1].distance_to_skin - 490.0).abs() < 1e-9,
        "{}",
        m[1].distance_to_skin
    );
    let e = parse_csv("name,x,y,z\nside,10,5,10\nside,10,5,0\n").unwrap_err();
    assert!(
        e.contains("given twice") && e.contains("surface column"),
        "{e}"
    );
    let twice = vec![on[0].clone(), on[0].clone()];
    let e = landmark_motions(&model, &twice, &u, &g)
        .unwrap_err()
        .to_string();
    assert!(e.contains("listed twice"), "{e}");
    let odd = parse_csv("name,surface,x,y,z\nside,Skull,10,5,10\n").unwrap();
    let e = landmark_motions(&model, &odd, &u, &g)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not one of skull"), "{e}");
}
