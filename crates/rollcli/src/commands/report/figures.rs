//! The report's figures, drawn with plotters on any backend: SVG for the HTML report,
//! an RGB bitmap encoded as PNG for papers and slides. Both render the same drawing.
//!
//! Text is laid out (and, in bitmaps, drawn) with a bundled DejaVu Sans, so the output
//! needs no font on the machine (see `font/LICENSE`).

use std::sync::Once;

use anyhow::anyhow;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::element::ComposedElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::select::Grid;
use super::trajectories::RecordedRun;

/// Result of drawing on backend `DB`.
type Drawn<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// The bundled font (DejaVu Sans 2.37; licence in `font/LICENSE`).
static FONT_BYTES: &[u8] = include_bytes!("font/DejaVuSans.ttf");

static FONT: Once = Once::new();

/// Registers the bundled font as plotters' `sans-serif` (once per process).
fn register_font() {
    FONT.call_once(|| {
        // A failure leaves the family unregistered; drawing then fails with a font
        // error, reported like any other.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT_BYTES);
    });
}

fn font(size: u32) -> FontDesc<'static> {
    FontDesc::new(FontFamily::SansSerif, f64::from(size), FontStyle::Normal)
}

/// Colour of a grid cell whose value is undefined.
const MISSING: RGBColor = RGBColor(205, 205, 205);

/// Colours of gain sets (and other categories), in order.
const CATEGORY: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The colour of category `i`.
pub fn category(i: usize) -> RGBColor {
    CATEGORY[i % CATEGORY.len()]
}

/// A sequential colour map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Palette {
    /// Pale yellow to dark red: probabilities of something bad.
    Risk,
    /// Viridis (dark blue to yellow): times and other magnitudes.
    Viridis,
}

impl Palette {
    fn anchors(self) -> &'static [(u8, u8, u8)] {
        match self {
            Palette::Risk => &[
                (255, 255, 204),
                (254, 217, 118),
                (253, 141, 60),
                (227, 26, 28),
                (128, 0, 38),
            ],
            Palette::Viridis => &[
                (68, 1, 84),
                (71, 44, 122),
                (59, 81, 139),
                (44, 113, 142),
                (33, 144, 141),
                (39, 173, 129),
                (92, 200, 99),
                (170, 220, 50),
                (253, 231, 37),
            ],
        }
    }

    /// The colour at `t` in [0, 1] (clamped), interpolated linearly between anchors.
    pub fn at(self, t: f64) -> RGBColor {
        let a = self.anchors();
        let t = if t.is_finite() {
            t.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let x = t * (a.len() - 1) as f64;
        let i = (x.floor() as usize).min(a.len() - 2);
        let f = x - i as f64;
        let mix = |p: u8, q: u8| (f64::from(p) + (f64::from(q) - f64::from(p)) * f).round() as u8;
        RGBColor(
            mix(a[i].0, a[i + 1].0),
            mix(a[i].1, a[i + 1].1),
            mix(a[i].2, a[i + 1].2),
        )
    }
}

/// Black or white, whichever reads better on `c`.
fn ink_on(c: RGBColor) -> RGBColor {
    let luma = 0.299 * f64::from(c.0) + 0.587 * f64::from(c.1) + 0.114 * f64::from(c.2);
    if luma > 140.0 { BLACK } else { WHITE }
}

/// A colour scale: the value range, its palette and the colour bar's label.
#[derive(Debug, Clone, PartialEq)]
pub struct Scale {
    /// Value at the palette's start.
    pub lo: f64,
    /// Value at the palette's end.
    pub hi: f64,
    /// Colour map.
    pub palette: Palette,
    /// Label of the colour bar, with the unit.
    pub title: String,
}

impl Scale {
    /// A scale over the finite values of `values` (or over `fixed`); never empty.
    pub fn new(
        values: impl Iterator<Item = f64>,
        fixed: Option<(f64, f64)>,
        palette: Palette,
        title: String,
    ) -> Self {
        let (lo, hi) = fixed.unwrap_or_else(|| {
            values
                .filter(|v| v.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                })
        });
        let (lo, hi) = if !lo.is_finite() || !hi.is_finite() {
            (0.0, 1.0)
        } else if hi - lo <= 1e-12 * hi.abs().max(1.0) {
            (lo - 0.5 * lo.abs().max(1.0), hi + 0.5 * hi.abs().max(1.0))
        } else {
            (lo, hi)
        };
        Self {
            lo,
            hi,
            palette,
            title,
        }
    }

    /// The colour of `v`.
    pub fn colour(&self, v: f64) -> RGBColor {
        self.palette.at((v - self.lo) / (self.hi - self.lo))
    }
}

