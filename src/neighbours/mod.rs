//! Neighbour search on a uniform grid of cells no smaller than the search radius (App. D, Fig. 43).
//!
//! Particles are binned by a stable counting sort, so each cell lists its particles in ascending
//! index order; a particle's neighbours are gathered by visiting the 3^D surrounding cells in a
//! fixed order. The result is therefore identical whatever the number of threads. The list of a
//! particle includes the particle itself (r = 0), as summation density needs.
//!
//! Bounded dimensions reject particles outside `[lo, hi]`; periodic dimensions wrap positions
//! and use minimum-image separations, and need at least three cells (a period of at least three
//! search radii) so that no pair is found through two images.

use crate::error::{Error, Result};
use rayon::prelude::*;

/// An axis-aligned domain; each dimension bounded or periodic.
#[derive(Clone, Debug, PartialEq)]
pub struct Domain<const D: usize> {
    pub lo: [f64; D],
    pub hi: [f64; D],
    pub periodic: [bool; D],
}

impl<const D: usize> Domain<D> {
    pub fn bounded(lo: [f64; D], hi: [f64; D]) -> Self {
        Domain {
            lo,
            hi,
            periodic: [false; D],
        }
    }

    pub fn periodic(lo: [f64; D], hi: [f64; D]) -> Self {
        Domain {
            lo,
            hi,
            periodic: [true; D],
        }
    }

    pub fn length(&self, a: usize) -> f64 {
        self.hi[a] - self.lo[a]
    }

    pub fn validate(&self) -> Result<()> {
        for a in 0..D {
            if !(self.lo[a].is_finite() && self.hi[a].is_finite() && self.hi[a] > self.lo[a]) {
                return Err(Error::InvalidDomain(format!(
                    "dimension {a}: need finite lo < hi, got lo = {}, hi = {}",
                    self.lo[a], self.hi[a]
                )));
            }
        }
        Ok(())
    }

    /// x_i − x_j, by minimum image in periodic dimensions.
    #[inline(always)]
    pub fn separation(&self, xi: &[f64; D], xj: &[f64; D]) -> [f64; D] {
        std::array::from_fn(|a| {
            let mut d = xi[a] - xj[a];
            if self.periodic[a] {
                let l = self.hi[a] - self.lo[a];
                d -= l * (d / l).round();
            }
            d
        })
    }

    fn describe(&self) -> String {
        let dims: Vec<String> = (0..D)
            .map(|a| {
                format!(
                    "[{}, {}]{}",
                    self.lo[a],
                    self.hi[a],
                    if self.periodic[a] { " periodic" } else { "" }
                )
            })
            .collect();
        dims.join(" × ")
    }
}

/// Neighbour lists in compressed-row form: the neighbours of particle i are
/// `indices[offsets[i]..offsets[i + 1]]`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct NeighbourList {
    pub offsets: Vec<usize>,
    pub indices: Vec<u32>,
}

impl NeighbourList {
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }

    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Total number of (ordered) pairs, self pairs included.
    pub fn pair_count(&self) -> usize {
        self.indices.len()
    }
}

/// A uniform cell grid over a domain, stored only over the box of cells the particles occupy
/// (periodic dimensions whole), so that its memory follows the particles and not the domain: a
/// dense cell table when the box has at most [`DENSE_CELLS_PER_PARTICLE`] cells per particle,
/// else the occupied cells only, found by binary search. The cells are those of the whole
/// domain (origin `domain.lo`), so the neighbour lists and their order are the same either way.
#[derive(Clone, Debug)]
pub struct CellGrid<const D: usize> {
    domain: Domain<D>,
    radius: f64,
    /// Cells of the whole domain per dimension.
    full: [usize; D],
    cell_size: [f64; D],
    /// The first cell of the occupied box and the box's extent, per dimension.
    k0: [usize; D],
    cells: [usize; D],
    /// Particle indices sorted by cell (stable: ascending index within a cell).
    sorted: Vec<u32>,
    /// Whether the cell table is dense: `start[c]..start[c + 1]` for every cell c of the box;
    /// else the occupied cells `keys` (ascending) and their ranges `start[k]..start[k + 1]`.
    dense: bool,
    keys: Vec<usize>,
    start: Vec<usize>,
    /// Each particle's cell, as a linear index in the box.
    cell_of: Vec<usize>,
    /// Scratch of [`CellGrid::rebuild`], kept with the grid: each particle's whole-grid cell
    /// coordinates and the counting sort's fill pointers.
    coords: Vec<[usize; D]>,
    fill: Vec<usize>,
}

