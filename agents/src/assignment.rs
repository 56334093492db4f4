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
//! smallest vector of assigned slots (vehicles by id, slots by index): the weight of (i, j) is
//! q(c_ij)·nⁿ + j·n^(n−1−i), so that Σ of the tie terms is the assignment read as a base-n
//! number, always below nⁿ. The callers feed every car the same inputs (the broadcasts of one
//! tick, the virtual vehicle at that tick), so every car reaches the same assignment to the bit.

use nalgebra::{Point2, Rotation2, Vector2};
use pathfinding::matrix::Matrix;
use pathfinding::prelude::kuhn_munkres_min;
use plant::bus::{MAX_FOLLOWERS, VehicleId};
use plant::scenario::Pattern;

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

/// The pattern for a team of `size`: the scenario's `[[formation]]` of that size if there is
/// one, else `current` (the slots the healthy cars hold: the team keeps its shape).
pub fn pattern(patterns: &[Pattern], size: usize, current: &[[f64; 2]]) -> Vec<[f64; 2]> {
    patterns
        .iter()
        .find(|p| p.size == size && p.slots.len() == size)
        .map_or_else(|| current.to_vec(), |p| p.slots.clone())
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

/// Eq. 3.50: the optimal assignment of cars at `positions` to `slots` (as many as cars, at most
/// [`MAX_FOLLOWERS`]): σ(i) = the slot of car i, with its cost Σ ‖p_i − s_σ(i)‖² (m²). Ties are
/// broken to the lexicographically smallest σ; see the module documentation.
pub fn solve(positions: &[[f64; 2]], slots: &[[f64; 2]]) -> Result<(Vec<usize>, f64), AssignError> {
    let n = positions.len();
    if slots.len() != n || n > MAX_FOLLOWERS {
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
    let base = (n as i128).pow(n as u32);
    let mut w = Vec::with_capacity(n * n);
    for (i, p) in positions.iter().enumerate() {
        let digit = (n as i128).pow((n - 1 - i) as u32);
        for (j, s) in slots.iter().enumerate() {
            let q = (cost(*p, *s) / COST_QUANTUM).round() as i128;
            w.push(q * base + j as i128 * digit);
        }
    }
    let m = Matrix::from_vec(n, n, w).expect("n × n weights");
    let (_, sigma) = kuhn_munkres_min(&m);
    let c = total_cost(positions, slots, &sigma);
    Ok((sigma, c))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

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
        let perms = permutations(4);
        let costs: Vec<f64> = perms
            .iter()
            .map(|p| total_cost(&positions, &slots, p))
            .collect();
        let best = costs.iter().cloned().fold(f64::INFINITY, f64::min);
        let lex_min = perms
            .iter()
            .zip(&costs)
            .filter(|(_, c)| (**c - best).abs() < 1e-9)
            .map(|(p, _)| p.clone())
            .min()
            .unwrap();
        assert_eq!(sigma, lex_min);
    }

    #[test]
    fn pattern_placed_at_the_virtual_vehicle() {
        let pats = vec![Pattern {
            size: 3,
            slots: vec![[0.5, 0.2], [-0.4, 0.2], [0.05, 1.0]],
        }];
        assert_eq!(pattern(&pats, 3, &[]), pats[0].slots);
        let keep = [[0.0, 0.5]];
        assert_eq!(pattern(&pats, 1, &keep), keep.to_vec());
        // Eq. 3.49 at heading π/2: (l_x, l_y) → (−l_y, l_x) about the centre.
        let placed = place(
            Point2::new(1.0, 2.0),
            std::f64::consts::FRAC_PI_2,
            &pats[0].slots,
        );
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
        // The largest team fits the integer weights.
        let n = MAX_FOLLOWERS;
        let positions: Vec<[f64; 2]> = (0..n).map(|i| [i as f64 * 10.0, 0.0]).collect();
        let slots: Vec<[f64; 2]> = (0..n).rev().map(|i| [i as f64 * 10.0, 50.0]).collect();
        let (sigma, _) = solve(&positions, &slots).unwrap();
        assert_eq!(sigma, (0..n).rev().collect::<Vec<_>>());
    }
}
