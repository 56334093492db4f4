//! The geometry of drawing a series: [`envelope`] reduces it to what a pixel column shows,
//! [`range_of`] finds its axes, and, in pixels of the plotting area, [`simplify`], [`clip`],
//! [`unfold`] and [`dash`] make a polyline that plotters draws faithfully (see each one's
//! IMPORTANT note for what plotters would do otherwise).

use std::ops::Range;

/// A series' data reduced for drawing: split at every non-finite sample (a gap, not a jump to
/// zero), each piece reduced to at most four samples per `columns`-th of `x` (its first,
/// lowest, highest and last, in time order). Pieces with fewer samples than that are kept whole.
pub fn envelope(points: &[(f64, f64)], x: &Range<f64>, columns: u32) -> Vec<Vec<(f64, f64)>> {
    let mut pieces: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut piece: Vec<(f64, f64)> = Vec::new();
    for &(t, y) in points {
        if t.is_finite() && y.is_finite() {
            piece.push((t, y));
        } else if !piece.is_empty() {
            pieces.push(std::mem::take(&mut piece));
        }
    }
    if !piece.is_empty() {
        pieces.push(piece);
    }
    let columns = columns.max(1) as usize;
    let width = (x.end - x.start).max(f64::MIN_POSITIVE);
    pieces
        .into_iter()
        .map(|p| {
            if p.len() <= 4 * columns {
                return p;
            }
            let column = |t: f64| (((t - x.start) / width) * columns as f64).floor() as i64;
            let mut out = Vec::with_capacity(4 * columns);
            let mut i = 0;
            while i < p.len() {
                let c = column(p[i].0);
                let mut j = i;
                let (mut lo, mut hi) = (i, i);
                while j < p.len() && column(p[j].0) == c {
                    if p[j].1 < p[lo].1 {
                        lo = j;
                    }
                    if p[j].1 > p[hi].1 {
                        hi = j;
                    }
                    j += 1;
                }
                let mut keep = [i, lo, hi, j - 1];
                keep.sort_unstable();
                let mut last = usize::MAX;
                for k in keep {
                    if k != last {
                        out.push(p[k]);
                        last = k;
                    }
                }
                i = j;
            }
            out
        })
        .collect()
}

/// A range around `values` (finite ones), padded by `pad` of its width on each side; a single
/// value or none gets a unit-wide range.
pub fn range_of(values: impl IntoIterator<Item = f64>, pad: f64) -> Range<f64> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return -1.0..1.0;
    }
    let w = hi - lo;
    if w <= 1e-12 * lo.abs().max(1.0) {
        let half = (lo.abs() * 0.1).max(0.5);
        return lo - half..hi + half;
    }
    lo - pad * w..hi + pad * w
}

/// Points of a polyline closer than `d` to the last kept one left out (the first and last
/// kept): what rounding to whole pixels would turn into a staircase of tiny segments.
pub(super) fn simplify(points: &[(f64, f64)], d: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(points.len());
    for (i, &p) in points.iter().enumerate() {
        match out.last() {
            Some(&q) if i + 1 < points.len() && (p.0 - q.0).hypot(p.1 - q.1) < d => {}
            _ => out.push(p),
        }
    }
    out
}

/// The part of the segment a → b inside [0, w] × [0, h] (Liang–Barsky).
pub(super) fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    w: f64,
    h: f64,
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [(-dx, a.0), (dx, w - a.0), (-dy, a.1), (dy, h - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| {
        if t == 0.0 {
            a
        } else if t == 1.0 {
            b
        } else {
            (a.0 + t * dx, a.1 + t * dy)
        }
    };
    Some((at(t0), at(t1)))
}

/// The runs of a polyline that lie inside [0, w] × [0, h].
pub(super) fn clip(points: &[(f64, f64)], w: f64, h: f64) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    for s in points.windows(2) {
        match clip_segment(s[0], s[1], w, h) {
            Some((p, q)) => {
                if run.last() != Some(&p) {
                    if run.len() > 1 {
                        runs.push(std::mem::take(&mut run));
                    }
                    run.clear();
                    run.push(p);
                }
                run.push(q);
            }
            None => {
                if run.len() > 1 {
                    runs.push(std::mem::take(&mut run));
                }
                run.clear();
            }
        }
    }
    if run.len() > 1 {
        runs.push(run);
    }
    runs
}

