//! The sparse solves of the PPE on faer: LU with symbolic reuse, BiCGSTAB and CG with a
//! Jacobi preconditioner, the true residual checked after every solve. faer's API changes
//! between 0.x releases: every faer call of the implicit mode is in this file.

use super::state::{Buffers, IsphState, SolveWork};
use crate::error::{Error, Result, SolverFailure, SolverFailureKind};
use crate::scene::PpeSolver;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::lu::{LuRef, NumericLu};
use faer::sparse::{SparseColMat, Triplet};
use std::mem::MaybeUninit;
use std::sync::Arc;

/// The iterative solvers log the true residual at every this many iterations.
pub const HISTORY_EVERY: usize = 10;

/// faer's scratch for `req` in the kept buffer `mem`, grown (a reallocation, at least doubling)
/// when it is too small: its length leaves room to align the request wherever the buffer
/// starts.
fn scratch(mem: &mut Vec<MaybeUninit<u8>>, req: StackReq) -> &mut MemStack {
    let need = req.size_bytes() + req.align_bytes();
    if mem.len() < need {
        mem.resize(need, MaybeUninit::uninit());
    }
    MemStack::new(mem)
}

/// The PPE solutions for the matrix `a`, into `st.solved.sol` (and `sol_q`): the pressure for
/// the right side `b` and, when `second` holds a right side and its initial guess, the
/// volume-correction potential for it (the same matrix). `lagged-lu` solves the two together,
/// by block BiCGSTAB with its old factors (each application of the factors reads them once for
/// both columns); the other solvers, and `lagged-lu` on a step that renews its factors, solve
/// them one after the other.
pub(crate) fn solve(
    st: &mut IsphState,
    a: &SparseColMat<usize, f64>,
    b: &[f64],
    guess: &[f64],
    unknowns: &[usize],
    second: Option<(&[f64], &[f64])>,
) -> Result<()> {
    let mut w = std::mem::take(&mut st.solved);
    let out = solve_with(st, &mut w, a, b, guess, unknowns, second);
    st.solved = w;
    out
}

fn solve_with(
    st: &mut IsphState,
    w: &mut SolveWork,
    a: &SparseColMat<usize, f64>,
    b: &[f64],
    guess: &[f64],
    unknowns: &[usize],
    second: Option<(&[f64], &[f64])>,
) -> Result<()> {
    let SolveWork { sol, sol_q, bufs } = w;
    if let (PpeSolver::LaggedLu, Some((bq, gq))) = (st.spec.solver, second) {
        let n = b.len();
        let fail = |kind| SolverFailure::error("lagged-lu", n, kind);
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let (bn, bqn) = (norm(b), norm(bq));
        if bn.is_finite() && bqn.is_finite() && bn > 0.0 && bqn > 0.0 {
            renew_lagged(st, a, unknowns, &fail)?;
            if !st.lu_fresh
                && lagged_pair(
                    st,
                    bufs,
                    a,
                    [b, bq],
                    [bn, bqn],
                    [guess, gq],
                    unknowns,
                    [sol, sol_q],
                )?
            {
                return Ok(());
            }
            // Fresh factors (renewed now or after a failed block solve): both by LU.
            solve_one(st, bufs, a, b, guess, unknowns, false, sol)?;
            return solve_one(st, bufs, a, bq, gq, unknowns, false, sol_q);
        }
    }
    solve_one(st, bufs, a, b, guess, unknowns, true, sol)?;
    match second {
        Some((bq, gq)) => solve_one(st, bufs, a, bq, gq, unknowns, false, sol_q),
        None => Ok(()),
    }
}

/// A second right side of the last matrix solved (the volume correction after the active set
/// of the extended surface condition), into `st.solved.sol_q`: LU reuses its factors,
/// `lagged-lu` too when they are fresh.
pub(crate) fn solve_second(
    st: &mut IsphState,
    a: &SparseColMat<usize, f64>,
    b: &[f64],
    guess: &[f64],
    unknowns: &[usize],
) -> Result<()> {
    let mut w = std::mem::take(&mut st.solved);
    let SolveWork { sol_q, bufs, .. } = &mut w;
    let out = solve_one(st, bufs, a, b, guess, unknowns, false, sol_q);
    st.solved = w;
    out
}

/// `lagged-lu`'s two right sides by block BiCGSTAB with the old factors, each column scaled
/// to unit norm (so that the block's stopping test weighs them alike) and its true residual
/// checked, into `out`. `false` (and the factors renewed) when BiCGSTAB did not converge.
#[allow(clippy::too_many_arguments)]
fn lagged_pair(
    st: &mut IsphState,
    bufs: &mut Buffers,
    a: &SparseColMat<usize, f64>,
    b: [&[f64]; 2],
    bn: [f64; 2],
    guess: [&[f64]; 2],
    unknowns: &[usize],
    out: [&mut Vec<f64>; 2],
) -> Result<bool> {
    let n = b[0].len();
    let fail = |kind| SolverFailure::error("lagged-lu", n, kind);
    let spec = st.spec.clone();
    let Some(lu) = factors(st) else {
        return Ok(false);
    };
    let Buffers {
        rhs,
        x,
        dinv,
        old,
        r: rbuf,
        history,
        mem,
    } = bufs;
    let pre = LaggedLu::new(lu, &st.lu_unknowns, unknowns, a, old, dinv);
    rhs.clear();
    x.clear();
    for c in 0..2 {
        rhs.extend(b[c].iter().map(|v| v / bn[c]));
        x.extend((0..n).map(|i| guess[c].get(i).copied().unwrap_or(0.0) / bn[c]));
    }
    let res = krylov(&spec, a, rhs, x, 2, &pre, false, rbuf, history, mem);
    let Ok(k) = res else {
        st.stats.lagged_fallbacks += 1;
        factorise(st, a, unknowns, &fail)?;
        return Ok(false);
    };
    let mut r = [0.0; 2];
    let [out0, out1] = out;
    for (c, o) in [out0, out1].into_iter().enumerate() {
        o.clear();
        o.extend(x[c * n..(c + 1) * n].iter().map(|v| v * bn[c]));
        r[c] = residual_with(a, o, b[c], rbuf) / bn[c];
    }
    // BiCGSTAB's recursive residual can fall below the tolerance while the true one stays
    // above it (the residual gap, near round-off with old factors): fresh factors then.
    let limit = 10.0 * spec.tolerance;
    if r.iter().any(|r| r.is_nan() || *r > limit) {
        st.stats.lagged_fallbacks += 1;
        factorise(st, a, unknowns, &fail)?;
        return Ok(false);
    }
    for r in r {
        accept(st, &fail, r, limit, k)?;
    }
    std::mem::swap(&mut st.stats.last_history, history);
    st.stats.pair_solves += 1;
    st.lagged_iterations = k;
    Ok(true)
}

/// `lagged-lu` before a new matrix's solve: renews the factors when there are none, when the
/// particle count changed or when the last solve with them took more than
/// `refactor_iterations`; `st.lu_fresh` says whether they are the new matrix's.
fn renew_lagged(
    st: &mut IsphState,
    a: &SparseColMat<usize, f64>,
    unknowns: &[usize],
    fail: &dyn Fn(SolverFailureKind) -> Error,
) -> Result<()> {
    let stale = st.lu.is_none()
        || st.lu_unknowns.len() != unknowns.len()
        || st.lagged_iterations > st.spec.refactor_iterations;
    st.lu_fresh = false;
    if stale {
        factorise(st, a, unknowns, fail)?;
    }
    Ok(())
}

