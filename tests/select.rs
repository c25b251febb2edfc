//! The selection vocabulary (`mesh::select`): its forms agree where they
//! mean the same nodes.

use masque::mesh::generate;
use masque::mesh::select::{Context, Plane, Select};
use nalgebra::Point3;

/// A sharp plane and the half-space it bounds select the same nodes, nodes
/// on the plane (to round-off) in: on a box with coordinates 0.1 … 0.7, a
/// new user found nine planes through its nodes where they disagreed.
#[test]
fn sharp_planes_and_half_spaces_select_the_same_nodes() {
    let m = generate::box_tets(
        Point3::new(0.1, 0.1, 0.1),
        Point3::new(0.7, 0.7, 0.7),
        [6, 6, 6],
    );
    let ctx = Context::new(&m);
    let mut tried = 0;
    for point in [
        [0.3, 0.4, 0.0],
        [0.2, 0.5, 0.3],
        [0.7, 0.1, 0.4],
        [0.1, 0.3, 0.6],
    ] {
        for normal in [
            [1.0, 1.0, 0.0],
            [1.0, -1.0, 0.0],
            [1.0, 1.0, 1.0],
            [0.0, 1.0, -1.0],
            [2.0, 1.0, 0.0],
        ] {
            let half = Select::HalfSpace { point, normal }
                .nodes(&ctx, "h")
                .unwrap();
            let planes = Select::Planes(vec![Plane {
                point,
                normal,
                blend: 0.0,
            }])
            .nodes(&ctx, "p")
            .unwrap();
            let differ = half.iter().zip(&planes).filter(|(a, b)| a != b).count();
            assert_eq!(
                differ, 0,
                "point {point:?}, normal {normal:?}: {differ} nodes differ"
            );
            tried += 1;
        }
    }
    assert_eq!(tried, 20);
}