/// One metric over two grid axes, one panel per gain set, with a shared colour bar.
#[derive(Debug, Clone)]
pub struct Heatmap {
    /// Title of the x axis.
    pub x_title: String,
    /// Tick labels of the x values.
    pub x_ticks: Vec<String>,
    /// Title of the y axis.
    pub y_title: String,
    /// Tick labels of the y values.
    pub y_ticks: Vec<String>,
    /// (panel caption, grid) per gain set.
    pub panels: Vec<(String, Grid)>,
    /// The colour scale.
    pub scale: Scale,
}

/// One series of a line plot.
#[derive(Debug, Clone)]
pub struct Curve {
    /// Legend entry.
    pub name: String,
    /// (x, y) points; an undefined y breaks the line.
    pub points: Vec<(f64, Option<f64>)>,
    /// Category colour index.
    pub colour: usize,
    /// Draw dashed (a secondary statistic of the same category).
    pub dashed: bool,
}

/// Curves against one axis.
#[derive(Debug, Clone)]
pub struct Lines {
    /// Title of the x axis.
    pub x_title: String,
    /// Title of the y axis.
    pub y_title: String,
    /// A fixed y range, e.g. [0, 1] for fractions.
    pub y_range: Option<(f64, f64)>,
    /// The curves.
    pub curves: Vec<Curve>,
}

/// Empirical distribution functions: per gain set, the fraction of its samples settled
/// by time t (it tops out at the settled fraction).
#[derive(Debug, Clone)]
pub struct Ecdf {
    /// Title of the x axis.
    pub x_title: String,
    /// Title of the y axis.
    pub y_title: String,
    /// (legend entry, ascending times, count of all samples) per gain set.
    pub series: Vec<(String, Vec<f64>, usize)>,
}

/// Time series of recorded runs: roll angle above, torque below.
#[derive(Debug, Clone)]
pub struct Traces {
    /// (panel caption, run).
    pub runs: Vec<(String, RecordedRun)>,
    /// α beyond which the ship capsizes, drawn as a line.
    pub capsize_threshold: Option<f64>,
    /// Title of the roll-angle axis.
    pub alpha_title: String,
    /// Title of the time axis.
    pub time_title: String,
}

/// One estimate with its 95 % interval, or only an upper bound.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Where it sits along the x axis.
    pub x: f64,
    /// The estimate; None when nothing was observed, so that only the bound is drawn
    /// (a bar at `high` with an arrow pointing down).
    pub value: Option<f64>,
    /// Lower end of the interval (≤ 0: to the bottom of the plot).
    pub low: f64,
    /// Upper end of the interval, or the upper bound.
    pub high: f64,
    /// Drawn as an open marker (a second kind of point of the same series).
    pub open: bool,
}

/// Estimates of one category.
#[derive(Debug, Clone)]
pub struct EstimateSeries {
    /// Legend entry.
    pub name: String,
    /// Category colour index.
    pub colour: usize,
    /// The points.
    pub points: Vec<Estimate>,
}

/// Estimates with error bars against one axis, on a logarithmic y axis.
#[derive(Debug, Clone)]
pub struct LogEstimates {
    /// Title of the x axis.
    pub x_title: String,
    /// Title of the y axis.
    pub y_title: String,
    /// The series, dodged sideways so that their bars do not hide each other.
    pub series: Vec<EstimateSeries>,
    /// Scattered points (a level curve): no dodge, small dots.
    pub scatter: bool,
}

/// What a figure draws.
#[derive(Debug, Clone)]
pub enum Plot {
    /// Heatmaps per gain set.
    Heatmap(Heatmap),
    /// Curves against an axis.
    Lines(Lines),
    /// Distribution functions.
    Ecdf(Ecdf),
    /// Time series.
    Traces(Traces),
    /// Estimates with intervals on a log scale.
    LogEstimates(LogEstimates),
}

impl Plot {
    /// Every axis and colour-bar title, to be rewritten in place.
    pub fn titles_mut(&mut self) -> Vec<&mut String> {
        match self {
            Plot::Heatmap(h) => vec![&mut h.x_title, &mut h.y_title, &mut h.scale.title],
            Plot::Lines(l) => vec![&mut l.x_title, &mut l.y_title],
            Plot::Ecdf(e) => vec![&mut e.x_title, &mut e.y_title],
            Plot::Traces(t) => vec![&mut t.alpha_title, &mut t.time_title],
            Plot::LogEstimates(e) => vec![&mut e.x_title, &mut e.y_title],
        }
    }
}

/// A figure of the report.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Identifier: the HTML anchor and the PNG file's stem.
    pub id: String,
    /// Title, drawn above the plot.
    pub title: String,
    /// What the plot reduces over (the averaged and fixed axes), drawn under the title.
    pub subtitle: String,
    /// How to read it (HTML caption).
    pub caption: String,
    /// The plot.
    pub plot: Plot,
}

const WIDTH: u32 = 1100;
const PANEL_COLUMNS: usize = 3;
const BAR_WIDTH: u32 = 150;

