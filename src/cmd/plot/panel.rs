//! One set of axes in the figures' style ([`Panel`]): labelled axes with units, a light grid,
//! inward ticks, a frame on four sides, lines drawn through [`envelope`] (per device pixel
//! column its first, lowest, highest and last sample, so a 1 kHz series draws as it looks at full
//! resolution, peaks included, in a few thousand points), markers, reference lines, and a legend
//! put in the corner where it hides the fewest drawn points.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::geometry::{clip, dash, envelope, simplify, unfold};
use super::style::{AXIS_DESC, Drawn, GRID, INK, LABEL, Scale, TITLE, tick};

/// Segments per drawn piece of a line (see [`Panel::polyline`]).
const PIECE: usize = 12;

/// The chart a panel draws on.
pub type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Margins and label areas around a panel's plotting area, figure pixels.
const MARGIN: f64 = 10.0;
const MARGIN_RIGHT: f64 = 16.0;
const X_LABEL_AREA: f64 = 44.0;
const Y_LABEL_AREA: f64 = 72.0;

/// The plotting area of a `w` × `h` panel without a title, figure pixels (for equal axis
/// scales).
pub fn plot_size(w: u32, h: u32) -> (f64, f64) {
    (
        f64::from(w) - MARGIN - MARGIN_RIGHT - Y_LABEL_AREA,
        f64::from(h) - 2.0 * MARGIN - X_LABEL_AREA,
    )
}

/// What a panel shows: its ranges and axis descriptions (with units), its title.
pub struct Axes<'t> {
    /// x range, in the data's unit.
    pub x: Range<f64>,
    /// y range.
    pub y: Range<f64>,
    /// The x axis' description, unit in brackets.
    pub x_desc: &'t str,
    /// The y axis' description.
    pub y_desc: &'t str,
    /// A title above the panel.
    pub title: Option<&'t str>,
}

/// A marker's shape.
#[derive(Debug, Clone, Copy)]
pub enum Shape {
    /// An upward triangle (fault onsets).
    Triangle,
    /// A diagonal cross (exclusions).
    Cross,
    /// An open circle (starts).
    Circle,
    /// A filled circle.
    Dot,
}

/// How an entry looks in the legend.
#[derive(Debug, Clone, Copy)]
enum Swatch {
    Line {
        color: RGBColor,
        width: f64,
        dashed: bool,
    },
    Marker {
        shape: Shape,
        color: RGBColor,
    },
}

/// A set of axes being drawn on.
pub struct Panel<'a, DB: DrawingBackend> {
    chart: Chart<'a, DB>,
    s: Scale,
    legend: Vec<(Swatch, String)>,
    /// Every drawn point, pixels relative to the plotting area (where a legend would hide data).
    obstacles: Vec<(i32, i32)>,
}

/// The step between the ticks plotters draws on `range` with at most `n` labels.
fn step_of(range: &Range<f64>, n: usize) -> f64 {
    let kp = RangedCoordf64::from(range.clone()).key_points(n);
    kp.windows(2)
        .map(|w| w[1] - w[0])
        .next()
        .unwrap_or(range.end - range.start)
}

impl<'a, DB: DrawingBackend> Panel<'a, DB> {
    /// Axes on `area`: the grid, the ticks and the axis descriptions, drawn.
    pub fn new(
        area: &'a DrawingArea<DB, Shift>,
        s: Scale,
        ax: &Axes<'_>,
    ) -> Result<Self, DrawingAreaErrorKind<DB::ErrorType>> {
        Self::build(area, s, ax, None)
    }

    /// Axes whose x is categories: `labels[i]` under x = i, the range −0.5 … n − 0.5.
    pub fn categorical(
        area: &'a DrawingArea<DB, Shift>,
        s: Scale,
        ax: &Axes<'_>,
        labels: &[String],
    ) -> Result<Self, DrawingAreaErrorKind<DB::ErrorType>> {
        let ax = Axes {
            x: -0.5..labels.len() as f64 - 0.5,
            y: ax.y.clone(),
            x_desc: ax.x_desc,
            y_desc: ax.y_desc,
            title: ax.title,
        };
        Self::build(area, s, &ax, Some(labels))
    }

