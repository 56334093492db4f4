//! The scenario's `formation`: the pattern S* a team of each size takes after exclusions
//! (eq. 3.49), either listed size by size or generated for any size.
//!
//! Listed (`[[formation]]`, one table per team size, as the thesis' experiments do):
//!
//! ```toml
//! [[formation]]
//! size = 3
//! slots = [[0.45, 0.7], [-0.45, 0.7], [0.0, 1.48]]
//! ```
//!
//! Generated (`[formation]`, one table for every size, for large teams where re-assignment after
//! k exclusions needs a pattern for every N − k):
//!
//! ```toml
//! [formation]
//! pattern = "grid"      # "line" (abreast), "wedge", "grid" or "ring"
//! spacing_m = 1.0       # distance between neighbouring slots, m
//! origin = [0.0, 0.0]   # where the pattern's centroid sits, leader frame, m (default 0, 0)
//! ```
//!
//! The geometry of [`Shape::slots`] (leader frame: x ahead, y left; s = `spacing_m`), each
//! pattern centred so that the mean of its slots is `origin`, the virtual vehicle's position by
//! default (the thesis' diamond and triangle are centred on it the same way):
//! - `line`: line abreast, all slots side by side across the direction of travel, s apart,
//!   slot 0 leftmost.
//! - `wedge`: a V pointing ahead; slot 0 at the apex, then pairs (left, right) rank by rank,
//!   each rank s/√2 behind and s/√2 further out than the one before (neighbours along an arm s
//!   apart, arms at 45° to the direction of travel); an even team leaves its last car on the left.
//! - `grid`: ⌈√n⌉ columns across, rows s apart front to back, slot 0 front left; a last row
//!   that is not full is centred across.
//! - `ring`: a circle of radius R = s / (2 sin(π/n)) (neighbours s apart along the chord),
//!   slot 0 straight ahead of the centre, then counter-clockwise at 2π/n; one car sits at the
//!   centre, two are s apart along the direction of travel.
//!
//! The full team keeps its `[[followers]] offset`s; a pattern serves every smaller team. The
//! slots' order is fixed by the size alone, so every car builds the same pattern to the bit.

use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};

/// A formation pattern for a team of `size` cars (eq. 3.49): offsets in the leader's frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Pattern {
    /// Team size this pattern is for.
    pub size: usize,
    /// One offset per slot, m.
    pub slots: Vec<[f64; 2]>,
}

/// The shape of a generated pattern; see the module documentation for the geometry.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// Line abreast: side by side across the direction of travel.
    Line,
    /// A V pointing ahead, arms at 45°.
    Wedge,
    /// Rows and ⌈√n⌉ columns.
    Grid,
    /// A circle, neighbours one spacing apart.
    Ring,
}

/// A pattern generated for any team size (`[formation]`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Generated {
    /// The shape.
    pub pattern: Shape,
    /// s, the distance between neighbouring slots, m (> 0).
    pub spacing_m: f64,
    /// Where the slots' centroid sits, leader frame (x ahead, y left), m.
    #[serde(default)]
    pub origin: [f64; 2],
}

/// The scenario's formation patterns: listed per size, or generated for every size.
#[derive(Debug, Clone, Serialize, PartialEq)]
#[serde(untagged)]
pub enum Formation {
    /// `[[formation]]`: one pattern per team size (sizes not listed keep the slots they hold).
    Listed(Vec<Pattern>),
    /// `[formation]`: one shape for every size.
    Generated(Generated),
}

impl Default for Formation {
    fn default() -> Self {
        Self::Listed(Vec::new())
    }
}

impl Formation {
    /// The pattern S* for a team of `size`, if the scenario has one.
    pub fn pattern(&self, size: usize) -> Option<Vec<[f64; 2]>> {
        match self {
            Self::Listed(p) => p
                .iter()
                .find(|p| p.size == size && p.slots.len() == size)
                .map(|p| p.slots.clone()),
            Self::Generated(g) => Some(g.slots(size)),
        }
    }

    /// The generator, when the patterns are generated.
    pub fn generated(&self) -> Option<&Generated> {
        match self {
            Self::Listed(_) => None,
            Self::Generated(g) => Some(g),
        }
    }

    /// The listed patterns (none when generated).
    pub fn listed(&self) -> &[Pattern] {
        match self {
            Self::Listed(p) => p,
            Self::Generated(_) => &[],
        }
    }
}