impl Figure {
    /// Size in pixels.
    pub fn size(&self) -> (u32, u32) {
        let h = match &self.plot {
            Plot::Heatmap(h) => {
                let rows = h.panels.len().div_ceil(PANEL_COLUMNS).max(1) as u32;
                70 + rows * 330
            }
            Plot::Lines(_) | Plot::Ecdf(_) | Plot::LogEstimates(_) => 480,
            Plot::Traces(t) => 70 + t.runs.len().max(1) as u32 * 400,
        };
        (WIDTH, h)
    }

    /// Draws the figure on `root` (white background, title, plot).
    pub fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Drawn<DB> {
        register_font();
        root.fill(&WHITE)?;
        let mut area = root.titled(&self.title, font(19))?;
        if !self.subtitle.is_empty() {
            area = area.titled(&self.subtitle, font(13))?;
        }
        match &self.plot {
            Plot::Heatmap(h) => draw_heatmap(h, &area),
            Plot::Lines(l) => draw_lines(l, &area),
            Plot::Ecdf(e) => draw_ecdf(e, &area),
            Plot::Traces(t) => draw_traces(t, &area),
            Plot::LogEstimates(e) => draw_log_estimates(e, &area),
        }
    }

    /// The figure as an SVG document.
    pub fn svg(&self) -> anyhow::Result<String> {
        let mut out = String::new();
        {
            let root = SVGBackend::with_string(&mut out, self.size()).into_drawing_area();
            self.draw(&root)
                .map_err(|e| anyhow!("cannot draw the figure {}: {e}", self.id))?;
            root.present()
                .map_err(|e| anyhow!("cannot draw the figure {}: {e}", self.id))?;
        }
        Ok(out)
    }

    /// The figure as a PNG file's bytes.
    pub fn png(&self) -> anyhow::Result<Vec<u8>> {
        let (w, h) = self.size();
        let mut rgb = vec![255u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            self.draw(&root)
                .map_err(|e| anyhow!("cannot draw the figure {}: {e}", self.id))?;
            root.present()
                .map_err(|e| anyhow!("cannot draw the figure {}: {e}", self.id))?;
        }
        let mut out = Vec::new();
        let mut encoder = png::Encoder::new(&mut out, w, h);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(&rgb)?;
        writer.finish()?;
        Ok(out)
    }
}

/// A discrete axis of `n` cells, cell i spanning [i, i + 1], ticked at the centres.
struct CellAxis(usize);

impl Ranged for CellAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let f = v / self.0.max(1) as f64;
        limit.0 + (f64::from(limit.1 - limit.0) * f).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, _hint: H) -> Vec<f64> {
        (0..self.0).map(|i| i as f64 + 0.5).collect()
    }

    fn range(&self) -> std::ops::Range<f64> {
        0.0..self.0.max(1) as f64
    }
}

/// The label of the tick at a cell's centre.
fn tick(v: &f64, ticks: &[String]) -> String {
    let i = (v - 0.5).round();
    if i >= 0.0 {
        ticks.get(i as usize).cloned().unwrap_or_default()
    } else {
        String::new()
    }
}

