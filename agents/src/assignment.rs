//! Re-assignment after a severe fault (thesis §3.4, eq. 3.49–3.50, Algorithm 3.1 lines 15–25).
//!
//! When a car is excluded, every healthy car takes the formation pattern S* for the new team size
//! ([`pattern`]), places it at the virtual vehicle's pose (eq. 3.49,
//! p^v = 1 ⊗ p̄^v + (I ⊗ R_φ) S*, [`place`]) and solves the assignment
//!
//! ```text
//! min Σᵢ Σⱼ x_ij ‖p_i − p_j^v‖²   s.t. Σⱼ x_ij = 1, Σᵢ x_ij = 1, x_ij ∈ {0, 1}      (3.50)
//! ```
//!
//! ([`solve`]). The print writes ‖p_i − p_i^v‖ inside the double sum, which does not depend on
//! j; the cost of putting car i on slot j is read as ‖p_i − p_j^v‖². The thesis solves the LP
//! relaxation by Simplex (the assignment polytope is integral, so the LP optimum is a
//! permutation); here the Hungarian method (`pathfinding::kuhn_munkres`), exact on integers,
//! finds the same optimum in O(n³).
//!
//! **Same answer everywhere.** Each car solves locally, so the answer must depend on nothing but
//! the broadcast data. Costs are quantised to [`COST_QUANTUM`] (1 nm², far below any
//! measurement) and solved exactly in integers, with ties broken to the lexicographically
//! smallest vector of assigned slots (vehicles by id, slots by index): of the optima of the
//! integer costs, car by car the smallest slot that some optimum gives it (`lexicographic_min`).
//! The callers feed every car the same inputs (the broadcasts of one tick, the virtual vehicle
//! at that tick), so every car reaches the same assignment to the bit.

use nalgebra::{Point2, Rotation2, Vector2};
use pathfinding::matrix::Matrix;
use pathfinding::prelude::kuhn_munkres_min;
use plant::bus::VehicleId;
use plant::scenario::Formation;

/// Costs are compared in units of this, m² (1 nm²).
pub const COST_QUANTUM: f64 = 1e-9;

/// One re-assignment, as a car solved it and as `/formation/assignment` logs it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Assignment {
    /// When it was solved, s (the data are the broadcasts of one control period before).
    pub t: f64,
    /// The car that solved it.
    pub solver: VehicleId,
    /// The healthy cars, by id.
    pub vehicles: Vec<VehicleId>,
    /// Their positions p_i (rear-axle midpoints, as broadcast), world frame, m.
    pub positions: Vec<[f64; 2]>,
    /// The pattern S*: slot offsets in the virtual vehicle's frame (x ahead, y left), m.
    pub offsets: Vec<[f64; 2]>,
    /// The slots p_j^v in the world frame (eq. 3.49), m.
    pub slots: Vec<[f64; 2]>,
    /// Slot index of each listed vehicle.
    pub assigned_slot: Vec<usize>,
    /// Σ ‖p_i − p_{σ(i)}^v‖², m² (eq. 3.50 at the optimum).
    pub cost: f64,
}

/// The pattern for a team of `size`: the scenario's (`[[formation]]` of that size, or the
/// `[formation]` generated for it) if it has one, else `current` (the slots the healthy cars
/// hold: the team keeps its shape).
pub fn pattern(formation: &Formation, size: usize, current: &[[f64; 2]]) -> Vec<[f64; 2]> {
    formation.pattern(size).unwrap_or_else(|| current.to_vec())
}

/// Eq. 3.49: the slots of `pattern` placed at the virtual vehicle's position `center` and
/// heading `heading` (rad), world frame.
pub fn place(center: Point2<f64>, heading: f64, pattern: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let r = Rotation2::new(heading);
    pattern
        .iter()
        .map(|s| {
            let p = center + r * Vector2::new(s[0], s[1]);
            [p.x, p.y]
        })
        .collect()
}

/// ‖p − s‖², m².
pub fn cost(p: [f64; 2], s: [f64; 2]) -> f64 {
    let (dx, dy) = (p[0] - s[0], p[1] - s[1]);
    dx * dx + dy * dy
}

