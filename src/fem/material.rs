//! Isotropic linear-elastic materials (seed 001 eq. 2.1: σ = 2με + λ tr(ε) I).

use crate::error::{Error, Result};
use std::collections::BTreeMap;

/// Young's modulus E (MPa) and Poisson ratio ν.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Material {
    #[serde(rename = "E")]
    pub young: f64,
    #[serde(rename = "nu")]
    pub poisson: f64,
}

impl Material {
    /// Soft tissue: E = 3 kPa = 0.003 MPa, ν = 0.45 (DESIGN.md conventions).
    pub const SOFT_TISSUE: Material = Material {
        young: 0.003,
        poisson: 0.45,
    };

    pub fn new(young: f64, poisson: f64) -> Result<Self> {
        let m = Material { young, poisson };
        m.check()?;
        Ok(m)
    }

    pub fn check(&self) -> Result<()> {
        if !(self.young.is_finite() && self.young > 0.0) {
            return Err(Error::input(format!(
                "Young's modulus E = {} must be positive",
                self.young
            )));
        }
        if !(self.poisson > -1.0 && self.poisson < 0.5) {
            return Err(Error::input(format!(
                "Poisson ratio nu = {} must lie in (-1, 0.5)",
                self.poisson
            )));
        }
        Ok(())
    }

    /// Lamé coefficients (λ, μ): λ = Eν/((1+ν)(1−2ν)), μ = E/(2(1+ν)).
    pub fn lame(&self) -> (f64, f64) {
        let (e, nu) = (self.young, self.poisson);
        (
            e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)),
            e / (2.0 * (1.0 + nu)),
        )
    }
}

/// One material per region label, with a default for unlisted regions.
#[derive(Clone, Debug)]
pub struct MaterialMap {
    pub default: Option<Material>,
    pub by_region: BTreeMap<i32, Material>,
}

impl MaterialMap {
    pub fn uniform(m: Material) -> Self {
        MaterialMap {
            default: Some(m),
            by_region: BTreeMap::new(),
        }
    }

    pub fn get(&self, region: i32) -> Option<Material> {
        self.by_region.get(&region).copied().or(self.default)
    }

    /// Lamé pair per tet; an error names the first region without a material.
    pub fn lame_per_tet(&self, regions: &[i32], n_tets: usize) -> Result<Vec<(f64, f64)>> {
        let mut cache: BTreeMap<i32, (f64, f64)> = BTreeMap::new();
        (0..n_tets)
            .map(|t| {
                let r = regions.get(t).copied().unwrap_or(0);
                if let Some(l) = cache.get(&r) {
                    return Ok(*l);
                }
                let m = self.get(r).ok_or_else(|| {
                    Error::input(format!("tet {t} has region {r}, which has no material (and no default material is given)"))
                })?;
                m.check()?;
                cache.insert(r, m.lame());
                Ok(m.lame())
            })
            .collect()
    }
}
