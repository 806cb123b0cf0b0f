//! Plots of recorded signals, drawn once with plotters and rendered as SVG and PNG.
//!
//! A [`Panel`] is one set of axes: a title, a shared unit label and one line per signal. Each kind
//! of figure ([`TimePanel`], [`XyPanel`], [`ProfilePlot`], [`Overview`]) is a [`Figure`]: one
//! drawing function generic over plotters' backend, so that [`render`] gives the SVG (text as text
//! elements, for documents that scale) and the PNG (for word processors and e-mail) from the same
//! code. [`Overview`] stacks all panels of a run vertically on one shared time axis, the way the
//! thesis lays out its figures.
//!
//! Text is laid out and rasterised with the DejaVu Sans font bundled in the binary
//! (`assets/fonts`), registered with plotters as `sans-serif`: a fresh machine needs no font
//! library, and the SVG's layout uses the same metrics as the PNG's pixels.
//!
//! Tick labels have four significant digits at most, trailing zeros dropped; a panel with a `unit`
//! takes one SI prefix for its axis (`kN m`, `MW`, `kA`) from its largest value. Lines differ in
//! colour and dash and are drawn widest first, so that one line never hides another of the same
//! values. Markers (events on time panels, marks on profiles) are dashed vertical lines, labelled
//! in the legend or at the top of the axes.
//!
//! Long recordings are thinned before drawing: the samples are cut into [`MAX_BUCKETS`] buckets and
//! each bucket keeps its first, smallest and largest samples, so peaks survive and files stay small.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::format::{format_sig, prefixed_unit, si_exponent, SIG_DIGITS};
use super::OutputError;

/// The number of buckets a long line is thinned to.
pub const MAX_BUCKETS: usize = 1500;

/// The font of every label, DejaVu Sans (its licence beside it in assets/fonts).
const SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers [`SANS`] as plotters' `sans-serif` once per process; plotters finds no other font
/// (the `ab_glyph` feature reads only registered ones).
fn register_fonts() -> Result<(), OutputError> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font("sans-serif", FontStyle::Normal, SANS)
                .map_err(|_| "the bundled DejaVu Sans font does not parse".to_string())
        })
        .clone()
        .map_err(OutputError::Plot)
}

/// A figure: its size in pixels and the drawing, written once for every plotters backend.
pub trait Figure {
    /// Width and height in pixels (SVG user units).
    fn size(&self) -> (u32, u32);
    /// Draws the figure onto `root`, which is filled white already.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), OutputError>;
}

/// A figure rendered as SVG and PNG.
#[derive(Clone, Debug)]
pub struct Rendered {
    pub svg: String,
    pub png: Vec<u8>,
}

impl Rendered {
    /// Writes `STEM.svg` and `STEM.png` under `dir` (a folder being written atomically).
    pub fn write(&self, dir: &Path, stem: &str) -> Result<(), OutputError> {
        super::write_file(dir, &format!("{stem}.svg"), &self.svg)?;
        super::write_bytes(dir, &format!("{stem}.png"), &self.png)
    }
}

/// The SVG of `figure`.
pub fn svg(figure: &impl Figure) -> Result<String, OutputError> {
    register_fonts()?;
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, figure.size()).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        figure.draw(&root)?;
        root.present().map_err(err)?;
    }
    Ok(buf)
}

/// The PNG of `figure`: 8-bit RGB, drawn by plotters' bitmap backend, encoded by the png crate.
pub fn png(figure: &impl Figure) -> Result<Vec<u8>, OutputError> {
    register_fonts()?;
    let (w, h) = figure.size();
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        figure.draw(&root)?;
        root.present().map_err(err)?;
    }
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(err)?;
    writer.write_image_data(&rgb).map_err(err)?;
    writer.finish().map_err(err)?;
    Ok(out)
}

/// `figure` as SVG and PNG.
pub fn render(figure: &impl Figure) -> Result<Rendered, OutputError> {
    Ok(Rendered { svg: svg(figure)?, png: png(figure)? })
}

