//! The pressure Poisson equation of the projection (dissertation App. C, SPEC §6) on the pair
//! layer: per-particle moments, the source, the matrix rows and the corrected gradients.
//!
//! These are the functions the implicit step runs *and* the functions the verification cases
//! `isph.ppe.*` and `isph.projection.*` run on their lattices (with no images and a boundary
//! layer of known values): a planted error in any of them fails those cases.

use crate::boundary::mirror::Image;
use crate::kernel::Kernel;
use crate::neighbours::{Domain, NeighbourList};
use crate::pairs::terms::{self, ClearyMonaghan, DivergenceForm, GradientForm, Regularisation};
use crate::pairs::{dot, sub, Pair};
use crate::scene::{Laplacian, PpeSource};
use faer::sparse::Triplet;

/// The smaller eigenvalue of the moment matrix below which the corrected gradient falls back to
/// a scaled identity (a particle with a nearly empty support).
pub const CORRECTION_FLOOR: f64 = 0.25;

/// What the PPE reads: the kernel, the particles, their neighbour pairs and mirror images.
pub struct Ppe<'a, K> {
    pub kernel: K,
    pub h: f64,
    /// η² = 0.01 h².
    pub eta2: f64,
    pub rho0: f64,
    pub gravity: [f64; 2],
    pub domain: &'a Domain<2>,
    pub positions: &'a [[f64; 2]],
    pub mass: &'a [f64],
    pub list: &'a NeighbourList,
    /// Particles `0..n_fluid` are fluid; the rest are wall particles (rows of [`Ppe::wall_row`]).
    pub n_fluid: usize,
    /// The mirror images of each fluid particle's neighbours (none without mirror walls).
    pub images: &'a Images,
}

/// The mirror images of each fluid particle's neighbours, all in one buffer: those of particle
/// i are `all[start[i]..start[i + 1]]` (no particle has images when `start` is empty). Kept
/// between steps by the implicit state, so that a step writes them without allocating.
#[derive(Clone, Debug, Default)]
pub struct Images {
    pub start: Vec<usize>,
    pub all: Vec<Image>,
}

/// No images (the verification lattices, scenes without mirror walls).
pub static NO_IMAGES: Images = Images::new();

impl Images {
    pub const fn new() -> Self {
        Images {
            start: Vec::new(),
            all: Vec::new(),
        }
    }

    /// The images of fluid particle i (`None` without mirror walls).
    pub fn get(&self, i: usize) -> Option<&[Image]> {
        let (a, b) = (*self.start.get(i)?, *self.start.get(i + 1)?);
        Some(&self.all[a..b])
    }

    /// No particle has images; the buffers keep their capacity.
    pub fn clear(&mut self) {
        self.start.clear();
        self.all.clear();
    }
}

/// Per fluid particle, from one pass over its pairs at x^n.
#[derive(Clone, Copy, Debug)]
pub struct Moments {
    /// ∇·r_i = −Σ_j V_j x_ij·∇_iW_ij (the free-surface detector; 2 in a full 2D support).
    pub divr: f64,
    /// ∇·u*_i (4.36) in the form the source asks for.
    pub divu: f64,
    /// Summation density Σ_j m_j W_ij (images included).
    pub rho: f64,
    /// The correction matrix L_i of the corrected gradient ([`terms::correction_matrix`]).
    pub l: [[f64; 2]; 2],
    /// m_i = Σ_j c_ij x_ij of the corrected Laplacian.
    pub m: [f64; 2],
}

/// The divergence form of ∇·u* in the source: (C.1) as printed is the printed (4.36).
pub fn source_divergence(source: PpeSource) -> DivergenceForm {
    match source {
        PpeSource::DivergencePrinted => DivergenceForm::Printed,
        PpeSource::Divergence | PpeSource::DensityInvariant => DivergenceForm::Correct,
    }
}