/// Σᵢ ‖p_i − s_{σ(i)}‖² of the assignment σ, m².
pub fn total_cost(positions: &[[f64; 2]], slots: &[[f64; 2]], sigma: &[usize]) -> f64 {
    positions
        .iter()
        .zip(sigma)
        .map(|(p, &j)| cost(*p, slots[j]))
        .sum()
}

/// Why an assignment could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AssignError {
    /// As many slots as cars are needed.
    #[error("{cars} cars but {slots} slots")]
    Size {
        /// Cars.
        cars: usize,
        /// Slots.
        slots: usize,
    },
    /// A position or slot is not finite, or too far for the integer costs.
    #[error("position or slot not finite or beyond 10³ m")]
    NotFinite,
}

/// Eq. 3.50: the optimal assignment of cars at `positions` to `slots` (as many as cars):
/// σ(i) = the slot of car i, with its cost Σ ‖p_i − s_σ(i)‖² (m²). Ties are broken to the
/// lexicographically smallest σ; see the module documentation.
pub fn solve(positions: &[[f64; 2]], slots: &[[f64; 2]]) -> Result<(Vec<usize>, f64), AssignError> {
    let n = positions.len();
    if slots.len() != n {
        return Err(AssignError::Size {
            cars: n,
            slots: slots.len(),
        });
    }
    if n == 0 {
        return Ok((Vec::new(), 0.0));
    }
    let far =
        |p: &[f64; 2]| !(p[0].is_finite() && p[1].is_finite()) || p[0].abs().max(p[1].abs()) > 1e3;
    if positions.iter().chain(slots).any(far) {
        return Err(AssignError::NotFinite);
    }
    // Below 8·10¹⁵ each (coordinates within 10³ m); a sum of n of them fits an i64 for
    // n < 1100, far beyond any team the bus takes.
    let q: Vec<i64> = positions
        .iter()
        .flat_map(|p| {
            slots
                .iter()
                .map(|s| (cost(*p, *s) / COST_QUANTUM).round() as i64)
        })
        .collect();
    let m = Matrix::from_vec(n, n, q).expect("n × n weights");
    let (_, optimum) = kuhn_munkres_min(&m);
    let sigma = lexicographic_min(&m, optimum);
    let c = total_cost(positions, slots, &sigma);
    Ok((sigma, c))
}

