//! Operator checks: exactness on linear and quadratic fields, the sign errata of (4.36) and
//! (4.42), Bonet–Lok exactness on any particle set, and the two error regimes of SPEC §2 on a
//! periodic plane wave with two-sided error predictions from Fourier analysis.

use super::fourier::{poisson_bound, poisson_bound_vector, shells, shells_to, Radial, Table};
use super::{Check, Ctx, Outcome};
use crate::error::{Error, Result};
use crate::kernel::{Kernel, KernelName, RadialKernel};
use crate::lattice::{self, Rng};
use crate::neighbours::{find_neighbours, Domain, NeighbourList};
use crate::ops::{ClearyMonaghan, DivergenceForm, GradientForm, Sph, ETA2_FACTOR};
use crate::{with_dim, with_kernel};
use std::collections::HashMap;
use std::f64::consts::PI;
use std::sync::{Arc, Mutex, OnceLock};

pub const CHECKS: &[(&str, Check)] = &[
    ("ops-gradient-linear-corrected", gradient_linear_corrected),
    ("ops-gradient-linear-regular", gradient_linear_regular),
    ("ops-divergence-identity", divergence_identity),
    ("ops-divergence-sign-jittered", divergence_sign_jittered),
    ("ops-laplacian-cm-quadratic", laplacian_cm_quadratic),
    ("ops-laplacian-cm-printed-half", laplacian_cm_printed_half),
    ("ops-plane-wave", plane_wave),
    ("ops-gradient-jittered-floor", gradient_jittered_floor),
    ("ops-pair-antisymmetry", pair_antisymmetry),
];

/// The smoothing length of the lattice cases: not 1, so that a power of h misplaced in an
/// operator or a kernel (h^D against h, 1/h against h) changes the result; every bound of these
/// cases is in units of h (h/dx, η² = 0.01h², fields polynomial in x), so it holds at any h.
const H: f64 = 0.7;
/// The lattice cases' density: water's, not 1, so that an operator that confuses m with m/ρ
/// (or ρ with 1/ρ) changes the result; the operators are invariant under m, ρ → λm, λρ.
const RHO: f64 = 1000.0;

/// A block of particles with density [`RHO`], volume dx^D and mass ρV, built through the real
/// search.
pub struct Block<const D: usize> {
    pub pos: Vec<[f64; D]>,
    pub regular: Vec<[f64; D]>,
    pub domain: Domain<D>,
    pub nl: NeighbourList,
    pub volume: Vec<f64>,
    pub mass: Vec<f64>,
    pub rho: Vec<f64>,
    pub len: f64,
    pub dx: f64,
}

impl<const D: usize> Block<D> {
    pub fn new(radius: f64, dx: f64, jitter: f64, seed: u64) -> Result<Self> {
        let n_side = (2.0 * radius / dx).ceil() as usize + 8;
        let regular = lattice::regular([0.0; D], [n_side; D], dx);
        let mut pos = regular.clone();
        lattice::jitter(&mut pos, jitter * dx, &mut Rng::new(seed));
        let len = n_side as f64 * dx;
        let domain = Domain::bounded([-dx; D], [len + dx; D]);
        let nl = find_neighbours(&domain, radius, &pos)?;
        let v = dx.powi(D as i32);
        Ok(Block {
            volume: vec![v; pos.len()],
            mass: vec![RHO * v; pos.len()],
            rho: vec![RHO; pos.len()],
            pos,
            regular,
            domain,
            nl,
            len,
            dx,
        })
    }

    /// Particles (by regular-lattice position) whose full support, plus a margin, is inside.
    pub fn interior(&self, radius: f64) -> Vec<usize> {
        let m = radius + 2.0 * self.dx;
        (0..self.pos.len())
            .filter(|&i| self.regular[i].iter().all(|&v| v > m && v < self.len - m))
            .collect()
    }

