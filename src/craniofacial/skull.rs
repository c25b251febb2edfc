//! Skull matching (seed 001 §4, "face-to-skull mapping"): the displacement
//! u0 that carries the reference skull volume S0 onto an unknown skull S_T
//! (the matching of §3 onto the inside of S_T), and the correspondence
//! between the reference mask's skull boundary and S0's nodes, through
//! which u0 becomes the Dirichlet data of every template's transport.

use super::cache::{Cache, Key};
use super::matched::{cached_match, MatchInfo};
use crate::error::{Error, Result};
use crate::geometry::{Domain, SignMethod, SignedDistance};
use crate::matching::{GridSpacing, MatchOptions, OntoOptions};
use crate::mesh::{labels, TetMesh, TriMesh};
use nalgebra::{Point3, Vector3};
use std::collections::HashMap;

/// The mask's skull-boundary nodes and, for each, the skull volume's node
/// at the same place.
#[derive(Clone, Debug)]
pub struct SkullNodes {
    pub mask: Vec<usize>,
    pub volume: Vec<usize>,
}

/// Pair the nodes of `mask`'s skull patch with the nodes of `volume` at the
/// same coordinates (to 1e-7 of the mask's size). A mask whose skull is not
/// the skull volume's boundary is refused: its skull boundary could not
/// follow a skull matching. `what` names the subject in the error.
pub fn skull_nodes(mask: &TetMesh, volume: &TetMesh, what: &str) -> Result<SkullNodes> {
    let mut on_skull = vec![false; mask.vertices.len()];
    for (f, &p) in mask.faces.iter().zip(&mask.face_patches) {
        if p == labels::SKULL {
            for &v in f {
                on_skull[v] = true;
            }
        }
    }
    let q = 1e-7
        * crate::mesh::bounds(&mask.vertices)
            .map(|(a, b)| (b - a).norm())
            .unwrap_or(1.0)
            .max(1e-300);
    let key = |p: &Point3<f64>| [p.x, p.y, p.z].map(|c| (c / q).round() as i64);
    let index: HashMap<[i64; 3], usize> = volume
        .vertices
        .iter()
        .enumerate()
        .map(|(i, p)| (key(p), i))
        .collect();
    let mut nodes = SkullNodes {
        mask: Vec::new(),
        volume: Vec::new(),
    };
    let mut missing = 0;
    for (v, _) in on_skull.iter().enumerate().filter(|(_, &s)| s) {
        match index.get(&key(&mask.vertices[v])) {
            Some(&j) => {
                nodes.mask.push(v);
                nodes.volume.push(j);
            }
            None => missing += 1,
        }
    }
    if nodes.mask.is_empty() || missing > 0 {
        return Err(Error::input(format!(
            "{what}: {missing} of {} nodes of the mask's skull boundary are not nodes of the skull volume; \
             the mask's skull must be the skull volume's boundary (the same vertices) for the skull \
             matching to move it",
            missing + nodes.mask.len()
        )));
    }
    Ok(nodes)
}

/// How a skull is matched.
#[derive(Clone, Debug)]
pub struct SkullOptions {
    pub divisions: f64,
    pub max_iterations: usize,
    /// Stop below this fraction of the grid spacing (`MatchOptions::stop_error`).
    pub stop_error: f64,
    /// Refactorise on Ω_k every this many steps (`MatchOptions::refactor_every`;
    /// 0: the fixed metric). The updated metric reaches the same skull on
    /// the phantom's pairs (D 0.0613 / 0.0622 both, S00 onto S07, +2.3 s) and
    /// a scanned skull unlike the reference where the fixed one stalls (the
    /// real scan at the reference's size, `masque match`: boundary error
    /// 3.12 → 1.86 mm).
    pub refactor_every: usize,
}

impl Default for SkullOptions {
    fn default() -> Self {
        SkullOptions {
            divisions: 150.0,
            max_iterations: 120,
            stop_error: 0.02,
            refactor_every: 10,
        }
    }
}

/// The signed distance to a skull: exact (pseudonormals) when it is closed
/// and manifold, else by winding numbers.
pub fn skull_distance(skull: &TriMesh) -> Result<SignedDistance> {
    SignedDistance::new(skull, SignMethod::Pseudonormal)
        .or_else(|_| SignedDistance::new(skull, SignMethod::WindingNumber))
}

/// Match the skull volume `start` onto the inside of `target` (cache unit
/// `name`, keyed by `start_key`: what `start`'s positions came from, and
/// `target_hash`): u0 on the skull volume's nodes.
pub fn match_skull(
    start: &TetMesh,
    start_key: &str,
    target: &TriMesh,
    target_hash: &str,
    opts: &SkullOptions,
    cache: &Cache,
    name: &str,
) -> Result<(MatchInfo, Vec<Vector3<f64>>)> {
    let onto = OntoOptions {
        matching: MatchOptions {
            max_iterations: opts.max_iterations,
            stop_error: opts.stop_error,
            refactor_every: opts.refactor_every,
            ..Default::default()
        },
        spacing: GridSpacing::Divisions(opts.divisions),
        align: false,
        measure: false,
        reach: Default::default(),
    };
    let key = Key::new("skull matching").with(start_key).with(target_hash);
    cached_match(name, key, start, &onto, cache, || {
        Ok((Domain::inside(skull_distance(target)?), target.clone()))
    })
}
