//! The radial kernels of a thin-plate spline (seed 000 eq. 2), several
//! centres at a time, and the weighted moments of moving least squares
//! (seed 002 eqs. 5, 8), several points at a time. The formulas — ln, φ,
//! the radial sum Σ w_i φ(‖p − x_i‖), a column of Φ, the MLS moments — are
//! written once, over the small [`Lanes`] trait, and compiled three times:
//! for AVX-512 and for AVX2 + FMA (chosen at run time, when the CPU has
//! them) and for `wide`'s portable f64x4 (SSE2). Each sum runs in one fixed order, so a
//! machine gives the same bits for any thread count; the two paths differ
//! by the round-off of fused multiply-adds (≤ 1e-15 relative).

use super::Kernel;
use nalgebra::{Point3, Vector3};
use wide::{f64x4, u64x4, CmpGt};

/// N f64 lanes and the operations the kernels need.
pub(crate) trait Lanes: Copy {
    const N: usize;
    fn splat(x: f64) -> Self;
    /// The first N values of `s` (`s.len()` ≥ N).
    fn load(s: &[f64]) -> Self;
    /// The lanes into the first N values of `out`.
    fn store(self, out: &mut [f64]);
    fn add(self, b: Self) -> Self;
    fn sub(self, b: Self) -> Self;
    fn mul(self, b: Self) -> Self;
    fn div(self, b: Self) -> Self;
    /// self · b + c (fused where the CPU has FMA).
    fn mul_add(self, b: Self, c: Self) -> Self;
    fn sqrt(self) -> Self;
    /// x = 2^e m for x ≥ 0: (m in [1, 2), e), e read from the bits with the
    /// 2⁵² trick (no integer-to-float conversion). x = 0 gives (1, −1023).
    fn frexp(self) -> (Self, Self);
    /// self > b ? then : otherwise, lane by lane.
    fn select_gt(self, b: Self, then: Self, otherwise: Self) -> Self;
    /// Whether self > b in any lane.
    fn any_gt(self, b: Self) -> bool;
    /// The lanes' sum, pairwise in one fixed order.
    #[inline(always)]
    fn sum(self) -> f64 {
        let mut a = [0.0; 8];
        self.store(&mut a);
        let mut width = Self::N;
        while width > 1 {
            width /= 2;
            for i in 0..width {
                a[i] = a[2 * i] + a[2 * i + 1];
            }
        }
        a[0]
    }
}

const MANTISSA: u64 = 0x000f_ffff_ffff_ffff;
const ONE_BITS: u64 = 0x3ff0_0000_0000_0000;
const TWO52_BITS: u64 = 0x4330_0000_0000_0000;
const TWO52_PLUS_BIAS: f64 = 4503599627370496.0 + 1023.0;

impl Lanes for f64x4 {
    const N: usize = 4;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        f64x4::splat(x)
    }
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        f64x4::from([s[0], s[1], s[2], s[3]])
    }
    #[inline(always)]
    fn store(self, out: &mut [f64]) {
        out[..4].copy_from_slice(&self.to_array());
    }
    #[inline(always)]
    fn add(self, b: Self) -> Self {
        self + b
    }
    #[inline(always)]
    fn sub(self, b: Self) -> Self {
        self - b
    }
    #[inline(always)]
    fn mul(self, b: Self) -> Self {
        self * b
    }
    #[inline(always)]
    fn div(self, b: Self) -> Self {
        self / b
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        f64x4::mul_add(self, b, c)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64x4::sqrt(self)
    }
    #[inline(always)]
    fn frexp(self) -> (Self, Self) {
        let bits: u64x4 = bytemuck::cast(self);
        let e: f64x4 = bytemuck::cast(u64x4::splat(TWO52_BITS) | (bits >> 52));
        let m: f64x4 = bytemuck::cast((bits & u64x4::splat(MANTISSA)) | u64x4::splat(ONE_BITS));
        (m, e - f64x4::splat(TWO52_PLUS_BIAS))
    }
    #[inline(always)]
    fn select_gt(self, b: Self, then: Self, otherwise: Self) -> Self {
        self.cmp_gt(b).blend(then, otherwise)
    }
    #[inline(always)]
    fn any_gt(self, b: Self) -> bool {
        self.cmp_gt(b).any()
    }
}