    pub fn sph<K: Kernel<D>>(&self, kernel: K, h: f64) -> Sph<'_, K, D> {
        Sph {
            kernel,
            h,
            domain: &self.domain,
            positions: &self.pos,
            neighbours: &self.nl,
        }
    }
}

fn radial_of<K: RadialKernel>(
    k: K,
    f: impl Fn(K, f64) -> f64 + Sync,
) -> impl Fn(f64) -> f64 + Sync {
    move |r| f(k, r)
}

fn breaks(k: KernelName, dim: usize) -> Vec<f64> {
    with_kernel!(k, kk => kk.exact_shape(dim))
        .map(|s| {
            s.pieces
                .iter()
                .map(|p| num_traits::ToPrimitive::to_f64(&p.hi).unwrap_or(0.0))
                .collect()
        })
        .unwrap_or_else(|| vec![k.support()])
}

/// Poisson bound of the isotropic first moment `m = −(1/d) Σ_j V r W′` (continuum value 1) on a
/// regular lattice, h = 1. The uncorrected difference gradient of a linear field and the
/// divergence of x are off by exactly (m − 1) on such a lattice.
fn moment_bound(k: KernelName, dim: usize, h_dx: f64) -> f64 {
    with_kernel!(k, kk => {
        let f = radial_of(kk, move |kk, r| -r * kk.dw_dr(dim, r, 1.0) / dim as f64);
        let rad = Radial { f: &f, support: k.support(), breaks: breaks(k, dim) };
        poisson_bound(&|xi| rad.ft(dim, xi), dim, 1.0 / h_dx, shells(h_dx, dim))
    })
}

fn linear_field<const D: usize>(x: &[f64; D]) -> f64 {
    let g = [2.0, -3.0, 0.5];
    1.0 + (0..D).map(|a| g[a] * x[a]).sum::<f64>()
}

fn grad_norm<const D: usize>() -> f64 {
    [2.0f64, -3.0, 0.5][..D]
        .iter()
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt()
}

fn gradient_linear_corrected(ctx: &Ctx) -> Result<Outcome> {
    let (k, d) = (ctx.kernel()?, ctx.dim()?);
    let bound = ctx.bound()?;
    let h_dx = ctx.f64("h_dx")?;
    let jitter = ctx.f64("jitter")?;
    let (worst, n) = with_kernel!(k, kk => with_dim!(d, D => {
        let h = H;
        let b = Block::<D>::new(kk.support_radius_h(h), h / h_dx, jitter, 3)?;
        let sph = b.sph(kk, h);
        let f: Vec<f64> = b.pos.iter().map(linear_field).collect();
        let l = sph.bonet_lok(&b.volume);
        let g = sph.gradient(&f, &b.mass, &b.rho, GradientForm::Difference, Some(&l));
        let exact = [2.0, -3.0, 0.5];
        let mut worst = 0.0f64;
        for gi in &g {
            let e: f64 = (0..D).map(|a| (gi[a] - exact[a]).powi(2)).sum::<f64>().sqrt();
            worst = worst.max(e / grad_norm::<D>());
        }
        (worst, b.pos.len())
    }));
    Ok(Outcome::at_most(
        worst,
        bound,
        format!("Bonet–Lok corrected difference gradient of a linear field, ±{jitter}·dx disorder, all {n} particles (edges included)"),
    ))
}

trait SupportH {
    fn support_radius_h(&self, h: f64) -> f64;
}
impl<K: RadialKernel> SupportH for K {
    fn support_radius_h(&self, h: f64) -> f64 {
        K::SUPPORT * h
    }
}