    fn build(
        area: &'a DrawingArea<DB, Shift>,
        s: Scale,
        ax: &Axes<'_>,
        categories: Option<&[String]>,
    ) -> Result<Self, DrawingAreaErrorKind<DB::ErrorType>> {
        const X_LABELS: usize = 9;
        const Y_LABELS: usize = 6;
        let mut builder = ChartBuilder::on(area);
        builder
            .margin_top(s.px(MARGIN))
            .margin_bottom(s.px(MARGIN))
            .margin_left(s.px(MARGIN))
            .margin_right(s.px(MARGIN_RIGHT))
            .x_label_area_size(s.px(X_LABEL_AREA))
            .y_label_area_size(s.px(Y_LABEL_AREA));
        if let Some(title) = ax.title {
            builder.caption(title, s.font(TITLE));
        }
        let mut chart = builder.build_cartesian_2d(ax.x.clone(), ax.y.clone())?;
        // As many y labels per pixel as x labels, for a tall panel (equal scales, equal steps).
        let (w, h) = chart.plotting_area().dim_in_pixel();
        let y_labels =
            Y_LABELS.max((X_LABELS as f64 * f64::from(h) / f64::from(w.max(1))) as usize);
        let (dx, dy) = (step_of(&ax.x, X_LABELS), step_of(&ax.y, y_labels));
        let fx = move |x: &f64| match categories {
            Some(labels) if (x - x.round()).abs() < 1e-6 && *x >= -0.1 => {
                labels.get(x.round() as usize).cloned().unwrap_or_default()
            }
            Some(_) => String::new(),
            None => tick(*x, dx),
        };
        let fy = move |y: &f64| tick(*y, dy);
        chart
            .configure_mesh()
            .bold_line_style(GRID.stroke_width(s.stroke(1.0)))
            .light_line_style(TRANSPARENT)
            .axis_style(BLACK.stroke_width(s.stroke(1.0)))
            .x_labels(categories.map_or(X_LABELS, |c| c.len().max(1)))
            .y_labels(y_labels)
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style(s.font(LABEL))
            .axis_desc_style(s.font(AXIS_DESC))
            .x_desc(ax.x_desc)
            .y_desc(ax.y_desc)
            .set_all_tick_mark_size(s.px(4.0))
            .draw()?;
        Ok(Self {
            chart,
            s,
            legend: Vec::new(),
            obstacles: Vec::new(),
        })
    }

    /// The plotting area's width, device pixels.
    pub fn columns(&self) -> u32 {
        self.chart.plotting_area().dim_in_pixel().0
    }