impl Generated {
    /// The slots for a team of `n`, centroid at [`Generated::origin`].
    pub fn slots(&self, n: usize) -> Vec<[f64; 2]> {
        let mut s = self.pattern.slots(n, self.spacing_m);
        for p in &mut s {
            p[0] += self.origin[0];
            p[1] += self.origin[1];
        }
        s
    }
}

impl Shape {
    /// Its name in scenarios.
    pub fn name(self) -> &'static str {
        match self {
            Self::Line => "line",
            Self::Wedge => "wedge",
            Self::Grid => "grid",
            Self::Ring => "ring",
        }
    }

    /// The `n` slots of this shape with spacing `s` (m), leader frame, centroid at the origin.
    pub fn slots(self, n: usize, s: f64) -> Vec<[f64; 2]> {
        let raw: Vec<[f64; 2]> = match self {
            Self::Line => (0..n).map(|k| [0.0, -s * k as f64]).collect(),
            Self::Wedge => {
                let d = s * std::f64::consts::FRAC_1_SQRT_2;
                (0..n)
                    .map(|k| {
                        let rank = k.div_ceil(2) as f64;
                        let side = if k % 2 == 1 { 1.0 } else { -1.0 };
                        [-d * rank, side * d * rank]
                    })
                    .collect()
            }
            Self::Grid => {
                let cols = (1..=n).find(|c| c * c >= n).unwrap_or(1);
                (0..n)
                    .map(|k| {
                        let (row, col) = (k / cols, k % cols);
                        // The last row may be short: centre it across.
                        let in_row = (n - row * cols).min(cols);
                        let half = (in_row as f64 - 1.0) / 2.0;
                        [-s * row as f64, s * (half - col as f64)]
                    })
                    .collect()
            }
            Self::Ring if n <= 2 => (0..n).map(|k| [-s * k as f64, 0.0]).collect(),
            Self::Ring => {
                let r = s / (2.0 * (std::f64::consts::PI / n as f64).sin());
                (0..n)
                    .map(|k| {
                        let a = std::f64::consts::TAU * k as f64 / n as f64;
                        [r * a.cos(), r * a.sin()]
                    })
                    .collect()
            }
        };
        centred(raw)
    }
}

/// `slots` moved so that their mean is the origin.
fn centred(mut slots: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    if slots.is_empty() {
        return slots;
    }
    let n = slots.len() as f64;
    let mx = slots.iter().map(|p| p[0]).sum::<f64>() / n;
    let my = slots.iter().map(|p| p[1]).sum::<f64>() / n;
    for p in &mut slots {
        p[0] -= mx;
        p[1] -= my;
    }
    slots
}