fn gradient_linear_regular(ctx: &Ctx) -> Result<Outcome> {
    let (k, d) = (ctx.kernel()?, ctx.dim()?);
    let h_dx = ctx.f64("h_dx")?;
    let worst = with_kernel!(k, kk => with_dim!(d, D => {
        let h = H;
        let radius = kk.support_radius_h(h);
        let b = Block::<D>::new(radius, h / h_dx, 0.0, 0)?;
        let sph = b.sph(kk, h);
        let f: Vec<f64> = b.pos.iter().map(linear_field).collect();
        let exact = [2.0, -3.0, 0.5];
        let mut worst = 0.0f64;
        for form in [GradientForm::Plain, GradientForm::Difference, GradientForm::Symmetric] {
            let g = sph.gradient(&f, &b.mass, &b.rho, form, None);
            for i in b.interior(radius) {
                let e: f64 = (0..D).map(|a| (g[i][a] - exact[a]).powi(2)).sum::<f64>().sqrt();
                worst = worst.max(e / grad_norm::<D>());
            }
        }
        worst
    }));
    let bound = moment_bound(k, d, h_dx) + 1e-12;
    Ok(Outcome::at_most(
        worst,
        bound,
        format!("plain, difference and symmetric gradients of a linear field, regular lattice h/dx = {h_dx}: relative error vs Poisson bound on the first moment"),
    ))
}

fn divergence_on<const D: usize, K: Kernel<D> + Copy>(
    kk: K,
    radius: f64,
    h_dx: f64,
    jitter: f64,
    form: DivergenceForm,
) -> Result<(Vec<f64>, Vec<usize>)> {
    let h = H;
    let b = Block::<D>::new(radius, h / h_dx, jitter, 21)?;
    let sph = b.sph(kk, h);
    let a: Vec<[f64; D]> = b
        .pos
        .iter()
        .map(|x| std::array::from_fn(|c| x[c] + 0.3 * c as f64))
        .collect();
    let div = sph.divergence(&a, &b.mass, &b.rho, form);
    Ok((div, b.interior(radius)))
}

fn parse_div_form(ctx: &Ctx) -> Result<DivergenceForm> {
    match ctx.str("form")? {
        "correct" => Ok(DivergenceForm::Correct),
        "printed" => Ok(DivergenceForm::Printed),
        other => Err(Error::Parse {
            file: ctx.case.file.clone(),
            message: format!(
                "case \"{}\", field params.form: \"{other}\" is not \"correct\" or \"printed\"",
                ctx.case.spec.name
            ),
        }),
    }
}

fn divergence_identity(ctx: &Ctx) -> Result<Outcome> {
    let (k, d) = (ctx.kernel()?, ctx.dim()?);
    let h_dx = ctx.f64("h_dx")?;
    let form = parse_div_form(ctx)?;
    let expect = ctx.f64("expect_per_dimension")? * d as f64;
    let (worst, mean) = with_kernel!(k, kk => with_dim!(d, D => {
        let (div, interior) = divergence_on::<D, _>(kk, kk.support_radius_h(H), h_dx, 0.0, form)?;
        let worst = interior.iter().map(|&i| (div[i] - expect).abs()).fold(0.0, f64::max);
        let mean = interior.iter().map(|&i| div[i]).sum::<f64>() / interior.len() as f64;
        (worst, mean)
    }));
    let bound = d as f64 * moment_bound(k, d, h_dx) + 1e-12;
    Ok(Outcome::at_most(
        worst,
        bound,
        format!("{form:?} (4.36) on A(x) = x: mean {mean:.6} against {expect} (regular lattice, h/dx = {h_dx})"),
    ))
}

fn divergence_sign_jittered(ctx: &Ctx) -> Result<Outcome> {
    let (k, d) = (ctx.kernel()?, ctx.dim()?);
    let h_dx = ctx.f64("h_dx")?;
    let jitter = ctx.f64("jitter")?;
    let (wrong, n, lo, hi) = with_kernel!(k, kk => with_dim!(d, D => {
        let r = kk.support_radius_h(H);
        let (c, interior) = divergence_on::<D, _>(kk, r, h_dx, jitter, DivergenceForm::Correct)?;
        let (p, _) = divergence_on::<D, _>(kk, r, h_dx, jitter, DivergenceForm::Printed)?;
        let wrong = interior.iter().filter(|&&i| !(c[i] > 0.0 && p[i] < 0.0)).count();
        let lo = interior.iter().map(|&i| c[i]).fold(f64::INFINITY, f64::min);
        let hi = interior.iter().map(|&i| c[i]).fold(f64::NEG_INFINITY, f64::max);
        (wrong, interior.len(), lo, hi)
    }));
    Ok(Outcome::exactly(
        wrong as f64,
        0.0,
        format!("±{jitter}·dx disorder: correct ∇·x in [{lo:.3}, {hi:.3}] (> 0) and printed < 0 at all {n} interior particles; count of violations"),
    ))
}