/// A path's entry points: the generic formulas compiled with the path's
/// target features (the `Lanes` methods, `inline(always)`, inline into
/// them, and with them the intrinsics).
#[cfg(target_arch = "x86_64")]
macro_rules! entry_points {
    ($lanes:ty, $features:literal) => {
        #[target_feature(enable = $features)]
        pub(crate) unsafe fn radial(soa: &Soa, kernel: Kernel, p: &Point3<f64>) -> Vector3<f64> {
            super::radial::<$lanes>(soa, kernel, p)
        }

        #[target_feature(enable = $features)]
        pub(crate) unsafe fn column(
            c: &Coordinates,
            kernel: Kernel,
            p: &Point3<f64>,
            out: &mut [f64],
        ) {
            super::column::<$lanes>(c, kernel, p, out)
        }

        #[target_feature(enable = $features)]
        pub(crate) unsafe fn moments(
            h: &Handles,
            w: Weight,
            inv_radius: &[f64; CHUNK],
            v: &[Point3<f64>; CHUNK],
            spread: bool,
            out: &mut [Moments; CHUNK],
        ) {
            match spread {
                true => super::moments::<$lanes, true>(h, w, inv_radius, v, out),
                false => super::moments::<$lanes, false>(h, w, inv_radius, v, out),
            }
        }

        #[target_feature(enable = $features)]
        pub(crate) unsafe fn kth_nearest(h: &Handles, v: &[Point3<f64>; CHUNK]) -> [f64; CHUNK] {
            super::kth_nearest::<$lanes>(h, v)
        }

        #[target_feature(enable = $features)]
        pub(crate) unsafe fn polar(
            x: &[[f64; 9]; CHUNK],
            out: &mut [[f64; 9]; CHUNK],
            converged: &mut [bool; CHUNK],
        ) {
            super::polar::<$lanes>(x, out, converged)
        }

        #[cfg(test)]
        #[target_feature(enable = $features)]
        pub(crate) unsafe fn ln(x: &[f64], out: &mut [f64]) {
            super::ln(<$lanes>::load(x)).store(out)
        }
    };
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;
    use std::arch::x86_64::*;

    /// Four lanes in a 256-bit register. Private to this module, so that it
    /// is only built inside the functions compiled with `avx2,fma` (below),
    /// which run only after the CPU was asked.
    #[derive(Clone, Copy)]
    struct Avx2(__m256d);

    // SAFETY (every method): an `Avx2` exists only inside the
    // `#[target_feature(enable = "avx2,fma")]` functions of this module,
    // which run only where `detected()` said the CPU has both.
    impl Lanes for Avx2 {
        const N: usize = 4;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            unsafe { Avx2(_mm256_set1_pd(x)) }
        }
        #[inline(always)]
        fn load(s: &[f64]) -> Self {
            assert!(s.len() >= 4);
            unsafe { Avx2(_mm256_loadu_pd(s.as_ptr())) }
        }
        #[inline(always)]
        fn store(self, out: &mut [f64]) {
            assert!(out.len() >= 4);
            unsafe { _mm256_storeu_pd(out.as_mut_ptr(), self.0) };
        }
        #[inline(always)]
        fn add(self, b: Self) -> Self {
            unsafe { Avx2(_mm256_add_pd(self.0, b.0)) }
        }
        #[inline(always)]
        fn sub(self, b: Self) -> Self {
            unsafe { Avx2(_mm256_sub_pd(self.0, b.0)) }
        }
        #[inline(always)]
        fn mul(self, b: Self) -> Self {
            unsafe { Avx2(_mm256_mul_pd(self.0, b.0)) }
        }
        #[inline(always)]
        fn div(self, b: Self) -> Self {
            unsafe { Avx2(_mm256_div_pd(self.0, b.0)) }
        }
        #[inline(always)]
        fn mul_add(self, b: Self, c: Self) -> Self {
            unsafe { Avx2(_mm256_fmadd_pd(self.0, b.0, c.0)) }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            unsafe { Avx2(_mm256_sqrt_pd(self.0)) }
        }
        #[inline(always)]
        fn frexp(self) -> (Self, Self) {
            unsafe {
                let bits = _mm256_castpd_si256(self.0);
                let e = _mm256_or_si256(
                    _mm256_srli_epi64::<52>(bits),
                    _mm256_set1_epi64x(TWO52_BITS as i64),
                );
                let m = _mm256_or_si256(
                    _mm256_and_si256(bits, _mm256_set1_epi64x(MANTISSA as i64)),
                    _mm256_set1_epi64x(ONE_BITS as i64),
                );
                (
                    Avx2(_mm256_castsi256_pd(m)),
                    Avx2(_mm256_sub_pd(
                        _mm256_castsi256_pd(e),
                        _mm256_set1_pd(TWO52_PLUS_BIAS),
                    )),
                )
            }
        }
        #[inline(always)]
        fn select_gt(self, b: Self, then: Self, otherwise: Self) -> Self {
            unsafe {
                let mask = _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, b.0);
                Avx2(_mm256_blendv_pd(otherwise.0, then.0, mask))
            }
        }
        #[inline(always)]
        fn any_gt(self, b: Self) -> bool {
            unsafe { _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(self.0, b.0)) != 0 }
        }
    }

    /// Whether this CPU runs the AVX2 + FMA path (cached by std).
    pub(crate) fn detected() -> bool {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }

    entry_points!(Avx2, "avx2,fma");
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::*;
    use std::arch::x86_64::*;

    /// Eight lanes in a 512-bit register, private as `Avx2` is; built only
    /// inside the functions compiled with `avx512f` (below).
    #[derive(Clone, Copy)]
    struct Avx512(__m512d);

    // SAFETY (every method): as for `Avx2`, with `avx512f`.
    impl Lanes for Avx512 {
        const N: usize = 8;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            unsafe { Avx512(_mm512_set1_pd(x)) }
        }
        #[inline(always)]
        fn load(s: &[f64]) -> Self {
            assert!(s.len() >= 8);
            unsafe { Avx512(_mm512_loadu_pd(s.as_ptr())) }
        }
        #[inline(always)]
        fn store(self, out: &mut [f64]) {
            assert!(out.len() >= 8);
            unsafe { _mm512_storeu_pd(out.as_mut_ptr(), self.0) };
        }
        #[inline(always)]
        fn add(self, b: Self) -> Self {
            unsafe { Avx512(_mm512_add_pd(self.0, b.0)) }
        }
        #[inline(always)]
        fn sub(self, b: Self) -> Self {
            unsafe { Avx512(_mm512_sub_pd(self.0, b.0)) }
        }
        #[inline(always)]
        fn mul(self, b: Self) -> Self {
            unsafe { Avx512(_mm512_mul_pd(self.0, b.0)) }
        }
        #[inline(always)]
        fn div(self, b: Self) -> Self {
            unsafe { Avx512(_mm512_div_pd(self.0, b.0)) }
        }
        #[inline(always)]
        fn mul_add(self, b: Self, c: Self) -> Self {
            unsafe { Avx512(_mm512_fmadd_pd(self.0, b.0, c.0)) }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            unsafe { Avx512(_mm512_sqrt_pd(self.0)) }
        }
        #[inline(always)]
        fn frexp(self) -> (Self, Self) {
            unsafe {
                let bits = _mm512_castpd_si512(self.0);
                let e = _mm512_or_si512(
                    _mm512_srli_epi64::<52>(bits),
                    _mm512_set1_epi64(TWO52_BITS as i64),
                );
                let m = _mm512_or_si512(
                    _mm512_and_si512(bits, _mm512_set1_epi64(MANTISSA as i64)),
                    _mm512_set1_epi64(ONE_BITS as i64),
                );
                (
                    Avx512(_mm512_castsi512_pd(m)),
                    Avx512(_mm512_sub_pd(
                        _mm512_castsi512_pd(e),
                        _mm512_set1_pd(TWO52_PLUS_BIAS),
                    )),
                )
            }
        }
        #[inline(always)]
        fn select_gt(self, b: Self, then: Self, otherwise: Self) -> Self {
            unsafe {
                let mask = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(self.0, b.0);
                Avx512(_mm512_mask_blend_pd(mask, otherwise.0, then.0))
            }
        }
        #[inline(always)]
        fn any_gt(self, b: Self) -> bool {
            unsafe { _mm512_cmp_pd_mask::<_CMP_GT_OQ>(self.0, b.0) != 0 }
        }
    }

    /// Whether this CPU runs the AVX-512 path (cached by std).
    pub(crate) fn detected() -> bool {
        is_x86_feature_detected!("avx512f")
    }

    entry_points!(Avx512, "avx512f");
}