/// The PPE solution for the matrix `a` and right side `b`, with the true residual checked,
/// into `out`. `unknowns`: each particle's unknown in `a` (or `usize::MAX`), by which
/// `lagged-lu` carries its old factors over to a system whose unknowns changed. `refactor`:
/// this is a new matrix (the pressure solve), not a second right side of the last one (the
/// volume correction): `lu` factorises it, `lagged-lu` decides whether to.
#[allow(clippy::too_many_arguments)]
fn solve_one(
    st: &mut IsphState,
    bufs: &mut Buffers,
    a: &SparseColMat<usize, f64>,
    b: &[f64],
    guess: &[f64],
    unknowns: &[usize],
    refactor: bool,
    out: &mut Vec<f64>,
) -> Result<()> {
    let n = b.len();
    let name = match st.spec.solver {
        PpeSolver::Lu => "lu",
        PpeSolver::Bicgstab => "bicgstab",
        PpeSolver::Cg => "cg",
        PpeSolver::LaggedLu => "lagged-lu",
    };
    let fail = |kind| SolverFailure::error(name, n, kind);
    if refactor {
        // A new matrix: the factors held are an older one's (also when this side is 0 and
        // nothing is factorised for it, so that a second side is not solved with them).
        st.lu_fresh = false;
    }
    let bn = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    if !bn.is_finite() {
        return Err(fail(SolverFailureKind::NonFiniteRhs));
    }
    out.clear();
    if bn == 0.0 {
        out.resize(n, 0.0);
        return Ok(());
    }
    let spec = st.spec.clone();
    let Buffers {
        rhs,
        x,
        dinv,
        old,
        r: rbuf,
        history,
        mem,
    } = bufs;
    let load = |rhs: &mut Vec<f64>, x: &mut Vec<f64>| {
        rhs.clear();
        rhs.extend_from_slice(b);
        x.clear();
        x.extend((0..n).map(|i| guess.get(i).copied().unwrap_or(0.0)));
    };
    let not_converged = |xs: &[f64], detail: String, rbuf: &mut Vec<f64>| {
        fail(SolverFailureKind::NotConverged {
            iterations: spec.max_iterations,
            residual: residual_with(a, xs, b, rbuf) / bn,
            tolerance: spec.tolerance,
            detail,
        })
    };
    // (iterations, solved by the iterative method, its true residual when known); the
    // solution in `out`.
    let (iters, iterative, known) = match spec.solver {
        PpeSolver::Lu => {
            if !st.lu_fresh {
                factorise(st, a, unknowns, &fail)?;
            }
            lu_apply(st, b, out, mem)?;
            (1, false, None)
        }
        PpeSolver::Bicgstab | PpeSolver::Cg => {
            jacobi(a, dinv);
            let cg = spec.solver == PpeSolver::Cg;
            load(rhs, x);
            let pre = faer::ColRef::from_slice(dinv);
            let res = krylov(
                &spec,
                a,
                rhs,
                x,
                1,
                pre.as_diagonal(),
                cg,
                rbuf,
                history,
                mem,
            );
            let iters = res.map_err(|e| not_converged(x, e, rbuf))?;
            if refactor {
                // The pressure solve's history (not the volume correction's).
                std::mem::swap(&mut st.stats.last_history, history);
            }
            out.extend_from_slice(x);
            (iters, true, None)
        }
        PpeSolver::LaggedLu => {
            if refactor {
                renew_lagged(st, a, unknowns, &fail)?;
            }
            let mut lagged = None;
            if !st.lu_fresh {
                if let Some(lu) = factors(st) {
                    let pre = LaggedLu::new(lu, &st.lu_unknowns, unknowns, a, old, dinv);
                    load(rhs, x);
                    let res = krylov(&spec, a, rhs, x, 1, &pre, false, rbuf, history, mem);
                    // Converged by its own (recursive) residual but not by the true one (the
                    // residual gap): a fallback, as when it did not converge. The residual
                    // computed here is the one accepted below (one mat-vec per solve).
                    let res = res.and_then(|k| {
                        let r = residual_with(a, x, b, rbuf) / bn;
                        if r <= 10.0 * spec.tolerance {
                            Ok((k, r))
                        } else {
                            Err(format!("true residual {r:.3e}"))
                        }
                    });
                    if let Ok((k, r)) = res {
                        if refactor {
                            std::mem::swap(&mut st.stats.last_history, history);
                            st.lagged_iterations = k;
                        }
                        lagged = Some((k, r));
                    } else {
                        st.stats.lagged_fallbacks += 1;
                    }
                }
            }
            match lagged {
                Some((k, r)) => {
                    out.extend_from_slice(x);
                    (k, true, Some(r))
                }
                None => {
                    if !st.lu_fresh {
                        // No factors (a volume correction before any pressure solve) or
                        // BiCGSTAB did not converge with the old ones: renew them.
                        factorise(st, a, unknowns, &fail)?;
                    }
                    lu_apply(st, b, out, mem)?;
                    (1, false, None)
                }
            }
        }
    };
    let r = known.unwrap_or_else(|| residual_with(a, out, b, rbuf) / bn);
    // The true residual must meet the tolerance (LU: round-off; iterative: its stopping test
    // on the preconditioned residual, with a factor 10 of slack for the unpreconditioned norm).
    let limit = if iterative {
        10.0 * spec.tolerance
    } else {
        1e-8
    };
    accept(st, &fail, r, limit, iters)
}

/// A solve whose true relative residual `r` meets `limit` is counted; otherwise (or NaN) it is
/// an error naming both.
fn accept(
    st: &mut IsphState,
    fail: &dyn Fn(SolverFailureKind) -> Error,
    r: f64,
    limit: f64,
    iterations: usize,
) -> Result<()> {
    if r.is_nan() || r > limit {
        return Err(fail(SolverFailureKind::Residual {
            residual: r,
            limit,
            iterations,
        }));
    }
    st.stats.iterations += iterations as u64;
    st.stats.max_residual = st.stats.max_residual.max(r);
    st.stats.solves += 1;
    Ok(())
}

/// Factorises `a` (whose unknowns are `unknowns`) by sparse LU into `st.lu`, reusing the
/// symbolic factorisation while the sparsity pattern is unchanged.
fn factorise(
    st: &mut IsphState,
    a: &SparseColMat<usize, f64>,
    unknowns: &[usize],
    fail: &dyn Fn(SolverFailureKind) -> Error,
) -> Result<()> {
    let (col_ptr, row_idx) = (a.symbolic().col_ptr(), a.symbolic().row_idx());
    let reuse = st.symbolic.is_some() && st.pattern.0 == col_ptr && st.pattern.1 == row_idx;
    let symbolic = match (&st.symbolic, reuse) {
        (Some(s), true) => {
            st.stats.symbolic_reused += 1;
            s.clone()
        }
        _ => Arc::new(
            faer::sparse::linalg::lu::factorize_symbolic_lu(a.symbolic(), Default::default())
                .map_err(|e| fail(SolverFailureKind::Factorisation(format!("symbolic: {e:?}"))))?,
        ),
    };
    let par = faer::get_global_parallelism();
    // A new NumericLu each time: faer 0.24.4's simplicial factorisation only grows the column
    // pointers of a reused one, so factors of a smaller matrix after a larger one fail its
    // solve's shape assertion (found by the implicit resume test, a panic).
    let mut numeric = NumericLu::new();
    let mut mem =
        MemBuffer::try_new(symbolic.factorize_numeric_lu_scratch::<f64>(par, Default::default()))
            .map_err(|e| fail(SolverFailureKind::Factorisation(format!("{e:?}"))))?;
    symbolic
        .factorize_numeric_lu(
            &mut numeric,
            a.as_ref(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .map_err(|e| fail(SolverFailureKind::Factorisation(format!("{e:?}"))))?;
    st.symbolic = Some(symbolic);
    if !reuse {
        st.pattern.0.clear();
        st.pattern.0.extend_from_slice(col_ptr);
        st.pattern.1.clear();
        st.pattern.1.extend_from_slice(row_idx);
    }
    st.lu = Some(numeric);
    st.lu_unknowns.clear();
    st.lu_unknowns.extend_from_slice(unknowns);
    st.lu_fresh = true;
    st.lagged_iterations = 0;
    st.stats.factorisations += 1;
    Ok(())
}

/// The LU factors in `st`, if any.
fn factors(st: &IsphState) -> Option<LuRef<'_, usize, f64>> {
    match (&st.symbolic, &st.lu) {
        (Some(s), Some(n)) => Some(LuRef::new_unchecked(s, n)),
        _ => None,
    }
}

/// faer's scratch for one triangular solve of `ncols` columns with `lu` on `par`.
fn lu_solve_scratch(lu: LuRef<'_, usize, f64>, ncols: usize, par: faer::Par) -> StackReq {
    lu.symbolic().solve_in_place_scratch::<f64>(ncols, par)
}

/// The bytes of one column's triangular solve with `lu` (one thread), with room for its
/// alignment wherever its part of a stack starts.
fn column_scratch_bytes(lu: LuRef<'_, usize, f64>) -> usize {
    let one = lu_solve_scratch(lu, 1, faer::Par::Seq);
    one.size_bytes() + one.align_bytes()
}

/// `b` solved with the LU factors in `st`, into `out`.
fn lu_apply(
    st: &IsphState,
    b: &[f64],
    out: &mut Vec<f64>,
    mem: &mut Vec<MaybeUninit<u8>>,
) -> Result<()> {
    let lu = factors(st).ok_or(Error::Internal("no LU factors to solve with"))?;
    let par = faer::get_global_parallelism();
    out.clear();
    out.extend_from_slice(b);
    let x = faer::MatMut::from_column_major_slice_mut(&mut out[..], b.len(), 1);
    let stack = scratch(mem, lu_solve_scratch(lu, 1, par));
    lu.solve_in_place_with_conj(faer::Conj::No, x, par, stack);
    Ok(())
}

/// 1/diag(a) (1 where the diagonal is 0) into `dinv`: the Jacobi preconditioner.
fn jacobi(a: &SparseColMat<usize, f64>, dinv: &mut Vec<f64>) {
    let n = a.ncols();
    dinv.clear();
    dinv.resize(n, 0.0);
    for (j, d) in dinv.iter_mut().enumerate() {
        for (i, v) in a.as_ref().row_idx_of_col(j).zip(a.as_ref().val_of_col(j)) {
            if i == j {
                *d = *v;
            }
        }
    }
    for d in dinv.iter_mut() {
        *d = if *d != 0.0 { 1.0 / *d } else { 1.0 };
    }
}

/// BiCGSTAB (or CG) preconditioned by `pre` for the `k` right sides in `rhs` (column-major;
/// a block method when k > 1), from and into `x`: the iterations (or faer's error). The true
/// relative residual of the first column at every [`HISTORY_EVERY`]-th iteration goes to
/// `history` (cleared first).
#[allow(clippy::too_many_arguments)]
fn krylov<P: faer::matrix_free::Precond<f64>>(
    spec: &crate::scene::IsphSpec,
    a: &SparseColMat<usize, f64>,
    rhs: &[f64],
    x: &mut [f64],
    k: usize,
    pre: P,
    cg: bool,
    rbuf: &mut Vec<f64>,
    history: &mut Vec<f64>,
    mem: &mut Vec<MaybeUninit<u8>>,
) -> std::result::Result<usize, String> {
    use faer::matrix_free::{bicgstab, conjugate_gradient, IdentityPrecond};
    let n = rhs.len() / k;
    let b = &rhs[..n];
    let bn = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    let rhs = faer::MatRef::from_column_major_slice(rhs, n, k);
    let x = faer::MatMut::from_column_major_slice_mut(x, n, k);
    // The previous solution as the initial guess (never InitialGuessStatus::Zero: see
    // DEPENDENCIES.md, faer 0.24.4 returns wrong solutions with it).
    // The true relative residual ‖b − A x‖/‖b‖ at every HISTORY_EVERY-th iteration
    // (an extra product with A each time: every iteration would add ~60 % to the solve).
    history.clear();
    let mut it = 0usize;
    let mut log = |x: faer::MatRef<'_, f64>| {
        if it % HISTORY_EVERY == 0 {
            let r = match x.col(0).try_as_col_major() {
                Some(c) => residual_with(a, c.as_slice(), b, rbuf),
                None => {
                    let xs: Vec<f64> = (0..n).map(|i| x[(i, 0)]).collect();
                    residual_with(a, &xs, b, rbuf)
                }
            };
            history.push(r / bn);
        }
        it += 1;
    };
    let par = faer::Par::Seq;
    if !cg {
        let params = bicgstab::BicgParams {
            rel_tolerance: spec.tolerance,
            max_iters: spec.max_iterations,
            ..Default::default()
        };
        let req = bicgstab::bicgstab_scratch(&pre, IdentityPrecond { dim: n }, a.as_ref(), k, par);
        bicgstab::bicgstab(
            x,
            &pre,
            IdentityPrecond { dim: n },
            a.as_ref(),
            rhs,
            params,
            &mut log,
            par,
            scratch(mem, req),
        )
        .map(|i| i.iter_count)
        .map_err(|e| format!("{e:?}"))
    } else {
        let params = conjugate_gradient::CgParams {
            rel_tolerance: spec.tolerance,
            max_iters: spec.max_iterations,
            ..Default::default()
        };
        let req = conjugate_gradient::conjugate_gradient_scratch(&pre, a.as_ref(), k, par);
        conjugate_gradient::conjugate_gradient(
            x,
            &pre,
            a.as_ref(),
            rhs,
            params,
            &mut log,
            par,
            scratch(mem, req),
        )
        .map(|i| i.iter_count)
        .map_err(|e| format!("{e:?}"))
    }
}

