//! Broad phase: a uniform cell list (counting sort, linear in N) builds a Verlet neighbour list
//! of the pairs closer than r_i + r_j + skin; each step only filters that list for touching
//! pairs, and the list is rebuilt once a sphere has moved more than skin/2 since the last build
//! (before that no pair outside the list can touch).
//!
//! Cells are at least one largest diameter plus the skin wide, so listed pairs are always in the
//! same or adjacent cells. Pair lists come out sorted by (i, j) and are independent of the number
//! of threads: work is split into fixed-size chunks whose results are concatenated in order.
//! The touching pairs are exactly those a fresh search would find, so the list changes speed,
//! never results.

use crate::scene::TouchAtZero;
use nalgebra::Vector3;
use rayon::prelude::*;

/// Spheres per parallel work item; fixed so that the split never depends on the pool size.
const CHUNK: usize = 512;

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

/// Verlet lists for planes: per plane, the spheres whose gap to it was below the skin when the
/// list was built. A sphere can only touch a plane it is listed for until it has moved skin/2
/// or the plane has. The list is rebuilt whenever the pair list is (whose own skin is at most
/// this one's, so no sphere has moved skin/2 since) and whenever a plane has moved skin/2. A
/// box's wall then sees a face layer instead of every sphere (the plain search of all planes ×
/// all spheres was a quarter of a biaxial step).
#[derive(Debug, Clone, Default)]
pub struct PlaneList {
    skin: f64,
    /// Per plane, sphere indices in ascending order.
    pub near: Vec<Vec<u32>>,
    plane_at: Vec<Vector3<f64>>,
    /// The pair list's build count at this list's build.
    pair_builds: u64,
    pub builds: u64,
}

impl PlaneList {
    pub fn new(skin: f64) -> PlaneList {
        PlaneList {
            skin,
            ..Default::default()
        }
    }

    /// Rebuilds the lists if the pair list was rebuilt (`pair_builds` changed) or a plane moved
    /// more than skin/2 since the last build.
    pub fn update(
        &mut self,
        pos: &[Vector3<f64>],
        radius: &[f64],
        planes: &[crate::scene::Plane],
        pair_builds: u64,
    ) {
        let limit = 0.25 * self.skin * self.skin;
        let stale = self.builds == 0
            || pair_builds != self.pair_builds
            || self.plane_at.len() != planes.len()
            || planes
                .iter()
                .zip(&self.plane_at)
                .any(|(p, q)| (p.point - q).norm_squared() > limit);
        if !stale {
            return;
        }
        let skin = self.skin;
        self.near = planes
            .par_iter()
            .map(|p| {
                (0..pos.len())
                    // ≥: a sphere at a gap of exactly the skin can reach δ = 0, a contact
                    // under `TouchAtZero::Planes`, before the list is stale.
                    .filter(|&b| radius[b] - (pos[b] - p.point).dot(&p.normal) >= -skin)
                    .map(|b| b as u32)
                    .collect()
            })
            .collect();
        self.plane_at = planes.iter().map(|p| p.point).collect();
        self.pair_builds = pair_builds;
        self.builds += 1;
    }
}

