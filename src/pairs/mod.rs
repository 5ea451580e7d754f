//! The pair layer: one neighbour pair computed once, and every SPH pair term written once.
//!
//! A [`Pair`] holds what a pair term reads about the geometry of particles i and j —
//! `x_ij = x_i − x_j`, `r_ij`, `r_ij²` and `∇_i W_ij` (4.22) — with PySPH's fixed short names.
//! Its source does not matter to a term: a neighbour from the list (fluid or wall particle) and
//! a mirror image behind a wall ([`crate::boundary::mirror`]) give the same `Pair`, and the
//! explicit rates, the mirror walls, the implicit projection and the verification cases all
//! call the functions of [`terms`]. A check of a term is therefore a check of the code that
//! runs.

pub mod terms;

use crate::kernel::{GradConsts, Kernel};
use crate::lanes::Real;
use crate::neighbours::{Domain, NeighbourList};

/// η² = `ETA2_FACTOR`·h², the regulariser of (2.45), (4.42) and (C.1).
pub const ETA2_FACTOR: f64 = 0.01;

/// The geometry of one pair (i, j): `x_ij = x_i − x_j`, `r_ij = |x_ij|`, `r2 = x_ij·x_ij` and
/// `∇_i W_ij`. The kernel value `w_ij` is computed only where a term needs it ([`Pair::full`]).
/// `R` = [`crate::lanes::Lanes`]: L pairs of one particle i side by side ([`Pair::lanes`]).
#[derive(Clone, Copy, Debug)]
pub struct Pair<const D: usize, R = f64> {
    /// The source particle (for a mirror image: the particle it images; `usize::MAX` for
    /// pairs in lanes, whose j's their pass keeps).
    pub j: usize,
    pub x_ij: [R; D],
    pub r2: R,
    pub r_ij: R,
    /// W_ij; NaN unless the pair was made by [`Pair::full`], so that a term that reads it by
    /// mistake poisons its sum (and the stability guard stops the run) instead of reading 0.
    pub w_ij: R,
    pub grad_w_ij: [R; D],
}

impl<const D: usize, R: Real> Pair<D, R> {
    /// L pairs side by side with their gradients: [`Pair::new_with`] lane by lane, bit for
    /// bit (`Kernel::grad_lanes`).
    #[inline(always)]
    pub fn lanes<K: Kernel<D>, const L: usize>(kernel: &K, gc: &GradConsts, x_ij: [R; D]) -> Self
    where
        R: crate::lanes::Pack<L>,
    {
        let r2 = dot(&x_ij, &x_ij);
        let r_ij = Real::sqrt(r2);
        Pair {
            j: usize::MAX,
            x_ij,
            r2,
            r_ij,
            w_ij: Real::splat(f64::NAN),
            grad_w_ij: kernel.grad_lanes::<L, R>(&x_ij, r_ij, gc),
        }
    }
}

impl<const D: usize> Pair<D> {
    /// The pair with its kernel gradient.
    #[inline(always)]
    pub fn new<K: Kernel<D>>(kernel: &K, h: f64, j: usize, x_ij: [f64; D]) -> Self {
        Self::new_with(kernel, &kernel.grad_consts(h), j, x_ij)
    }

    /// [`Pair::new`] with the kernel's h-only factors taken once per pass.
    #[inline(always)]
    pub fn new_with<K: Kernel<D>>(kernel: &K, gc: &GradConsts, j: usize, x_ij: [f64; D]) -> Self {
        let r2 = dot(&x_ij, &x_ij);
        let r_ij = r2.sqrt();
        Pair {
            j,
            x_ij,
            r2,
            r_ij,
            w_ij: f64::NAN,
            grad_w_ij: kernel.grad_with(&x_ij, r_ij, gc),
        }
    }

    /// The pair with its kernel value and gradient.
    #[inline(always)]
    pub fn full<K: Kernel<D>>(kernel: &K, h: f64, j: usize, x_ij: [f64; D]) -> Self {
        let mut p = Self::new(kernel, h, j, x_ij);
        p.w_ij = kernel.value(&x_ij, p.r_ij, h);
        p
    }