/// A value in a heatmap cell: 2 decimals for fractions, 3 significant digits otherwise.
fn short(v: f64, fraction: bool) -> String {
    if fraction {
        format!("{v:.2}")
    } else if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

fn draw_heatmap<DB: DrawingBackend>(h: &Heatmap, area: &DrawingArea<DB, Shift>) -> Drawn<DB> {
    let (w, _) = area.dim_in_pixel();
    let (panels, bar) = area.split_horizontally(w.saturating_sub(BAR_WIDTH));
    let cols = h.panels.len().clamp(1, PANEL_COLUMNS);
    let rows = h.panels.len().div_ceil(cols).max(1);
    let cells = panels.split_evenly((rows, PANEL_COLUMNS.min(cols.max(1))));
    let fraction = h.scale.lo >= 0.0 && h.scale.hi <= 1.0;
    for ((name, grid), cell) in h.panels.iter().zip(&cells) {
        let mut chart = ChartBuilder::on(cell)
            .caption(name, font(15))
            .margin(8)
            .x_label_area_size(48)
            .y_label_area_size(70)
            .build_cartesian_2d(CellAxis(grid.nx), CellAxis(grid.ny))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(h.x_title.as_str())
            .y_desc(h.y_title.as_str())
            .x_labels(grid.nx)
            .y_labels(grid.ny)
            .x_label_formatter(&|v| tick(v, &h.x_ticks))
            .y_label_formatter(&|v| tick(v, &h.y_ticks))
            .label_style(font(12))
            .axis_desc_style(font(13))
            .draw()?;
        let at = |i: usize, j: usize| grid.values.get(j * grid.nx + i).copied().flatten();
        let fill = |i: usize, j: usize| at(i, j).map_or(MISSING, |v| h.scale.colour(v));
        let all = || (0..grid.ny).flat_map(|j| (0..grid.nx).map(move |i| (i, j)));
        chart.draw_series(all().map(|(i, j)| {
            let (x, y) = (i as f64, j as f64);
            Rectangle::new([(x, y), (x + 1.0, y + 1.0)], fill(i, j).filled())
        }))?;
        let (pw, ph) = chart.plotting_area().dim_in_pixel();
        if pw / grid.nx.max(1) as u32 >= 28 && ph / grid.ny.max(1) as u32 >= 14 {
            chart.draw_series(all().map(|(i, j)| {
                let mark = if grid.partial.get(j * grid.nx + i) == Some(&true) {
                    "*"
                } else {
                    ""
                };
                let text = at(i, j).map_or_else(|| "–".to_owned(), |v| short(v, fraction) + mark);
                let style = font(11)
                    .color(&ink_on(fill(i, j)))
                    .pos(Pos::new(HPos::Center, VPos::Center));
                Text::new(text, (i as f64 + 0.5, j as f64 + 0.5), style)
            }))?;
        }
    }
    draw_colour_bar(&h.scale, &bar)
}

/// About `n` round tick values (1, 2 or 5 times a power of ten apart) within [lo, hi],
/// each the f64 nearest its decimal (0.6, not 3 × 0.2 = 0.6000000000000001).
fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let raw = (hi - lo) / n.max(1) as f64;
    if raw.is_nan() || raw <= 0.0 || !raw.is_finite() {
        return vec![lo];
    }
    let exp = raw.log10().floor() as i32;
    let mag = 10f64.powi(exp);
    let (m, step) = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| (m, m * mag))
        .find(|&(_, s)| s >= raw)
        .unwrap_or((10.0, 10.0 * mag));
    // k m 10^exp from the integer k m: one correctly rounded product or quotient.
    let value = |k: i64| {
        let units = k as f64 * m;
        if exp >= 0 {
            units * 10f64.powi(exp)
        } else {
            units / 10f64.powi(-exp)
        }
    };
    let first = (lo / step).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last).map(value).collect()
}

/// The colour bar: the gradient in a strip at the left of `area`, round ticks to its
/// right, and its title, turned, at the right edge; everything inside the area.
fn draw_colour_bar<DB: DrawingBackend>(s: &Scale, area: &DrawingArea<DB, Shift>) -> Drawn<DB> {
    let (w, h) = area.dim_in_pixel();
    let (w, h) = (w as i32, h as i32);
    let (top, bottom) = (40, (h - 64).max(60));
    let (x0, x1) = (12, 36);
    const STEPS: i32 = 96;
    let span = f64::from(bottom - top);
    let y_of = |v: f64| bottom - ((v - s.lo) / (s.hi - s.lo) * span).round() as i32;
    for k in 0..STEPS {
        let (ya, yb) = (
            bottom - (k * (bottom - top)) / STEPS,
            bottom - ((k + 1) * (bottom - top)) / STEPS,
        );
        let v = s.lo + (s.hi - s.lo) * (f64::from(k) + 0.5) / f64::from(STEPS);
        area.draw(&Rectangle::new([(x0, yb), (x1, ya)], s.colour(v).filled()))?;
    }
    area.draw(&Rectangle::new([(x0, top), (x1, bottom)], BLACK.mix(0.5)))?;
    for v in nice_ticks(s.lo, s.hi, 5) {
        let y = y_of(v);
        area.draw(&PathElement::new(vec![(x1, y), (x1 + 5, y)], BLACK))?;
        let style = font(12)
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center));
        area.draw(&Text::new(axis_number(&v), (x1 + 8, y), style))?;
    }
    let title = font(13)
        .transform(FontTransform::Rotate90)
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Center));
    area.draw(&Text::new(
        s.title.clone(),
        (w - 22, (top + bottom) / 2),
        title,
    ))?;
    Ok(())
}

/// A tick label: 4 significant digits without trailing zeros, and never "-0".
fn axis_number(v: &f64) -> String {
    if v.abs() < 1e-9 {
        return "0".to_owned();
    }
    super::html::sig4(*v)
}

/// The range of `xs`, padded by `pad` of its width, never empty.
fn range_of(xs: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = xs
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * hi.abs().max(1.0) {
        let d = 0.5 * lo.abs().max(1.0);
        return (lo - d, hi + d);
    }
    let d = (hi - lo) * pad;
    (lo - d, hi + d)
}