/// Of the assignments as cheap as `optimum` on the integer costs `q`, the lexicographically
/// smallest (vehicles by index, slots by index).
///
/// Potentials u, v with u_i + v_j ≤ q_ij, equal on `optimum`, make an assignment optimal exactly
/// when it uses only tight pairs (u_i + v_j = q_ij): complementary slackness. They come from
/// the shortest paths of moving cars between slots (Bellman–Ford from every slot at 0; an
/// optimum has no negative cycle). Among the perfect matchings of the tight pairs, car by car
/// the smallest slot that leaves the rest a perfect matching (an alternating path, searched
/// from the car that holds it) is kept. Exact on integers: no float decides a tie. O(n⁴) at
/// worst, O(n³) without ties; a weight q·nⁿ + tie term would do it in one solve but overflows
/// i128 beyond 16 cars.
fn lexicographic_min(q: &Matrix<i64>, optimum: Vec<usize>) -> Vec<usize> {
    let n = optimum.len();
    // d(j): the cheapest chain of moves ending at slot j, moving car i from its slot σ(i) to j
    // costing q[i][j] − q[i][σ(i)].
    let mut d = vec![0i64; n];
    for _ in 0..n {
        let mut changed = false;
        for (i, &from) in optimum.iter().enumerate() {
            for j in 0..n {
                let via = d[from] + q[(i, j)] - q[(i, from)];
                if via < d[j] {
                    d[j] = via;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    // u_i = q[i][σ(i)] − d(σ(i)), v_j = d(j): pair (i, j) is tight when q[i][j] − d(j) = u_i.
    let u: Vec<i64> = (0..n).map(|i| q[(i, optimum[i])] - d[optimum[i]]).collect();
    let tight = |i: usize, j: usize| q[(i, j)] - d[j] == u[i];
    let mut slot_of = optimum;
    let mut car_of = vec![0; n];
    for (i, &j) in slot_of.iter().enumerate() {
        car_of[j] = i;
    }
    let mut fixed = vec![false; n];
    for i in 0..n {
        for j in 0..n {
            if fixed[j] || !tight(i, j) {
                continue;
            }
            if slot_of[i] == j {
                break;
            }
            // Car i takes j; its holder must reach slot_of[i] along tight pairs through slots
            // not yet fixed (breadth first: the path found is a function of the costs alone).
            let (goal, start) = (slot_of[i], car_of[j]);
            let mut came = vec![usize::MAX; n];
            let mut queue = std::collections::VecDeque::from([start]);
            let mut reached = false;
            'search: while let Some(c) = queue.pop_front() {
                for s in 0..n {
                    if fixed[s] || s == j || came[s] != usize::MAX || !tight(c, s) {
                        continue;
                    }
                    came[s] = c;
                    if s == goal {
                        reached = true;
                        break 'search;
                    }
                    queue.push_back(car_of[s]);
                }
            }
            if !reached {
                continue;
            }
            let mut s = goal;
            loop {
                let c = came[s];
                let prev = slot_of[c];
                slot_of[c] = s;
                car_of[s] = c;
                if c == start {
                    break;
                }
                s = prev;
            }
            slot_of[i] = j;
            car_of[j] = i;
            break;
        }
        fixed[slot_of[i]] = true;
    }
    slot_of
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use plant::scenario::Pattern;

    /// By brute force over `perms`: of the assignments within `tol` of the least cost, the
    /// smallest in lexicographic order (what [`solve`] must return).
    fn lex_min_optimum(
        perms: &[Vec<usize>],
        positions: &[[f64; 2]],
        slots: &[[f64; 2]],
        tol: f64,
    ) -> Vec<usize> {
        let costs: Vec<f64> = perms
            .iter()
            .map(|p| total_cost(positions, slots, p))
            .collect();
        let best = costs.iter().cloned().fold(f64::INFINITY, f64::min);
        perms
            .iter()
            .zip(&costs)
            .filter(|(_, c)| (**c - best).abs() < tol)
            .map(|(p, _)| p.clone())
            .min()
            .unwrap()
    }

    /// Every permutation of 0..n (Heap's algorithm), for the brute force.
    fn permutations(n: usize) -> Vec<Vec<usize>> {
        fn heap(k: usize, a: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
            if k <= 1 {
                out.push(a.clone());
                return;
            }
            for i in 0..k {
                heap(k - 1, a, out);
                let j = if k.is_multiple_of(2) { i } else { 0 };
                a.swap(j, k - 1);
            }
        }
        let mut a: Vec<usize> = (0..n).collect();
        let mut out = Vec::new();
        heap(n, &mut a, &mut out);
        out
    }

    /// Domain of this test's keyed random stream ("agents/a").
    const DOMAIN: u64 = 0x6167_656e_7473_2f61;

    #[test]
    fn optimal_against_brute_force_on_small_teams() {
        use rand::RngExt;
        for n in 1..=6 {
            let perms = permutations(n);
            let mut rng = plant::keyed::stream(42, DOMAIN, &[n as u64]);
            for _ in 0..60 {
                let mut pt = || [rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0)];
                let positions: Vec<[f64; 2]> = (0..n).map(|_| pt()).collect();
                let slots: Vec<[f64; 2]> = (0..n).map(|_| pt()).collect();
                let (sigma, c) = solve(&positions, &slots).unwrap();
                let mut seen = sigma.clone();
                seen.sort_unstable();
                assert_eq!(seen, (0..n).collect::<Vec<_>>(), "a permutation");
                let best = perms
                    .iter()
                    .map(|p| total_cost(&positions, &slots, p))
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    c <= best + n as f64 * COST_QUANTUM,
                    "n = {n}: {c} vs brute force {best}"
                );
                assert_relative_eq!(c, total_cost(&positions, &slots, &sigma));
            }
        }
    }

    /// Ties (a symmetric square of cars on a symmetric square of slots) go to the
    /// lexicographically smallest assignment, and the same input gives the same answer
    /// whatever the order of the calls.
    #[test]
    fn ties_are_broken_deterministically() {
        // Four cars at the centre: every assignment costs the same.
        let positions = vec![[0.0, 0.0]; 4];
        let slots = vec![[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]];
        let (sigma, c) = solve(&positions, &slots).unwrap();
        assert_eq!(sigma, vec![0, 1, 2, 3]);
        assert_relative_eq!(c, 4.0);
        // Two cars equidistant from two slots, the other two with a clear choice.
        let positions = vec![[0.0, 0.0], [0.0, 0.0], [5.0, 5.0], [-5.0, 5.0]];
        let slots = vec![[-5.0, 5.1], [1.0, 0.0], [5.0, 5.1], [-1.0, 0.0]];
        let (sigma, _) = solve(&positions, &slots).unwrap();
        assert_eq!(sigma, vec![1, 3, 2, 0]);
        for _ in 0..10 {
            assert_eq!(solve(&positions, &slots).unwrap().0, sigma);
        }
        // Ties among optima: of all optimal σ the smallest in lexicographic order.
        assert_eq!(
            sigma,
            lex_min_optimum(&permutations(4), &positions, &slots, 1e-9)
        );
    }

    #[test]
    fn pattern_placed_at_the_virtual_vehicle() {
        let slots = vec![[0.5, 0.2], [-0.4, 0.2], [0.05, 1.0]];
        let pats = Formation::Listed(vec![Pattern {
            size: 3,
            slots: slots.clone(),
        }]);
        assert_eq!(pattern(&pats, 3, &[]), slots);
        let keep = [[0.0, 0.5]];
        assert_eq!(pattern(&pats, 1, &keep), keep.to_vec());
        // A generated pattern serves every size.
        let ring = Formation::Generated(plant::scenario::Generated {
            pattern: plant::scenario::Shape::Ring,
            spacing_m: 1.0,
            origin: [0.0, 0.0],
        });
        assert_eq!(pattern(&ring, 1, &keep), vec![[0.0, 0.0]]);
        assert_eq!(pattern(&ring, 5, &[]).len(), 5);
        // Eq. 3.49 at heading π/2: (l_x, l_y) → (−l_y, l_x) about the centre.
        let placed = place(Point2::new(1.0, 2.0), std::f64::consts::FRAC_PI_2, &slots);
        assert_relative_eq!(placed[0][0], 1.0 - 0.2, epsilon = 1e-12);
        assert_relative_eq!(placed[0][1], 2.0 + 0.5, epsilon = 1e-12);
    }

    #[test]
    fn bad_sizes_and_values_are_refused() {
        assert!(matches!(
            solve(&[[0.0, 0.0]], &[]),
            Err(AssignError::Size { cars: 1, slots: 0 })
        ));
        assert_eq!(
            solve(&[[f64::NAN, 0.0]], &[[0.0, 0.0]]),
            Err(AssignError::NotFinite)
        );
        // A team past what the old base-n tie term held in an i128 (16 cars).
        let n = 128;
        let positions: Vec<[f64; 2]> = (0..n).map(|i| [i as f64 * 5.0, 0.0]).collect();
        let slots: Vec<[f64; 2]> = (0..n).rev().map(|i| [i as f64 * 5.0, 50.0]).collect();
        let (sigma, _) = solve(&positions, &slots).unwrap();
        assert_eq!(sigma, (0..n).rev().collect::<Vec<_>>());
    }

    /// Many exact ties (cars and slots on a coarse integer lattice): the answer is the
    /// lexicographically smallest of all optimal σ, by brute force, for every n up to 7.
    #[test]
    fn ties_go_to_the_lexicographic_minimum_of_all_optima() {
        use rand::RngExt;
        for n in 1..=7 {
            let perms = permutations(n);
            let mut rng = plant::keyed::stream(7, DOMAIN, &[n as u64, 1]);
            for _ in 0..40 {
                let mut pt = || {
                    [
                        f64::from(rng.random_range(-1i32..=1)),
                        f64::from(rng.random_range(-1i32..=1)),
                    ]
                };
                let positions: Vec<[f64; 2]> = (0..n).map(|_| pt()).collect();
                let slots: Vec<[f64; 2]> = (0..n).map(|_| pt()).collect();
                let (sigma, _) = solve(&positions, &slots).unwrap();
                let lex_min = lex_min_optimum(&perms, &positions, &slots, 1e-6);
                assert_eq!(sigma, lex_min, "n = {n}: {positions:?} → {slots:?}");
            }
        }
    }
}