/// Which path runs the kernels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Path {
    /// AVX-512F, eight lanes, where the CPU has it.
    Avx512,
    /// AVX2 + FMA, four lanes, where the CPU has them.
    Avx2,
    /// `wide`'s f64x4 (SSE2 on x86-64).
    Portable,
}

impl Path {
    /// The fastest path this CPU runs.
    pub(crate) fn best() -> Path {
        #[cfg(target_arch = "x86_64")]
        if avx512::detected() {
            return Path::Avx512;
        }
        #[cfg(target_arch = "x86_64")]
        if avx2::detected() {
            return Path::Avx2;
        }
        Path::Portable
    }

    /// Every path this CPU runs (for tests that compare them).
    #[cfg(test)]
    pub(crate) fn all() -> Vec<Path> {
        let mut paths = vec![Path::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            if avx2::detected() {
                paths.push(Path::Avx2);
            }
            if avx512::detected() {
                paths.push(Path::Avx512);
            }
        }
        paths
    }
}

/// ln x for x ≥ 0 to 3e-16 relative (`wide`'s own ln is NaN below 1e-30 and
/// 1e-13 off): x = 2^e m with m in [√½, √2), ln m = 2 atanh s =
/// 2 (s + s³/3 + s⁵/5 + …), s = (m − 1)/(m + 1), |s| ≤ 0.172, through s¹⁹
/// (the next term is below 1e-17). ln 0 is a finite −709.
#[inline(always)]
fn ln<L: Lanes>(x: L) -> L {
    let c = L::splat;
    let (mantissa, exponent) = x.frexp();
    let sqrt2 = c(std::f64::consts::SQRT_2);
    let m = mantissa.select_gt(sqrt2, mantissa.mul(c(0.5)), mantissa);
    let e = mantissa.select_gt(sqrt2, exponent.add(c(1.0)), exponent);
    let s = m.sub(c(1.0)).div(m.add(c(1.0)));
    // Σ_{k=0}^{9} z^k/(2k + 1) by Estrin's scheme: four multiply-adds deep
    // instead of Horner's nine (the sum is latency-bound).
    let z = s.mul(s);
    let pair = |k: usize| c(1.0 / (2 * k + 3) as f64).mul_add(z, c(1.0 / (2 * k + 1) as f64));
    let (p0, p1, p2, p3, p4) = (pair(0), pair(2), pair(4), pair(6), pair(8));
    let z2 = z.mul(z);
    let z4 = z2.mul(z2);
    let z8 = z4.mul(z4);
    let low = p3.mul_add(z2, p2).mul_add(z4, p1.mul_add(z2, p0));
    let series = p4.mul_add(z8, low);
    e.mul_add(c(std::f64::consts::LN_2), c(2.0).mul(s).mul(series))
}