impl<const D: usize> Default for CellGrid<D> {
    /// A grid of no particles, to be [rebuilt](CellGrid::rebuild).
    fn default() -> Self {
        CellGrid {
            domain: Domain::bounded([0.0; D], [0.0; D]),
            radius: 0.0,
            full: [1; D],
            cell_size: [0.0; D],
            k0: [0; D],
            cells: [0; D],
            sorted: Vec::new(),
            dense: true,
            keys: Vec::new(),
            start: vec![0],
            cell_of: Vec::new(),
            coords: Vec::new(),
            fill: Vec::new(),
        }
    }
}

/// A dense cell table is kept while the occupied box has at most this many cells per particle.
pub const DENSE_CELLS_PER_PARTICLE: usize = 8;

impl<const D: usize> CellGrid<D> {
    /// The grid's cells per dimension over the whole domain and their sizes, for `radius`:
    /// each dimension cut into ⌊length / radius⌋ equal cells (at least one).
    fn shape(domain: &Domain<D>, radius: f64) -> Result<([usize; D], [f64; D])> {
        domain.validate()?;
        if !(radius.is_finite() && radius > 0.0) {
            return Err(Error::SearchRadius { radius });
        }
        let mut full = [1usize; D];
        let mut cell_size = [0.0; D];
        for a in 0..D {
            let l = domain.length(a);
            let n = (l / radius).floor();
            if n >= 2f64.powi(40) {
                return Err(Error::InvalidDomain(format!(
                    "dimension {a} has length {l}, {n:.3e} search radii ({radius}): more than 2^40 cells; shrink the domain or raise h"
                )));
            }
            let n = (n as usize).max(1);
            if domain.periodic[a] && n < 3 {
                return Err(Error::InvalidDomain(format!(
                    "periodic dimension {a} has length {l}, less than three search radii \
                     (3 × {radius}); enlarge the domain or reduce h"
                )));
            }
            full[a] = n;
            cell_size[a] = l / n as f64;
        }
        Ok((full, cell_size))
    }

    /// The cell of every position in the grid of `radius` over the whole domain (what
    /// [`CellGrid::build`] bins by): the cell sort of the solver ([`crate::sim::reorder`])
    /// orders the particles by these.
    pub fn cells_of(
        domain: &Domain<D>,
        radius: f64,
        positions: &[[f64; D]],
        out: &mut Vec<[usize; D]>,
    ) -> Result<()> {
        let (full, cell_size) = Self::shape(domain, radius)?;
        cells_into(domain, &full, &cell_size, positions, out)
    }

    /// Bin `positions` into cells of size ≥ `radius`.
    pub fn build(domain: &Domain<D>, radius: f64, positions: &[[f64; D]]) -> Result<Self> {
        let mut grid = Self::default();
        grid.rebuild(domain, radius, positions)?;
        Ok(grid)
    }

