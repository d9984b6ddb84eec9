//! Pair search by a uniform cell list (counting sort, linear in N): every pair of spheres closer
//! than r_i + r_j (+ a skin), sorted by (i, j) and independent of the number of threads (work is
//! split into fixed-size chunks whose results are concatenated in order).
//!
//! It sits beneath both the scene's validation (initial overlaps, the contacts at t = 0 of the
//! stable step and of the precision warning) and the core's Verlet lists ([`crate::dem::broad`]),
//! so that both find the same pairs by the same code.

use nalgebra::Vector3;
use rayon::prelude::*;

/// Spheres per parallel work item; fixed so that the split never depends on the pool size.
pub(crate) const CHUNK: usize = 512;

pub struct CellGrid {
    origin: Vector3<f64>,
    inv_cell: f64,
    dims: [usize; 3],
    /// `start[c]..start[c+1]` indexes `members` for cell c.
    start: Vec<u32>,
    members: Vec<u32>,
}

impl CellGrid {
    pub fn build(pos: &[Vector3<f64>], radius: &[f64]) -> CellGrid {
        Self::build_with_skin(pos, radius, 0.0)
    }

    pub fn build_with_skin(pos: &[Vector3<f64>], radius: &[f64], skin: f64) -> CellGrid {
        let n = pos.len();
        let r_max = radius.iter().cloned().fold(0.0, f64::max) + 0.5 * skin;
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for p in pos {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if n == 0 {
            lo = Vector3::zeros();
            hi = Vector3::zeros();
        }
        let extent = hi - lo;
        // At least one diameter; grow the cells when the cloud is sparse so that the grid holds
        // O(N) cells however far a sphere has flown.
        let mut cell = (2.0 * r_max).max(1e-12);
        let max_cells = 8 * n + 64;
        let dims_for = |cell: f64| -> [usize; 3] {
            [0, 1, 2].map(|k| ((extent[k] / cell).floor() as usize).saturating_add(1))
        };
        let mut dims = dims_for(cell);
        while dims
            .iter()
            .try_fold(1usize, |acc, d| acc.checked_mul(*d))
            .is_none_or(|c| c > max_cells)
        {
            cell *= 1.5;
            dims = dims_for(cell);
        }
        let inv_cell = 1.0 / cell;
        let ncell = dims[0] * dims[1] * dims[2];
        let cell_of = |p: &Vector3<f64>| -> usize {
            let c = [0, 1, 2]
                .map(|k| (((p[k] - lo[k]) * inv_cell).floor().max(0.0) as usize).min(dims[k] - 1));
            (c[2] * dims[1] + c[1]) * dims[0] + c[0]
        };
        let cells: Vec<u32> = pos.iter().map(|p| cell_of(p) as u32).collect();
        let mut start = vec![0u32; ncell + 1];
        for &c in &cells {
            start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut members = vec![0u32; n];
        for (i, &c) in cells.iter().enumerate() {
            members[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        CellGrid {
            origin: lo,
            inv_cell,
            dims,
            start,
            members,
        }
    }

    fn coords(&self, p: &Vector3<f64>) -> [usize; 3] {
        [0, 1, 2].map(|k| {
            (((p[k] - self.origin[k]) * self.inv_cell).floor().max(0.0) as usize)
                .min(self.dims[k] - 1)
        })
    }

    /// Calls `f(j)` for every sphere j in the 27 cells around p.
    fn for_neighbours(&self, p: &Vector3<f64>, mut f: impl FnMut(usize)) {
        let c = self.coords(p);
        let range = |k: usize| c[k].saturating_sub(1)..=(c[k] + 1).min(self.dims[k] - 1);
        for z in range(2) {
            for y in range(1) {
                let row = (z * self.dims[1] + y) * self.dims[0];
                for x in range(0) {
                    let cell = row + x;
                    let (s, e) = (self.start[cell], self.start[cell + 1]);
                    for &j in &self.members[s as usize..e as usize] {
                        f(j as usize);
                    }
                }
            }
        }
    }
}

/// All pairs (i < j) with a strictly positive overlap, sorted by (i, j).
pub fn touching_pairs(pos: &[Vector3<f64>], radius: &[f64], out: &mut Vec<(u32, u32)>) {
    pairs_within(pos, radius, 0.0, out);
}

/// All pairs (i < j) closer than r_i + r_j + skin, sorted by (i, j).
pub(crate) fn pairs_within(
    pos: &[Vector3<f64>],
    radius: &[f64],
    skin: f64,
    out: &mut Vec<(u32, u32)>,
) {
    let grid = CellGrid::build_with_skin(pos, radius, skin);
    let chunks: Vec<Vec<(u32, u32)>> = (0..pos.len().div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut local = Vec::new();
            let mut row = Vec::new();
            for i in c * CHUNK..((c + 1) * CHUNK).min(pos.len()) {
                row.clear();
                let pi = pos[i];
                let ri = radius[i];
                grid.for_neighbours(&pi, |j| {
                    if j > i {
                        let r = ri + radius[j] + skin;
                        let d2 = (pos[j] - pi).norm_squared();
                        // A list (skin > 0) keeps the pairs at exactly r + skin too: both
                        // spheres may move skin/2 before it is stale and then touch at δ = 0,
                        // a contact under `TouchAtZero::All`.
                        if d2 < r * r || (skin > 0.0 && d2 == r * r) {
                            row.push(j as u32);
                        }
                    }
                });
                row.sort_unstable();
                local.extend(row.iter().map(|&j| (i as u32, j)));
            }
            local
        })
        .collect();
    out.clear();
    for c in chunks {
        out.extend_from_slice(&c);
    }
}

/// The pairs exactly touching, |d|² = (r_i + r_j)², sorted: where the contact rule at δ = 0
/// (`TouchAtZero`) decides whether a contact exists.
pub fn exactly_touching_pairs(pos: &[Vector3<f64>], radius: &[f64]) -> Vec<(u32, u32)> {
    // The smallest positive skin keeps the list's `d² = (r + skin)²` pairs, which are the
    // exactly touching ones (r + MIN_POSITIVE rounds to r).
    let mut out = Vec::new();
    pairs_within(pos, radius, f64::MIN_POSITIVE, &mut out);
    out.retain(|&(i, j)| {
        let r = radius[i as usize] + radius[j as usize];
        (pos[j as usize] - pos[i as usize]).norm_squared() == r * r
    });
    out
}

/// Overlapping pairs as indices, for scene validation.
pub fn overlapping_pairs(pos: &[Vector3<f64>], radius: &[f64]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    touching_pairs(pos, radius, &mut out);
    out.into_iter()
        .map(|(i, j)| (i as usize, j as usize))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::SplitMix64;

    /// The cell list finds exactly the pairs a brute-force double loop finds.
    #[test]
    fn cell_list_matches_brute_force() {
        let mut rng = SplitMix64::new(3);
        for n in [0, 1, 2, 50, 1500] {
            let pos: Vec<Vector3<f64>> = (0..n)
                .map(|_| Vector3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 6.0)
                .collect();
            let radius: Vec<f64> = (0..n).map(|_| 0.1 + 0.3 * rng.next_f64()).collect();
            let mut fast = Vec::new();
            touching_pairs(&pos, &radius, &mut fast);
            let mut slow = Vec::new();
            for i in 0..n {
                for j in i + 1..n {
                    let r = radius[i] + radius[j];
                    if (pos[j] - pos[i]).norm_squared() < r * r {
                        slow.push((i as u32, j as u32));
                    }
                }
            }
            assert_eq!(fast, slow, "n = {n}");
        }
    }

    /// A sphere far away must not blow up the grid (the cells grow instead).
    #[test]
    fn a_far_outlier_keeps_the_grid_small() {
        let pos = vec![
            Vector3::zeros(),
            Vector3::new(0.5, 0.0, 0.0),
            Vector3::new(1e9, 1e9, 1e9),
        ];
        let radius = vec![0.3; 3];
        let g = CellGrid::build(&pos, &radius);
        assert!(g.start.len() <= 8 * 3 + 64 + 1);
        let mut out = Vec::new();
        touching_pairs(&pos, &radius, &mut out);
        assert_eq!(out, vec![(0, 1)]);
    }
}