/// One line of a panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// One set of axes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Panel {
    pub title: String,
    /// The y axis label: with `unit` empty the whole label (`T_e [N*m]`), else the quantity only
    /// (`torque`), which the drawing completes with the prefixed unit (`torque [kN m]`).
    pub y_label: String,
    /// The values' SI unit (`N*m`), or `pu`; empty when `y_label` carries the unit itself.
    pub unit: String,
    pub lines: Vec<Line>,
    /// Dashed vertical lines at these x values with their labels: the run's events on a time
    /// panel.
    pub markers: Vec<(f64, String)>,
    /// The x range drawn (a zoom window); the data's range when absent.
    pub window: Option<(f64, f64)>,
}

impl Panel {
    /// The power of 1000 the y values are shown in, from the larger end of `y_range`.
    fn y_exponent(&self, y_range: (f64, f64)) -> i32 {
        if self.unit.is_empty() {
            return 0;
        }
        si_exponent(y_range.0.abs().max(y_range.1.abs()), &self.unit, SIG_DIGITS)
    }

    /// The y axis label with the unit prefixed for `e3`.
    fn y_desc(&self, e3: i32) -> String {
        if self.unit.is_empty() {
            self.y_label.clone()
        } else {
            format!("{} [{}]", self.y_label, prefixed_unit(&self.unit, e3))
        }
    }
}

/// A chart with two linear axes of `f64`.
type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The dash pattern of line `k` of a panel, in pixels (dash, gap); the first line is solid.
fn dash_of(k: usize) -> Option<(u32, u32)> {
    match k % 4 {
        0 => None,
        1 => Some((10, 5)),
        2 => Some((3, 4)),
        _ => Some((14, 4)),
    }
}

/// The stroke width of line `k` of `n`: the first widest, so that a later line of the same
/// values, drawn over it, leaves it visible at both sides.
fn width_of(k: usize, n: usize) -> u32 {
    if n <= 1 {
        2
    } else {
        (4 - k.min(2)) as u32
    }
}

/// Draws line `k` of `n` with its colour, dash and width, and its legend entry.
fn draw_line<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    k: usize,
    n: usize,
    label: Option<&str>,
    pts: Vec<(f64, f64)>,
) -> Result<(), OutputError> {
    let color = COLORS[k % COLORS.len()];
    let style = color.stroke_width(width_of(k, n));
    let series = match dash_of(k) {
        None => chart.draw_series(LineSeries::new(pts, style)).map_err(err)?,
        Some((dash, gap)) => chart.draw_series(DashedLineSeries::new(pts, dash, gap, style)).map_err(err)?,
    };
    if let Some(label) = label {
        series.label(label).legend(move |(x, y)| match dash_of(k) {
            None => DashedPathElement::new(vec![(x, y), (x + 24, y)], 24, 0, style),
            Some((dash, gap)) => {
                DashedPathElement::new(vec![(x, y), (x + 24, y)], dash.min(8), gap.min(4), style)
            }
        });
    }
    Ok(())
}

const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Thins `points` to at most about `3 * buckets` points, keeping each bucket's extremes.
pub fn thin(points: &[(f64, f64)], buckets: usize) -> Vec<(f64, f64)> {
    if points.len() <= 3 * buckets.max(1) {
        return points.to_vec();
    }
    let per = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(3 * buckets + 1);
    for chunk in points.chunks(per) {
        let first = 0;
        let (mut lo, mut hi) = (0, 0);
        for (k, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = k;
            }
            if p.1 > chunk[hi].1 {
                hi = k;
            }
        }
        let mut keep = [first, lo, hi];
        keep.sort_unstable();
        let mut last = usize::MAX;
        for k in keep {
            if k != last {
                out.push(chunk[k]);
                last = k;
            }
        }
    }
    if let Some(&p) = points.last() {
        if out.last() != Some(&p) {
            out.push(p);
        }
    }
    out
}