/// The Cleary–Monaghan Laplacian of `|x|² + linear` on a regular lattice (h = 1, h/dx given)
/// against `fraction · 2d`, with the bound `|C_η − 2d|·fraction + Poisson(G₂)·fraction`, where
/// `G₂(r) = −2 r³ W′/(r² + η²)` and `C_η = ∫ G₂ dV` is the continuum value with the η bias.
/// `fraction` is 1 for the correct form and ½ for the printed (4.42).
pub fn check_cm_quadratic(
    k: KernelName,
    dim: usize,
    h_dx: f64,
    variant: ClearyMonaghan,
    fraction: f64,
) -> Result<Outcome> {
    let (values, n) = with_kernel!(k, kk => with_dim!(dim, D => {
        let h = H;
        let radius = kk.support_radius_h(h);
        let b = Block::<D>::new(radius, h / h_dx, 0.0, 0)?;
        let sph = b.sph(kk, h);
        let f: Vec<f64> = b.pos.iter().map(|x| x.iter().map(|v| v * v).sum::<f64>() + linear_field(x)).collect();
        let lap = sph.laplacian_cm(&f, &b.mass, &b.rho, variant);
        let interior = b.interior(radius);
        (interior.iter().map(|&i| lap[i]).collect::<Vec<f64>>(), interior.len())
    }));
    let exact = 2.0 * dim as f64;
    let (c_eta, disc) = with_kernel!(k, kk => {
        let eta2 = ETA2_FACTOR;
        let g = radial_of(kk, move |kk, r| -2.0 * r * r * r * kk.dw_dr(dim, r, 1.0) / (r * r + eta2));
        let rad = Radial { f: &g, support: k.support(), breaks: breaks(k, dim) };
        (rad.ft(dim, 0.0), poisson_bound(&|xi| rad.ft(dim, xi), dim, 1.0 / h_dx, shells(h_dx, dim)))
    });
    let target = fraction * exact;
    let bound = fraction * ((c_eta - exact).abs() + disc) + 1e-10;
    let worst = values
        .iter()
        .map(|v| (v - target).abs())
        .fold(0.0, f64::max);
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    Ok(Outcome::at_most(
        worst,
        bound,
        format!(
            "{variant:?} (4.42) on |x|² + linear, h/dx = {h_dx}, {n} interior particles: mean {mean:.6} = {:.6} × ∇²f (target {fraction}); continuum η-bias {:.2e}, lattice bound {:.2e}",
            mean / exact,
            (c_eta - exact).abs() / exact,
            disc
        ),
    ))
}

fn laplacian_cm_quadratic(ctx: &Ctx) -> Result<Outcome> {
    let (k, d) = (ctx.kernel()?, ctx.dim()?);
    let h_dx = ctx.f64("h_dx")?;
    let variant = match ctx.str("variant")? {
        "correct" => ClearyMonaghan::Correct,
        "printed" => ClearyMonaghan::Printed,
        other => {
            return Err(Error::Parse {
                file: ctx.case.file.clone(),
                message: format!(
                "case \"{}\", field params.variant: \"{other}\" is not \"correct\" or \"printed\"",
                ctx.case.spec.name
            ),
            })
        }
    };
    let fraction = ctx.f64("fraction")?;
    check_cm_quadratic(k, d, h_dx, variant, fraction)
}