/// A polyline cut at every turn sharper than a right angle. IMPORTANT: plotters' raster
/// backend joins wide lines with unlimited miters, so the zigzag of a noisy series' envelope
/// (down, up, down within one pixel column) would draw spikes hundreds of pixels long.
pub(super) fn unfold(points: &[(i32, i32)]) -> Vec<&[(i32, i32)]> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..points.len().saturating_sub(1) {
        let (a, b, c) = (points[i - 1], points[i], points[i + 1]);
        let dot = i64::from(b.0 - a.0) * i64::from(c.0 - b.0)
            + i64::from(b.1 - a.1) * i64::from(c.1 - b.1);
        if dot < 0 {
            out.push(&points[start..=i]);
            start = i;
        }
    }
    if points.len() > start + 1 {
        out.push(&points[start..]);
    }
    out
}

/// A polyline cut into dashes `on` pixels long, `off` apart, the pattern running on across
/// its vertices.
pub(super) fn dash(points: &[(f64, f64)], on: f64, off: f64) -> Vec<Vec<(f64, f64)>> {
    let (on, off) = (on.max(1.0), off.max(1.0));
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let (mut drawing, mut left) = (true, on);
    if let Some(&p) = points.first() {
        cur.push(p);
    }
    for s in points.windows(2) {
        let (mut a, b) = (s[0], s[1]);
        let mut len = (b.0 - a.0).hypot(b.1 - a.1);
        while len > left {
            let f = left / len;
            let m = (a.0 + (b.0 - a.0) * f, a.1 + (b.1 - a.1) * f);
            if drawing {
                cur.push(m);
                out.push(std::mem::take(&mut cur));
            } else {
                cur = vec![m];
            }
            drawing = !drawing;
            len -= left;
            left = if drawing { on } else { off };
            a = m;
        }
        left -= len;
        if drawing {
            cur.push(b);
        }
    }
    if drawing && cur.len() > 1 {
        out.push(cur);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{clip, dash, envelope, range_of, unfold};

    #[test]
    fn polylines_unfold_at_reversals() {
        let zigzag = [(0, 0), (1, 0), (1, 5), (1, -5), (2, 0)];
        // Up then down is a reversal; down then up-right is sharper than a right angle too.
        let parts = unfold(&zigzag);
        assert_eq!(parts, [&zigzag[..3], &zigzag[2..4], &zigzag[3..]]);
        let gentle = [(0, 0), (2, 1), (4, 3), (5, 6)];
        assert_eq!(unfold(&gentle), [&gentle[..]]);
    }

    #[test]
    fn clipping_keeps_the_inside_and_dashes_alternate() {
        let runs = clip(&[(-10.0, 5.0), (10.0, 5.0), (30.0, 5.0)], 20.0, 10.0);
        assert_eq!(runs, vec![vec![(0.0, 5.0), (10.0, 5.0), (20.0, 5.0)]]);
        assert!(clip(&[(0.0, 20.0), (10.0, 30.0)], 20.0, 10.0).is_empty());
        let d = dash(&[(0.0, 0.0), (5.0, 0.0), (20.0, 0.0)], 6.0, 4.0);
        assert_eq!(
            d,
            vec![
                vec![(0.0, 0.0), (5.0, 0.0), (6.0, 0.0)],
                vec![(10.0, 0.0), (16.0, 0.0)]
            ]
        );
    }

    #[test]
    fn the_envelope_keeps_every_column_extreme_and_splits_at_gaps() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| {
                let t = i as f64 * 1e-3;
                (t, if i == 5_001 { 7.0 } else { (t * 3.0).sin() })
            })
            .collect();
        let e = envelope(&pts, &(0.0..10.0), 100);
        assert_eq!(e.len(), 1);
        assert!(e[0].len() <= 400, "{}", e[0].len());
        assert!(e[0].contains(&(5.001, 7.0)), "the peak survives");
        assert_eq!(e[0].first(), pts.first());
        assert_eq!(e[0].last(), pts.last());
        let gappy = [(0.0, 1.0), (1.0, f64::NAN), (2.0, 2.0), (3.0, 3.0)];
        assert_eq!(
            envelope(&gappy, &(0.0..3.0), 10),
            vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]
        );
    }

    #[test]
    fn ranges_pad_and_survive_constants() {
        assert_eq!(range_of([0.0, 10.0], 0.1), -1.0..11.0);
        assert_eq!(range_of([2.0, 2.0], 0.1), 1.5..2.5);
        assert_eq!(range_of([f64::NAN], 0.1), -1.0..1.0);
    }
}