    /// The chart, for what the panel has no method for.
    pub fn chart(&mut self) -> &mut Chart<'a, DB> {
        &mut self.chart
    }

    /// `p` (data) in pixels of the plotting area, from its top left, unrounded and unclamped.
    fn to_px(&self, p: (f64, f64)) -> (f64, f64) {
        let (x, y) = (self.chart.x_range(), self.chart.y_range());
        let (w, h) = self.chart.plotting_area().dim_in_pixel();
        (
            (p.0 - x.start) / (x.end - x.start) * f64::from(w.saturating_sub(1)),
            (y.end - p.1) / (y.end - y.start) * f64::from(h.saturating_sub(1)),
        )
    }

    /// Remember drawn pixels as places a legend should not cover (one every few pixels).
    fn obstruct(&mut self, px: &[(f64, f64)]) {
        let step = f64::from(self.s.px(6.0).max(1));
        for w in px.windows(2) {
            let (a, b) = (w[0], w[1]);
            let n = ((b.0 - a.0).hypot(b.1 - a.1) / step)
                .ceil()
                .clamp(1.0, 400.0) as usize;
            for k in 0..n {
                let f = k as f64 / n as f64;
                self.obstacles.push((
                    (a.0 + (b.0 - a.0) * f) as i32,
                    (a.1 + (b.1 - a.1) * f) as i32,
                ));
            }
        }
        self.obstacles
            .extend(px.last().map(|&(x, y)| (x as i32, y as i32)));
    }

    /// Draw a polyline given in plotting-area pixels: clipped to the area, dashed or solid.
    fn polyline(&mut self, px: &[(f64, f64)], style: ShapeStyle, dashed: bool) -> Drawn<DB> {
        let (w, h) = self.chart.plotting_area().dim_in_pixel();
        let (w, h) = (
            f64::from(w.saturating_sub(1)),
            f64::from(h.saturating_sub(1)),
        );
        let area = self.chart.plotting_area().strip_coord_spec();
        let px = simplify(px, 1.5 * self.s.0);
        // IMPORTANT: plotters fills a wide line as a polygon whose corners it truncates to
        // whole pixels; two pixels wide, a steep line comes out dotted. Three it is.
        let style = if style.stroke_width == 2 {
            style.stroke_width(3)
        } else {
            style
        };
        for run in clip(&px, w, h) {
            let runs = if dashed {
                dash(&run, f64::from(self.s.px(6.0)), f64::from(self.s.px(4.0)))
            } else {
                vec![run]
            };
            for r in runs {
                // IMPORTANT: no zero-length segment reaches plotters (its raster backend draws
                // a wide one as a spike), hence the rounding first, then the dedup.
                let mut pts: Vec<(i32, i32)> = r
                    .iter()
                    .map(|p| (p.0.round() as i32, p.1.round() as i32))
                    .collect();
                pts.dedup();
                // IMPORTANT: plotters fills a wide line as one polygon, even-odd: where a long
                // line crosses itself (a path driven twice) it leaves holes. Short pieces
                // never cross themselves.
                for part in unfold(&pts) {
                    for k in (0..part.len().saturating_sub(1)).step_by(PIECE) {
                        let piece = &part[k..(k + PIECE + 1).min(part.len())];
                        area.draw(&PathElement::new(piece.to_vec(), style))?;
                    }
                }
                self.obstruct(&r);
            }
        }
        Ok(())
    }

    /// A line through `points` (reduced by [`envelope`], gaps at non-finite samples, clipped to
    /// the axes), `width` figure pixels wide, dashed or solid; in the legend as `label`.
    pub fn line(
        &mut self,
        points: &[(f64, f64)],
        color: RGBColor,
        width: f64,
        dashed: bool,
        label: Option<String>,
    ) -> Drawn<DB> {
        let x = self.chart.x_range();
        let style = color.stroke_width(self.s.stroke(width));
        for piece in envelope(points, &x, self.columns()) {
            let px: Vec<(f64, f64)> = piece.iter().map(|&p| self.to_px(p)).collect();
            self.polyline(&px, style, dashed)?;
        }
        if let Some(label) = label {
            self.legend.push((
                Swatch::Line {
                    color,
                    width,
                    dashed,
                },
                label,
            ));
        }
        Ok(())
    }

    /// Markers at `points` (those inside the axes); in the legend as `label`.
    pub fn markers(
        &mut self,
        points: &[(f64, f64)],
        shape: Shape,
        color: RGBColor,
        label: Option<String>,
    ) -> Drawn<DB> {
        let (w, h) = self.chart.plotting_area().dim_in_pixel();
        let area = self.chart.plotting_area().strip_coord_spec();
        for &p in points.iter().filter(|p| p.0.is_finite() && p.1.is_finite()) {
            let (x, y) = self.to_px(p);
            if x < 0.0 || y < 0.0 || x > f64::from(w) || y > f64::from(h) {
                continue;
            }
            let at = (x.round() as i32, y.round() as i32);
            draw_marker(&area, at, shape, color, self.s)?;
            let r = self.s.px(5.0);
            self.obstacles
                .extend([at, (at.0 - r, at.1 - r), (at.0 + r, at.1 + r)]);
        }
        if let Some(label) = label {
            self.legend.push((Swatch::Marker { shape, color }, label));
        }
        Ok(())
    }

    /// A vertical line at x = `x` across the panel, with `text` beside its top.
    pub fn vline(
        &mut self,
        x: f64,
        color: RGBColor,
        dashed: bool,
        text: Option<&str>,
    ) -> Drawn<DB> {
        let y = self.chart.y_range();
        let style = color.stroke_width(self.s.stroke(1.0));
        let px = [self.to_px((x, y.start)), self.to_px((x, y.end))];
        self.polyline(&px, style, dashed)?;
        if let Some(text) = text {
            let font = self
                .s
                .font(LABEL)
                .color(&INK)
                .pos(Pos::new(HPos::Left, VPos::Top));
            let area = self.chart.plotting_area().strip_coord_spec();
            let at = (px[0].0 as i32 + self.s.px(4.0), self.s.px(4.0));
            let (tw, th) = area.estimate_text_size(text, &font)?;
            area.draw(&Text::new(text.to_string(), at, font))?;
            let step = self.s.px(4.0).max(1) as usize;
            for dx in (0..tw as i32).step_by(step) {
                for dy in (0..th as i32).step_by(step) {
                    self.obstacles.push((at.0 + dx, at.1 + dy));
                }
            }
        }
        Ok(())
    }

    /// A horizontal line at y = `y` across the panel; in the legend as `label`.
    pub fn hline(
        &mut self,
        y: f64,
        color: RGBColor,
        dashed: bool,
        label: Option<String>,
    ) -> Drawn<DB> {
        let x = self.chart.x_range();
        self.line(&[(x.start, y), (x.end, y)], color, 1.0, dashed, label)
    }

    /// The frame on four sides and the legend; the panel is done.
    pub fn finish(self) -> Drawn<DB> {
        let (x, y) = (self.chart.x_range(), self.chart.y_range());
        let frame = BLACK.stroke_width(self.s.stroke(1.0));
        self.chart
            .plotting_area()
            .draw(&Rectangle::new([(x.start, y.start), (x.end, y.end)], frame))?;
        if self.legend.is_empty() {
            return Ok(());
        }
        draw_legend(
            &self.chart.plotting_area().strip_coord_spec(),
            &self.legend,
            Placement::Inside(&self.obstacles),
            self.s,
        )
    }

    /// The frame, and the legend in `strip` (beside the axes, from [`legend_strip`]), level
    /// with the plotting area's top: for a panel whose data fill every corner.
    pub fn finish_beside(self, strip: &DrawingArea<DB, Shift>) -> Drawn<DB> {
        let (x, y) = (self.chart.x_range(), self.chart.y_range());
        let frame = BLACK.stroke_width(self.s.stroke(1.0));
        self.chart
            .plotting_area()
            .draw(&Rectangle::new([(x.start, y.start), (x.end, y.end)], frame))?;
        let top = self.chart.plotting_area().get_base_pixel().1 - strip.get_base_pixel().1;
        draw_legend(strip, &self.legend, Placement::At(0, top), self.s)
    }
}

