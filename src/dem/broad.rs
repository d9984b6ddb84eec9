//! Broad phase: a Verlet neighbour list of the pairs closer than r_i + r_j + skin, built by the
//! cell-list search of [`crate::pairs`]; each step only filters that list for touching pairs,
//! and the list is rebuilt once a sphere has moved more than skin/2 since the last build (before
//! that no pair outside the list can touch). Planes keep lists of their own.
//!
//! The touching pairs are exactly those a fresh search would find, so the lists change speed,
//! never results.

use crate::pairs::{pairs_within, CHUNK};
use crate::scene::TouchAtZero;
use nalgebra::Vector3;
use rayon::prelude::*;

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
            .for_each(|(c, kept_slot)| {
                // The chunk's list is filled on this thread's stack and put back. Pushed in
                // place, its length lives in a header beside the next chunk's, in one cache
                // line that the two threads' pushes bounce between the cores: the filter took
                // 0.35 s on two threads against 0.28 s on one (`lattice`, 5,000 steps), and
                // takes 0.19–0.21 s now.
                let mut kept = std::mem::take(kept_slot);
                kept.clear();
                kept.reserve(c.len());
                for &(i, j) in c {
                    let (a, b) = (i as usize, j as usize);
                    let r = radius[a] + radius[b];
                    if rule.pair_touches((pos[b] - pos[a]).norm_squared(), r) {
                        kept.push((i, j));
                    }
                }
                *kept_slot = kept;
            });
        out.clear();
        for c in &self.filtered[..chunks] {
            out.extend_from_slice(c);
        }
    }
}

/// The order the core keeps its spheres in: by the cell of a grid one largest radius wide
/// (half the largest diameter, as LAMMPS and LIGGGHTS bin their atoms for sorting), z slowest
/// and x fastest, a cell's spheres by position. Returns, for each place in that order, the
/// scene's index of the sphere there. Neighbours then sit near each other in memory whatever
/// order the scene listed them in, so that the pair laws' reads of both spheres' state hit the
/// cache: a packing read in shuffled order cost the step 1.13–1.29× before (docs/benchmarks.md,
/// "Sphere order"). The order depends on the positions alone (the scene's index decides only
/// between spheres at one point), so the same spheres listed in any order run the same bits.
/// A grid listed x fastest, as the scene's `[[grids]]` are, keeps its order.
pub fn cell_order(pos: &[Vector3<f64>], radius: &[f64]) -> Vec<u32> {
    let size = radius.iter().copied().fold(0.0, f64::max);
    let lo = pos
        .iter()
        .fold(Vector3::repeat(f64::INFINITY), |a, p| a.inf(p));
    // Saturating casts: a cell index beyond i64 (spheres 1e18 radii apart) only merges far
    // cells, which costs locality, not the order's being total.
    let cell = |p: &Vector3<f64>| {
        let c = (p - lo) / size;
        [c.z.floor() as i64, c.y.floor() as i64, c.x.floor() as i64]
    };
    let mut order: Vec<u32> = (0..pos.len() as u32).collect();
    if size > 0.0 && size.is_finite() {
        let keys: Vec<[i64; 3]> = pos.iter().map(cell).collect();
        order.sort_by(|&i, &j| {
            let (a, b) = (&pos[i as usize], &pos[j as usize]);
            keys[i as usize]
                .cmp(&keys[j as usize])
                .then(a.z.total_cmp(&b.z))
                .then(a.y.total_cmp(&b.y))
                .then(a.x.total_cmp(&b.x))
                .then(i.cmp(&j))
        });
    }
    order
}

#[cfg(test)]
mod tests {

    /// A grid listed x fastest keeps its order; listed any other way it is put back in it; the
    /// scene's index decides only between spheres at one point.
    #[test]
    fn cell_order_is_a_grid_s_x_fastest_order_whatever_the_listing() {
        let mut grid = Vec::new();
        for k in 0..4 {
            for j in 0..3 {
                for i in 0..5 {
                    grid.push(Vector3::new(i as f64, j as f64, k as f64) * 0.5);
                }
            }
        }
        let r = vec![0.25; grid.len()];
        let identity: Vec<u32> = (0..grid.len() as u32).collect();
        assert_eq!(cell_order(&grid, &r), identity);
        // Listed backwards, and with each position a hair low (a settled lattice: cells of one
        // diameter would put two rows in one cell there; cells of one radius do not).
        let back: Vec<Vector3<f64>> = grid
            .iter()
            .rev()
            .map(|p| p - Vector3::repeat(1e-9 * p.z))
            .collect();
        let order = cell_order(&back, &r);
        let expected: Vec<u32> = (0..grid.len() as u32).rev().collect();
        assert_eq!(order, expected);
        let twins = [
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::new(0.0, 0.0, -1.0),
        ];
        assert_eq!(cell_order(&twins, &[0.5; 3]), [2, 0, 1]);
        // No spheres, or no size to bin by: the scene's order.
        assert!(cell_order(&[], &[]).is_empty());
        assert_eq!(cell_order(&twins, &[0.0; 3]), [0, 1, 2]);
    }

    use super::*;
    use crate::pairs::{exactly_touching_pairs, touching_pairs};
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
}