    /// Bin `positions` into cells of size ≥ `radius`, in the buffers this grid holds: no
    /// allocation unless a buffer grows past its largest size so far (the explicit solver
    /// rebuilds its Verlet list this way). On an error the grid is left unusable until the
    /// next rebuild.
    pub fn rebuild(
        &mut self,
        domain: &Domain<D>,
        radius: f64,
        positions: &[[f64; D]],
    ) -> Result<()> {
        let (full, cell_size) = Self::shape(domain, radius)?;
        if positions.len() > u32::MAX as usize {
            return Err(Error::TooManyParticles {
                count: positions.len(),
            });
        }
        // Every particle's cell in the whole grid, then the occupied box.
        cells_into(domain, &full, &cell_size, positions, &mut self.coords)?;
        let coords = &self.coords;
        let mut k0 = [0usize; D];
        let mut cells = full;
        for a in 0..D {
            if !domain.periodic[a] && !coords.is_empty() {
                let lo = coords.iter().map(|c| c[a]).min().unwrap_or(0);
                let hi = coords.iter().map(|c| c[a]).max().unwrap_or(0);
                k0[a] = lo;
                cells[a] = hi - lo + 1;
            }
        }
        let ncell = cells
            .iter()
            .try_fold(1usize, |p, &n| p.checked_mul(n))
            .filter(|&p| p < usize::MAX / 2)
            .ok_or_else(|| {
                Error::InvalidDomain(format!(
                    "the particles span {cells:?} cells of size {radius}: too many to index"
                ))
            })?;
        let linear = |c: &[usize; D]| {
            let (mut idx, mut stride) = (0usize, 1usize);
            for a in 0..D {
                idx += (c[a] - k0[a]) * stride;
                stride *= cells[a];
            }
            idx
        };
        self.cell_of.clear();
        self.cell_of.extend(coords.iter().map(linear));
        let cell_of = &self.cell_of;
        self.dense = ncell <= DENSE_CELLS_PER_PARTICLE * positions.len() + 1024;
        let (start, sorted) = (&mut self.start, &mut self.sorted);
        start.clear();
        sorted.clear();
        self.keys.clear();
        if self.dense {
            start.resize(ncell + 1, 0);
            for &c in cell_of {
                start[c + 1] += 1;
            }
            for c in 0..ncell {
                start[c + 1] += start[c];
            }
            self.fill.clear();
            self.fill.extend_from_slice(start);
            sorted.resize(positions.len(), 0);
            for (i, &c) in cell_of.iter().enumerate() {
                sorted[self.fill[c]] = i as u32;
                self.fill[c] += 1;
            }
        } else {
            sorted.extend(0..positions.len() as u32);
            // (cell, index) keys are distinct: the unstable sort (which allocates nothing)
            // gives the stable order.
            sorted.sort_unstable_by_key(|&i| (cell_of[i as usize], i));
            for (k, &i) in sorted.iter().enumerate() {
                let c = cell_of[i as usize];
                if self.keys.last() != Some(&c) {
                    self.keys.push(c);
                    start.push(k);
                }
            }
            start.push(sorted.len());
        }
        self.domain = domain.clone();
        self.radius = radius;
        self.full = full;
        self.cell_size = cell_size;
        self.k0 = k0;
        self.cells = cells;
        Ok(())
    }

    /// Cells per dimension of the occupied box.
    pub fn cells(&self) -> [usize; D] {
        self.cells
    }

    pub fn cell_size(&self) -> [f64; D] {
        self.cell_size
    }

    /// Whether the cell table is dense over the occupied box (else only occupied cells).
    pub fn is_dense(&self) -> bool {
        self.dense
    }

    /// Bytes held by the grid's tables and its kept scratch (their capacities).
    pub fn memory_bytes(&self) -> usize {
        let words = self.keys.capacity()
            + self.start.capacity()
            + self.cell_of.capacity()
            + self.fill.capacity();
        8 * words + 8 * D * self.coords.capacity() + 4 * self.sorted.capacity()
    }

    /// The particles of cell `c` (a linear index in the occupied box), ascending.
    pub fn cell(&self, c: usize) -> &[u32] {
        let start = &self.start;
        if self.dense {
            &self.sorted[start[c]..start[c + 1]]
        } else {
            match self.keys.binary_search(&c) {
                Ok(k) => &self.sorted[start[k]..start[k + 1]],
                Err(_) => &[],
            }
        }
    }

    /// Visit the cells around the cell at whole-grid coordinates `coord` (itself included) in a
    /// fixed order, skipping those outside the occupied box (they hold no particle).
    #[inline]
    fn for_each_adjacent(&self, coord: [isize; D], mut f: impl FnMut(usize)) {
        let total = 3usize.pow(D as u32);
        'offsets: for o in 0..total {
            let mut code = o;
            let mut idx = 0usize;
            let mut stride = 1usize;
            for a in 0..D {
                let off = (code % 3) as isize - 1;
                code /= 3;
                let mut k = coord[a] + off;
                if self.domain.periodic[a] {
                    k = k.rem_euclid(self.full[a] as isize);
                }
                let k = k - self.k0[a] as isize;
                if k < 0 || k >= self.cells[a] as isize {
                    continue 'offsets;
                }
                idx += k as usize * stride;
                stride *= self.cells[a];
            }
            f(idx);
        }
    }

    /// Whole-grid coordinates of a box cell.
    #[inline]
    fn coords_of(&self, c: usize) -> [isize; D] {
        let mut coord = [0isize; D];
        let mut rem = c;
        for a in 0..D {
            coord[a] = (rem % self.cells[a] + self.k0[a]) as isize;
            rem /= self.cells[a];
        }
        coord
    }

    /// Append the neighbours of particle i (within `radius`, itself included) to `out`.
    #[inline]
    pub fn neighbours_of(&self, i: usize, positions: &[[f64; D]], out: &mut Vec<u32>) {
        let r2 = self.radius * self.radius;
        let xi = &positions[i];
        self.for_each_adjacent(self.coords_of(self.cell_of[i]), |c| {
            for &j in self.cell(c) {
                let d = self.domain.separation(xi, &positions[j as usize]);
                let dd: f64 = d.iter().map(|v| v * v).sum();
                if dd < r2 {
                    out.push(j);
                }
            }
        });
    }
}