/// The time and value ranges of a panel's finite points, widened a little so lines clear the frame.
/// With `zoom`, a panel's `window` (a single panel's) sets the time range and only the points
/// inside it count for the values.
fn ranges(panels: &[&Panel], zoom: bool) -> ((f64, f64), Vec<(f64, f64)>) {
    let mut t = (f64::INFINITY, f64::NEG_INFINITY);
    let mut ys = Vec::new();
    for p in panels {
        let window = if zoom { p.window } else { None };
        let mut y = (f64::INFINITY, f64::NEG_INFINITY);
        for l in &p.lines {
            for &(tt, v) in &l.points {
                if window.is_some_and(|(a, b)| !(a..=b).contains(&tt)) {
                    continue;
                }
                if tt.is_finite() {
                    t = (t.0.min(tt), t.1.max(tt));
                }
                if v.is_finite() {
                    y = (y.0.min(v), y.1.max(v));
                }
            }
        }
        if let Some(w) = window {
            t = w;
        }
        if y.0 > y.1 {
            y = (-1.0, 1.0);
        }
        let span = y.1 - y.0;
        let pad = if span > 1e-12 * y.0.abs().max(y.1.abs()) && span > 0.0 {
            0.05 * span
        } else {
            0.1 * y.0.abs().max(1e-9)
        };
        ys.push((y.0 - pad, y.1 + pad));
    }
    if t.0 >= t.1 {
        t = if t.0.is_finite() { (t.0, t.0 + 1.0) } else { (0.0, 1.0) };
    }
    (t, ys)
}

/// The error of a plotters call, as the message the commands print.
pub(crate) fn err<E: std::fmt::Debug>(e: E) -> OutputError {
    OutputError::Plot(format!("{e:?}"))
}

/// Draws the legend of `chart`'s labelled series at `position`, in the style of every afc plot.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<(), OutputError> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(position)
        .draw()
        .map_err(err)
}

/// Draws one panel into `area`; `x_desc` labels the x axis (only the bottom panel of a stack).
/// Markers are drawn as grey dashed vertical lines; `label_markers` writes their labels at the
/// top of the axes (the top panel of a stack only, so that labels do not repeat).
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    t_range: (f64, f64),
    y_range: (f64, f64),
    x_desc: Option<&str>,
    label_markers: bool,
) -> Result<(), OutputError> {
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(if x_desc.is_some() { 40 } else { 25 })
        .y_label_area_size(80)
        .build_cartesian_2d(t_range.0..t_range.1, y_range.0..y_range.1)
        .map_err(err)?;
    let e3 = panel.y_exponent(y_range);
    let scale = 10f64.powi(e3);
    let x_fmt = |v: &f64| format_tick(*v);
    let y_fmt = |v: &f64| format_tick(*v / scale);
    let y_desc = panel.y_desc(e3);
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(y_desc.as_str())
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .light_line_style(RGBColor(235, 235, 235));
    if let Some(x) = x_desc {
        mesh.x_desc(x);
    }
    mesh.draw().map_err(err)?;
    draw_markers(&mut chart, &panel.markers, t_range, y_range, label_markers)?;
    let n = panel.lines.len();
    for (k, line) in panel.lines.iter().enumerate() {
        let pts: Vec<(f64, f64)> = thin(&line.points, MAX_BUCKETS)
            .into_iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        draw_line(&mut chart, k, n, Some(line.label.as_str()), pts)?;
    }
    if n > 1 || (n == 1 && panel.lines[0].label != panel.title) {
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}

/// Draws `markers` inside `x_range` as grey dashed vertical lines over `y_range`, with their
/// labels at the top of the axes when `labelled`, each label one line lower than the previous
/// one where two markers are closer than a tenth of the axis (a trip 8 ms after a step).
fn draw_markers<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    markers: &[(f64, String)],
    x_range: (f64, f64),
    y_range: (f64, f64),
    labelled: bool,
) -> Result<(), OutputError> {
    let grey = RGBColor(110, 110, 110);
    let span = x_range.1 - x_range.0;
    let mut row = 0usize;
    let mut last: Option<f64> = None;
    for (x, label) in markers.iter().filter(|(x, _)| (x_range.0..=x_range.1).contains(x)) {
        chart
            .draw_series(std::iter::once(DashedPathElement::new(
                vec![(*x, y_range.0), (*x, y_range.1)],
                4,
                4,
                grey.stroke_width(1),
            )))
            .map_err(err)?;
        if !labelled {
            continue;
        }
        row = if last.is_some_and(|l| (x - l).abs() < 0.1 * span) { (row + 1) % 4 } else { 0 };
        last = Some(*x);
        let y = y_range.1 - (0.05 + 0.08 * row as f64) * (y_range.1 - y_range.0);
        chart
            .draw_series(std::iter::once(Text::new(
                format!(" {label}"),
                (*x, y),
                ("sans-serif", 12).into_font().color(&grey),
            )))
            .map_err(err)?;
    }
    Ok(())
}