/// The erratum's exact claim: (4.42) as printed is one half of the correct form, pair by pair
/// (SPEC §2). Both variants of the production [`Sph::laplacian_cm`] on a ±`jitter`·dx disordered
/// block and a quadratic-plus-linear field: the factor 2 is a power of two, so the correct sum
/// is exactly twice the printed one in floating point. Measured: max_i |L_printed − L_correct/2|
/// over every particle, relative to max_i |L_correct|; any other difference between the two
/// formulas (a regulariser, a weight) shows.
fn laplacian_cm_printed_half(ctx: &Ctx) -> Result<Outcome> {
    let (k, d) = (ctx.kernel()?, ctx.dim()?);
    let h_dx = ctx.f64("h_dx")?;
    let jitter = ctx.f64("jitter")?;
    let (worst, scale, n) = with_kernel!(k, kk => with_dim!(d, D => {
        let h = H;
        let radius = kk.support_radius_h(h);
        let b = Block::<D>::new(radius, h / h_dx, jitter, 11)?;
        let sph = b.sph(kk, h);
        let f: Vec<f64> = b.pos.iter().map(|x| x.iter().map(|v| v * v).sum::<f64>() + linear_field(x)).collect();
        let correct = sph.laplacian_cm(&f, &b.mass, &b.rho, ClearyMonaghan::Correct);
        let printed = sph.laplacian_cm(&f, &b.mass, &b.rho, ClearyMonaghan::Printed);
        let worst = correct.iter().zip(&printed).map(|(c, p)| (p - 0.5 * c).abs()).fold(0.0, f64::max);
        let scale = correct.iter().map(|c| c.abs()).fold(0.0, f64::max);
        (worst, scale, correct.len())
    }));
    Ok(Outcome::at_most(
        worst / scale.max(1e-300),
        ctx.bound()?,
        format!("max |L_printed − L_correct/2| / max |L_correct| over {n} particles (±{jitter}·dx disorder, h/dx = {h_dx}): exactly 0 expected"),
    ))
}

// ---------------------------------------------------------------------------------------------
// Plane waves on a periodic lattice: f = sin(2x) cos(y) on [0, 2π]², i.e. four plane waves
// e^{i k·x} with k = (±2, ±1) and amplitude ¼. Every SPH operator here is a lattice sum, so
// (Poisson summation) its error at particle i is an exact smoothing part plus a discretisation
// part bounded by the m ≠ 0 terms; max_i |error| lies within [S − B, S + B].

/// Which operator the plane-wave check applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WaveOp {
    Gradient,
    LaplacianNaive,
    LaplacianCm,
}

const WAVES: [[f64; 2]; 4] = [[2.0, 1.0], [2.0, -1.0], [-2.0, 1.0], [-2.0, -1.0]];
const K_NORM: f64 = 2.236_067_977_499_79; // √5

type TableKey = (KernelName, u8);
fn tables() -> &'static Mutex<HashMap<TableKey, Arc<Table>>> {
    static T: OnceLock<Mutex<HashMap<TableKey, Arc<Table>>>> = OnceLock::new();
    T.get_or_init(|| Mutex::new(HashMap::new()))
}

/// Tabulated 2D transforms at h = 1 of W (which = 0) and of G = 2rW′/(r² + η²) (which = 1).
fn table(k: KernelName, which: u8) -> Arc<Table> {
    if let Some(t) = tables()
        .lock()
        .ok()
        .and_then(|m| m.get(&(k, which)).cloned())
    {
        return t;
    }
    let t = with_kernel!(k, kk => {
        let f = radial_of(kk, move |kk, r| {
            if which == 0 { kk.w_r(2, r, 1.0) } else { 2.0 * r * kk.dw_dr(2, r, 1.0) / (r * r + ETA2_FACTOR) }
        });
        let rad = Radial { f: &f, support: k.support(), breaks: breaks(k, 2) };
        Arc::new(Table::new(&rad, 2, 170.0, 34000))
    });
    if let Ok(mut m) = tables().lock() {
        m.insert((k, which), t.clone());
    }
    t
}