impl<const D: usize> CellGrid<D> {
    /// Append the grid particles within `radius` of an arbitrary point (no self exclusion).
    /// A point outside a bounded grid has no neighbours.
    pub fn neighbours_of_point(&self, x: &[f64; D], positions: &[[f64; D]], out: &mut Vec<u32>) {
        self.for_each_near_point(x, positions, |j| out.push(j));
    }

    /// Call `f` for each grid particle within `radius` of `x`, in the order
    /// [`CellGrid::neighbours_of_point`] lists them, without collecting them (no allocation: the
    /// wall forces call this for every fluid particle at every evaluation).
    #[inline]
    pub fn for_each_near_point(
        &self,
        x: &[f64; D],
        positions: &[[f64; D]],
        mut f: impl FnMut(u32),
    ) {
        let Ok(c) = cell_coords(&self.domain, &self.full, &self.cell_size, 0, x) else {
            return;
        };
        let r2 = self.radius * self.radius;
        self.for_each_adjacent(c.map(|k| k as isize), |cell| {
            for &j in self.cell(cell) {
                let d = self.domain.separation(x, &positions[j as usize]);
                if d.iter().map(|v| v * v).sum::<f64>() < r2 {
                    f(j);
                }
            }
        });
    }
}

/// The whole-grid cell coordinates of every position into `out` (its buffer reused).
fn cells_into<const D: usize>(
    domain: &Domain<D>,
    cells: &[usize; D],
    cell_size: &[f64; D],
    positions: &[[f64; D]],
    out: &mut Vec<[usize; D]>,
) -> Result<()> {
    out.clear();
    for (i, x) in positions.iter().enumerate() {
        out.push(cell_coords(domain, cells, cell_size, i, x)?);
    }
    Ok(())
}

/// The whole-grid cell coordinates of a point.
fn cell_coords<const D: usize>(
    domain: &Domain<D>,
    cells: &[usize; D],
    cell_size: &[f64; D],
    i: usize,
    x: &[f64; D],
) -> Result<[usize; D]> {
    if x.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinitePosition {
            particle: i,
            position: format!("{x:?}"),
        });
    }
    let mut k = [0usize; D];
    for a in 0..D {
        let n = cells[a];
        let rel = x[a] - domain.lo[a];
        k[a] = if domain.periodic[a] {
            let l = domain.length(a);
            let w = rel.rem_euclid(l);
            ((w / cell_size[a]) as usize).min(n - 1)
        } else {
            if x[a] < domain.lo[a] || x[a] > domain.hi[a] {
                return Err(Error::OutsideDomain {
                    particle: i,
                    position: format!("{x:?}"),
                    domain: domain.describe(),
                });
            }
            ((rel / cell_size[a]) as usize).min(n - 1)
        };
    }
    Ok(k)
}

/// Find every particle's neighbours within `radius` (self included), in parallel on the current
/// rayon pool. The order is deterministic and independent of the thread count.
pub fn find_neighbours<const D: usize>(
    domain: &Domain<D>,
    radius: f64,
    positions: &[[f64; D]],
) -> Result<NeighbourList> {
    let mut list = NeighbourList::default();
    NeighbourSearch::default().search(domain, radius, positions, &mut list)?;
    Ok(list)
}

/// Particles per parallel job of the list gathering.
const CHUNK: usize = 2048;

/// A neighbour search that keeps its buffers (the grid and one list per chunk of particles)
/// between searches, so that a search allocates only when a buffer grows past its largest size
/// so far: the explicit solver's Verlet list is rebuilt this way ([`crate::sim::verlet`]).
/// [`find_neighbours`] is a search with fresh buffers.
#[derive(Clone, Debug, Default)]
pub struct NeighbourSearch<const D: usize> {
    grid: CellGrid<D>,
    /// Per chunk of [`CHUNK`] particles: each particle's neighbour count and the neighbours.
    chunks: Vec<(Vec<u32>, Vec<u32>)>,
}

