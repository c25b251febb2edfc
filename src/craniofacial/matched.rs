//! A matching (seed 001 §3) as a unit of a study's cache: what the study
//! keeps of it — its summary and the displacement of the start's nodes —
//! computed once per key (the start, the target and the full matching
//! options).

use super::cache::{triples, Cache, Key};
use crate::error::Result;
use crate::geometry::Domain;
use crate::matching::{match_onto, OntoOptions, Reach, SurfaceMatch};
use crate::mesh::{TetMesh, TriMesh};
use nalgebra::Vector3;

/// What a study keeps of a matching.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct MatchInfo {
    /// Boundary error (L2 of d_T over the loaded boundary), before and after.
    pub initial_error: f64,
    pub final_error: f64,
    /// The largest |d_T| over the loaded boundary's nodes after the
    /// matching: where it missed most (a nose tip), which the L2 hides.
    /// None in a templates index written before it was kept.
    #[serde(default)]
    pub final_max_abs: Option<f64>,
    pub iterations: usize,
    pub min_scaled_jacobian: f64,
    /// The descent and the distance grid.
    pub seconds: f64,
    /// How far the d_T grid was exact before the descent
    /// (`matching::match_on_grid`: its cells are made exact as the descent
    /// reads them). None in a unit written before it was kept.
    #[serde(default)]
    pub grid: Option<Reach>,
}

impl MatchInfo {
    pub fn of(sm: &SurfaceMatch) -> Self {
        let r = &sm.matched.report;
        MatchInfo {
            initial_error: r.initial_error,
            final_error: r.final_error,
            final_max_abs: Some(r.final_max_abs),
            iterations: r.iterations,
            min_scaled_jacobian: r.min_scaled_jacobian,
            seconds: r.seconds + sm.grid_seconds,
            grid: Some(sm.grid_reach),
        }
    }

    /// The identity "matching" (the reference onto itself).
    pub fn identity(min_scaled_jacobian: f64) -> Self {
        MatchInfo {
            initial_error: 0.0,
            final_error: 0.0,
            final_max_abs: Some(0.0),
            iterations: 0,
            min_scaled_jacobian,
            seconds: 0.0,
            grid: None,
        }
    }
}

/// The options a cached matching runs with and its full key: `key` with
/// the options added. What is kept does not use the boundary measure: it is
/// never computed there, and not part of the key.
fn unit_key(key: Key, onto: &OntoOptions) -> (OntoOptions, Key) {
    let onto = OntoOptions {
        measure: false,
        ..onto.clone()
    };
    // The ICP's starts screened on a subsample (`IcpOptions::screen_points`).
    let key = key.with(&format!("{onto:?}")).with("icp: screened starts");
    (onto, key)
}

/// Whether [`cached_match`] with these arguments would read its unit back.
pub fn is_cached(name: &str, key: Key, onto: &OntoOptions, cache: &Cache) -> bool {
    cache.has(name, &unit_key(key, onto).1)
}

/// The matching of `start` onto the domain and boundary surfaces that
/// `target` gives (read only when the unit must be computed), as cache unit
/// `name`. `key` names the start and the target; the options `onto` are
/// added to it here. The displacement is from `start`'s own nodes: with
/// `onto.align` it includes the similarity that pre-aligned them.
pub fn cached_match(
    name: &str,
    key: Key,
    start: &TetMesh,
    onto: &OntoOptions,
    cache: &Cache,
    target: impl FnOnce() -> Result<(Domain, TriMesh)>,
) -> Result<(MatchInfo, Vec<Vector3<f64>>)> {
    let (onto, key) = unit_key(key, onto);
    let onto = &onto;
    let (info, values) = cache.unit(name, &key, || {
        let (domain, surfaces) = target()?;
        let sm = match_onto(start, &domain, &surfaces, onto, &|_| {})?;
        let u: Vec<Vector3<f64>> = match &sm.alignment {
            // x0 ↦ T(x0) + u(T(x0)): the matched position from the start's.
            Some(a) => start
                .vertices
                .iter()
                .zip(&sm.matched.displacement)
                .map(|(x0, d)| a.transform.apply(x0) + d - x0)
                .collect(),
            None => sm.matched.displacement.clone(),
        };
        Ok((MatchInfo::of(&sm), crate::fem::to_dofs(&u)))
    })?;
    Ok((info, triples(name, &values, start.vertices.len())?))
}