fn draw_lines<DB: DrawingBackend>(l: &Lines, area: &DrawingArea<DB, Shift>) -> Drawn<DB> {
    let (x0, x1) = range_of(
        l.curves.iter().flat_map(|c| c.points.iter().map(|p| p.0)),
        0.03,
    );
    let (y0, y1) = l.y_range.unwrap_or_else(|| {
        let (lo, hi) = range_of(
            l.curves
                .iter()
                .flat_map(|c| c.points.iter().filter_map(|p| p.1)),
            0.08,
        );
        (if lo > 0.0 && lo < hi * 0.5 { 0.0 } else { lo }, hi)
    });
    let mut chart = ChartBuilder::on(area)
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(76)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_label_formatter(&axis_number)
        .y_label_formatter(&axis_number)
        .x_desc(l.x_title.as_str())
        .y_desc(l.y_title.as_str())
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215))
        .label_style(font(12))
        .axis_desc_style(font(13))
        .draw()?;
    for c in &l.curves {
        let colour = category(c.colour);
        let style = colour.stroke_width(if c.dashed { 1 } else { 2 });
        // Runs of defined points, each a line of its own.
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for &(x, y) in &c.points {
            match y {
                Some(y) => runs.last_mut().map_or((), |r| r.push((x, y.clamp(y0, y1)))),
                None => runs.push(Vec::new()),
            }
        }
        for run in runs.iter().filter(|r| !r.is_empty()) {
            if c.dashed {
                chart.draw_series(DashedLineSeries::new(run.iter().copied(), 6, 4, style))?;
            } else {
                chart.draw_series(LineSeries::new(run.iter().copied(), style))?;
            }
            chart.draw_series(
                run.iter()
                    .map(|&p| Circle::new(p, if c.dashed { 2 } else { 3 }, colour.filled())),
            )?;
        }
        let dashed = c.dashed;
        chart
            .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?
            .label(c.name.as_str())
            .legend(move |(x, y)| {
                legend_line(
                    (x, y),
                    colour.stroke_width(if dashed { 1 } else { 2 }),
                    dashed,
                )
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(font(12))
        .draw()?;
    Ok(())
}

/// The decades [10^a, 10^b] that hold every positive finite value, at least one
/// decade wide.
fn decades(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (1e-6, 1.0);
    }
    let a = lo.log10().floor();
    let b = hi.log10().ceil().max(a + 1.0);
    (10f64.powf(a), 10f64.powf(b))
}

/// A tick of a logarithmic axis: powers of ten as 1e-5, others to 4 digits.
fn log_tick(v: &f64) -> String {
    let e = v.log10();
    if v.is_finite() && *v > 0.0 && (e - e.round()).abs() < 1e-9 {
        format!("1e{}", e.round() as i32)
    } else {
        super::html::sig4(*v)
    }
}

fn draw_log_estimates<DB: DrawingBackend>(
    e: &LogEstimates,
    area: &DrawingArea<DB, Shift>,
) -> Drawn<DB> {
    let (x0, x1) = range_of(
        e.series.iter().flat_map(|s| s.points.iter().map(|p| p.x)),
        0.06,
    );
    let (y0, y1) = decades(e.series.iter().flat_map(|s| {
        s.points
            .iter()
            .flat_map(|p| [p.value.unwrap_or(f64::NAN), p.low, p.high])
    }));
    // Room above the data for the legend (upper left, about 16 px per entry of a plot
    // about 340 px high): the top decade is raised until that band is free.
    let band = (16.0 * (e.series.len() as f64 + 1.0) / 340.0).min(0.6);
    let (l0, l1) = (y0.log10(), y1.log10());
    let y1 = 10f64.powf(((l1 - band * l0) / (1.0 - band)).ceil().max(l1));
    let mut chart = ChartBuilder::on(area)
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(76)
        .build_cartesian_2d(x0..x1, (y0..y1).log_scale())?;
    chart
        .configure_mesh()
        .x_label_formatter(&axis_number)
        .y_label_formatter(&log_tick)
        .x_desc(e.x_title.as_str())
        .y_desc(e.y_title.as_str())
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215))
        .label_style(font(12))
        .axis_desc_style(font(13))
        .draw()?;
    let n = e.series.len();
    let (dodge, dot) = if e.scatter {
        (0.0, 2)
    } else {
        (0.012 * (x1 - x0), 4)
    };
    for (i, s) in e.series.iter().enumerate() {
        let colour = category(s.colour);
        let bar = colour.stroke_width(2);
        let shift = dodge * (i as f64 - 0.5 * (n as f64 - 1.0));
        for p in &s.points {
            let x = p.x + shift;
            let high = p.high.clamp(y0, y1);
            match p.value {
                Some(v) => {
                    let low = if p.low > 0.0 { p.low.max(y0) } else { y0 };
                    if high > low {
                        chart.draw_series(std::iter::once(PathElement::new(
                            vec![(x, low), (x, high)],
                            bar,
                        )))?;
                        for end in [low, high] {
                            chart.draw_series(std::iter::once(
                                EmptyElement::at((x, end))
                                    + PathElement::new(vec![(-5, 0), (5, 0)], bar),
                            ))?;
                        }
                    }
                    let style = if p.open {
                        colour.stroke_width(2)
                    } else {
                        colour.filled()
                    };
                    chart.draw_series(std::iter::once(Circle::new(
                        (x, v.clamp(y0, y1)),
                        dot,
                        style,
                    )))?;
                }
                None => {
                    // An upper bound: a bar at the bound and an arrow down from it.
                    chart.draw_series(std::iter::once(
                        EmptyElement::at((x, high))
                            + PathElement::new(vec![(-6, 0), (6, 0)], bar)
                            + PathElement::new(vec![(0, 0), (0, 18)], bar)
                            + Polygon::new(vec![(-5, 14), (5, 14), (0, 22)], colour.filled()),
                    ))?;
                }
            }
        }
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label(s.name.as_str())
            .legend(move |(x, y)| Circle::new((x + 11, y), 4, colour.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(font(12))
        .draw()?;
    Ok(())
}

/// Two composed legend segments.
type Segments<DB> =
    ComposedElement<(i32, i32), DB, PathElement<(i32, i32)>, PathElement<(i32, i32)>>;

/// Three composed legend segments: a legend's line sample.
type LegendLine<DB> = ComposedElement<(i32, i32), DB, PathElement<(i32, i32)>, Segments<DB>>;

/// A legend's line sample from x to x + 22 at height y in `style`: solid, or dashed as
/// [`DashedLineSeries`] draws it (6 on, 4 off) when `dashed`, so that the legend shows
/// the line as it is plotted.
fn legend_line<DB: DrawingBackend>(
    (x, y): (i32, i32),
    style: ShapeStyle,
    dashed: bool,
) -> LegendLine<DB> {
    let s = if dashed {
        [(0, 6), (10, 16), (20, 22)]
    } else {
        [(0, 8), (8, 16), (16, 22)]
    };
    let seg = |(a, b): (i32, i32)| PathElement::new(vec![(a, 0), (b, 0)], style);
    EmptyElement::at((x, y)) + seg(s[0]) + seg(s[1]) + seg(s[2])
}

/// Most steps drawn per distribution function.
const ECDF_POINTS: usize = 1500;

fn draw_ecdf<DB: DrawingBackend>(e: &Ecdf, area: &DrawingArea<DB, Shift>) -> Drawn<DB> {
    let t_max = e
        .series
        .iter()
        .filter_map(|s| s.1.last().copied())
        .fold(0.0f64, f64::max);
    let t_max = if t_max > 0.0 { t_max * 1.05 } else { 1.0 };
    let mut chart = ChartBuilder::on(area)
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(76)
        .build_cartesian_2d(0.0..t_max, 0.0..1.0)?;
    chart
        .configure_mesh()
        .x_label_formatter(&axis_number)
        .y_label_formatter(&axis_number)
        .x_desc(e.x_title.as_str())
        .y_desc(e.y_title.as_str())
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215))
        .label_style(font(12))
        .axis_desc_style(font(13))
        .draw()?;
    for (k, (name, times, total)) in e.series.iter().enumerate() {
        let colour = category(k);
        let n = (*total).max(1) as f64;
        // A step function: 0 before the first time, k/n after the k-th; at most
        // ECDF_POINTS steps (evenly spaced in rank) for large samples.
        let mut points = vec![(0.0, 0.0)];
        let m = times.len();
        let ranks: Vec<usize> = if m <= ECDF_POINTS {
            (0..m).collect()
        } else {
            (0..=ECDF_POINTS)
                .map(|k| k * (m - 1) / ECDF_POINTS)
                .collect()
        };
        let mut last = 0;
        for &i in &ranks {
            points.push((times[i], last as f64 / n));
            points.push((times[i], (i + 1) as f64 / n));
            last = i + 1;
        }
        points.push((t_max, times.len() as f64 / n));
        chart
            .draw_series(LineSeries::new(points, colour.stroke_width(2)))?
            .label(name.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 22, y)], colour.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(font(12))
        .draw()?;
    Ok(())
}