impl<const D: usize> NeighbourSearch<D> {
    /// Every particle's neighbours within `radius` into `list` (its buffers reused).
    pub fn search(
        &mut self,
        domain: &Domain<D>,
        radius: f64,
        positions: &[[f64; D]],
        list: &mut NeighbourList,
    ) -> Result<()> {
        self.grid.rebuild(domain, radius, positions)?;
        gather_lists(&self.grid, positions, &mut self.chunks, list);
        Ok(())
    }
}

/// Neighbour lists from an already built grid.
pub fn neighbours_from_grid<const D: usize>(
    grid: &CellGrid<D>,
    positions: &[[f64; D]],
) -> NeighbourList {
    let mut list = NeighbourList::default();
    gather_lists(grid, positions, &mut Vec::new(), &mut list);
    list
}

/// Each particle's neighbours in `grid`, chunk by chunk in parallel into `chunks`, then joined
/// in chunk order into `list` (the order of a serial search on any number of threads).
fn gather_lists<const D: usize>(
    grid: &CellGrid<D>,
    positions: &[[f64; D]],
    chunks: &mut Vec<(Vec<u32>, Vec<u32>)>,
    list: &mut NeighbourList,
) {
    let n = positions.len();
    chunks.resize_with(n.div_ceil(CHUNK), Default::default);
    chunks
        .par_iter_mut()
        .enumerate()
        .for_each(|(c, (counts, idx))| {
            let (s, e) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
            counts.clear();
            idx.clear();
            for i in s..e {
                let before = idx.len();
                grid.neighbours_of(i, positions, idx);
                counts.push((idx.len() - before) as u32);
            }
        });
    let total: usize = chunks.iter().map(|p| p.1.len()).sum();
    let (offsets, indices) = (&mut list.offsets, &mut list.indices);
    offsets.clear();
    indices.clear();
    offsets.reserve(n + 1);
    indices.reserve(total);
    offsets.push(0);
    for (counts, idx) in chunks.iter() {
        for &c in counts {
            let last = *offsets.last().unwrap_or(&0);
            offsets.push(last + c as usize);
        }
        indices.extend_from_slice(idx);
    }
}

/// O(N²) reference: every j with |x_i − x_j| < radius (minimum image), ascending j.
pub fn brute_force<const D: usize>(
    domain: &Domain<D>,
    radius: f64,
    positions: &[[f64; D]],
) -> NeighbourList {
    let r2 = radius * radius;
    let mut offsets = vec![0];
    let mut indices = Vec::new();
    for xi in positions {
        for (j, xj) in positions.iter().enumerate() {
            let d = domain.separation(xi, xj);
            if d.iter().map(|v| v * v).sum::<f64>() < r2 {
                indices.push(j as u32);
            }
        }
        offsets.push(indices.len());
    }
    NeighbourList { offsets, indices }
}