/// The lagged LU preconditioner: a vector of the new system's unknowns is carried to the
/// factorised system's (the particles that are unknowns in both; 0 for the old unknowns that
/// are not new ones), solved with the old factors and carried back; a new unknown that was not
/// one of the old system's takes the Jacobi step 1/a_ii. A fixed linear map, so BiCGSTAB may
/// use it as its preconditioner. Its work vectors come from faer's scratch.
#[derive(Debug)]
struct LaggedLu<'a> {
    lu: LuRef<'a, usize, f64>,
    /// Each new unknown's index in the factorised system (or `usize::MAX`).
    old: &'a [usize],
    m_old: usize,
    dinv: &'a [f64],
}

impl<'a> LaggedLu<'a> {
    /// The preconditioner, its maps written into the kept `old` and `dinv`.
    fn new(
        lu: LuRef<'a, usize, f64>,
        old_unknowns: &[usize],
        new_unknowns: &[usize],
        a: &SparseColMat<usize, f64>,
        old: &'a mut Vec<usize>,
        dinv: &'a mut Vec<f64>,
    ) -> Self {
        old.clear();
        old.resize(a.ncols(), usize::MAX);
        for (&u_new, &u_old) in new_unknowns.iter().zip(old_unknowns) {
            if u_new != usize::MAX {
                old[u_new] = u_old;
            }
        }
        let m_old = old_unknowns.iter().filter(|&&u| u != usize::MAX).count();
        jacobi(a, dinv);
        LaggedLu {
            lu,
            old,
            m_old,
            dinv,
        }
    }
}

impl faer::matrix_free::LinOp<f64> for LaggedLu<'_> {
    /// The old system's vectors (m_old × k) and one triangular solve's scratch per column,
    /// each with room for its alignment wherever it starts.
    fn apply_scratch(&self, rhs_ncols: usize, _par: faer::Par) -> StackReq {
        let tmp = faer::linalg::temp_mat_scratch::<f64>(self.m_old, rhs_ncols);
        let per = column_scratch_bytes(self.lu);
        StackReq::new::<u8>(tmp.size_bytes() + tmp.align_bytes() + per * rhs_ncols)
    }
    fn nrows(&self) -> usize {
        self.old.len()
    }
    fn ncols(&self) -> usize {
        self.old.len()
    }
    fn apply(
        &self,
        mut out: faer::MatMut<'_, f64>,
        rhs: faer::MatRef<'_, f64>,
        _par: faer::Par,
        stack: &mut MemStack,
    ) {
        let k = rhs.ncols();
        let (mut tmp, stack) = faer::linalg::temp_mat_zeroed::<f64, _, _>(self.m_old, k, stack);
        let mut tmp = faer::mat::AsMatMut::as_mat_mut(&mut tmp);
        for c in 0..k {
            for (u, &o) in self.old.iter().enumerate() {
                if o != usize::MAX {
                    tmp[(o, c)] = rhs[(u, c)];
                }
            }
        }
        // Each column on one thread, the columns side by side: faer's parallel supernodal
        // triangular solve is slower on two cores than on one (the implicit benchmark at 1e5:
        // 1.50 s against 1.28 s of solve per step), and a column's result does not depend on
        // the threads. Each column has its own part of the scratch.
        let per = column_scratch_bytes(self.lu);
        fn each_column(
            lu: LuRef<'_, usize, f64>,
            m: faer::MatMut<'_, f64>,
            per: usize,
            stack: &mut MemStack,
        ) {
            if m.ncols() <= 1 {
                lu.solve_in_place_with_conj(faer::Conj::No, m, faer::Par::Seq, stack);
            } else {
                let half = m.ncols() / 2;
                let (l, r) = m.split_at_col_mut(half);
                let (mine, rest) = stack.make_aligned_uninit::<u8>(per * half, 1);
                let mine = MemStack::new(mine);
                rayon::join(
                    || each_column(lu, l, per, mine),
                    || each_column(lu, r, per, rest),
                );
            }
        }
        each_column(self.lu, tmp.as_mut(), per, stack);
        for c in 0..k {
            for (u, &o) in self.old.iter().enumerate() {
                out[(u, c)] = if o != usize::MAX {
                    tmp[(o, c)]
                } else {
                    rhs[(u, c)] * self.dinv[u]
                };
            }
        }
    }
    fn conj_apply(
        &self,
        out: faer::MatMut<'_, f64>,
        rhs: faer::MatRef<'_, f64>,
        par: faer::Par,
        stack: &mut MemStack,
    ) {
        // Real: the conjugate is the operator itself.
        self.apply(out, rhs, par, stack)
    }
}

impl faer::matrix_free::Precond<f64> for LaggedLu<'_> {}

/// ‖b − A x‖.
pub fn residual(a: &SparseColMat<usize, f64>, x: &[f64], b: &[f64]) -> f64 {
    residual_with(a, x, b, &mut Vec::new())
}

