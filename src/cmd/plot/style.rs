//! The look every figure shares, a paper's: a white page, black axes boxed on four sides, a light
//! grid, a serif face (CMU Serif, the font of a LaTeX thesis, bundled in `assets/fonts/` and
//! compiled in), MATLAB's line colours; and [`save`], which draws a [`Figure`] once as SVG (its
//! natural size) and once as PNG (twice that, for print).
//!
//! Why the font is bundled: plotters' own text (`ttf`) goes through font-kit, which needs
//! fontconfig and freetype, absent on a fresh Debian; its `ab_glyph` text reads the font from
//! memory, pure Rust, so the PNG looks the same on every machine. The SVG names the family
//! `serif` and leaves the face to the viewer.

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

/// The family the figures name (the SVG's `font-family`, and the bundled face's name here).
pub const FAMILY: &str = "serif";

/// CMU Serif Roman (SIL Open Font License 1.1, `assets/fonts/OFL.txt`).
static FONT: &[u8] = include_bytes!("../../../assets/fonts/cmunrm.ttf");

/// MATLAB's default line colours, in order: what a thesis' figures mostly look like.
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 189),
    RGBColor(217, 83, 25),
    RGBColor(237, 177, 32),
    RGBColor(126, 47, 142),
    RGBColor(119, 172, 48),
    RGBColor(77, 190, 238),
    RGBColor(162, 20, 47),
];

/// The colour of the i-th series.
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// `c` at opacity `a` over white, opaque (a lighter shade of it).
pub fn light(c: RGBColor, a: f64) -> RGBColor {
    let over = |x: u8| (f64::from(x) * a + 255.0 * (1.0 - a)).round() as u8;
    RGBColor(over(c.0), over(c.1), over(c.2))
}

/// The grid's colour: light grey.
pub const GRID: RGBColor = RGBColor(222, 222, 222);
/// Limits, references and injected signals: near black.
pub const INK: RGBColor = RGBColor(30, 30, 30);
/// Markers of where faults began (amber, as the Foxglove scene marks them yellow).
pub const FAULT: RGBColor = RGBColor(230, 140, 0);
/// Markers of where a car was excluded (magenta, as in the scene).
pub const EXCLUDED: RGBColor = RGBColor(200, 0, 160);

/// How many device pixels one figure pixel is: 1 for the SVG, 2 for the PNG.
#[derive(Debug, Clone, Copy)]
pub struct Scale(pub f64);

impl Scale {
    /// `x` figure pixels in device pixels.
    pub fn px(self, x: f64) -> i32 {
        (x * self.0).round() as i32
    }
    /// A stroke of `x` figure pixels, at least one device pixel.
    pub fn stroke(self, x: f64) -> u32 {
        ((x * self.0).round() as u32).max(1)
    }
    /// The serif face at `size` figure pixels.
    pub fn font(self, size: f64) -> TextStyle<'static> {
        (FAMILY, size * self.0).into_font().color(&BLACK)
    }
}

/// Font sizes, figure pixels.
pub const AXIS_DESC: f64 = 15.0;
/// Tick labels and legend.
pub const LABEL: f64 = 13.0;
/// A panel's title.
pub const TITLE: f64 = 14.0;

/// The result of drawing on a backend.
pub type Drawn<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A figure: its size in figure pixels, and how to draw it on any backend at any scale.
pub trait Figure {
    /// Width and height, figure pixels (the SVG's size; the PNG is twice as large).
    fn size(&self) -> (u32, u32);
    /// Draw on `root`, already white.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, s: Scale) -> Drawn<DB>;
}

/// Make the bundled face the `serif` of every figure (once per process).
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is compiled in and known good: a failure here is a broken build.
        if plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_err() {
            panic!("the bundled font assets/fonts/cmunrm.ttf does not parse");
        }
    });
}

/// Draw `fig` as `dir/NAME.svg` and `dir/NAME.png`; returns both paths.
pub fn save(fig: &impl Figure, dir: &Path, name: &str) -> Result<Vec<PathBuf>> {
    register_font();
    let (w, h) = fig.size();
    let svg = dir.join(format!("{name}.svg"));
    {
        let root = SVGBackend::new(&svg, (w, h)).into_drawing_area();
        let err = |e: &dyn std::fmt::Display| anyhow!("drawing {}: {e}", svg.display());
        root.fill(&WHITE).map_err(|e| err(&e))?;
        fig.draw(&root, Scale(1.0)).map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    let png = dir.join(format!("{name}.png"));
    {
        let root = BitMapBackend::new(&png, (2 * w, 2 * h)).into_drawing_area();
        let err = |e: &dyn std::fmt::Display| anyhow!("drawing {}: {e}", png.display());
        root.fill(&WHITE).map_err(|e| err(&e))?;
        fig.draw(&root, Scale(2.0)).map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    Ok(vec![png, svg])
}

/// A tick label: as few decimals as ticks `step` apart need, a true minus sign.
pub fn tick(x: f64, step: f64) -> String {
    // The fewest decimals that write every multiple of the step exactly.
    let decimals = if step > 0.0 && step.is_finite() {
        (0..=6)
            .find(|&d| {
                let k = step * 10f64.powi(d);
                (k - k.round()).abs() < 1e-6 * k.max(1.0)
            })
            .unwrap_or(6) as usize
    } else {
        2
    };
    let text = format!("{:.*}", decimals, x);
    // "-0" and "-0.00" are zero.
    let text = if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        text.trim_start_matches('-').to_string()
    } else {
        text
    };
    text.replace('-', "\u{2212}")
}

#[cfg(test)]
mod tests {
    use super::tick;

    #[test]
    fn ticks_have_the_decimals_their_step_needs_and_a_minus_sign() {
        assert_eq!(tick(10.0, 5.0), "10");
        assert_eq!(tick(0.25, 0.05), "0.25");
        assert_eq!(tick(-0.1, 0.1), "\u{2212}0.1");
        assert_eq!(tick(-0.0001, 0.1), "0.0");
        assert_eq!(tick(0.002, 0.001), "0.002");
    }
}