/// The same lists with each particle's neighbours sorted ascending (for set comparison).
pub fn sorted_lists(list: &NeighbourList) -> NeighbourList {
    let mut out = list.clone();
    for i in 0..list.len() {
        out.indices[list.offsets[i]..list.offsets[i + 1]].sort_unstable();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outside_and_nan_are_errors() {
        let d = Domain::bounded([0.0, 0.0], [1.0, 1.0]);
        let e = find_neighbours(&d, 0.1, &[[0.5, 0.5], [1.5, 0.5]]).unwrap_err();
        assert!(e.to_string().contains("particle 1"), "{e}");
        let e = find_neighbours(&d, 0.1, &[[f64::NAN, 0.5]]).unwrap_err();
        assert!(e.to_string().contains("particle 0") && e.to_string().contains("not finite"));
    }

    /// A ±1000 m domain with a search radius of 2 cm has 10^10 cells: the grid keeps only the
    /// occupied ones (two clusters 1270 m apart), its lists equal the brute-force ones, and a
    /// single cluster gets a dense table over its own box. (A dense table over the domain
    /// needed 5.6 GB and 51 s for 1 257 particles, issue 13.)
    /// The table is dense while the occupied box has at most 8 cells per particle (+1 024):
    /// 10 000 cells for 100 particles are sparse, 5 000 for 1 000 dense; the lists the same.
    #[test]
    fn the_cell_table_is_dense_up_to_eight_cells_per_particle() {
        let d = Domain::bounded([0.0, 0.0], [100.0, 100.0]);
        for (n, far, dense) in [(100, [99.5, 99.5], false), (1000, [49.5, 99.5], true)] {
            let mut pos: Vec<[f64; 2]> = (0..n - 1)
                .map(|k| [0.5 + 0.03 * (k % 30) as f64, 0.5 + 0.03 * (k / 30) as f64])
                .collect();
            pos.push(far);
            let g = CellGrid::build(&d, 1.0, &pos).unwrap();
            let cells = g.cells()[0] * g.cells()[1];
            println!("{n} particles, {cells} cells: dense {}", g.is_dense());
            assert_eq!(g.is_dense(), dense, "{n} particles, {cells} cells");
            let found = sorted_lists(&neighbours_from_grid(&g, &pos));
            assert_eq!(found, brute_force(&d, 1.0, &pos));
        }
    }

    /// One search reused on sets of other sizes, sparse and dense, bounded and periodic (each
    /// buffer shrinking and growing), lists every set as a fresh search and the O(N²) one do.
    #[test]
    fn a_reused_search_lists_what_a_fresh_one_lists() {
        let bounded = Domain::bounded([0.0, 0.0], [1000.0, 1000.0]);
        let periodic = Domain::periodic([0.0, 0.0], [1.0, 1.0]);
        let cloud = |n: usize, spread: f64, seed: f64| -> Vec<[f64; 2]> {
            (0..n)
                .map(|k| {
                    let a = seed + 2.399963 * k as f64;
                    let r = spread * ((k as f64 + 0.5) / n as f64).sqrt();
                    [0.5 + r * a.cos(), 0.5 + r * a.sin()]
                })
                .collect()
        };
        let mut far = cloud(300, 0.4, 0.1);
        far.extend(
            cloud(200, 0.4, 0.7)
                .iter()
                .map(|x| [x[0] + 900.0, x[1] + 900.0]),
        );
        let sets = [
            (&bounded, 0.06, cloud(5000, 0.45, 0.3)),
            (&bounded, 0.06, far),
            (&periodic, 0.1, cloud(700, 0.5, 0.2)),
            (&bounded, 0.05, cloud(9000, 0.45, 0.9)),
            (&bounded, 0.2, cloud(40, 0.45, 0.4)),
        ];
        let mut search = NeighbourSearch::default();
        let mut list = NeighbourList::default();
        for (domain, radius, pos) in &sets {
            search.search(domain, *radius, pos, &mut list).unwrap();
            assert_eq!(list, find_neighbours(domain, *radius, pos).unwrap());
            assert_eq!(sorted_lists(&list), brute_force(domain, *radius, pos));
            println!(
                "{} particles, radius {radius}: {} pairs, dense table {}",
                pos.len(),
                list.pair_count(),
                search.grid.is_dense()
            );
        }
    }

    #[test]
    fn a_huge_domain_costs_what_its_particles_need() {
        let d = Domain::bounded([-1000.0, -1000.0], [1000.0, 1000.0]);
        let cluster = |c: [f64; 2]| -> Vec<[f64; 2]> {
            (0..100)
                .map(|k| {
                    [
                        c[0] + 0.011 * (k % 10) as f64,
                        c[1] + 0.013 * (k / 10) as f64,
                    ]
                })
                .collect()
        };
        let mut pos = cluster([0.0, 0.0]);
        pos.extend(cluster([899.0, -899.0]));
        let g = CellGrid::build(&d, 0.02, &pos).unwrap();
        println!(
            "two clusters: box {:?} cells, dense {}, {} bytes",
            g.cells(),
            g.is_dense(),
            g.memory_bytes()
        );
        assert!(!g.is_dense() && g.memory_bytes() < 64 * pos.len());
        let found = sorted_lists(&neighbours_from_grid(&g, &pos));
        assert_eq!(found, brute_force(&d, 0.02, &pos));
        let one = cluster([-500.0, 700.0]);
        let g = CellGrid::build(&d, 0.02, &one).unwrap();
        println!(
            "one cluster: box {:?} cells, dense {}",
            g.cells(),
            g.is_dense()
        );
        assert!(g.is_dense() && g.cells().iter().product::<usize>() <= 64);
        assert_eq!(
            sorted_lists(&neighbours_from_grid(&g, &one)),
            brute_force(&d, 0.02, &one)
        );
        // A point next to the box (one cell outside it) still finds its neighbours.
        let mut out = Vec::new();
        g.neighbours_of_point(&[-500.018, 700.0], &one, &mut out);
        assert_eq!(out, vec![0]);
    }

    #[test]
    fn small_periodic_box_is_an_error() {
        let d = Domain::periodic([0.0], [1.0]);
        let e = find_neighbours(&d, 0.4, &[[0.5]]).unwrap_err();
        assert!(e.to_string().contains("three search radii"), "{e}");
    }
}