/// φ as a function of r² (r² log r = ½ r² ln r²; at r² = 0, ln is a finite
/// −709 and φ is 0).
#[inline(always)]
fn phi<L: Lanes>(kernel: Kernel, r2: L) -> L {
    match kernel {
        Kernel::ThinPlate => L::splat(0.5).mul(r2).mul(ln(r2)),
        Kernel::Biharmonic => L::splat(0.0).sub(r2.sqrt()),
        Kernel::Triharmonic => r2.mul(r2.sqrt()),
    }
}

/// ‖p − x_i‖² for the N centres from `i`.
#[inline(always)]
fn distance2<L: Lanes>(c: &Coordinates, i: usize, p: [L; 3]) -> L {
    let dx = p[0].sub(L::load(&c.x[i..]));
    let dy = p[1].sub(L::load(&c.y[i..]));
    let dz = p[2].sub(L::load(&c.z[i..]));
    dz.mul_add(dz, dy.mul_add(dy, dx.mul(dx)))
}

fn splat3<L: Lanes>(p: &Point3<f64>) -> [L; 3] {
    [L::splat(p.x), L::splat(p.y), L::splat(p.z)]
}

/// Two blocks of N centres per step, each with its own sums: two
/// independent chains for the CPU to overlap.
#[inline(always)]
fn radial<L: Lanes>(soa: &Soa, kernel: Kernel, p: &Point3<f64>) -> Vector3<f64> {
    let q = splat3::<L>(p);
    let mut acc = [[L::splat(0.0); 3]; 2];
    for i in (0..soa.centres.x.len()).step_by(2 * L::N) {
        for (b, acc) in acc.iter_mut().enumerate() {
            let j = i + b * L::N;
            let phi = phi(kernel, distance2(&soa.centres, j, q));
            for (k, a) in acc.iter_mut().enumerate() {
                *a = L::load(&soa.weights[k][j..]).mul_add(phi, *a);
            }
        }
    }
    let total = |k: usize| acc[0][k].add(acc[1][k]).sum();
    Vector3::new(total(0), total(1), total(2))
}

#[inline(always)]
fn column<L: Lanes>(c: &Coordinates, kernel: Kernel, p: &Point3<f64>, out: &mut [f64]) {
    let q = splat3::<L>(p);
    let mut values = [0.0; 8];
    for (i, chunk) in (0..c.x.len()).step_by(L::N).zip(out.chunks_mut(L::N)) {
        phi(kernel, distance2(c, i, q)).store(&mut values);
        chunk.copy_from_slice(&values[..chunk.len()]);
    }
}

/// Columns are padded to a multiple of this: two blocks of the widest
/// lanes.
const PAD: usize = 16;

/// Points as three columns padded with copies of the first to a multiple of
/// [`PAD`].
#[derive(Clone, Debug, Default)]
pub(crate) struct Coordinates {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
}

impl Coordinates {
    pub(crate) fn new(points: &[Point3<f64>]) -> Self {
        let padded = |k: usize| -> Vec<f64> {
            let mut v: Vec<f64> = points.iter().map(|p| p[k]).collect();
            v.resize(
                points.len().div_ceil(PAD) * PAD,
                points.first().map_or(0.0, |p| p[k]),
            );
            v
        };
        Coordinates {
            x: padded(0),
            y: padded(1),
            z: padded(2),
        }
    }

    /// φ(‖p − x_i‖) for every point x_i, into `out` (its length: the
    /// number of points).
    pub(crate) fn column(&self, path: Path, kernel: Kernel, p: &Point3<f64>, out: &mut [f64]) {
        match path {
            // SAFETY: a path is chosen only where the CPU has it.
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 => unsafe { avx512::column(self, kernel, p, out) },
            #[cfg(target_arch = "x86_64")]
            Path::Avx2 => unsafe { avx2::column(self, kernel, p, out) },
            _ => column::<f64x4>(self, kernel, p, out),
        }
    }
}