/// A tick label: at most four significant digits without trailing zeros (`2.5`, `1500`, `0.3`
/// for 0.30000000000000004), scientific notation outside 1e-3 to 1e5 (`2.6e9`, `1e-4` for
/// 9.999999999999999e-5).
pub fn format_tick(v: f64) -> String {
    // A tick at zero can arrive as -5.6e-17 from the tick arithmetic: show it as zero.
    if v.abs() < 1e-15 {
        return "0".to_string();
    }
    let s = format_sig(v, SIG_DIGITS);
    let trim = |m: &str| -> String {
        if m.contains('.') {
            m.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            m.to_string()
        }
    };
    match s.split_once('e') {
        Some((m, e)) => format!("{}e{e}", trim(m)),
        None => trim(&s),
    }
}

/// One panel against time (the x label is `time [s]`).
pub struct TimePanel<'a> {
    pub panel: &'a Panel,
    pub size: (u32, u32),
}

impl Figure for TimePanel<'_> {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), OutputError> {
        let (t, ys) = ranges(&[self.panel], true);
        draw_panel(root, self.panel, t, ys[0], Some("time [s]"), true)
    }
}

/// One panel whose x axis is not time: `x_label` names it, with its unit.
pub struct XyPanel<'a> {
    pub panel: &'a Panel,
    pub size: (u32, u32),
    pub x_label: &'a str,
}

impl Figure for XyPanel<'_> {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), OutputError> {
        let (x, ys) = ranges(&[self.panel], true);
        draw_panel(root, self.panel, x, ys[0], Some(self.x_label), true)
    }
}

/// A profile along a position axis: the panel's lines against position over `[0, length]`, with a
/// dashed vertical line and a label at each mark (race boundaries, sprockets; labels of close
/// marks stagger downwards). `x_label` names the axis, with its unit.
pub struct ProfilePlot<'a> {
    pub panel: &'a Panel,
    pub size: (u32, u32),
    pub x_label: &'a str,
    pub length: f64,
    pub marks: &'a [(f64, String)],
}

impl Figure for ProfilePlot<'_> {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), OutputError> {
        let panel = self.panel;
        let (_, ys) = ranges(&[panel], false);
        let y_range = ys[0];
        let x_range = (0.0, if self.length > 0.0 && self.length.is_finite() { self.length } else { 1.0 });
        let mut chart = ChartBuilder::on(root)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
            .map_err(err)?;
        let e3 = panel.y_exponent(y_range);
        let scale = 10f64.powi(e3);
        let x_fmt = |v: &f64| format_tick(*v);
        let y_fmt = |v: &f64| format_tick(*v / scale);
        let y_desc = panel.y_desc(e3);
        chart
            .configure_mesh()
            .y_desc(y_desc.as_str())
            .x_desc(self.x_label)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        draw_markers(&mut chart, self.marks, x_range, y_range, true)?;
        let n = panel.lines.len();
        for (k, line) in panel.lines.iter().enumerate() {
            // Empty bins break the line rather than being bridged.
            let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
            for &p in &line.points {
                if p.0.is_finite() && p.1.is_finite() {
                    if let Some(r) = runs.last_mut() {
                        r.push(p);
                    }
                } else if runs.last().is_some_and(|r| !r.is_empty()) {
                    runs.push(Vec::new());
                }
            }
            for (j, run) in runs.into_iter().filter(|r| !r.is_empty()).enumerate() {
                draw_line(&mut chart, k, n, (j == 0).then_some(line.label.as_str()), run)?;
            }
        }
        if panel.lines.len() > 1 {
            draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        }
        Ok(())
    }
}