/// The PPE source s_i of ∇·(∇P/ρ0)_i = s_i: ∇·u*/Δt (+ α(ρ_ref − ρ_i)/(ρ_ref Δt²) on the complete
/// supports), the printed sign through the printed divergence, or the density-invariant
/// (ρ_ref − ρ*)/(ρ_ref Δt²), ρ* = ρ_i(1 − Δt ∇·u*) (Shao & Lo 2003) on the complete supports.
/// `err` = (ρ_ref − ρ_i)/ρ_ref on a complete support, else 0.
pub fn source_term(
    source: PpeSource,
    mom: &Moments,
    dt: f64,
    alpha: f64,
    err: f64,
    inner: bool,
    rho_ref: f64,
) -> f64 {
    let divu = mom.divu;
    match source {
        PpeSource::Divergence => divu / dt + alpha * err / (dt * dt),
        PpeSource::DivergencePrinted => divu / dt,
        PpeSource::DensityInvariant if inner => {
            let rs = mom.rho * (1.0 - dt * divu);
            (rho_ref - rs) / (rho_ref * dt * dt)
        }
        PpeSource::DensityInvariant => divu / dt,
    }
}

impl<K: Kernel<2>> Ppe<'_, K> {
    #[inline(always)]
    fn vol(&self, j: usize) -> f64 {
        self.mass[j] / self.rho0
    }

    /// The (C.1) coefficient c_ij of (P_i − P_j) in ∇·(∇P/ρ0)_i ([`terms::cleary_monaghan`]
    /// with weight V_j/ρ0), plus V_j (Lᵀm_i)·∇_iW_ij for the corrected Laplacian (`lt_m` = 0
    /// for Cleary–Monaghan as printed).
    #[inline(always)]
    pub fn coefficient(&self, vol_j: f64, pair: &Pair<2>, lt_m: &[f64; 2]) -> f64 {
        terms::cleary_monaghan(ClearyMonaghan::Correct, vol_j / self.rho0, pair, self.eta2)
            + vol_j * dot(lt_m, &pair.grad_w_ij)
    }

    /// The corrected velocity of step 4, u = u* − Δt ∇P/ρ0.
    #[inline(always)]
    pub fn velocity(&self, u_star: &[f64; 2], grad_p: &[f64; 2], dt: f64) -> [f64; 2] {
        [
            u_star[0] - dt * grad_p[0] / self.rho0,
            u_star[1] - dt * grad_p[1] / self.rho0,
        ]
    }

    /// The moments of fluid particle i with the predicted velocities `us` (images carry theirs
    /// in `v`), ∇·u* in the form `form`.
    pub fn moments(&self, i: usize, us: &[[f64; 2]], form: DivergenceForm) -> Moments {
        let (k, h) = (&self.kernel, self.h);
        let (mut divr, mut divu, mut rho) = (0.0, 0.0, 0.0);
        let (mut mm, mut mv) = ([[0.0; 2]; 2], [0.0; 2]);
        let mut add = |p: &Pair<2>, vol_j: f64, u_ij: [f64; 2]| {
            divr += terms::divergence(DivergenceForm::Correct, vol_j, &p.x_ij, &p.grad_w_ij);
            divu += terms::divergence(form, vol_j, &u_ij, &p.grad_w_ij);
            terms::correction_moment(vol_j, p, &mut mm);
            let c = self.coefficient(vol_j, p, &[0.0; 2]);
            for a in 0..2 {
                mv[a] += c * p.x_ij[a];
            }
        };
        let pos = self.positions;
        for &j in self.list.of(i) {
            let j = j as usize;
            let x = self.domain.separation(&pos[i], &pos[j]);
            let p = Pair::full(k, h, j, x);
            rho += terms::summation(self.mass[j], &p);
            if j == i {
                continue;
            }
            add(&p, self.vol(j), sub(&us[i], &us[j]));
        }
        if let Some(images) = self.images.get(i) {
            for im in images {
                let p = im.full_pair(k, h, &pos[i]);
                rho += terms::summation(self.mass[im.j], &p);
                add(&p, self.vol(im.j), sub(&us[i], &im.v));
            }
        }
        Moments {
            divr,
            divu,
            rho,
            l: terms::correction_matrix(mm, Regularisation::Floor(CORRECTION_FLOOR)),
            m: mv,
        }
    }

    /// The row of fluid unknown i (`row`): −Σ_j c_ij (P_i − P_j − s_j) = −s_i, with s_j the
    /// hydrostatic extension ρ0 g·(x' − x_j) of an image (a Neumann condition at the wall).
    /// A neighbour with no unknown (`idx[j] = usize::MAX`) has a known pressure: 0 (the free
    /// surface) or `known[j]` when given (the verification lattices' boundary layer).
    #[allow(clippy::too_many_arguments)]
    pub fn fluid_row(
        &self,
        i: usize,
        row: usize,
        idx: &[usize],
        mom: &Moments,
        laplacian: Laplacian,
        source: f64,
        known: Option<&[f64]>,
        t: &mut Vec<Triplet<usize, usize, f64>>,
    ) -> f64 {
        let (k, h, pos) = (&self.kernel, self.h, self.positions);
        let mut diag = 0.0;
        let mut rhs = -source;
        // The corrected Laplacian: c_ij + V_j (Lᵀm_i)·∇W_ij, exact for a linear pressure on a
        // truncated support.
        let lt_m = match laplacian {
            Laplacian::Corrected => {
                let (l, mv) = (mom.l, mom.m);
                [
                    l[0][0] * mv[0] + l[1][0] * mv[1],
                    l[0][1] * mv[0] + l[1][1] * mv[1],
                ]
            }
            Laplacian::ClearyMonaghan => [0.0; 2],
        };
        let mut add = |j: usize, c: f64, shift: f64, t: &mut Vec<Triplet<usize, usize, f64>>| {
            // Term −c (P_i − P_j − shift), c < 0.
            diag -= c;
            if idx[j] != usize::MAX {
                t.push(Triplet::new(row, idx[j], c));
            } else if let Some(known) = known {
                rhs += -c * known[j];
            }
            rhs += -c * shift;
        };
        for &j in self.list.of(i) {
            let j = j as usize;
            if j == i {
                continue;
            }
            let p = Pair::new(k, h, j, self.domain.separation(&pos[i], &pos[j]));
            add(j, self.coefficient(self.vol(j), &p, &lt_m), 0.0, t);
        }
        if let Some(images) = self.images.get(i) {
            let g = self.gravity;
            for im in images {
                let p = im.pair(k, h, &pos[i]);
                // P' = P_j + ρ0 g·(x' − x_j): hydrostatic below a floor.
                let d = [im.x[0] - pos[im.j][0], im.x[1] - pos[im.j][1]];
                add(
                    im.j,
                    self.coefficient(self.vol(im.j), &p, &lt_m),
                    self.rho0 * dot(&g, &d),
                    t,
                );
            }
        }
        // The P_i coefficient of a surface neighbour is in diag; its P_j = 0 drops out.
        t.push(Triplet::new(row, row, diag));
        rhs
    }

    /// The diagonal −Σ_j c_ij of a full support: the square lattice of spacing √V (V = m/ρ0 of
    /// the particle, the lattice the scenes are seeded on) summed over the kernel's support,
    /// Cleary–Monaghan coefficients (the correction term vanishes on a full support).
    pub fn full_support_diagonal(&self, vol: f64) -> f64 {
        let (k, h) = (&self.kernel, self.h);
        let s = vol.sqrt();
        let radius = k.support_radius(h);
        let n = (radius / s).ceil() as i64;
        let mut diag = 0.0;
        for a in -n..=n {
            for b in -n..=n {
                let x = [a as f64 * s, b as f64 * s];
                let r2 = x[0] * x[0] + x[1] * x[1];
                if (a, b) == (0, 0) || r2 >= radius * radius {
                    continue;
                }
                let p = Pair::new(k, h, 0, x);
                diag -= self.coefficient(vol, &p, &[0.0; 2]);
            }
        }
        diag
    }

    /// The row of free-surface unknown i under [`SurfaceCondition::Extended`]: the
    /// Cleary–Monaghan row over its neighbours (and images) with the missing part of its support
    /// at P = 0, i.e. its diagonal raised to `full` ([`Ppe::full_support_diagonal`]) where the
    /// neighbours sum to less, and no source: −Σ_j c_ij (P_i − P_j) + (full − Σ_j |c_ij|) P_i = 0.
    /// The truncated support's ∇·u* is not imposed (it is inconsistent there, O(|u|/h) off
    /// for a linear velocity).
    ///
    /// [`SurfaceCondition::Extended`]: crate::scene::SurfaceCondition::Extended
    pub fn surface_row(
        &self,
        i: usize,
        row: usize,
        idx: &[usize],
        mom: &Moments,
        full: f64,
        t: &mut Vec<Triplet<usize, usize, f64>>,
    ) -> f64 {
        let rhs = self.fluid_row(i, row, idx, mom, Laplacian::ClearyMonaghan, 0.0, None, t);
        // The row's diagonal is the entry it pushed last.
        if let Some(d) = t.last_mut() {
            d.val = d.val.max(full);
        }
        rhs
    }

    /// The row of wall unknown w (Adami, Hu & Adams 2012): P_w Σ_f W_wf − Σ_f W_wf P_f =
    /// Σ_f W_wf ρ0 g·(x_w − x_f) over the fluid neighbours f.
    pub fn wall_row(
        &self,
        w: usize,
        row: usize,
        idx: &[usize],
        t: &mut Vec<Triplet<usize, usize, f64>>,
    ) -> f64 {
        let (k, h, pos, g) = (&self.kernel, self.h, self.positions, self.gravity);
        let (mut diag, mut rhs) = (0.0, 0.0);
        for &j in self.list.of(w) {
            let j = j as usize;
            if j >= self.n_fluid {
                continue;
            }
            let p = Pair::value(k, h, j, self.domain.separation(&pos[w], &pos[j]));
            diag += p.w_ij;
            if idx[j] != usize::MAX {
                t.push(Triplet::new(row, idx[j], -p.w_ij));
            }
            rhs -= p.w_ij * self.rho0 * dot(&g, &[-p.x_ij[0], -p.x_ij[1]]);
        }
        t.push(Triplet::new(row, row, diag));
        rhs
    }

    /// The corrected gradients L_i Σ_j V_j (f_j − f_i) ∇_iW_ij ([`terms::gradient`], difference
    /// form, Bonet & Lok 1999) of the pressure `p` and of the volume-correction potential `q`
    /// (images carry P_j + ρ0 g·(x' − x_j) and q_j: ∂q/∂n = 0 at the walls).
    pub fn corrected_gradients(
        &self,
        i: usize,
        l: &[[f64; 2]; 2],
        p: &[f64],
        q: &[f64],
    ) -> ([f64; 2], [f64; 2]) {
        let (k, h, pos, rho0) = (&self.kernel, self.h, self.positions, self.rho0);
        let (mut gp, mut gq) = ([0.0; 2], [0.0; 2]);
        let mut acc = |pair: &Pair<2>, m_j: f64, p_j: f64, q_j: f64| {
            let sp = terms::gradient(GradientForm::Difference, m_j, rho0, rho0, p[i], p_j);
            let sq = terms::gradient(GradientForm::Difference, m_j, rho0, rho0, q[i], q_j);
            for a in 0..2 {
                gp[a] += sp * pair.grad_w_ij[a];
                gq[a] += sq * pair.grad_w_ij[a];
            }
        };
        for &j in self.list.of(i) {
            let j = j as usize;
            if j == i {
                continue;
            }
            let pair = Pair::new(k, h, j, self.domain.separation(&pos[i], &pos[j]));
            acc(&pair, self.mass[j], p[j], q[j]);
        }
        if let Some(images) = self.images.get(i) {
            for im in images {
                let pair = im.pair(k, h, &pos[i]);
                let d = [im.x[0] - pos[im.j][0], im.x[1] - pos[im.j][1]];
                let pj = p[im.j] + rho0 * dot(&self.gravity, &d);
                acc(&pair, self.mass[im.j], pj, q[im.j]);
            }
        }
        (terms::apply(l, &gp), terms::apply(l, &gq))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;
    use crate::neighbours::find_neighbours;

    /// A 12 × 12 lattice of spacing dx (h = 1.3 dx), every particle a fluid unknown.
    fn lattice() -> (Vec<[f64; 2]>, f64, f64) {
        let dx = 0.1;
        let pos = (0..144)
            .map(|k| [(k % 12) as f64 * dx + 0.05, (k / 12) as f64 * dx + 0.05])
            .collect();
        (pos, dx, 1.3 * dx)
    }

    /// A PPE with the cubic spline at h = 0.13, ρ0 = 1000 and a tilted gravity (4.9, −8.5).
    fn tilted<'a>(
        pos: &'a [[f64; 2]],
        domain: &'a Domain<2>,
        nl: &'a NeighbourList,
        mass: &'a [f64],
        n_fluid: usize,
        images: &'a Images,
    ) -> Ppe<'a, CubicSpline> {
        let h = 0.13;
        Ppe {
            kernel: CubicSpline,
            h,
            eta2: crate::pairs::ETA2_FACTOR * h * h,
            rho0: 1000.0,
            gravity: [4.9, -8.5],
            domain,
            positions: pos,
            mass,
            list: nl,
            n_fluid,
            images,
        }
    }

    /// The wall row of Adami, Hu & Adams 2012 by hand, under a gravity with both components
    /// (a tilted tank): P_w Σ_f W_wf − Σ_f W_wf P_f = Σ_f W_wf ρ0 g·(x_w − x_f). Three fluid
    /// particles (unknowns 0 and 2; 1 is on the surface, no column) and the wall particle w = 3;
    /// the diagonal is Σ_f W_wf and each fluid unknown's entry −W_wf. (Shard 9/10 of
    /// src/implicit missed −x_ij,x → x_ij,x in g·(x_w − x_f): the scenes' gravity is vertical.)
    #[test]
    fn the_wall_row_is_adamis_under_a_tilted_gravity() {
        let k = CubicSpline;
        let h = 0.13;
        let pos = vec![[0.05, 0.08], [-0.07, 0.11], [0.12, 0.02], [0.0, 0.0]];
        let domain = Domain::bounded([-1.0, -1.0], [1.0, 1.0]);
        let nl = find_neighbours(&domain, Kernel::<2>::support_radius(&k, h), &pos).unwrap();
        let mass = vec![10.0; pos.len()];
        let ppe = tilted(&pos, &domain, &nl, &mass, 3, &NO_IMAGES);
        let (rho0, g) = (ppe.rho0, ppe.gravity);
        let idx = vec![0, usize::MAX, 1, 2];
        let mut t = Vec::new();
        let rhs = ppe.wall_row(3, 2, &idx, &mut t);
        let (mut diag, mut want) = (0.0, 0.0);
        let mut cols = Vec::new();
        for f in 0..3 {
            let d = [pos[3][0] - pos[f][0], pos[3][1] - pos[f][1]];
            let w = Kernel::<2>::value(&k, &d, d[0].hypot(d[1]), h);
            assert!(w > 0.0, "fluid {f} is a neighbour of the wall particle");
            diag += w;
            want += w * rho0 * (g[0] * d[0] + g[1] * d[1]);
            if idx[f] != usize::MAX {
                cols.push((idx[f], -w));
            }
        }
        println!("wall row: rhs {rhs:.12e} by hand {want:.12e}, diagonal {diag:.6e}, {t:?}");
        assert!((rhs - want).abs() <= 1e-12 * want.abs(), "{rhs} ≠ {want}");
        let d = t.last().unwrap();
        assert_eq!((d.row, d.col), (2, 2));
        assert!((d.val - diag).abs() <= 1e-12 * diag);
        let mut off: Vec<(usize, f64)> = t[..t.len() - 1].iter().map(|e| (e.col, e.val)).collect();
        off.sort_by_key(|e| e.0);
        assert_eq!(off.len(), cols.len());
        for ((c, v), (cw, vw)) in off.iter().zip(&cols) {
            assert_eq!(c, cw);
            assert!((v - vw).abs() <= 1e-12 * vw.abs());
        }
        assert!(t.iter().all(|e| e.row == 2));
    }

    /// An image's hydrostatic extension in the fluid row, under a gravity with both components:
    /// the row's term −c (P_i − P_j − s) with s = ρ0 g·(x′ − x_j). Particle i's only partner is
    /// one image, of a particle j far away with a known pressure (not an unknown), so the
    /// diagonal is −c and the right side −source − c s = −source + diag ρ0 g·(x′ − x_j).
    /// The corrected gradient's images carry the same extension. (Shard 9/10 of src/implicit
    /// missed x′ − x_j → x′ + x_j in the row's x component: the scenes' gravity is vertical.)
    #[test]
    fn an_images_hydrostatic_shift_follows_a_tilted_gravity() {
        let k = CubicSpline;
        let h = 0.13;
        let pos = vec![[0.0, 0.0], [5.0, 5.0]];
        let domain = Domain::bounded([-1.0, -1.0], [6.0, 6.0]);
        let nl = find_neighbours(&domain, Kernel::<2>::support_radius(&k, h), &pos).unwrap();
        assert!(
            nl.of(0).iter().all(|&j| j == 0),
            "j is not a neighbour of i"
        );
        let mass = vec![10.0; 2];
        let image = Image {
            j: 1,
            x: [0.07, -0.04],
            v: [0.0; 2],
            vw: [0.0; 2],
        };
        let images = Images {
            start: vec![0, 1, 1],
            all: vec![image],
        };
        let ppe = tilted(&pos, &domain, &nl, &mass, 2, &images);
        let (rho0, g) = (ppe.rho0, ppe.gravity);
        let mom = ppe.moments(0, &[[0.0; 2]; 2], DivergenceForm::Correct);
        let idx = [0, usize::MAX];
        let mut t = Vec::new();
        let source = 0.25;
        let rhs = ppe.fluid_row(
            0,
            0,
            &idx,
            &mom,
            Laplacian::ClearyMonaghan,
            source,
            None,
            &mut t,
        );
        assert_eq!(t.len(), 1, "the diagonal only: {t:?}");
        let diag = t[0].val;
        let d = [image.x[0] - pos[1][0], image.x[1] - pos[1][1]];
        let want = -source + diag * rho0 * (g[0] * d[0] + g[1] * d[1]);
        println!("diagonal {diag:.6e}, right side {rhs:.9e} against {want:.9e}");
        assert!(diag > 0.0);
        assert!((rhs - want).abs() <= 1e-12 * want.abs(), "{rhs} ≠ {want}");
        // The corrected pressure gradient sees the same extension: with P_j = 0 under g it
        // equals the gradient without gravity and P_j = ρ0 g·(x′ − x_j) given.
        let l = [[1.0, 0.0], [0.0, 1.0]];
        let s = rho0 * (g[0] * d[0] + g[1] * d[1]);
        let (under_g, _) = ppe.corrected_gradients(0, &l, &[0.0, 0.0], &[0.0, 0.0]);
        let flat = Ppe {
            gravity: [0.0; 2],
            ..ppe
        };
        let (given, _) = flat.corrected_gradients(0, &l, &[0.0, s], &[0.0, 0.0]);
        println!("∇P under g {under_g:?}, with the extension given {given:?}");
        assert!(given[0].hypot(given[1]) > 0.0);
        for a in 0..2 {
            assert!((under_g[a] - given[a]).abs() <= 1e-12 * given[0].hypot(given[1]));
        }
    }

    /// Each source form at Δt = 0.5 s (not 1, where s/Δt = sΔt): with ∇·u* = 3, ρ_i = 990,
    /// ρ_ref = 1000, so err = 0.01, and α = 0.2, the correct source is ∇·u*/Δt + α err/Δt² =
    /// 6 + 0.008; the printed one is ∇·u*/Δt alone (its divergence form is chosen by
    /// [`source_divergence`]); Shao & Lo's density-invariant one is (ρ_ref − ρ_i(1 − Δt∇·u*))
    /// /(ρ_ref Δt²) = 0.04 + 5.94 on a complete support and ∇·u*/Δt on an incomplete one.
    /// (Shard 9/10 of src/implicit missed the printed ∇·u*/Δt → ∇·u*·Δt: the lattice case of
    /// `verify::isph` calls it at Δt = 1.)
    #[test]
    fn each_source_form_at_a_step_other_than_one() {
        let mom = Moments {
            divr: 2.0,
            divu: 3.0,
            rho: 990.0,
            l: [[1.0, 0.0], [0.0, 1.0]],
            m: [0.0; 2],
        };
        let (dt, alpha, rho_ref) = (0.5, 0.2, 1000.0);
        let err = (rho_ref - mom.rho) / rho_ref;
        let got =
            |src: PpeSource, inner: bool| source_term(src, &mom, dt, alpha, err, inner, rho_ref);
        let cases = [
            (PpeSource::Divergence, true, 6.0 + 0.2 * 0.01 / 0.25),
            (PpeSource::DivergencePrinted, true, 6.0),
            (
                PpeSource::DensityInvariant,
                true,
                (1000.0 - 990.0 * (1.0 - 1.5)) / 250.0,
            ),
            (PpeSource::DensityInvariant, false, 6.0),
        ];
        for (src, inner, want) in cases {
            let s = got(src, inner);
            println!("{src:?} (inner {inner}): {s} against {want}");
            assert!(
                (s - want).abs() <= 1e-13 * want.abs(),
                "{src:?}: {s} ≠ {want}"
            );
        }
    }

    #[test]
    fn the_full_support_diagonal_is_an_interior_rows_and_a_surface_row_gets_it() {
        let (pos, dx, h) = lattice();
        let k = CubicSpline;
        let domain = Domain::bounded([-1.0, -1.0], [3.0, 3.0]);
        let nl = find_neighbours(&domain, Kernel::<2>::support_radius(&k, h), &pos).unwrap();
        let rho0 = 1000.0;
        let mass = vec![rho0 * dx * dx; pos.len()];
        let ppe = Ppe {
            kernel: k,
            h,
            eta2: crate::pairs::ETA2_FACTOR * h * h,
            rho0,
            gravity: [0.0, -9.81],
            domain: &domain,
            positions: &pos,
            mass: &mass,
            list: &nl,
            n_fluid: pos.len(),
            images: &NO_IMAGES,
        };
        let idx: Vec<usize> = (0..pos.len()).collect();
        let rest = vec![[0.0; 2]; pos.len()];
        let full = ppe.full_support_diagonal(dx * dx);
        assert!(
            full > 0.0,
            "the full-support diagonal must be positive: {full}"
        );
        let diag = |i: usize, surface: bool| {
            let mom = ppe.moments(i, &rest, DivergenceForm::Correct);
            let mut t = Vec::new();
            let rhs = if surface {
                ppe.surface_row(i, i, &idx, &mom, full, &mut t)
            } else {
                ppe.fluid_row(
                    i,
                    i,
                    &idx,
                    &mom,
                    Laplacian::ClearyMonaghan,
                    0.0,
                    None,
                    &mut t,
                )
            };
            let d = t.last().unwrap();
            assert_eq!(
                (d.row, d.col),
                (i, i),
                "the diagonal is the row's last entry"
            );
            (d.val, rhs, t.len())
        };
        // An interior particle (6, 6): its neighbours sum to the lattice's full support.
        let (d_in, _, _) = diag(6 * 12 + 6, false);
        println!("full-support diagonal {full:.9e}, interior row {d_in:.9e}");
        assert!(
            ((d_in - full) / full).abs() < 1e-12,
            "interior {d_in} against full {full}"
        );
        // A corner particle: truncated, so its neighbours sum to less; the surface row lifts
        // its diagonal to the full one, keeps its off-diagonal entries, and has no source.
        let (d_plain, _, n_plain) = diag(0, false);
        let (d_surf, rhs, n_surf) = diag(0, true);
        println!("corner: neighbours {d_plain:.6e}, surface row {d_surf:.6e}");
        assert!(
            d_plain < 0.5 * full,
            "a corner has less than half a support: {d_plain}"
        );
        assert_eq!(d_surf, full);
        assert_eq!(n_plain, n_surf);
        assert_eq!(rhs, 0.0, "the surface row has no source");
    }
}