/// A spline's centres and weights as padded columns (weight 0 in the
/// padding), for the radial sums of [`Soa::radial`].
#[derive(Clone, Debug, Default)]
pub(crate) struct Soa {
    centres: Coordinates,
    weights: [Vec<f64>; 3],
}

impl Soa {
    pub(crate) fn new(centres: &[Point3<f64>], weights: &[Vector3<f64>]) -> Self {
        let padded = |k: usize| -> Vec<f64> {
            let mut v: Vec<f64> = weights.iter().map(|w| w[k]).collect();
            v.resize(weights.len().div_ceil(PAD) * PAD, 0.0);
            v
        };
        Soa {
            centres: Coordinates::new(centres),
            weights: [padded(0), padded(1), padded(2)],
        }
    }

    /// Σ_i w_i φ(‖p − x_i‖), in one fixed order.
    pub(crate) fn radial(&self, path: Path, kernel: Kernel, p: &Point3<f64>) -> Vector3<f64> {
        match path {
            // SAFETY: a path is chosen only where the CPU has it.
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 => unsafe { avx512::radial(self, kernel, p) },
            #[cfg(target_arch = "x86_64")]
            Path::Avx2 => unsafe { avx2::radial(self, kernel, p) },
            _ => radial::<f64x4>(self, kernel, p),
        }
    }
}

/// The weight of a handle at distance r from the point deformed, R the
/// effect radius of seed 002 eq. 11 (given per point as 1/R).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Weight {
    /// Wendland's C2 function ψ₃,₁(x) = (1 − x)⁴ (4x + 1), x = r/R.
    Wendland,
    /// The seed's printed eq. 11, (1 − x)⁴ (1 + x), x = r/R.
    Seed,
    /// 1/r² (Schaefer et al. 2006, α = 1): infinite at a handle.
    InverseSquare,
}

/// w(r) from r², lane by lane.
#[inline(always)]
fn weight<L: Lanes>(w: Weight, inv_radius: L, r2: L) -> L {
    match w {
        Weight::Wendland => compact(r2, inv_radius, 4.0),
        Weight::Seed => compact(r2, inv_radius, 1.0),
        Weight::InverseSquare => L::splat(1.0).div(r2),
    }
}

/// (1 − x)₊⁴ (a x + 1), x = r/R (a function, not a closure: see [`minus`]).
#[inline(always)]
fn compact<L: Lanes>(r2: L, inv_radius: L, a: f64) -> L {
    let c = L::splat;
    let x = r2.sqrt().mul(inv_radius);
    let t = x.select_gt(c(1.0), c(0.0), c(1.0).sub(x));
    let t2 = t.mul(t);
    t2.mul(t2).mul(x.mul_add(c(a), c(1.0)))
}

/// Points go through the MLS sums this many at a time, one per lane (two
/// registers of four lanes, or one of eight).
pub(crate) const CHUNK: usize = 8;

/// The handles p_i ↦ q_i of a moving least squares deformation.
#[derive(Clone, Debug, Default)]
pub(crate) struct Handles {
    from: Vec<[f64; 3]>,
    to: Vec<[f64; 3]>,
}

/// How many nearest handles [`Handles::kth_nearest`] ranks.
pub(crate) const NEAREST: usize = 10;

impl Handles {
    pub(crate) fn new(from: &[Point3<f64>], to: &[Point3<f64>]) -> Self {
        Handles {
            from: from.iter().map(|p| [p.x, p.y, p.z]).collect(),
            to: to.iter().map(|p| [p.x, p.y, p.z]).collect(),
        }
    }

    /// The weighted moments of the handles about each of [`CHUNK`] points,
    /// each point's sums over the handles in their order (so a point's
    /// moments do not depend on the points beside it). `pp`, the spread
    /// Σ w_i d_i d_iᵀ, only with `spread` (the affine fit needs it, the
    /// rigid one not); zero otherwise.
    pub(crate) fn moments(
        &self,
        path: Path,
        w: Weight,
        inv_radius: &[f64; CHUNK],
        v: &[Point3<f64>; CHUNK],
        spread: bool,
    ) -> [Moments; CHUNK] {
        let mut out = [Moments::default(); CHUNK];
        match (path, spread) {
            // SAFETY: a path is chosen only where the CPU has it.
            #[cfg(target_arch = "x86_64")]
            (Path::Avx512, _) => unsafe {
                avx512::moments(self, w, inv_radius, v, spread, &mut out)
            },
            #[cfg(target_arch = "x86_64")]
            (Path::Avx2, _) => unsafe { avx2::moments(self, w, inv_radius, v, spread, &mut out) },
            (_, true) => moments::<f64x4, true>(self, w, inv_radius, v, &mut out),
            (_, false) => moments::<f64x4, false>(self, w, inv_radius, v, &mut out),
        }
        out
    }