/// All panels stacked vertically on one time axis, under `title`.
pub struct Overview<'a> {
    pub title: &'a str,
    pub panels: &'a [Panel],
    pub width: u32,
    pub panel_height: u32,
}

/// The height of an overview's title bar, in pixels.
const OVERVIEW_TITLE_HEIGHT: u32 = 40;

impl Figure for Overview<'_> {
    fn size(&self) -> (u32, u32) {
        (self.width, OVERVIEW_TITLE_HEIGHT + self.panel_height * self.panels.len().max(1) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), OutputError> {
        let refs: Vec<&Panel> = self.panels.iter().collect();
        // The overview shares one time axis: it shows the whole run, each panel's own plot its
        // window.
        let (t, ys) = ranges(&refs, false);
        let body = root.titled(self.title, ("sans-serif", 22)).map_err(err)?;
        let areas = body.split_evenly((self.panels.len().max(1), 1));
        for (k, (area, panel)) in areas.iter().zip(self.panels).enumerate() {
            let x_desc = (k + 1 == self.panels.len()).then_some("time [s]");
            draw_panel(area, panel, t, ys[k], x_desc, k == 0)?;
        }
        Ok(())
    }
}

/// One log-log chart of a [`LogLogPlot`]: its title, axis labels (with units) and lines. Points
/// that are not positive and finite cannot be drawn on a log axis and are left out.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LogChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub lines: Vec<Line>,
    /// Per line, its place in the colour and dash cycle (so that one method keeps its style in
    /// every chart of a figure); empty: the lines' own places.
    pub styles: Vec<usize>,
    /// The legend in the upper left corner (where a rising line leaves room), else upper right.
    pub legend_left: bool,
}

/// The range of the positive finite values `vs` on a log axis, widened by a factor of 1.5 each
/// side (a decade when there is one value only); `(1e-16, 1)` when there is none.
fn log_range(vs: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = vs
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if lo > hi {
        (1e-16, 1.0)
    } else if lo == hi {
        (lo / 10.0, hi * 10.0)
    } else {
        (lo / 1.5, hi * 1.5)
    }
}

/// Log-log charts side by side under `title` (a convergence study: error against step and against
/// cost). Lines are styled as in every afc plot (colour, dash and width by their place, `dash_of`,
/// `width_of`), each point is marked with a circle (a study has few points), and tick labels are
/// [`format_tick`]'s.
pub struct LogLogPlot<'a> {
    pub title: &'a str,
    pub charts: &'a [LogChart],
    pub size: (u32, u32),
}