    /// The pair with its kernel value only (summation sums, Shepard sums, wall weights).
    #[inline(always)]
    pub fn value<K: Kernel<D>>(kernel: &K, h: f64, j: usize, x_ij: [f64; D]) -> Self {
        let r2 = dot(&x_ij, &x_ij);
        let r_ij = r2.sqrt();
        Pair {
            j,
            x_ij,
            r2,
            r_ij,
            w_ij: kernel.value(&x_ij, r_ij, h),
            grad_w_ij: [f64::NAN; D],
        }
    }
}

/// The neighbour source of pairs: particle i and its neighbours in the list, through the
/// domain's (periodic) separation.
pub struct Neighbours<'a, K, const D: usize> {
    pub kernel: &'a K,
    pub h: f64,
    pub domain: &'a Domain<D>,
    pub positions: &'a [[f64; D]],
    pub list: &'a NeighbourList,
    /// The kernel support squared: a list with a skin (the Verlet list of the explicit
    /// solver) holds pairs beyond it, which the pair sources skip.
    r2_max: f64,
    /// The kernel's h-only factors of ∇W.
    gc: GradConsts,
}

impl<'a, K: Kernel<D>, const D: usize> Neighbours<'a, K, D> {
    pub fn new(
        kernel: &'a K,
        h: f64,
        domain: &'a Domain<D>,
        positions: &'a [[f64; D]],
        list: &'a NeighbourList,
    ) -> Self {
        let r = kernel.support_radius(h);
        Neighbours {
            kernel,
            h,
            domain,
            positions,
            list,
            r2_max: r * r,
            gc: kernel.grad_consts(h),
        }
    }

    /// x_i − x_j through the domain's (periodic) separation.
    #[inline(always)]
    pub fn x_ij(&self, i: usize, j: usize) -> [f64; D] {
        self.domain
            .separation(&self.positions[i], &self.positions[j])
    }

    /// The kernel support squared: the pair sources keep the pairs with r² below it.
    #[inline(always)]
    pub fn support2(&self) -> f64 {
        self.r2_max
    }

    /// The kernel's h-only factors of ∇W ([`Pair::new_with`], [`Pair::lanes`]).
    #[inline(always)]
    pub fn grad_consts(&self) -> &GradConsts {
        &self.gc
    }

    /// The pairs (i, j ≠ i) within the support, with their gradients.
    #[inline(always)]
    pub fn pairs(&self, i: usize) -> PairIter<'_, 'a, K, D, false> {
        PairIter {
            src: self,
            i,
            js: self.list.of(i).iter(),
        }
    }

    /// The pairs (i, j) within the support, j = i included, with kernel values (summation
    /// sums).
    #[inline(always)]
    pub fn value_pairs(&self, i: usize) -> PairIter<'_, 'a, K, D, true> {
        PairIter {
            src: self,
            i,
            js: self.list.of(i).iter(),
        }
    }
}

/// The pairs of particle i from [`Neighbours`]: `VALUE` = false gives [`Pair::new`] for j ≠ i,
/// true gives [`Pair::value`] with j = i included; pairs at or beyond the support are skipped.
/// A hand-written iterator (not a chain of adaptors), so that the skip inlines into the loops.
pub struct PairIter<'s, 'a, K, const D: usize, const VALUE: bool> {
    src: &'s Neighbours<'a, K, D>,
    i: usize,
    js: std::slice::Iter<'a, u32>,
}

impl<K: Kernel<D>, const D: usize, const VALUE: bool> Iterator for PairIter<'_, '_, K, D, VALUE> {
    type Item = Pair<D>;

    #[inline(always)]
    fn next(&mut self) -> Option<Pair<D>> {
        let src = self.src;
        for &j in self.js.by_ref() {
            let j = j as usize;
            if !VALUE && j == self.i {
                continue;
            }
            let x = src.x_ij(self.i, j);
            if dot(&x, &x) < src.r2_max {
                return Some(if VALUE {
                    Pair::value(src.kernel, src.h, j, x)
                } else {
                    Pair::new_with(src.kernel, &src.gc, j, x)
                });
            }
        }
        None
    }
}

#[inline(always)]
pub fn dot<R: Real, const D: usize>(a: &[R; D], b: &[R; D]) -> R {
    let mut s = R::splat(0.0);
    for k in 0..D {
        s = s + a[k] * b[k];
    }
    s
}

#[inline(always)]
pub fn sub<R: Real, const D: usize>(a: &[R; D], b: &[R; D]) -> [R; D] {
    std::array::from_fn(|k| a[k] - b[k])
}
