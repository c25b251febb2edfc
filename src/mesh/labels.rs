//! The label vocabulary: the numbers of boundary-face patches and their
//! names, stated once for the crate (the phantom writes them, `match
//! --exclude-patch` and the osteotomy plans read them) and for `meshing/`,
//! which writes the same numbers (`meshing/__init__.py` mirrors this table,
//! and its tests check it).
//!
//! | patch | name      | what                                                   |
//! |-------|-----------|--------------------------------------------------------|
//! | 1     | `skull`   | the bone under the soft tissue (Dirichlet data)         |
//! | 2     | `face`    | the skin                                               |
//! | 3     | `ears`    | the ears (left out of a matching's load, remark 3.1)   |
//! | 4     | `rim`     | where a scan or a cut plane ends the tissue (the neck) |
//! | 5     | `fissure` | the walls of a slit opened in the tissue (free)        |

//!
//! The phantom's masks also carry a cell array `muscle` (0: none), the
//! facial muscles whose overlap seed 000 scores (§2.4: recall, precision):
//!
//! | muscle | name                 |
//! |--------|----------------------|
//! | 1      | `masseter`           |
//! | 2      | `zygomaticus_major`  |
//! | 3      | `buccinator`         |
//! | 4      | `orbicularis_oris`   |
//! | 5      | `mentalis`           |

use super::TetMesh;

/// The cell array of muscle labels.
pub const MUSCLE_ARRAY: &str = "muscle";

/// Every muscle label, in number order (left and right share a label).
pub const MUSCLES: [(&str, i32); 5] = [
    ("masseter", 1),
    ("zygomaticus_major", 2),
    ("buccinator", 3),
    ("orbicularis_oris", 4),
    ("mentalis", 5),
];

pub const SKULL: i32 = 1;
pub const FACE: i32 = 2;
pub const EARS: i32 = 3;
pub const RIM: i32 = 4;
pub const FISSURE: i32 = 5;

/// Every named patch, in number order.
pub const PATCHES: [(&str, i32); 5] = [
    ("skull", SKULL),
    ("face", FACE),
    ("ears", EARS),
    ("rim", RIM),
    ("fissure", FISSURE),
];

/// The patch a name or a number stands for (`"rim"` or `"4"`); None for
/// anything else.
pub fn patch_number(name: &str) -> Option<i32> {
    PATCHES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|&(_, k)| k)
        .or_else(|| name.parse().ok())
}

/// The distinct labels of a list, in increasing order.
pub fn present(labels: impl IntoIterator<Item = i32>) -> Vec<i32> {
    let mut v: Vec<i32> = labels.into_iter().collect();
    v.sort_unstable();
    v.dedup();
    v
}

impl TetMesh {
    /// The patch labels of the mesh's labelled faces, in increasing order.
    pub fn patches_present(&self) -> Vec<i32> {
        present(self.face_patches.iter().copied())
    }

    /// The region labels of the mesh's tets (0 where it has none), in
    /// increasing order.
    pub fn regions_present(&self) -> Vec<i32> {
        present((0..self.tets.len()).map(|t| self.region(t)))
    }
}