/// The predicted smoothing error S and discretisation bound B for the operator on f at
/// resolution N (dx = 2π/N) and h = h_dx·dx. `f_max` and `grad_max` are the maxima of |f| and
/// |∇f| over the particles (the smoothing error at particle i is an exact multiple of f_i or
/// ∇f_i, since all four waves share |k| = √5).
///
/// The m ≠ 0 terms are bounded through the transform of the whole pair function, not of its
/// parts: for the difference gradient φ(y) = (e^{−ik·y} − 1)∇W(y) and
/// |φ̂(ξ)| = |(ξ + k)Ŵ(|ξ + k|) − ξŴ(|ξ|)|; for Cleary–Monaghan φ̂(ξ) = Ĝ(|ξ|) − Ĝ(|ξ + k|);
/// for the naive Laplacian |φ̂(ξ)| = |ξ + k|²|Ŵ(|ξ + k|)|.
pub fn plane_wave_prediction(
    k: KernelName,
    op: WaveOp,
    n: usize,
    h_dx: f64,
    f_max: f64,
    grad_max: f64,
) -> (f64, f64) {
    let dx = 2.0 * PI / n as f64;
    let h = h_dx * dx;
    let tw = table(k, 0);
    let tg = table(k, 1);
    let what = |xi: f64| tw.eval(xi * h);
    let ghat = |xi: f64| tg.eval(xi * h) / (h * h);
    let kmax = shells_to(h_dx, 160.0);
    let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1]).sqrt();
    let plus = |xi: [f64; 3], w: &[f64; 2]| [xi[0] + w[0], xi[1] + w[1], 0.0];
    let sum_waves = |psi: &dyn Fn([f64; 3], &[f64; 2]) -> f64| -> f64 {
        WAVES
            .iter()
            .map(|w| 0.25 * poisson_bound_vector(&|xi| psi(xi, w), 2, dx, kmax))
            .sum()
    };
    let (smooth, disc) = match op {
        WaveOp::Gradient => {
            let s = (what(K_NORM) - 1.0).abs() * grad_max;
            let b = sum_waves(&|xi, w| {
                let xk = plus(xi, w);
                let (a, c) = (what(norm(xk)), what(norm(xi)));
                ((xk[0] * a - xi[0] * c).powi(2) + (xk[1] * a - xi[1] * c).powi(2)).sqrt()
            });
            (s, b)
        }
        WaveOp::LaplacianNaive => {
            let s = (what(K_NORM) - 1.0).abs() * 5.0 * f_max;
            let b = sum_waves(&|xi, w| {
                let xk = plus(xi, w);
                norm(xk).powi(2) * what(norm(xk))
            });
            (s, b)
        }
        WaveOp::LaplacianCm => {
            let s = (ghat(0.0) - ghat(K_NORM) + 5.0).abs() * f_max;
            let b = sum_waves(&|xi, w| ghat(norm(xi)) - ghat(norm(plus(xi, w))));
            (s, b)
        }
    };
    // Linear interpolation of the tables: relative error ≤ (Δξ·κ)²/8 ≈ 1e-5; allow 1e-3.
    (smooth, disc * 1.001 + 1e-13)
}