impl Figure for LogLogPlot<'_> {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    // One loop over the charts, each drawn whole (axes, lines, markers, legend): splitting it would
    // only pass the chart context around.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), OutputError> {
        let charts = self.charts;
        let body = root.titled(self.title, ("sans-serif", 20)).map_err(err)?;
        let areas = body.split_evenly((1, charts.len().max(1)));
        for (area, c) in areas.iter().zip(charts) {
            let finite = |p: &&(f64, f64)| p.0.is_finite() && p.0 > 0.0 && p.1.is_finite() && p.1 > 0.0;
            let pts = || c.lines.iter().flat_map(|l| l.points.iter().filter(finite));
            let x = log_range(pts().map(|p| p.0));
            let y = log_range(pts().map(|p| p.1));
            let mut chart = ChartBuilder::on(area)
                .caption(&c.title, ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d((x.0..x.1).log_scale(), (y.0..y.1).log_scale())
                .map_err(err)?;
            let fmt = |v: &f64| format_tick(*v);
            chart
                .configure_mesh()
                .x_desc(c.x_label.as_str())
                .y_desc(c.y_label.as_str())
                .x_label_formatter(&fmt)
                .y_label_formatter(&fmt)
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(err)?;
            let n = c.lines.len();
            for (j, line) in c.lines.iter().enumerate() {
                let k = c.styles.get(j).copied().unwrap_or(j);
                let pts: Vec<(f64, f64)> = line.points.iter().filter(finite).copied().collect();
                let color = COLORS[k % COLORS.len()];
                let style = color.stroke_width(width_of(k, n));
                let series = match dash_of(k) {
                    None => chart.draw_series(LineSeries::new(pts.clone(), style)).map_err(err)?,
                    Some((dash, gap)) => chart
                        .draw_series(DashedLineSeries::new(pts.clone(), dash, gap, style))
                        .map_err(err)?,
                };
                series.label(line.label.as_str()).legend(move |(x, y)| match dash_of(k) {
                    None => DashedPathElement::new(vec![(x, y), (x + 24, y)], 24, 0, style),
                    Some((dash, gap)) => {
                        DashedPathElement::new(vec![(x, y), (x + 24, y)], dash.min(8), gap.min(4), style)
                    }
                });
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled()))).map_err(err)?;
            }
            if n > 0 {
                let corner = if c.legend_left {
                    SeriesLabelPosition::UpperLeft
                } else {
                    SeriesLabelPosition::UpperRight
                };
                draw_legend(&mut chart, corner)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_extremes_and_ends() {
        let pts: Vec<(f64, f64)> = (0..100_000)
            .map(|k| (k as f64, if k == 54_321 { 10.0 } else { (k as f64 * 0.001).sin() }))
            .collect();
        let t = thin(&pts, 100);
        assert!(t.len() <= 301, "{}", t.len());
        assert!(t.iter().any(|p| p.1 == 10.0));
        assert_eq!(t.first(), pts.first());
        assert_eq!(t.last(), pts.last());
        assert!(t.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn writes_svg_text() {
        let p = Panel {
            title: "Motor torque".into(),
            y_label: "T_e [N*m]".into(),
            lines: vec![
                Line {
                    label: "T_e".into(),
                    points: (0..50).map(|k| (k as f64 * 0.1, (k as f64).sin())).collect(),
                },
                Line { label: "T_l".into(), points: vec![(0.0, 0.0), (4.9, 0.5)] },
            ],
            ..Default::default()
        };
        let svg = super::svg(&TimePanel { panel: &p, size: (640, 360) }).unwrap();
        assert!(svg.starts_with("<svg"));
        assert!(svg.contains("Motor torque") && svg.contains("time [s]") && svg.contains("T_e [N*m]"));
        let panels = [p.clone(), p];
        let o =
            super::svg(&Overview { title: "run", panels: &panels, width: 800, panel_height: 240 }).unwrap();
        assert!(o.contains("run") && o.matches("Motor torque").count() == 2);
    }

    /// The PNG is the same drawing as the SVG: decoded, it has the figure's size, a white
    /// background, the first line's colour where the SVG draws that line, and dark text pixels
    /// (labels rasterised from the bundled font, which a machine without fonts also has).
    #[test]
    fn png_is_the_same_figure_in_pixels() {
        let p = Panel {
            title: "Motor torque".into(),
            y_label: "T_e [N*m]".into(),
            lines: vec![Line { label: "T_e".into(), points: vec![(0.0, 0.0), (1.0, 1.0)] }],
            ..Default::default()
        };
        let figure = TimePanel { panel: &p, size: (640, 360) };
        let bytes = png(&figure).unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut pixels = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut pixels).unwrap();
        assert_eq!((info.width, info.height), (640, 360));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        let rgb: Vec<[u8; 3]> = pixels.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
        let count = |f: &dyn Fn(&[u8; 3]) -> bool| rgb.iter().filter(|c| f(c)).count();
        assert!(count(&|c| *c == [255, 255, 255]) > rgb.len() / 2, "mostly white background");
        let RGBColor(r, g, b) = COLORS[0];
        assert!(count(&|c| *c == [r, g, b]) > 200, "the line in the first colour");
        assert!(count(&|c| c.iter().all(|v| *v < 80)) > 200, "black text and frame");
        // The SVG draws the same line in the same colour.
        let text = svg(&figure).unwrap();
        assert!(text.contains(&format!("#{r:02X}{g:02X}{b:02X}")), "{}", &text[..400.min(text.len())]);
    }

    #[test]
    fn flat_and_empty_lines_still_draw() {
        let p = Panel {
            title: "flat".into(),
            y_label: "x".into(),
            lines: vec![Line { label: "x".into(), points: vec![(0.0, 3.0), (1.0, 3.0)] }],
            ..Default::default()
        };
        assert!(render(&TimePanel { panel: &p, size: (400, 300) }).is_ok());
        let p = Panel {
            title: "empty".into(),
            y_label: "x".into(),
            lines: vec![Line { label: "x".into(), points: vec![] }],
            ..Default::default()
        };
        assert!(render(&TimePanel { panel: &p, size: (400, 300) }).is_ok());
    }

    #[test]
    fn tick_labels() {
        assert_eq!(format_tick(0.0), "0");
        assert_eq!(format_tick(2.5), "2.5");
        assert_eq!(format_tick(1500.0), "1500");
        assert_eq!(format_tick(77000.0), "77000");
        assert_eq!(format_tick(2.6e9), "2.6e9");
        assert_eq!(format_tick(8.0e5), "8e5");
        assert_eq!(format_tick(0.30000000000000004), "0.3");
        assert_eq!(format_tick(9.999999999999999e-5), "1e-4");
        assert_eq!(format_tick(-1234.5678), "-1235");
    }

    /// The tick labels of an SVG: the text elements right of the y axis or under the x axis are
    /// numbers; this takes every text element that parses as one.
    fn numbers(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| {
                t.split_once('>')
                    .and_then(|(_, r)| r.split_once("</text>"))
                    .map(|(x, _)| x.trim().to_string())
            })
            .filter(|x| x.parse::<f64>().is_ok())
            .collect()
    }

    fn texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| {
                t.split_once('>')
                    .and_then(|(_, r)| r.split_once("</text>"))
                    .map(|(x, _)| x.trim().to_string())
            })
            .collect()
    }

    #[test]
    fn si_prefixed_axes_label_ticks_at_four_digits() {
        // Power up to 1.7 MW: the axis reads in MW, its ticks are plain short numbers.
        let p = Panel {
            title: "Electrical input power".into(),
            y_label: "P_in".into(),
            unit: "W".into(),
            lines: vec![
                Line {
                    label: "P_in_MG".into(),
                    points: (0..200).map(|k| (k as f64 * 0.1, 8500.0 * k as f64)).collect(),
                },
                Line {
                    label: "P_in_TG".into(),
                    points: (0..200).map(|k| (k as f64 * 0.1, 8500.0 * k as f64)).collect(),
                },
            ],
            markers: vec![(5.0, "trip MG".into()), (5.008, "trip TG".into())],
            window: None,
        };
        let svg = super::svg(&TimePanel { panel: &p, size: (900, 420) }).unwrap();
        let all = texts(&svg);
        assert!(all.iter().any(|t| t == "P_in [MW]"), "{all:?}");
        let ticks = numbers(&svg);
        assert!(ticks.len() > 6, "{ticks:?}");
        for t in &ticks {
            let digits = t.trim_start_matches('-').replace('.', "");
            assert!(digits.trim_start_matches('0').len() <= 4 && !t.contains('e'), "tick `{t}` in {ticks:?}");
        }
        // The largest value, 1.69 MW, lies under the top tick: a tick between 1 and 1.8 (MW).
        assert!(ticks.iter().filter_map(|t| t.parse::<f64>().ok()).any(|v| v > 0.9 && v < 1.8), "{ticks:?}");
        // Both markers are labelled; the second line is dashed, so the first shows under it.
        assert!(all.iter().any(|t| t == "trip MG") && all.iter().any(|t| t == "trip TG"), "{all:?}");
        assert!(svg.matches("<polyline").count() + svg.matches("<line").count() > 2);
        // A zoom window: the time ticks lie inside it.
        let zoomed = Panel { window: Some((4.9, 5.1)), ..p };
        let svg = super::svg(&TimePanel { panel: &zoomed, size: (900, 420) }).unwrap();
        let times: Vec<f64> =
            numbers(&svg).iter().map(|t| t.parse().unwrap()).filter(|v| (4.0..6.0).contains(v)).collect();
        assert!(times.len() >= 3, "{:?}", numbers(&svg));
        assert!(times.iter().all(|t| (4.9..=5.1).contains(t)), "{times:?}");
    }
}