/// ‖b − A x‖ with `r` as the work vector.
fn residual_with(a: &SparseColMat<usize, f64>, x: &[f64], b: &[f64], r: &mut Vec<f64>) -> f64 {
    r.clear();
    r.extend_from_slice(b);
    let a = a.as_ref();
    for j in 0..x.len() {
        for (i, v) in a.row_idx_of_col(j).zip(a.val_of_col(j)) {
            r[i] -= v * x[j];
        }
    }
    r.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The matrix's storage, kept between steps: [`CscStore::build`] assembles a matrix from
/// triplets into these vectors (no allocation once they have grown), [`CscStore::recycle`]
/// takes them back from a matrix no longer needed.
#[derive(Default)]
pub(crate) struct CscStore {
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    val: Vec<f64>,
    /// The triplets in column order (faer's "argsort", the top bit marking a duplicate).
    order: Vec<usize>,
}

impl CscStore {
    /// The m × m matrix of `trips`, duplicates summed: the same matrix, bit for bit, as
    /// faer's `SparseColMat::try_new_from_triplets` (faer 0.24.4, `try_new_from_indices_impl`
    /// and `new_from_argsort_impl`), whose steps it repeats: the triplets bucketed by column
    /// in their order, each column's bucket sorted by `sort_unstable_by_key` on (row, col),
    /// duplicates summed in that sorted order (the order of a sum of three or more duplicates,
    /// the mirror images of one neighbour, sets its rounding). A unit test compares the two.
    pub(crate) fn build(
        &mut self,
        m: usize,
        trips: &[Triplet<usize, usize, f64>],
    ) -> Result<SparseColMat<usize, f64>> {
        let top = 1usize << (usize::BITS - 1);
        let n = trips.len();
        if let Some(t) = trips.iter().find(|t| t.row >= m || t.col >= m) {
            return Err(SolverFailure::error(
                "assembly",
                m,
                SolverFailureKind::Assembly(format!(
                    "entry ({}, {}) outside the {m} × {m} matrix",
                    t.row, t.col
                )),
            ));
        }
        let mut col_ptr = std::mem::take(&mut self.col_ptr);
        let mut row_idx = std::mem::take(&mut self.row_idx);
        let mut val = std::mem::take(&mut self.val);
        let order = &mut self.order;
        col_ptr.clear();
        col_ptr.resize(m + 1, 0);
        row_idx.clear();
        val.clear();
        order.clear();
        for t in trips {
            col_ptr[t.col + 1] += 1;
        }
        let mut prev = 0;
        for c in col_ptr.iter_mut() {
            let start = prev;
            prev += *c;
            *c = start;
        }
        order.resize(n, 0);
        for (i, t) in trips.iter().enumerate() {
            let off = &mut col_ptr[t.col + 1];
            order[*off] = i;
            *off += 1;
        }
        for c in 0..m {
            order[col_ptr[c]..col_ptr[c + 1]]
                .sort_unstable_by_key(|&i| (trips[i].row, trips[i].col));
        }
        let mut prev = (usize::MAX, usize::MAX);
        for o in order.iter_mut() {
            let t = &trips[*o];
            let key = (t.row, t.col);
            if key == prev {
                *o |= top;
            }
            prev = key;
        }
        let mut reader = 0;
        for c in 0..m {
            let mut unique = 0;
            let mut prev = usize::MAX;
            while reader < n {
                let t = &trips[order[reader] & !top];
                if t.col != c {
                    break;
                }
                reader += 1;
                if t.row == prev {
                    continue;
                }
                prev = t.row;
                row_idx.push(t.row);
                unique += 1;
            }
            col_ptr[c + 1] = col_ptr[c] + unique;
        }
        for &o in order.iter() {
            let v = trips[o & !top].val;
            if o & top != 0 {
                let last = val.len() - 1;
                val[last] += v;
            } else {
                val.push(v);
            }
        }
        // `new_checked` verifies the structure faer's solvers rely on (sorted, in-bounds row
        // indices per column). No triplets: the column pointers are all 0, as faer's.
        let symbolic =
            faer::sparse::SymbolicSparseColMat::new_checked(m, m, col_ptr, None, row_idx);
        Ok(SparseColMat::new(symbolic, val))
    }

    /// Takes back the storage of a matrix built by [`CscStore::build`].
    pub(crate) fn recycle(&mut self, a: SparseColMat<usize, f64>) {
        let (symbolic, val) = a.into_parts();
        let (_, _, col_ptr, _, row_idx) = symbolic.into_parts();
        self.col_ptr = col_ptr;
        self.row_idx = row_idx;
        self.val = val;
    }
}

/// One sparse LU solve of the matrix given by triplets (duplicates summed), with the true
/// residual ‖b − Ax‖/‖b‖ required below 1e-8: the reference solves of the verification cases.
pub fn lu_solve(m: usize, trips: &[Triplet<usize, usize, f64>], b: &[f64]) -> Result<Vec<f64>> {
    use faer::linalg::solvers::Solve;
    let fail = |kind| SolverFailure::error("lu", m, kind);
    let a = SparseColMat::<usize, f64>::try_new_from_triplets(m, m, trips)
        .map_err(|e| fail(SolverFailureKind::Assembly(format!("{e:?}"))))?;
    use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
    let sym = SymbolicLu::try_new(a.symbolic())
        .map_err(|e| fail(SolverFailureKind::Factorisation(format!("{e:?}"))))?;
    let lu = Lu::try_new_with_symbolic(sym, a.as_ref())
        .map_err(|e| fail(SolverFailureKind::Factorisation(format!("{e:?}"))))?;
    let x = lu.solve(&faer::Col::<f64>::from_fn(m, |i| b[i]));
    let x: Vec<f64> = (0..m).map(|i| x[i]).collect();
    let bn = b.iter().map(|v| v * v).sum::<f64>().sqrt();
    let r = residual(&a, &x, b) / bn.max(1e-300);
    if r.is_nan() || r >= 1e-8 {
        return Err(fail(SolverFailureKind::Residual {
            residual: r,
            limit: 1e-8,
            iterations: 1,
        }));
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`solve`], its solutions copied out of the state (the second only when asked for).
    fn solved(
        st: &mut IsphState,
        a: &SparseColMat<usize, f64>,
        b: &[f64],
        guess: &[f64],
        unknowns: &[usize],
        second: Option<(&[f64], &[f64])>,
    ) -> Result<(Vec<f64>, Option<Vec<f64>>)> {
        solve(st, a, b, guess, unknowns, second)?;
        let w = &st.solved;
        Ok((w.sol.clone(), second.map(|_| w.sol_q.clone())))
    }

    /// A 1D Laplacian-like matrix of `n` unknowns, diagonal `d` and off-diagonals −1, scaled
    /// by `s` off the diagonal (the same pattern for every `d`, `s`).
    fn tridiagonal(n: usize, d: f64, s: f64) -> SparseColMat<usize, f64> {
        let mut t = Vec::new();
        for i in 0..n {
            t.push(Triplet::new(i, i, d + 0.01 * i as f64));
            if i > 0 {
                t.push(Triplet::new(i, i - 1, -s));
            }
            if i + 1 < n {
                t.push(Triplet::new(i, i + 1, -s * 0.9));
            }
        }
        SparseColMat::try_new_from_triplets(n, n, &t).unwrap()
    }

    fn lagged(max_iterations: usize) -> IsphState {
        let spec = crate::scene::IsphSpec {
            solver: PpeSolver::LaggedLu,
            max_iterations,
            ..Default::default()
        };
        IsphState::with(spec, None)
    }

    /// The tests' unknowns (one per particle), right sides b and bq and a zero vector.
    fn sides(n: usize) -> (Vec<usize>, Vec<f64>, Vec<f64>, Vec<f64>) {
        (
            (0..n).collect(),
            (0..n).map(|i| 1.0 + (i as f64).sin()).collect(),
            (0..n).map(|i| (0.3 * i as f64).cos()).collect(),
            vec![0.0; n],
        )
    }

    /// The two right sides, each times `scale`.
    fn scaled(b: &[f64], bq: &[f64], scale: f64) -> (Vec<f64>, Vec<f64>) {
        (
            b.iter().map(|v| v * scale).collect(),
            bq.iter().map(|v| v * scale).collect(),
        )
    }

    /// `st` after solving b with the first matrix (`tridiagonal(n, 2.5, 1.0)`, factorised).
    fn after_first_matrix(mut st: IsphState, n: usize) -> IsphState {
        let (unknowns, b, _, zero) = sides(n);
        solved(
            &mut st,
            &tridiagonal(n, 2.5, 1.0),
            &b,
            &zero,
            &unknowns,
            None,
        )
        .unwrap();
        st
    }

    fn relative_residual(a: &SparseColMat<usize, f64>, x: &[f64], b: &[f64]) -> f64 {
        residual(a, x, b) / b.iter().map(|v| v * v).sum::<f64>().sqrt()
    }

    /// The relative residuals of `a`'s two right sides solved as a pair (one unknown per
    /// particle, zero initial guesses).
    fn pair_residuals(
        st: &mut IsphState,
        a: &SparseColMat<usize, f64>,
        b: &[f64],
        bq: &[f64],
    ) -> [f64; 2] {
        let n = b.len();
        let (unknowns, zero) = ((0..n).collect::<Vec<usize>>(), vec![0.0; n]);
        let (x, xq) = solved(st, a, b, &zero, &unknowns, Some((bq, &zero))).unwrap();
        [
            relative_residual(a, &x, b),
            relative_residual(a, &xq.unwrap(), bq),
        ]
    }

    /// `lagged-lu` factorises the first matrix and solves by LU; a nearby matrix (the next
    /// step's) is solved by BiCGSTAB with those factors, both right sides together, each to the
    /// tolerance; after a solve that took more than `refactor_iterations`, the next matrix is
    /// factorised again.
    #[test]
    fn lagged_lu_reuses_its_factors_for_a_nearby_matrix_and_renews_them() {
        let n = 40;
        let unknowns: Vec<usize> = (0..n).collect();
        let mut st = lagged(2000);
        let b: Vec<f64> = (0..n).map(|i| 1.0 + (i as f64).sin()).collect();
        let bq: Vec<f64> = (0..n).map(|i| (0.3 * i as f64).cos()).collect();
        let zero = vec![0.0; n];
        let a1 = tridiagonal(n, 2.5, 1.0);
        let (x, xq) = solved(&mut st, &a1, &b, &zero, &unknowns, Some((&bq, &zero))).unwrap();
        let xq = xq.unwrap();
        let r = [
            relative_residual(&a1, &x, &b),
            relative_residual(&a1, &xq, &bq),
        ];
        println!(
            "first matrix: {} factorisations, residuals {r:?}",
            st.stats.factorisations
        );
        assert_eq!((st.stats.factorisations, st.stats.iterations), (1, 2));
        assert_eq!(st.stats.pair_solves, 0, "fresh factors: both sides by LU");
        assert!(r[0] < 1e-14 && r[1] < 1e-14, "{r:?}");
        // 5 % off: the old factors are a good preconditioner.
        let a2 = tridiagonal(n, 2.5, 1.05);
        let (x, xq) = solved(&mut st, &a2, &b, &x, &unknowns, Some((&bq, &xq))).unwrap();
        let xq = xq.unwrap();
        let r = [
            relative_residual(&a2, &x, &b),
            relative_residual(&a2, &xq, &bq),
        ];
        let k = st.lagged_iterations;
        println!("nearby matrix: {k} block iterations, residuals {r:?}");
        assert_eq!(
            st.stats.factorisations, 1,
            "the old factors were not reused"
        );
        assert!((1..=20).contains(&k), "{k} iterations");
        assert_eq!(
            st.stats.pair_solves, 1,
            "the two sides were not solved together"
        );
        let tol = 10.0 * st.spec.tolerance;
        assert!(r[0] <= tol && r[1] <= tol, "{r:?}");
        // More iterations than allowed: the next matrix is factorised.
        st.spec.refactor_iterations = k - 1;
        let a3 = tridiagonal(n, 2.5, 1.1);
        let (x, _) = solved(&mut st, &a3, &b, &x, &unknowns, None).unwrap();
        assert_eq!(
            st.stats.factorisations, 2,
            "not renewed after {k} iterations"
        );
        assert!(relative_residual(&a3, &x, &b) < 1e-14);
        assert_eq!(st.stats.lagged_fallbacks, 0);
    }

    /// `lagged-lu` renews its factors when the number of unknowns changes (a particle joined
    /// or left the free-surface set), however few iterations the last solve took: the old
    /// factors are of another size. The next matrix of the same size reuses them. (Shard 9/10
    /// of src/implicit missed `no factors || count changed` → `&&`: the test above keeps n.)
    #[test]
    fn lagged_lu_renews_its_factors_when_the_unknowns_change() {
        let mut st = after_first_matrix(lagged(2000), 40);
        assert_eq!(st.stats.factorisations, 1);
        let (unknowns, b, _, zero) = sides(41);
        let a = tridiagonal(41, 2.5, 1.02);
        let (x, _) = solved(&mut st, &a, &b, &zero, &unknowns, None).unwrap();
        let renewed = st.stats.factorisations;
        let a2 = tridiagonal(41, 2.5, 1.04);
        solved(&mut st, &a2, &b, &x, &unknowns, None).unwrap();
        println!(
            "40 → 41 unknowns: {renewed} factorisations; the next 41: {}",
            st.stats.factorisations
        );
        assert_eq!(renewed, 2, "not renewed for a new count");
        assert_eq!(st.stats.factorisations, 2, "not reused at the same count");
        assert!(relative_residual(&a, &x, &b) < 1e-14);
    }

    /// LU factorises a smaller matrix after a larger one (the fluid leaving the surface set, a
    /// resumed run): each factorisation has storage of its own size (faer 0.24.4 only grows a
    /// reused one's column pointers, and its solve then fails a shape assertion).
    #[test]
    fn lu_factorises_a_smaller_matrix_after_a_larger_one() {
        let spec = crate::scene::IsphSpec::default();
        let mut st = IsphState::with(spec, None);
        for n in [40, 10, 25] {
            let a = tridiagonal(n, 2.5, 1.0);
            let b: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
            let unknowns: Vec<usize> = (0..n).collect();
            let (x, _) = solved(&mut st, &a, &b, &vec![0.0; n], &unknowns, None).unwrap();
            let r = relative_residual(&a, &x, &b);
            println!("n = {n}: residual {r:.2e}");
            assert!(r < 1e-14, "n = {n}: {r}");
        }
        assert_eq!(st.stats.factorisations, 3);
        // Three patterns: no symbolic factorisation reused. A fourth matrix of the last
        // pattern (other values) reuses it and is solved as well. (Sample 5/7 of src/implicit
        // missed the reuse arm deleted: nothing read the count.)
        assert_eq!(st.stats.symbolic_reused, 0);
        let a = tridiagonal(25, 2.9, 1.2);
        let b: Vec<f64> = (0..25).map(|i| 1.0 + i as f64).collect();
        let unknowns: Vec<usize> = (0..25).collect();
        let (x, _) = solved(&mut st, &a, &b, &[0.0; 25], &unknowns, None).unwrap();
        let r = relative_residual(&a, &x, &b);
        println!(
            "same pattern, new values: residual {r:.2e}, symbolic reused {}",
            st.stats.symbolic_reused
        );
        assert!(r < 1e-14, "{r}");
        assert_eq!((st.stats.factorisations, st.stats.symbolic_reused), (4, 1));
        // The same column pointers with other row indices (the rows reversed: every column
        // keeps its count) are another pattern: factorised anew, not with the old symbolic
        // factorisation. (A mutant that compared the column pointers only survived.)
        let reversed: Vec<Triplet<usize, usize, f64>> = (0..25)
            .flat_map(|j| {
                let a = a.as_ref();
                a.row_idx_of_col(j)
                    .zip(a.val_of_col(j))
                    .map(move |(i, &v)| Triplet::new(24 - i, j, v))
                    .collect::<Vec<_>>()
            })
            .collect();
        let ar = SparseColMat::<usize, f64>::try_new_from_triplets(25, 25, &reversed).unwrap();
        assert_eq!(ar.symbolic().col_ptr(), a.symbolic().col_ptr());
        assert_ne!(ar.symbolic().row_idx(), a.symbolic().row_idx());
        let (x, _) = solved(&mut st, &ar, &b, &[0.0; 25], &unknowns, None).unwrap();
        let r = relative_residual(&ar, &x, &b);
        println!(
            "rows reversed: residual {r:.2e}, symbolic reused {}",
            st.stats.symbolic_reused
        );
        assert!(r < 1e-14, "{r}");
        assert_eq!((st.stats.factorisations, st.stats.symbolic_reused), (5, 1));
    }

    /// When BiCGSTAB does not converge with the old factors, the matrix is factorised and
    /// solved by LU: counted, and the answer meets LU's residual.
    #[test]
    fn lagged_lu_falls_back_to_new_factors_when_bicgstab_does_not_converge() {
        let n = 40;
        let (unknowns, b, bq, zero) = sides(n);
        let mut st = after_first_matrix(lagged(1), n);
        // Far from the first matrix: one iteration does not reach 1e-9.
        let a2 = tridiagonal(n, 2.1, 1.0);
        let (x, _) = solved(&mut st, &a2, &b, &zero, &unknowns, None).unwrap();
        let r = relative_residual(&a2, &x, &b);
        println!("fallbacks {}, residual {r:.2e}", st.stats.lagged_fallbacks);
        assert_eq!((st.stats.lagged_fallbacks, st.stats.factorisations), (1, 2));
        assert!(r < 1e-14, "{r}");
        // The same for the two right sides solved together.
        let r = pair_residuals(&mut st, &tridiagonal(n, 2.9, 1.0), &b, &bq);
        println!(
            "pair: fallbacks {}, residuals {r:?}",
            st.stats.lagged_fallbacks
        );
        assert_eq!((st.stats.lagged_fallbacks, st.stats.factorisations), (2, 3));
        assert!(r[0] < 1e-14 && r[1] < 1e-14, "{r:?}");
    }

    /// The residual gap: with old factors that precondition the new matrix poorly
    /// (`tridiagonal(40, 2.5, 1.5)`, no longer diagonally dominant, after the factors of
    /// s = 1.0) and a tolerance near round-off (1e-15, which a scene may set), BiCGSTAB's own
    /// recursive residual meets the tolerance while the true residual misses the limit
    /// 10 × tolerance (6.5e-14 for one side, 5.3e-11 for the pair's worse column). lagged-lu
    /// then renews its factors and solves by LU, for a pair and for one side, counted as a
    /// fallback; before 2026-12-24 the run stopped with a residual error there. (Sample 5/7 of
    /// src/implicit missed 10 × tolerance → 10 / tolerance in the pair's check, which was
    /// listed as unreachable on 2026-12-22.)
    #[test]
    fn lagged_lu_renews_its_factors_when_the_true_residual_misses() {
        let n = 40;
        let (unknowns, b, bq, zero) = sides(n);
        let a2 = tridiagonal(n, 2.5, 1.5);
        let fresh = |pair: bool| {
            let mut st = after_first_matrix(lagged(2000), n);
            st.spec.tolerance = 1e-15;
            if !pair {
                // The premise: the old factors' BiCGSTAB reports convergence with a true
                // residual far above the tolerance.
                let lu = factors(&st).unwrap();
                let (mut old, mut dinv) = (Vec::new(), Vec::new());
                let pre = LaggedLu::new(lu, &st.lu_unknowns, &unknowns, &a2, &mut old, &mut dinv);
                let mut xs = zero.clone();
                let (mut r, mut h, mut mem) = (Vec::new(), Vec::new(), Vec::new());
                let res = krylov(
                    &st.spec, &a2, &b, &mut xs, 1, &pre, false, &mut r, &mut h, &mut mem,
                );
                let r = relative_residual(&a2, &xs, &b);
                println!("old factors' BiCGSTAB: {res:?} iterations, true residual {r:.2e}");
                assert!(res.is_ok() && r > 10.0 * st.spec.tolerance, "{res:?} {r:e}");
            }
            st
        };
        // The fresh factors' solutions are the `lu` solver's, bit for bit.
        let mut lu = IsphState::with(crate::scene::IsphSpec::default(), None);
        let (x_lu, xq_lu) = solved(&mut lu, &a2, &b, &zero, &unknowns, Some((&bq, &zero))).unwrap();
        let xq_lu = xq_lu.unwrap();
        let mut st = fresh(false);
        let (x1, _) = solved(&mut st, &a2, &b, &zero, &unknowns, None).unwrap();
        let one = (st.stats.lagged_fallbacks, st.stats.factorisations);
        let mut st = fresh(true);
        let (x2, xq2) = solved(&mut st, &a2, &b, &zero, &unknowns, Some((&bq, &zero))).unwrap();
        println!(
            "LU's true residuals {:.2e}, {:.2e}; (fallbacks, factorisations): one side {one:?}, pair {:?}, pair solves {}",
            relative_residual(&a2, &x_lu, &b),
            relative_residual(&a2, &xq_lu, &bq),
            (st.stats.lagged_fallbacks, st.stats.factorisations),
            st.stats.pair_solves
        );
        assert_eq!(one, (1, 2));
        assert_eq!((st.stats.lagged_fallbacks, st.stats.factorisations), (1, 2));
        assert_eq!(st.stats.pair_solves, 0);
        assert_eq!(x1, x_lu);
        assert_eq!(x2, x_lu);
        assert_eq!(xq2.unwrap(), xq_lu);
    }

    /// lagged-lu's pair is scaled column by column to unit norm and its true residuals are
    /// relative to each side's norm: right sides of norm ~1e-7 and ~1e9 are solved together
    /// alike (no fallback), each to the tolerance. (Sample 5/7 of src/implicit missed the
    /// norm's x·x → x/x, which takes √n for the norm: the unit tests' sides were of order 1.)
    #[test]
    fn the_lagged_pair_is_relative_to_each_sides_norm() {
        let n = 40;
        let (_, b, bq, _) = sides(n);
        let a2 = tridiagonal(n, 2.5, 1.05);
        for scale in [1e-8, 1e8] {
            let mut st = after_first_matrix(lagged(2000), n);
            let (bs, bqs) = scaled(&b, &bq, scale);
            let r = pair_residuals(&mut st, &a2, &bs, &bqs);
            println!(
                "sides × {scale:e}: relative residuals {:.2e}, {:.2e}; pair solves {}, fallbacks {}",
                r[0], r[1], st.stats.pair_solves, st.stats.lagged_fallbacks
            );
            assert_eq!((st.stats.pair_solves, st.stats.lagged_fallbacks), (1, 0));
            assert!(r.iter().all(|&r| r <= 10.0 * st.spec.tolerance), "{r:?}");
        }
    }

    /// The pair's warm start is its guesses, each scaled by its side's norm like the side: a
    /// pair solved again from its own solutions converges at once (0 block iterations, against
    /// the first solve's), at both scales of the sides. (A mutant that scaled the guesses by
    /// `%` instead of `/` survived: a wrong start still converges, in more iterations.)
    #[test]
    fn a_pair_started_from_its_solution_takes_no_iterations() {
        let n = 40;
        let (unknowns, b, bq, zero) = sides(n);
        let a2 = tridiagonal(n, 2.5, 1.05);
        for scale in [1e-3, 1e3] {
            let mut st = after_first_matrix(lagged(2000), n);
            let (bs, bqs) = scaled(&b, &bq, scale);
            let (x, xq) = solved(&mut st, &a2, &bs, &zero, &unknowns, Some((&bqs, &zero))).unwrap();
            let first = st.lagged_iterations;
            let xq = xq.unwrap();
            solved(&mut st, &a2, &bs, &x, &unknowns, Some((&bqs, &xq))).unwrap();
            println!(
                "sides × {scale:e}: {first} block iterations from 0, {} from the solution; pair solves {}",
                st.lagged_iterations, st.stats.pair_solves
            );
            assert_eq!(st.stats.pair_solves, 2);
            assert!(first > 0);
            assert_eq!(st.lagged_iterations, 0);
        }
    }

    /// BiCGSTAB with Jacobi (no factors to fall back to) at a tolerance that the true residual
    /// cannot reach (1e-14 on `tridiagonal(40, 2.5, 1.5)`): its recursive residual converges,
    /// the true one stays at 2.8e-13, above the limit 10 × tolerance, and the solve is an
    /// error naming both. (Sample 5/7 of src/implicit missed the limit 10 × tolerance →
    /// 10 + tolerance: every unit test's solve converged to its limit.)
    #[test]
    fn an_iterative_solve_that_misses_its_true_residual_is_an_error() {
        let n = 40;
        let (unknowns, b, _, zero) = sides(n);
        let spec = crate::scene::IsphSpec {
            solver: PpeSolver::Bicgstab,
            tolerance: 1e-14,
            max_iterations: 2000,
            ..Default::default()
        };
        let mut st = IsphState::with(spec, None);
        let a = tridiagonal(n, 2.5, 1.5);
        let run = |st: &mut IsphState| solved(st, &a, &b, &zero, &unknowns, None);
        let e = run(&mut st).unwrap_err().to_string();
        println!("{e}");
        assert!(
            e.contains("true relative residual") && e.contains("above 1.0e-13"),
            "{e}"
        );
        // The same system at the default tolerance (1e-9) is solved.
        st.spec.tolerance = 1e-9;
        run(&mut st).unwrap();
    }

    /// A zero right side (no pressure, or no density error) with lagged-lu: its solution is 0
    /// and the other side is still solved, with the old factors' BiCGSTAB, without a fallback.
    #[test]
    fn lagged_lu_solves_a_pair_with_a_zero_side() {
        let n = 40;
        let (unknowns, b, _, zero) = sides(n);
        let mut st = after_first_matrix(lagged(2000), n);
        let a2 = tridiagonal(n, 2.5, 1.05);
        for zero_first in [true, false] {
            let (p, q) = if zero_first { (&zero, &b) } else { (&b, &zero) };
            let (x, xq) = solved(&mut st, &a2, p, &zero, &unknowns, Some((q, &zero))).unwrap();
            let xq = xq.unwrap();
            let (xz, xb) = if zero_first { (&x, &xq) } else { (&xq, &x) };
            assert!(xz.iter().all(|v| *v == 0.0), "{xz:?}");
            assert!(relative_residual(&a2, xb, &b) <= 10.0 * st.spec.tolerance);
        }
        println!(
            "zero sides: {} factorisations, {} fallbacks, {} iterations",
            st.stats.factorisations, st.stats.lagged_fallbacks, st.stats.iterations
        );
        assert_eq!((st.stats.factorisations, st.stats.lagged_fallbacks), (1, 0));
    }

    /// LU with a zero pressure side on a new matrix: the volume correction's side is solved
    /// with that matrix's factors, not the previous matrix's (they were, before 2026-12-22,
    /// and the residual check then stopped the run).
    #[test]
    fn lu_solves_the_second_side_of_a_new_matrix_when_the_first_is_zero() {
        let n = 40;
        let (unknowns, b, _, zero) = sides(n);
        let mut st =
            after_first_matrix(IsphState::with(crate::scene::IsphSpec::default(), None), n);
        let a2 = tridiagonal(n, 2.5, 1.05);
        let (x, xq) = solved(&mut st, &a2, &zero, &zero, &unknowns, Some((&b, &zero))).unwrap();
        let r = relative_residual(&a2, &xq.unwrap(), &b);
        println!("second side after a zero first: residual {r:.2e}");
        assert!(x.iter().all(|v| *v == 0.0));
        assert!(r < 1e-14, "{r}");
        assert_eq!(st.stats.factorisations, 2);
    }

    /// The kept-storage assembly is faer's `try_new_from_triplets`, bit for bit: the same
    /// column pointers, row indices and values (compared as bits) on triplets with up to six
    /// duplicates of an entry, of magnitudes 1e-8 to 1e8 so that any other order of a
    /// duplicate sum rounds differently; the store reused for a smaller and a larger matrix
    /// after the first, and for one with no entries. (With the duplicates summed in triplet
    /// order instead, a stable sort, 91 of the first matrix's 358 values differ.)
    #[test]
    fn the_kept_assembly_is_faers_bit_for_bit() {
        let mut store = CscStore::default();
        let mut seed = 12345u64;
        let mut rand = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as usize
        };
        for (m, nt) in [(60, 2400), (25, 300), (90, 5000), (7, 0), (40, 1600)] {
            let trips: Vec<Triplet<usize, usize, f64>> = (0..nt)
                .map(|_| {
                    let (r, c) = (rand() % m, rand() % m);
                    // Few distinct columns per row, so that entries repeat.
                    let c = (r + c % 6) % m;
                    let mag = 10f64.powi((rand() % 17) as i32 - 8);
                    let v = mag * (1.0 + (rand() % 1000) as f64 / 997.0);
                    Triplet::new(r, c, if rand() % 2 == 0 { v } else { -v })
                })
                .collect();
            let ours = store.build(m, &trips).unwrap();
            let theirs = SparseColMat::<usize, f64>::try_new_from_triplets(m, m, &trips).unwrap();
            assert_eq!(
                ours.symbolic().col_ptr(),
                theirs.symbolic().col_ptr(),
                "m = {m}"
            );
            assert_eq!(
                ours.symbolic().row_idx(),
                theirs.symbolic().row_idx(),
                "m = {m}"
            );
            let bits = |a: &SparseColMat<usize, f64>| {
                (0..m)
                    .flat_map(|j| {
                        a.as_ref()
                            .val_of_col(j)
                            .iter()
                            .map(|v| v.to_bits())
                            .collect::<Vec<_>>()
                    })
                    .collect::<Vec<u64>>()
            };
            let (ob, tb) = (bits(&ours), bits(&theirs));
            let nnz = ob.len();
            let dups = nt - nnz;
            let differ = ob.iter().zip(&tb).filter(|(a, b)| a != b).count();
            println!("m = {m}: {nt} triplets, {nnz} entries ({dups} duplicates summed), {differ} values differ");
            assert_eq!(differ, 0, "m = {m}");
            store.recycle(ours);
        }
        // An entry outside the matrix is an error, not a panic.
        let bad = [Triplet::new(3, 0, 1.0)];
        assert!(store.build(3, &bad).is_err());
    }

    /// A second side of the last matrix (the extended surface condition's volume correction)
    /// reuses its factors, for LU and for lagged-lu's fresh ones: solved, no new factorisation.
    #[test]
    fn a_second_side_reuses_the_last_matrix_factors() {
        let n = 40;
        let unknowns: Vec<usize> = (0..n).collect();
        let b: Vec<f64> = (0..n).map(|i| 1.0 + (i as f64).sin()).collect();
        let bq: Vec<f64> = (0..n).map(|i| (0.3 * i as f64).cos()).collect();
        let zero = vec![0.0; n];
        let a = tridiagonal(n, 2.5, 1.0);
        for solver in [PpeSolver::Lu, PpeSolver::LaggedLu] {
            let spec = crate::scene::IsphSpec {
                solver,
                ..Default::default()
            };
            let mut st = IsphState::with(spec, None);
            solved(&mut st, &a, &b, &zero, &unknowns, None).unwrap();
            solve_second(&mut st, &a, &bq, &zero, &unknowns).unwrap();
            let r = relative_residual(&a, &st.solved.sol_q, &bq);
            println!("{solver:?}: second side residual {r:.2e}");
            assert!(r < 1e-14, "{solver:?}: {r}");
            assert_eq!(st.stats.factorisations, 1, "{solver:?}");
        }
    }

    /// The iterative solves' history is the true relative residual ‖b − Ax‖/‖b‖: the same
    /// for b and 1000 b (to round-off), and it falls.
    #[test]
    fn the_residual_history_is_relative_to_the_right_side() {
        let n = 40;
        let unknowns: Vec<usize> = (0..n).collect();
        let a = tridiagonal(n, 2.5, 1.0);
        let history = |scale: f64| {
            let b: Vec<f64> = (0..n).map(|i| scale * (1.0 + (i as f64).sin())).collect();
            let spec = crate::scene::IsphSpec {
                solver: PpeSolver::Bicgstab,
                tolerance: 1e-12,
                ..Default::default()
            };
            let mut st = IsphState::with(spec, None);
            solved(&mut st, &a, &b, &vec![0.0; n], &unknowns, None).unwrap();
            (st.stats.last_history, st.stats.iterations as usize)
        };
        let ((h1, iters), (h1000, _)) = (history(1.0), history(1000.0));
        println!("history over {iters} iterations {h1:?}; ×1000: {h1000:?}");
        assert_eq!(h1.len(), h1000.len());
        // One entry at every HISTORY_EVERY-th iteration, the first at iteration 0. (A mutant
        // that logged the first ten iterations instead survived.)
        assert!(iters > HISTORY_EVERY, "{iters}");
        assert_eq!(
            h1.len(),
            iters.div_ceil(HISTORY_EVERY),
            "{iters} iterations"
        );
        assert!(h1.len() >= 2 && h1[h1.len() - 1] < h1[0], "{h1:?}");
        for (x, y) in h1.iter().zip(&h1000) {
            assert!(
                (x - y).abs() <= 1e-9 * x.abs().max(1e-12),
                "{x} against {y}"
            );
        }
    }

    /// BiCGSTAB and CG stop at the scene's tolerance (fewer iterations at 1e-3 than at 1e-12)
    /// and fail, with the residual reached, when `max_iterations` is too few.
    #[test]
    fn the_iterative_solvers_take_their_tolerance_and_iteration_limit() {
        let n = 60;
        let unknowns: Vec<usize> = (0..n).collect();
        let mut t = Vec::new();
        for i in 0..n {
            t.push(Triplet::new(i, i, 2.05));
            if i > 0 {
                t.push(Triplet::new(i, i - 1, -1.0));
                t.push(Triplet::new(i - 1, i, -1.0));
            }
        }
        let a = SparseColMat::try_new_from_triplets(n, n, &t).unwrap();
        let b: Vec<f64> = (0..n).map(|i| 1.0 + (i as f64).sin()).collect();
        for solver in [PpeSolver::Bicgstab, PpeSolver::Cg] {
            let run = |tolerance: f64, max_iterations: usize| {
                let spec = crate::scene::IsphSpec {
                    solver,
                    tolerance,
                    max_iterations,
                    ..Default::default()
                };
                let mut st = IsphState::with(spec, None);
                solved(&mut st, &a, &b, &vec![0.0; n], &unknowns, None).map(|_| st.stats.iterations)
            };
            let (loose, tight) = (run(1e-3, 2000).unwrap(), run(1e-12, 2000).unwrap());
            println!("{solver:?}: {loose} iterations at 1e-3, {tight} at 1e-12");
            assert!(loose < tight, "{solver:?}: {loose} against {tight}");
            match run(1e-12, 2) {
                Err(e) => println!("{solver:?}, 2 iterations: {e}"),
                Ok(k) => panic!("{solver:?} converged to 1e-12 in {k} ≤ 2 iterations"),
            }
        }
    }

    /// The lagged preconditioner carries a vector to the factorised system's unknowns and
    /// back: the particles that are unknowns in both get the old matrix's inverse applied (0
    /// for the old unknowns no longer in the system), a new unknown gets 1/a_ii.
    #[test]
    fn the_lagged_preconditioner_maps_unknowns_by_particle() {
        use faer::matrix_free::LinOp;
        let a_old = tridiagonal(3, 3.0, 1.0);
        let mut st = lagged(2000);
        // Particles 0, 1, 2 are the old unknowns; 1, 2, 3 the new ones (in another order).
        let old = [0, 1, 2, usize::MAX];
        let new = [usize::MAX, 2, 0, 1];
        solved(&mut st, &a_old, &[1.0, 1.0, 1.0], &[0.0; 3], &old, None).unwrap();
        let a_new = tridiagonal(3, 4.0, 1.0);
        let (mut old_of_new, mut dinv) = (Vec::new(), Vec::new());
        let pre = LaggedLu::new(
            factors(&st).unwrap(),
            &st.lu_unknowns,
            &new,
            &a_new,
            &mut old_of_new,
            &mut dinv,
        );
        // A square operator of the new system's size (faer's `LinOp` contract; faer 0.24's
        // BiCGSTAB reads the matrix's dimensions, not the preconditioner's, so no solve shows
        // it: sample 5/7 of src/implicit missed `nrows` → 0).
        assert_eq!((pre.nrows(), pre.ncols()), (a_new.nrows(), a_new.ncols()));
        let v = [5.0, 7.0, 11.0]; // new unknowns 0 (particle 2), 1 (particle 3), 2 (particle 1)
        let mut out = faer::Mat::<f64>::zeros(3, 1);
        let rhs = faer::Mat::<f64>::from_fn(3, 1, |i, _| v[i]);
        let mut mem = MemBuffer::new(pre.apply_scratch(1, faer::Par::Seq));
        pre.apply(
            out.as_mut(),
            rhs.as_ref(),
            faer::Par::Seq,
            faer::dyn_stack::MemStack::new(&mut mem),
        );
        // The old system's right side: particle 0 → 0, particle 1 → 11, particle 2 → 5.
        let trips: Vec<Triplet<usize, usize, f64>> = (0..3)
            .flat_map(|j| {
                let a = a_old.as_ref();
                a.row_idx_of_col(j)
                    .zip(a.val_of_col(j))
                    .map(move |(i, &v)| Triplet::new(i, j, v))
                    .collect::<Vec<_>>()
            })
            .collect();
        let y = lu_solve(3, &trips, &[0.0, 11.0, 5.0]).unwrap();
        let expect = [y[2], 7.0 / (4.0 + 0.01), y[1]];
        println!(
            "applied {:?}, expected {expect:?}",
            [out[(0, 0)], out[(1, 0)], out[(2, 0)]]
        );
        for i in 0..3 {
            assert!((out[(i, 0)] - expect[i]).abs() < 1e-14, "unknown {i}");
        }
    }

    /// The lagged preconditioner's scratch (`apply_scratch`) is enough wherever faer's stack
    /// hands it over: applied to 1, 2 and 4 columns from a buffer of exactly the requested
    /// bytes starting 0, 1, 3 and 7 bytes past an aligned address, every column comes out as
    /// the one-column application from a roomy buffer, bit for bit. (Mutants that shrank the
    /// alignment slack or one half's share of a split survived the solver tests, whose stacks
    /// faer aligns.)
    #[test]
    fn the_lagged_preconditioner_fits_its_scratch_at_any_alignment() {
        use faer::matrix_free::LinOp;
        let n = 30;
        let (unknowns, b, _, zero) = sides(n);
        let mut st = lagged(2000);
        solved(
            &mut st,
            &tridiagonal(n, 3.0, 1.0),
            &b,
            &zero,
            &unknowns,
            None,
        )
        .unwrap();
        let a_new = tridiagonal(n, 3.5, 1.1);
        let (mut old, mut dinv) = (Vec::new(), Vec::new());
        let pre = LaggedLu::new(
            factors(&st).unwrap(),
            &st.lu_unknowns,
            &unknowns,
            &a_new,
            &mut old,
            &mut dinv,
        );
        let col = |c: usize| -> Vec<f64> {
            (0..n)
                .map(|i| ((i * 7 + c * 3) % 11) as f64 - 5.0)
                .collect()
        };
        let one = |c: usize| {
            let mut out = faer::Mat::<f64>::zeros(n, 1);
            let rhs = faer::Mat::<f64>::from_fn(n, 1, |i, _| col(c)[i]);
            let mut mem = MemBuffer::new(pre.apply_scratch(1, faer::Par::Seq));
            pre.apply(
                out.as_mut(),
                rhs.as_ref(),
                faer::Par::Seq,
                MemStack::new(&mut mem),
            );
            (0..n).map(|i| out[(i, 0)].to_bits()).collect::<Vec<u64>>()
        };
        for k in [1, 2, 4] {
            let req = pre.apply_scratch(k, faer::Par::Seq);
            for offset in [0, 1, 3, 7] {
                let mut mem = MemBuffer::new(StackReq::new::<u8>(req.size_bytes() + offset + 128));
                let bytes: &mut [MaybeUninit<u8>] = &mut mem;
                let start = bytes.as_ptr().align_offset(128) + offset;
                let stack = MemStack::new(&mut bytes[start..start + req.size_bytes()]);
                let mut out = faer::Mat::<f64>::zeros(n, k);
                let rhs = faer::Mat::<f64>::from_fn(n, k, |i, c| col(c)[i]);
                pre.apply(out.as_mut(), rhs.as_ref(), faer::Par::Seq, stack);
                for c in 0..k {
                    let got: Vec<u64> = (0..n).map(|i| out[(i, c)].to_bits()).collect();
                    assert_eq!(got, one(c), "{k} columns, offset {offset}, column {c}");
                }
            }
            println!(
                "{k} columns: {} bytes of scratch, fits at offsets 0, 1, 3, 7",
                req.size_bytes()
            );
        }
    }

    /// The reference solve refuses an answer whose true residual is not small: a well-posed
    /// 2 × 2 system solves to round-off; a singular, inconsistent one (no solution: the pivot
    /// is 0, x is not finite, so is the residual) is an error, not a silently wrong reference.
    #[test]
    fn the_reference_lu_checks_its_true_residual() {
        let t = |v: [f64; 4]| {
            vec![
                Triplet::new(0, 0, v[0]),
                Triplet::new(0, 1, v[1]),
                Triplet::new(1, 0, v[2]),
                Triplet::new(1, 1, v[3]),
            ]
        };
        let x = lu_solve(2, &t([2.0, 1.0, 1.0, 3.0]), &[3.0, 4.0]).unwrap();
        assert!(
            (x[0] - 1.0).abs() < 1e-15 && (x[1] - 1.0).abs() < 1e-15,
            "{x:?}"
        );
        match lu_solve(2, &t([1.0, 1.0, 1.0, 1.0]), &[1.0, 2.0]) {
            Err(e) => println!("{e}"),
            Ok(x) => {
                let r = [1.0 - x[0] - x[1], 2.0 - x[0] - x[1]];
                panic!("accepted x = {x:?} with residual {r:?}");
            }
        }
        // The limit is on the residual relative to |b|: a well-conditioned system with a right
        // side of order 10¹² (pressures in Pa of a deep tank, squared spacings) solves to a
        // round-off residual far above 1e-8 in absolute terms, and is accepted. (Shard 9/10 of
        // src/implicit missed r/|b| → r % |b|, which is the absolute r here.)
        let m = 40;
        let mut trips = Vec::new();
        for i in 0..m {
            trips.push(Triplet::new(i, i, 4.0 + (i as f64).sqrt()));
            if i + 1 < m {
                trips.push(Triplet::new(i, i + 1, -1.0 / 3.0));
                trips.push(Triplet::new(i + 1, i, -std::f64::consts::PI / 7.0));
            }
        }
        let b: Vec<f64> = (0..m)
            .map(|i| 1e12 * (1.0 + (i as f64 * 0.7).sin()))
            .collect();
        let x = lu_solve(m, &trips, &b).expect("a well-conditioned system is accepted");
        let mut r = vec![0.0; m];
        for e in &trips {
            r[e.row] += e.val * x[e.col];
        }
        let abs = r
            .iter()
            .zip(&b)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        let bn = b.iter().map(|v| v * v).sum::<f64>().sqrt();
        println!(
            "|b| = {bn:.3e}: absolute residual {abs:.3e}, relative {:.3e}",
            abs / bn
        );
        assert!(
            abs > 1e-8,
            "the absolute residual is above the limit: {abs:e}"
        );
        assert!(abs / bn < 1e-14, "{:e}", abs / bn);
    }

    /// `accept` counts a solve whose true relative residual is within its limit (its
    /// iterations, the worst residual, one more solve) and refuses one above it or NaN, naming
    /// both figures, without counting it. (Shard 8/10 of src/implicit missed `is_nan() || r >
    /// limit` → `&&`: no case's solve fails.)
    #[test]
    fn accept_counts_a_solve_within_its_limit_and_refuses_others() {
        let mut st = IsphState::with(crate::scene::IsphSpec::default(), None);
        let fail = |kind| SolverFailure::error("lu", 3, kind);
        accept(&mut st, &fail, 4e-9, 1e-8, 7).unwrap();
        assert_eq!((st.stats.solves, st.stats.iterations), (1, 7));
        assert_eq!(st.stats.max_residual, 4e-9);
        for r in [2e-8, f64::NAN] {
            let e = accept(&mut st, &fail, r, 1e-8, 5).unwrap_err().to_string();
            println!("residual {r}: {e}");
            assert!(e.contains("1e-8") || e.contains("1.0e-8"), "{e}");
        }
        assert_eq!(
            (st.stats.solves, st.stats.iterations),
            (1, 7),
            "refused solves not counted"
        );
        assert_eq!(st.stats.max_residual, 4e-9);
    }
}