/// Measured max error of the operator on the plane wave at resolution N, h/dx, with jitter.
/// Returns (max error, mean error, max |f_i|, max |∇f_i|).
pub fn plane_wave_error(
    k: KernelName,
    op: WaveOp,
    n: usize,
    h_dx: f64,
    jitter: f64,
    corrected: bool,
) -> Result<(f64, f64, f64, f64)> {
    with_kernel!(k, kk => {
        let l = 2.0 * PI;
        let dx = l / n as f64;
        let h = h_dx * dx;
        let mut pos = lattice::regular([0.0; 2], [n; 2], dx);
        lattice::jitter(&mut pos, jitter * dx, &mut Rng::new(77));
        let domain = Domain::periodic([0.0; 2], [l; 2]);
        let nl = find_neighbours(&domain, Kernel::<2>::support_radius(&kk, h), &pos)?;
        let sph = Sph { kernel: kk, h, domain: &domain, positions: &pos, neighbours: &nl };
        let v = dx * dx;
        let mass = vec![v; pos.len()];
        let rho = vec![1.0; pos.len()];
        let f: Vec<f64> = pos.iter().map(|x| (2.0 * x[0]).sin() * x[1].cos()).collect();
        let errs: Vec<f64> = match op {
            WaveOp::Gradient => {
                let corr = corrected.then(|| sph.bonet_lok(&mass));
                let g = sph.gradient(&f, &mass, &rho, GradientForm::Difference, corr.as_deref());
                pos.iter().zip(&g).map(|(x, gi)| {
                    let ex = [2.0 * (2.0 * x[0]).cos() * x[1].cos(), -(2.0 * x[0]).sin() * x[1].sin()];
                    ((gi[0] - ex[0]).powi(2) + (gi[1] - ex[1]).powi(2)).sqrt()
                }).collect()
            }
            WaveOp::LaplacianNaive => {
                // Water's ρ0 = 1000 with m = ρ0 V: the operator must see V = m/ρ (with ρ = 1 a
                // mutation that multiplies m by ρ would not show).
                let water_m: Vec<f64> = mass.iter().map(|m| 1000.0 * m).collect();
                let water_rho = vec![1000.0; pos.len()];
                let lap = sph.laplacian_naive(&f, &water_m, &water_rho);
                lap.iter().zip(&f).map(|(a, fi)| (a + 5.0 * fi).abs()).collect()
            }
            WaveOp::LaplacianCm => {
                let water_m: Vec<f64> = mass.iter().map(|m| 1000.0 * m).collect();
                let water_rho = vec![1000.0; pos.len()];
                let lap = sph.laplacian_cm(&f, &water_m, &water_rho, ClearyMonaghan::Correct);
                lap.iter().zip(&f).map(|(a, fi)| (a + 5.0 * fi).abs()).collect()
            }
        };
        let max = errs.iter().copied().fold(0.0, f64::max);
        let mean = errs.iter().sum::<f64>() / errs.len() as f64;
        let f_max = f.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let g_max = pos
            .iter()
            .map(|x| (4.0 * ((2.0 * x[0]).cos() * x[1].cos()).powi(2) + ((2.0 * x[0]).sin() * x[1].sin()).powi(2)).sqrt())
            .fold(0.0, f64::max);
        Ok((max, mean, f_max, g_max))
    })
}

fn fit_order(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let mx = lx.iter().sum::<f64>() / n;
    let my = ly.iter().sum::<f64>() / n;
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx).powi(2)).sum();
    sxy / sxx
}