/// At most `max` evenly spaced indices of `0..n`, always with the last.
fn thin(n: usize, max: usize) -> Vec<usize> {
    if n <= max {
        return (0..n).collect();
    }
    let step = n.div_ceil(max);
    let mut idx: Vec<usize> = (0..n).step_by(step).collect();
    if idx.last() != Some(&(n - 1)) {
        idx.push(n - 1);
    }
    idx
}

fn draw_traces<DB: DrawingBackend>(t: &Traces, area: &DrawingArea<DB, Shift>) -> Drawn<DB> {
    let areas = area.split_evenly((t.runs.len().max(1), 1));
    for ((caption, run), cell) in t.runs.iter().zip(&areas) {
        let (_, h) = cell.dim_in_pixel();
        let (top, bottom) = cell.split_vertically(h * 11 / 20);
        let idx = thin(run.t.len(), 2000);
        let t_end = run.t.last().copied().unwrap_or(1.0).max(1e-9);
        let threshold = t.capsize_threshold.unwrap_or(1.0);

        let (a0, a1) = range_of(
            idx.iter()
                .map(|&i| run.alpha[i])
                .chain([threshold * 1.05, -0.1]),
            0.05,
        );
        let mut chart = ChartBuilder::on(&top)
            .caption(caption, font(14))
            .margin(8)
            .x_label_area_size(22)
            .y_label_area_size(76)
            .build_cartesian_2d(0.0..t_end, a0..a1)?;
        chart
            .configure_mesh()
            .x_label_formatter(&axis_number)
            .y_label_formatter(&axis_number)
            .y_desc(t.alpha_title.as_str())
            .y_labels(6)
            .light_line_style(RGBColor(238, 238, 238))
            .bold_line_style(RGBColor(218, 218, 218))
            .label_style(font(11))
            .axis_desc_style(font(12))
            .draw()?;
        chart
            .draw_series(LineSeries::new(
                idx.iter().map(|&i| (run.t[i], run.alpha[i].clamp(a0, a1))),
                category(0).stroke_width(2),
            ))?
            .label("α")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 22, y)], category(0).stroke_width(2))
            });
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, threshold), (t_end, threshold)],
                6,
                4,
                category(3).stroke_width(1),
            ))?
            .label(format!("capsize threshold α = {threshold}"))
            .legend(|(x, y)| legend_line((x, y), category(3).stroke_width(1), true));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .label_font(font(11))
            .draw()?;

        // Torque: delivered u and commanded u_cmd over the command's whole range, unless
        // the command runs away (as it does while the ship capsizes): then clipped at 20×
        // the largest |u|, with the clip drawn and the command's range in the legend.
        let u_max = idx.iter().map(|&i| run.u[i].abs()).fold(0.0f64, f64::max);
        let (c_lo, c_hi) = idx
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &i| {
                (a.min(run.u_cmd[i]), b.max(run.u_cmd[i]))
            });
        let bound = if u_max > 0.0 {
            20.0 * u_max
        } else {
            f64::INFINITY
        };
        let clipped = c_lo < -bound || c_hi > bound;
        let (u0, u1) = range_of(
            idx.iter()
                .flat_map(|&i| [run.u[i], run.u_cmd[i].clamp(-bound, bound)]),
            0.05,
        );
        let mut chart = ChartBuilder::on(&bottom)
            .margin(8)
            .x_label_area_size(40)
            .y_label_area_size(76)
            .build_cartesian_2d(0.0..t_end, u0..u1)?;
        chart
            .configure_mesh()
            .x_label_formatter(&axis_number)
            .y_label_formatter(&axis_number)
            .x_desc(t.time_title.as_str())
            .y_desc("torque (plant units)")
            .y_labels(5)
            .light_line_style(RGBColor(238, 238, 238))
            .bold_line_style(RGBColor(218, 218, 218))
            .label_style(font(11))
            .axis_desc_style(font(12))
            .draw()?;
        let shade = RGBColor(255, 200, 120).mix(0.45);
        let mut spans = Vec::new();
        let mut start = None;
        for (i, &s) in run.saturated.iter().enumerate() {
            match (s, start) {
                (true, None) => start = Some(run.t[i]),
                (false, Some(t0)) => {
                    spans.push((t0, run.t[i]));
                    start = None;
                }
                _ => {}
            }
        }
        if let Some(t0) = start {
            spans.push((t0, t_end));
        }
        chart
            .draw_series(
                spans
                    .iter()
                    .map(|&(a, b)| Rectangle::new([(a, u0), (b, u1)], shade.filled())),
            )?
            .label("saturated")
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 22, y + 5)], shade.filled()));
        chart
            .draw_series(LineSeries::new(
                idx.iter().map(|&i| (run.t[i], run.u_cmd[i].clamp(u0, u1))),
                RGBColor(120, 120, 120).stroke_width(1),
            ))?
            .label(format!(
                "commanded u_cmd (15): {} to {}{}",
                axis_number(&c_lo),
                axis_number(&c_hi),
                if clipped {
                    format!(", clipped at ±{} (dotted)", axis_number(&bound))
                } else {
                    String::new()
                }
            ))
            .legend(|(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 22, y)],
                    RGBColor(120, 120, 120).stroke_width(1),
                )
            });
        if clipped {
            for edge in [-bound, bound]
                .into_iter()
                .filter(|e| (u0..=u1).contains(e))
            {
                chart.draw_series(DashedLineSeries::new(
                    [(0.0, edge), (t_end, edge)],
                    2,
                    3,
                    RGBColor(120, 120, 120).stroke_width(1),
                ))?;
            }
        }
        chart
            .draw_series(LineSeries::new(
                idx.iter().map(|&i| (run.t[i], run.u[i].clamp(u0, u1))),
                category(1).stroke_width(2),
            ))?
            .label("delivered u")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 22, y)], category(1).stroke_width(2))
            });
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .label_font(font(11))
            .draw()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small_heatmap() -> Figure {
        Figure {
            id: "capsize".into(),
            title: "capsize <probability> & more".into(),
            subtitle: "mean over 'this'".into(),
            caption: String::new(),
            plot: Plot::Heatmap(Heatmap {
                x_title: "wave frequency Ω (× ω0)".into(),
                x_ticks: vec!["0.8".into(), "1".into()],
                y_title: "wave moment F".into(),
                y_ticks: vec!["0.1".into(), "0.2".into(), "0.3".into()],
                panels: vec![(
                    "gains a".into(),
                    Grid {
                        nx: 2,
                        ny: 3,
                        values: vec![Some(0.0), Some(0.5), None, Some(1.0), Some(0.2), Some(0.9)],
                        partial: vec![false, true, false, false, false, false],
                    },
                )],
                scale: Scale::new(
                    std::iter::empty(),
                    Some((0.0, 1.0)),
                    Palette::Risk,
                    "p".into(),
                ),
            }),
        }
    }

    #[test]
    fn palettes_run_from_their_first_to_their_last_anchor() {
        assert_eq!(Palette::Viridis.at(0.0), RGBColor(68, 1, 84));
        assert_eq!(Palette::Viridis.at(1.0), RGBColor(253, 231, 37));
        assert_eq!(Palette::Risk.at(f64::NAN), RGBColor(255, 255, 204));
        assert_eq!(Palette::Risk.at(2.0), RGBColor(128, 0, 38));
    }

    #[test]
    fn a_degenerate_scale_is_widened() {
        let s = Scale::new([3.0, 3.0].into_iter(), None, Palette::Viridis, "t".into());
        assert!(s.lo < 3.0 && s.hi > 3.0);
        let s = Scale::new(std::iter::empty(), None, Palette::Viridis, "t".into());
        assert_eq!((s.lo, s.hi), (0.0, 1.0));
    }

    #[test]
    fn svg_is_escaped_xml_and_png_is_a_png() -> anyhow::Result<()> {
        let f = small_heatmap();
        let svg = f.svg()?;
        assert!(svg.starts_with("<svg"), "{}", &svg[..60]);
        assert!(svg.contains("capsize &lt;probability&gt; &amp; more"));
        assert!(svg.matches("<rect").count() >= 6);
        let png = f.png()?;
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        Ok(())
    }

    #[test]
    fn the_colour_bar_keeps_its_ticks_inside_the_figure_and_apart() -> anyhow::Result<()> {
        // Round ticks, at least 3, inside the figure (a tick's width at 12 px is at most
        // 7.5 px per character), at least 1.5 font heights apart.
        assert_eq!(nice_ticks(0.0, 1.0, 5), [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        assert_eq!(nice_ticks(0.84, 15.5, 5), [5.0, 10.0, 15.0]);
        let mut f = small_heatmap();
        if let Plot::Heatmap(h) = &mut f.plot {
            h.scale = Scale::new(
                [0.84, 15.5].into_iter(),
                None,
                Palette::Viridis,
                "p90 settling time (1/ω0)".into(),
            );
        }
        let svg = f.svg()?;
        let doc = roxmltree::Document::parse(&svg)?;
        let (w, _) = f.size();
        let bar_x = f64::from(w - BAR_WIDTH);
        let mut ys = Vec::new();
        for t in doc.descendants().filter(|n| n.has_tag_name("text")) {
            let (Some(x), Some(y)) = (t.attribute("x"), t.attribute("y")) else {
                continue;
            };
            let (x, y): (f64, f64) = (x.parse()?, y.parse()?);
            let text = t.text().unwrap_or("");
            if x < bar_x || t.attribute("transform").is_some() {
                continue;
            }
            assert!(
                x + 7.5 * text.chars().count() as f64 <= f64::from(w),
                "tick {text} at x = {x} leaves the figure"
            );
            ys.push(y);
        }
        assert!(ys.len() >= 3, "{} ticks", ys.len());
        ys.sort_by(f64::total_cmp);
        assert!(
            ys.windows(2).all(|p| p[1] - p[0] >= 18.0),
            "ticks {ys:?} are cramped"
        );
        Ok(())
    }

    #[test]
    fn thinning_keeps_the_last_point() {
        assert_eq!(thin(5, 10), [0, 1, 2, 3, 4]);
        let t = thin(10_001, 2000);
        assert!(t.len() <= 2001);
        assert_eq!(t.last(), Some(&10_000));
    }
}