/// All pairs (i < j) closer than r_i + r_j + skin, sorted by (i, j).
fn pairs_within(pos: &[Vector3<f64>], radius: &[f64], skin: f64, out: &mut Vec<(u32, u32)>) {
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

/// A Verlet neighbour list with its build positions.
#[derive(Debug, Clone, Default)]
pub struct NeighbourList {
    skin: f64,
    listed: Vec<(u32, u32)>,
    /// Scratch of `touching`: the touching pairs of each chunk of `listed`.
    filtered: Vec<Vec<(u32, u32)>>,
    built_at: Vec<Vector3<f64>>,
    /// How many times the list was built (for the stage report).
    pub builds: u64,
}

impl NeighbourList {
    /// `skin` in m: larger means rarer rebuilds and a longer list to filter.
    pub fn new(skin: f64) -> NeighbourList {
        NeighbourList {
            skin,
            ..Default::default()
        }
    }

    fn stale(&self, pos: &[Vector3<f64>], moved: Option<f64>) -> bool {
        if self.built_at.len() != pos.len() {
            return true;
        }
        let limit = 0.25 * self.skin * self.skin; // (skin/2)²
        match moved {
            Some(m) => m > limit,
            None => pos
                .par_iter()
                .zip(self.built_at.par_iter())
                .any(|(p, q)| (p - q).norm_squared() > limit),
        }
    }

    /// The positions at the last build (empty before the first).
    pub fn built_at(&self) -> &[Vector3<f64>] {
        &self.built_at
    }

    /// The touching pairs at `pos`, sorted by (i, j): the same set `touching_pairs` finds
    /// (with `TouchAtZero::None`; `rule` says whether exactly touching pairs are in).
    /// `moved`, when the caller has it, is the largest squared displacement of a sphere since
    /// the last build ([`NeighbourList::built_at`]), which spares a pass over the spheres.
    pub fn touching(
        &mut self,
        pos: &[Vector3<f64>],
        radius: &[f64],
        moved: Option<f64>,
        rule: TouchAtZero,
        out: &mut Vec<(u32, u32)>,
    ) {
        if self.stale(pos, moved) {
            pairs_within(pos, radius, self.skin, &mut self.listed);
            self.built_at.clear();
            self.built_at.extend_from_slice(pos);
            self.builds += 1;
        }
        // Per-chunk buffers kept between steps: the filter allocates nothing.
        let chunks = self.listed.len().div_ceil(8 * CHUNK);
        self.filtered.resize_with(chunks, Vec::new);
        self.listed
            .par_chunks(8 * CHUNK)
            .zip(self.filtered.par_iter_mut())
            .for_each(|(c, kept)| {
                kept.clear();
                kept.reserve(c.len());
                for &(i, j) in c {
                    let (a, b) = (i as usize, j as usize);
                    let r = radius[a] + radius[b];
                    if rule.pair_touches((pos[b] - pos[a]).norm_squared(), r) {
                        kept.push((i, j));
                    }
                }
            });
        out.clear();
        for c in &self.filtered[..chunks] {
            out.extend_from_slice(c);
        }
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

    /// An exactly touching pair (|d|² = r², here 1 = 1·1) is a contact under `All` only, and
    /// stays one after the spheres moved skin/2 each towards it from a gap of one skin (the
    /// list kept it); a sphere on a plane at δ = 0 is one under `Planes` and `All`.
    #[test]
    fn the_rule_at_zero_overlap_decides_exact_touches() {
        let pos = vec![Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0)];
        let radius = vec![0.5, 0.5];
        for (rule, n) in [
            (TouchAtZero::None, 0),
            (TouchAtZero::Planes, 0),
            (TouchAtZero::All, 1),
        ] {
            let mut out = Vec::new();
            NeighbourList::new(0.25).touching(&pos, &radius, None, rule, &mut out);
            assert_eq!(out.len(), n, "{rule:?}");
        }
        // Built 0.5 apart (gap = skin), then each moved skin/2 = 0.25 inwards: δ = 0.
        let apart = vec![Vector3::new(-0.25, 0.0, 0.0), Vector3::new(1.25, 0.0, 0.0)];
        let mut list = NeighbourList::new(0.5);
        let mut out = Vec::new();
        list.touching(&apart, &radius, None, TouchAtZero::All, &mut out);
        assert!(out.is_empty());
        list.touching(&pos, &radius, Some(0.0625), TouchAtZero::All, &mut out);
        assert_eq!(
            (list.builds, out.len()),
            (1, 1),
            "kept by the list, found touching"
        );
        assert_eq!(exactly_touching_pairs(&pos, &radius), vec![(0, 1)]);
        assert!(!TouchAtZero::None.plane_touches(0.0));
        assert!(TouchAtZero::Planes.plane_touches(0.0) && TouchAtZero::All.plane_touches(0.0));
        assert!(!TouchAtZero::All.plane_touches(-1e-300));
    }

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

    /// The plane lists give exactly the spheres a full search finds touching each plane, while
    /// the spheres and the planes move (walls closing in faster than the spheres move).
    #[test]
    fn plane_lists_match_a_full_search_while_spheres_and_planes_move() {
        let mut rng = SplitMix64::new(9);
        let n = 600;
        let mut pos: Vec<Vector3<f64>> = (0..n)
            .map(|_| Vector3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 5.0)
            .collect();
        let radius: Vec<f64> = (0..n).map(|_| 0.1 + 0.2 * rng.next_f64()).collect();
        let vel: Vec<Vector3<f64>> = (0..n)
            .map(|_| {
                Vector3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) - Vector3::repeat(0.5)
            })
            .collect();
        let plane = |point: [f64; 3], normal: [f64; 3]| crate::scene::Plane {
            name: String::new(),
            material: 0,
            point: Vector3::from(point),
            normal: Vector3::from(normal),
        };
        let mut planes = vec![
            plane([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
            plane([5.0, 0.0, 0.0], [-1.0, 0.0, 0.0]),
            plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ];
        let mut pairs = NeighbourList::new(0.05);
        let mut list = PlaneList::new(0.05);
        let mut scratch = Vec::new();
        for _ in 0..300 {
            for (p, v) in pos.iter_mut().zip(&vel) {
                *p += v * 0.01;
            }
            for p in planes.iter_mut() {
                p.point += p.normal * 0.012; // faster than any sphere
            }
            pairs.touching(&pos, &radius, None, TouchAtZero::None, &mut scratch);
            list.update(&pos, &radius, &planes, pairs.builds);
            for (k, p) in planes.iter().enumerate() {
                let touch = |b: usize| radius[b] - (pos[b] - p.point).dot(&p.normal) > 0.0;
                let listed: Vec<usize> = list.near[k]
                    .iter()
                    .map(|&b| b as usize)
                    .filter(|&b| touch(b))
                    .collect();
                let all: Vec<usize> = (0..n).filter(|&b| touch(b)).collect();
                assert_eq!(listed, all, "plane {k}");
            }
        }
        assert!(
            list.builds > 1 && list.builds < 300,
            "{} builds",
            list.builds
        );
    }

    /// The neighbour list gives exactly the fresh search's pairs as spheres move, across rebuilds.
    #[test]
    fn neighbour_list_matches_a_fresh_search_while_spheres_move() {
        let mut rng = SplitMix64::new(5);
        let n = 800;
        let mut pos: Vec<Vector3<f64>> = (0..n)
            .map(|_| Vector3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 5.0)
            .collect();
        let radius: Vec<f64> = (0..n).map(|_| 0.1 + 0.2 * rng.next_f64()).collect();
        let vel: Vec<Vector3<f64>> = (0..n)
            .map(|_| {
                Vector3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) - Vector3::repeat(0.5)
            })
            .collect();
        let mut list = NeighbourList::new(0.05);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for _ in 0..200 {
            for (p, v) in pos.iter_mut().zip(&vel) {
                *p += v * 0.01;
            }
            list.touching(&pos, &radius, None, TouchAtZero::None, &mut a);
            touching_pairs(&pos, &radius, &mut b);
            assert_eq!(a, b);
        }
        assert!(
            list.builds > 1 && list.builds < 200,
            "{} builds",
            list.builds
        );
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