fn plane_wave(ctx: &Ctx) -> Result<Outcome> {
    let k = ctx.kernel()?;
    let op = match ctx.str("operator")? {
        "gradient" => WaveOp::Gradient,
        "laplacian-naive" => WaveOp::LaplacianNaive,
        "laplacian-cm" => WaveOp::LaplacianCm,
        other => {
            return Err(Error::Parse {
                file: ctx.case.file.clone(),
                message: format!("case \"{}\", field params.operator: unknown operator \"{other}\" (gradient, laplacian-naive, laplacian-cm)", ctx.case.spec.name),
            })
        }
    };
    let ns = ctx.f64_list("n")?;
    let hdx = ctx.f64_list("h_dx")?;
    if ns.len() != hdx.len() || ns.len() < 2 {
        return Err(Error::Parse {
            file: ctx.case.file.clone(),
            message: format!(
                "case \"{}\": params.n and params.h_dx need the same length (≥ 2)",
                ctx.case.spec.name
            ),
        });
    }
    let order_range = ctx.f64_list("order_h").ok();
    let mut worst: f64 = 0.0;
    let mut notes = Vec::new();
    let mut hs = Vec::new();
    let mut errs = Vec::new();
    for (&n, &h_dx) in ns.iter().zip(&hdx) {
        let n = n as usize;
        let (max, mean, f_max, g_max) = plane_wave_error(k, op, n, h_dx, 0.0, false)?;
        let (s, b) = plane_wave_prediction(k, op, n, h_dx, f_max, g_max);
        worst = worst.max((max - s).abs() / b);
        let h = h_dx * 2.0 * PI / n as f64;
        hs.push(h);
        errs.push(max);
        notes.push(format!(
            "N={n} h/dx={h_dx}: max {max:.3e} (mean {mean:.2e}) vs S={s:.3e} ± B={b:.2e}"
        ));
    }
    let order = fit_order(&hs, &errs);
    let mut passed = worst <= 1.0;
    let mut detail = format!(
        "{op:?}: |max err − S|/B; {}; fitted order in h {order:.3}",
        notes.join("; ")
    );
    if let Some(r) = order_range {
        if r.len() == 2 {
            let ok = order >= r[0] && order <= r[1];
            passed &= ok;
            detail.push_str(&format!(
                " (required in [{}, {}]: {})",
                r[0],
                r[1],
                if ok { "yes" } else { "NO" }
            ));
        }
    }
    Ok(Outcome {
        measured: worst,
        bound: 1.0,
        passed,
        detail,
    })
}

fn gradient_jittered_floor(ctx: &Ctx) -> Result<Outcome> {
    let k = ctx.kernel()?;
    let n = ctx.usize("n")?;
    let h_dx = ctx.f64("h_dx")?;
    let jitter = ctx.f64("jitter")?;
    let (plain_max, plain_mean, _, _) =
        plane_wave_error(k, WaveOp::Gradient, n, h_dx, jitter, false)?;
    let (corr_max, corr_mean, _, _) = plane_wave_error(k, WaveOp::Gradient, n, h_dx, jitter, true)?;
    let (reg_max, reg_mean, _, _) = plane_wave_error(k, WaveOp::Gradient, n, h_dx, 0.0, false)?;
    Ok(Outcome::at_most(
        corr_mean,
        plain_mean,
        format!(
            "N={n}, h/dx={h_dx}: mean (max) gradient error on sin2x·cos y — regular {reg_mean:.2e} ({reg_max:.2e}), ±{jitter}·dx jitter {plain_mean:.2e} ({plain_max:.2e}), jitter + Bonet–Lok {corr_mean:.2e} ({corr_max:.2e}); the correction must lower the disordered floor"
        ),
    ))
}

fn pair_antisymmetry(ctx: &Ctx) -> Result<Outcome> {
    let (k, d) = (ctx.kernel()?, ctx.dim()?);
    let mut rng = Rng::new(17);
    let mut worst = 0.0f64;
    with_kernel!(k, kk => with_dim!(d, D => {
        let domain = Domain::periodic([0.0; D], [10.0; D]);
        for _ in 0..5000 {
            let xi: [f64; D] = std::array::from_fn(|_| rng.range(0.0, 10.0));
            let xj: [f64; D] = std::array::from_fn(|a| xi[a] + rng.range(-2.5, 2.5));
            let h = rng.range(0.3, 1.0);
            let xij = domain.separation(&xi, &xj);
            let xji = domain.separation(&xj, &xi);
            // The pair layer's constructor, as every loop of the solver makes its pairs.
            let gi = crate::pairs::Pair::new(&kk, h, 1, xij).grad_w_ij;
            let gj = crate::pairs::Pair::new(&kk, h, 0, xji).grad_w_ij;
            for a in 0..D {
                worst = worst.max((gi[a] + gj[a]).abs());
            }
        }
    }));
    Ok(Outcome::at_most(
        worst,
        0.0,
        "∇_i W_ij + ∇_j W_ji over 5000 random pairs (minimum image), bitwise",
    ))
}