    /// The distance from each of [`CHUNK`] points to its [`NEAREST`]-th
    /// nearest handle (infinite with fewer handles).
    pub(crate) fn kth_nearest(&self, path: Path, v: &[Point3<f64>; CHUNK]) -> [f64; CHUNK] {
        match path {
            // SAFETY: a path is chosen only where the CPU has it.
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 => unsafe { avx512::kth_nearest(self, v) },
            #[cfg(target_arch = "x86_64")]
            Path::Avx2 => unsafe { avx2::kth_nearest(self, v) },
            _ => kth_nearest::<f64x4>(self, v),
        }
    }
}

/// The orthogonal polar factors of a chunk's matrices (see [`polar`]), and
/// whether each converged.
pub(crate) fn polar_factors(
    path: Path,
    x: &[[f64; 9]; CHUNK],
) -> ([[f64; 9]; CHUNK], [bool; CHUNK]) {
    let (mut out, mut converged) = ([[0.0; 9]; CHUNK], [false; CHUNK]);
    match path {
        // SAFETY: a path is chosen only where the CPU has it.
        #[cfg(target_arch = "x86_64")]
        Path::Avx512 => unsafe { avx512::polar(x, &mut out, &mut converged) },
        #[cfg(target_arch = "x86_64")]
        Path::Avx2 => unsafe { avx2::polar(x, &mut out, &mut converged) },
        _ => polar::<f64x4>(x, &mut out, &mut converged),
    }
    (out, converged)
}

/// The sums MLS needs at a point v, with d_i = p_i − v and e_i = q_i − v:
/// W = Σ w_i, p = Σ w_i d_i, q = Σ w_i e_i, pp = Σ w_i d_i d_iᵀ (xx, xy, xz,
/// yy, yz, zz) and pq = Σ w_i d_i e_iᵀ (row-major, d's index first).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Moments {
    pub w: f64,
    pub p: [f64; 3],
    pub q: [f64; 3],
    pub pp: [f64; 6],
    pub pq: [f64; 9],
}

/// The upper triangle of a symmetric 3 × 3 matrix, in [`Moments::pp`]'s order.
const UPPER: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

/// The points' coordinates, lane by lane, from point `from` on.
#[inline(always)]
fn lanes_of<L: Lanes>(v: &[Point3<f64>; CHUNK], from: usize) -> [L; 3] {
    let mut c = [[0.0; 8]; 3];
    for (l, p) in v[from..from + L::N].iter().enumerate() {
        for k in 0..3 {
            c[k][l] = p[k];
        }
    }
    [L::load(&c[0]), L::load(&c[1]), L::load(&c[2])]
}

/// x − o, lane by lane (no closures in the kernels: a closure is compiled
/// without the caller's target features, and the intrinsics in it are then
/// calls).
#[inline(always)]
fn minus<L: Lanes>(x: &[f64; 3], o: &[L; 3]) -> [L; 3] {
    [
        L::splat(x[0]).sub(o[0]),
        L::splat(x[1]).sub(o[1]),
        L::splat(x[2]).sub(o[2]),
    ]
}

#[inline(always)]
fn moments<L: Lanes, const SPREAD: bool>(
    h: &Handles,
    kind: Weight,
    inv_radius: &[f64; CHUNK],
    v: &[Point3<f64>; CHUNK],
    out: &mut [Moments; CHUNK],
) {
    for first in (0..CHUNK).step_by(L::N) {
        let o = lanes_of::<L>(v, first);
        let inv = L::load(&inv_radius[first..]);
        let zero = L::splat(0.0);
        // A handle farther than this from every lane has weight 0 in each
        // (x > 1 with room for the round-off of x = √r² / R), and adds
        // exact zeros: it is skipped, the sums' bits unchanged. Infinite
        // for 1/r² (1/R = 0).
        let reach2 = L::splat(1.0 + 1e-12).div(inv.mul(inv));
        let (mut sw, mut sp, mut sq) = (zero, [zero; 3], [zero; 3]);
        let (mut spp, mut spq) = ([zero; 6], [zero; 9]);
        for (p, q) in h.from.iter().zip(&h.to) {
            let d = minus(p, &o);
            let r2 = d[2].mul_add(d[2], d[1].mul_add(d[1], d[0].mul(d[0])));
            if !reach2.any_gt(r2) {
                continue;
            }
            let e = minus(q, &o);
            let w = weight(kind, inv, r2);
            sw = sw.add(w);
            let wd = [w.mul(d[0]), w.mul(d[1]), w.mul(d[2])];
            for k in 0..3 {
                sp[k] = sp[k].add(wd[k]);
                sq[k] = w.mul_add(e[k], sq[k]);
                for l in 0..3 {
                    spq[3 * k + l] = wd[k].mul_add(e[l], spq[3 * k + l]);
                }
            }
            if SPREAD {
                for (m, (k, l)) in UPPER.into_iter().enumerate() {
                    spp[m] = wd[k].mul_add(d[l], spp[m]);
                }
            }
        }
        let mut lane = [[0.0; 8]; 22];
        sw.store(&mut lane[0]);
        for k in 0..3 {
            sp[k].store(&mut lane[1 + k]);
            sq[k].store(&mut lane[4 + k]);
        }
        for k in 0..6 {
            spp[k].store(&mut lane[7 + k]);
        }
        for k in 0..9 {
            spq[k].store(&mut lane[13 + k]);
        }
        for l in 0..L::N {
            let m = &mut out[first + l];
            m.w = lane[0][l];
            m.p = [0, 1, 2].map(|k| lane[1 + k][l]);
            m.q = [0, 1, 2].map(|k| lane[4 + k][l]);
            m.pp = [0, 1, 2, 3, 4, 5].map(|k| lane[7 + k][l]);
            m.pq = [0, 1, 2, 3, 4, 5, 6, 7, 8].map(|k| lane[13 + k][l]);
        }
    }
}