/// `area` cut into the axes' part and a strip `width` figure pixels wide on its right for a
/// legend ([`Panel::finish_beside`]).
pub fn legend_strip<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: Scale,
    width: f64,
) -> (DrawingArea<DB, Shift>, DrawingArea<DB, Shift>) {
    let w = area.dim_in_pixel().0 as i32;
    area.split_horizontally(w - s.px(width))
}

/// Where a legend goes: the corner of the axes that hides the fewest drawn pixels, or a place.
enum Placement<'o> {
    Inside(&'o [(i32, i32)]),
    At(i32, i32),
}

/// Draw a marker centred at `at` (pixels of `area`).
fn draw_marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    at: (i32, i32),
    shape: Shape,
    color: RGBColor,
    s: Scale,
) -> Drawn<DB> {
    let r = s.px(5.0);
    let stroke = color.stroke_width(s.stroke(1.6));
    match shape {
        Shape::Triangle => {
            let pts = vec![
                (at.0, at.1 - r),
                (at.0 - r, at.1 + r * 7 / 10),
                (at.0 + r, at.1 + r * 7 / 10),
            ];
            area.draw(&Polygon::new(pts.clone(), color.filled()))?;
            let mut closed = pts;
            closed.push(closed[0]);
            area.draw(&PathElement::new(closed, BLACK.stroke_width(s.stroke(0.6))))
        }
        Shape::Cross => {
            area.draw(&PathElement::new(
                vec![(at.0 - r, at.1 - r), (at.0 + r, at.1 + r)],
                stroke,
            ))?;
            area.draw(&PathElement::new(
                vec![(at.0 - r, at.1 + r), (at.0 + r, at.1 - r)],
                stroke,
            ))
        }
        Shape::Circle => area.draw(&Circle::new(at, r * 4 / 5, stroke)),
        Shape::Dot => area.draw(&Circle::new(at, r * 3 / 5, color.filled())),
    }
}