/// `[[formation]]` (an array of tables) reads as [`Formation::Listed`], `[formation]` (a table)
/// as [`Formation::Generated`]; each with its own type's errors, which an untagged enum would
/// replace by "did not match any variant".
impl<'de> Deserialize<'de> for Formation {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Formation;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "`[[formation]]` tables (size, slots) or one `[formation]` table \
                     (pattern, spacing_m, origin)",
                )
            }
            fn visit_seq<A: SeqAccess<'de>>(self, a: A) -> Result<Formation, A::Error> {
                Vec::<Pattern>::deserialize(de::value::SeqAccessDeserializer::new(a))
                    .map(Formation::Listed)
            }
            fn visit_map<A: MapAccess<'de>>(self, a: A) -> Result<Formation, A::Error> {
                Generated::deserialize(de::value::MapAccessDeserializer::new(a))
                    .map(Formation::Generated)
            }
        }
        d.deserialize_any(V)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const SHAPES: [Shape; 4] = [Shape::Line, Shape::Wedge, Shape::Grid, Shape::Ring];

    fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
        (a[0] - b[0]).hypot(a[1] - b[1])
    }

    /// Every shape, n = 1…64: n slots, centroid at the origin, and the closest two slots exactly
    /// one spacing apart (the spacing is the neighbours' distance: none closer, some at it).
    #[test]
    fn every_size_has_distinct_slots_one_spacing_apart() {
        let s = 0.8;
        for shape in SHAPES {
            for n in 1..=64 {
                let p = shape.slots(n, s);
                assert_eq!(p.len(), n, "{shape:?} n = {n}");
                let mean = |i: usize| p.iter().map(|q| q[i]).sum::<f64>() / n as f64;
                assert_relative_eq!(mean(0), 0.0, epsilon = 1e-9);
                assert_relative_eq!(mean(1), 0.0, epsilon = 1e-9);
                let closest = p
                    .iter()
                    .enumerate()
                    .flat_map(|(a, pa)| p[a + 1..].iter().map(move |pb| dist(*pa, *pb)))
                    .fold(f64::INFINITY, f64::min);
                if n > 1 {
                    assert_relative_eq!(closest, s, epsilon = 1e-9);
                }
            }
        }
    }

    /// Mirror symmetry about the direction of travel (y → −y maps the pattern onto itself):
    /// line, grid and ring always; the wedge when its arms are equal (odd n).
    #[test]
    fn patterns_are_symmetric_about_the_direction_of_travel() {
        for shape in SHAPES {
            for n in 1..=64 {
                if shape == Shape::Wedge && n % 2 == 0 {
                    continue;
                }
                let p = shape.slots(n, 1.0);
                for q in &p {
                    let mirrored = [q[0], -q[1]];
                    assert!(
                        p.iter().any(|r| dist(*r, mirrored) < 1e-9),
                        "{shape:?} n = {n}: {q:?} has no mirror image"
                    );
                }
            }
        }
    }

    #[test]
    fn the_geometry_is_as_documented() {
        // Line abreast: across the direction of travel, slot 0 on the left.
        let l = Shape::Line.slots(3, 1.0);
        assert_eq!(l, vec![[0.0, 1.0], [0.0, 0.0], [0.0, -1.0]]);
        // Wedge: the apex ahead of its arms.
        let w = Shape::Wedge.slots(5, 1.0);
        assert!(w[1..].iter().all(|q| q[0] < w[0][0]));
        assert!(w[1][1] > 0.0 && w[2][1] < 0.0);
        // Grid of 10: 4 columns, the last row's 2 cars centred across.
        let g = Shape::Grid.slots(10, 1.0);
        assert_relative_eq!(g[8][1], 0.5, epsilon = 1e-12);
        assert_relative_eq!(g[9][1], -0.5, epsilon = 1e-12);
        assert!(g[0][0] > g[4][0] && g[4][0] > g[8][0]);
        // Ring of 64: radius s / (2 sin(π/64)), slot 0 straight ahead, then counter-clockwise.
        let r = Shape::Ring.slots(64, 1.0);
        let radius = 1.0 / (2.0 * (std::f64::consts::PI / 64.0).sin());
        assert_relative_eq!(r[0][0], radius, epsilon = 1e-9);
        assert_relative_eq!(r[0][1], 0.0, epsilon = 1e-9);
        assert!(r[1][1] > 0.0);
        // The origin moves the centroid.
        let g = Generated {
            pattern: Shape::Ring,
            spacing_m: 1.0,
            origin: [-2.0, 0.5],
        };
        let c = g.slots(7);
        assert_relative_eq!(
            c.iter().map(|q| q[0]).sum::<f64>() / 7.0,
            -2.0,
            epsilon = 1e-9
        );
    }

    #[derive(Debug, Deserialize, Serialize, PartialEq)]
    struct Doc {
        #[serde(default)]
        formation: Formation,
    }

    #[test]
    fn both_forms_read_and_round_trip() {
        let listed: Doc =
            toml::from_str("[[formation]]\nsize = 1\nslots = [[0.0, 0.5]]\n").unwrap();
        assert_eq!(listed.formation.pattern(1), Some(vec![[0.0, 0.5]]));
        assert_eq!(listed.formation.pattern(2), None);
        let gen_: Doc =
            toml::from_str("[formation]\npattern = \"wedge\"\nspacing_m = 1.5\n").unwrap();
        assert_eq!(gen_.formation.pattern(3), Some(Shape::Wedge.slots(3, 1.5)));
        for d in [listed, gen_] {
            let json = serde_json::to_string(&d).unwrap();
            assert_eq!(serde_json::from_str::<Doc>(&json).unwrap(), d);
        }
        let none: Doc = toml::from_str("").unwrap();
        assert_eq!(none.formation, Formation::default());
        let bad = toml::from_str::<Doc>("[formation]\npattern = \"star\"\nspacing_m = 1.0\n")
            .unwrap_err()
            .to_string();
        assert!(bad.contains("star") && bad.contains("ring"), "{bad}");
        let bad = toml::from_str::<Doc>("[formation]\npattern = \"ring\"\nspacing = 1.0\n")
            .unwrap_err()
            .to_string();
        assert!(bad.contains("spacing"), "{bad}");
    }
}