#[inline(always)]
fn kth_nearest<L: Lanes>(h: &Handles, v: &[Point3<f64>; CHUNK]) -> [f64; CHUNK] {
    let mut out = [0.0; CHUNK];
    for first in (0..CHUNK).step_by(L::N) {
        let o = lanes_of::<L>(v, first);
        // The NEAREST smallest squared distances so far, in order: each
        // handle's is passed down the list, the smaller staying.
        let mut near = [L::splat(f64::INFINITY); NEAREST];
        for p in &h.from {
            let d = minus(p, &o);
            let mut r2 = d[2].mul_add(d[2], d[1].mul_add(d[1], d[0].mul(d[0])));
            if !near[NEAREST - 1].any_gt(r2) {
                continue; // farther than the list's last in every lane: no change
            }
            for n in near.iter_mut() {
                let (lo, hi) = (n.select_gt(r2, r2, *n), n.select_gt(r2, *n, r2));
                *n = lo;
                r2 = hi;
            }
        }
        near[NEAREST - 1].sqrt().store(&mut out[first..]);
    }
    out
}

/// At most this many steps of the polar iteration; a lane that has not
/// converged by then is reported so.
pub(crate) const POLAR_STEPS: usize = 40;
/// A lane stops after its first step below this (relative to ‖X‖_F = 1 at
/// the start): the iteration converges quadratically, the error after a step
/// about the step's square, so X is then orthogonal to round-off.
const POLAR_TOLERANCE: f64 = 1e-8;

/// The orthogonal polar factors of [`CHUNK`] non-singular 3 × 3 matrices
/// (row-major, each scaled to ‖X‖_F = 1), [`Lanes::N`] at a time, by
/// Higham's (1986) scaled Newton iteration
/// X ← ½ (ζ X + ζ⁻¹ X⁻ᵀ), ζ = (‖X⁻¹‖_F / ‖X‖_F)^½,
/// with X⁻ᵀ = cof(X) / det X. A lane is frozen after the step that
/// converged it, so its result is the one it would have alone; `converged`
/// is false for a lane still moving after [`POLAR_STEPS`] steps.
#[inline(always)]
fn polar<L: Lanes>(
    x: &[[f64; 9]; CHUNK],
    out: &mut [[f64; 9]; CHUNK],
    converged: &mut [bool; CHUNK],
) {
    let (zero, one, half) = (L::splat(0.0), L::splat(1.0), L::splat(0.5));
    let tolerance = L::splat(POLAR_TOLERANCE * POLAR_TOLERANCE);
    for first in (0..CHUNK).step_by(L::N) {
        let mut m: [L; 9] = [zero; 9];
        for (k, m) in m.iter_mut().enumerate() {
            let mut lane = [0.0; 8];
            for l in 0..L::N {
                lane[l] = x[first + l][k];
            }
            *m = L::load(&lane);
        }
        let mut active = one;
        for _ in 0..POLAR_STEPS {
            let c = cofactors(&m);
            let det = m[2].mul_add(c[2], m[1].mul_add(c[1], m[0].mul(c[0])));
            let (mut mm, mut cc) = (zero, zero);
            for k in 0..9 {
                mm = m[k].mul_add(m[k], mm);
                cc = c[k].mul_add(c[k], cc);
            }
            // ζ² = ‖cof‖ / (|det| ‖X‖) (det stays > 0 from a start with det > 0).
            let zeta = cc.div(det.mul(det).mul(mm)).sqrt().sqrt();
            let (a, b) = (half.mul(zeta), half.div(zeta.mul(det)));
            let mut step = zero;
            for k in 0..9 {
                let next = a.mul_add(m[k], b.mul(c[k]));
                let d = next.sub(m[k]);
                step = d.mul_add(d, step);
                m[k] = active.select_gt(half, next, m[k]);
            }
            // A NaN step stays active (and ends unconverged: the SVD's).
            active = tolerance.select_gt(step, zero, active);
            if active.sum() == 0.0 {
                break;
            }
        }
        let mut lane = [[0.0; 8]; 9];
        for k in 0..9 {
            m[k].store(&mut lane[k]);
        }
        let mut still = [0.0; 8];
        active.store(&mut still);
        for l in 0..L::N {
            out[first + l] = std::array::from_fn(|k| lane[k][l]);
            converged[first + l] = still[l] == 0.0;
        }
    }
}