/// The legend: a white box with a thin frame, one row per entry, in the corner of `area` that
/// covers the fewest `obstacles` (upper right first on a tie).
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(Swatch, String)],
    placement: Placement<'_>,
    s: Scale,
) -> Drawn<DB> {
    let font = s.font(LABEL).pos(Pos::new(HPos::Left, VPos::Center));
    let mut text_w = 0;
    for (_, label) in entries {
        let (w, _) = area.estimate_text_size(label, &font)?;
        text_w = text_w.max(w as i32);
    }
    let (swatch_w, pad, row) = (s.px(26.0), s.px(6.0), s.px(LABEL * 1.45));
    let w = pad + swatch_w + pad + text_w + pad;
    let h = pad + row * entries.len() as i32 + pad / 2;
    let (aw, ah) = area.dim_in_pixel();
    let (aw, ah) = (aw as i32, ah as i32);
    let inset = s.px(6.0);
    let corners = [
        (aw - w - inset, inset),
        (inset, inset),
        (aw - w - inset, ah - h - inset),
        (inset, ah - h - inset),
        ((aw - w) / 2, inset),
        ((aw - w) / 2, ah - h - inset),
    ];
    let obstacles = match placement {
        Placement::Inside(o) => o,
        Placement::At(..) => &[],
    };
    let covered = |(x0, y0): (i32, i32)| {
        obstacles
            .iter()
            .filter(|(x, y)| *x >= x0 && *x <= x0 + w && *y >= y0 && *y <= y0 + h)
            .count()
    };
    let (x0, y0) = match placement {
        Placement::At(x, y) => (x, y),
        Placement::Inside(_) => corners
            .iter()
            .copied()
            .min_by_key(|&c| covered(c))
            .unwrap_or(corners[0]),
    };
    area.draw(&Rectangle::new(
        [(x0, y0), (x0 + w, y0 + h)],
        WHITE.filled(),
    ))?;
    area.draw(&Rectangle::new(
        [(x0, y0), (x0 + w, y0 + h)],
        RGBColor(120, 120, 120).stroke_width(s.stroke(0.8)),
    ))?;
    for (i, (swatch, label)) in entries.iter().enumerate() {
        let cy = y0 + pad + row * i as i32 + row / 2;
        let sx = x0 + pad;
        match *swatch {
            Swatch::Line {
                color,
                width,
                dashed,
            } => {
                let style = color.stroke_width(s.stroke(width));
                if dashed {
                    let d = swatch_w / 3;
                    area.draw(&PathElement::new(vec![(sx, cy), (sx + d, cy)], style))?;
                    area.draw(&PathElement::new(
                        vec![(sx + 2 * d, cy), (sx + swatch_w, cy)],
                        style,
                    ))?;
                } else {
                    area.draw(&PathElement::new(
                        vec![(sx, cy), (sx + swatch_w, cy)],
                        style,
                    ))?;
                }
            }
            Swatch::Marker { shape, color } => {
                draw_marker(area, (sx + swatch_w / 2, cy), shape, color, s)?;
            }
        }
        area.draw(&Text::new(
            label.clone(),
            (sx + swatch_w + pad, cy),
            font.clone(),
        ))?;
    }
    Ok(())
}