/// The cofactor matrix of a row-major 3 × 3 (X⁻ᵀ det X), lane by lane.
#[inline(always)]
fn cofactors<L: Lanes>(m: &[L; 9]) -> [L; 9] {
    [
        minor(m, 4, 8, 5, 7),
        minor(m, 5, 6, 3, 8),
        minor(m, 3, 7, 4, 6),
        minor(m, 2, 7, 1, 8),
        minor(m, 0, 8, 2, 6),
        minor(m, 1, 6, 0, 7),
        minor(m, 1, 5, 2, 4),
        minor(m, 2, 3, 0, 5),
        minor(m, 0, 4, 1, 3),
    ]
}

/// m_a m_b − m_c m_d.
#[inline(always)]
fn minor<L: Lanes>(m: &[L; 9], a: usize, b: usize, c: usize, d: usize) -> L {
    m[a].mul(m[b]).sub(m[c].mul(m[d]))
}

/// The weights of four squared distances on the portable path (for the tests).
#[cfg(test)]
pub(crate) fn weight_on(w: Weight, inv_radius: f64, r2: f64x4, out: &mut [f64]) {
    weight(w, f64x4::splat(inv_radius), r2).store(out)
}

/// ln of eight values on one path (for the tests).
#[cfg(test)]
fn ln_on(path: Path, x: [f64; 8]) -> [f64; 8] {
    let mut out = [0.0; 8];
    for i in (0..8).step_by(4) {
        match path {
            // SAFETY: a path is chosen only where the CPU has it.
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 if i == 0 => unsafe { avx512::ln(&x, &mut out) },
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 => {}
            #[cfg(target_arch = "x86_64")]
            Path::Avx2 => unsafe { avx2::ln(&x[i..], &mut out[i..]) },
            _ => ln(f64x4::load(&x[i..])).store(&mut out[i..]),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ln on every path against std's, from 0 through round-off-small,
    /// subnormal-adjacent, ordinary and huge arguments.
    #[test]
    fn ln_is_std_ln_to_round_off_on_every_path() {
        for path in Path::all() {
            let mut worst: f64 = 0.0;
            for i in 0..20_000 {
                let x = 1e-300 * 1.04f64.powi(i);
                if !x.is_finite() {
                    break;
                }
                let xs = [1.0, 2.0, 0.5, 1.5, 1.1, 0.9, 1.3, 1.7].map(|f| f * x);
                for (g, x) in ln_on(path, xs).iter().zip(xs) {
                    worst = worst.max((g - x.ln()).abs() / x.ln().abs().max(1.0));
                }
            }
            assert!(worst < 1e-15, "{path:?}: {worst:e}");
            assert!(ln_on(path, [0.0; 8]).iter().all(|v| v.is_finite()));
        }
    }

    /// Every path's radial sums and columns agree with a scalar sum, for a
    /// count of centres that is not a multiple of four.
    #[test]
    fn every_path_is_the_scalar_sum() {
        let centres: Vec<Point3<f64>> = (0..37)
            .map(|i| {
                let t = i as f64;
                Point3::new(t.sin() * 30.0, t.cos() * 20.0, t * 3.0 - 10.0)
            })
            .collect();
        let weights: Vec<Vector3<f64>> = (0..37)
            .map(|i| Vector3::new(1.0 - 0.1 * i as f64, 0.3, (i as f64).cos()))
            .collect();
        let p = Point3::new(4.0, -7.0, 2.5);
        for kernel in [Kernel::ThinPlate, Kernel::Biharmonic, Kernel::Triharmonic] {
            let scalar: Vector3<f64> = centres
                .iter()
                .zip(&weights)
                .map(|(c, w)| w * kernel.phi((p - c).norm()))
                .sum();
            let soa = Soa::new(&centres, &weights);
            let coordinates = Coordinates::new(&centres);
            for path in Path::all() {
                let got = soa.radial(path, kernel, &p);
                assert!((got - scalar).norm() < 1e-11 * scalar.norm(), "{path:?}");
                let mut out = vec![0.0; 37];
                coordinates.column(path, kernel, &p, &mut out);
                for (o, c) in out.iter().zip(&centres) {
                    let want = kernel.phi((p - c).norm());
                    assert!((o - want).abs() < 1e-12 * want.abs().max(1.0), "{path:?}");
                }
            }
        }
    }
}
