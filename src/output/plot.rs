//! SVG plots of recorded signals, with plotters' SVG backend.
//!
//! A [`Panel`] is one set of axes: a title, a shared unit label and one line per signal. Each panel
//! becomes its own SVG, and [`overview_svg`] stacks all panels of a run vertically on one shared time
//! axis, the way the thesis lays out its figures. Text is written as SVG text elements, so no font
//! library is needed; the layout uses plotters' estimate of text widths.
//!
//! Long recordings are thinned before drawing: the samples are cut into [`MAX_BUCKETS`] buckets and
//! each bucket keeps its first, smallest and largest samples, so peaks survive and files stay small.

use plotters::prelude::*;

use super::OutputError;

/// The number of buckets a long line is thinned to.
pub const MAX_BUCKETS: usize = 1500;

/// One line of a panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// One set of axes.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    pub title: String,
    /// The y axis label, with its unit, like `T_e [N*m]`.
    pub y_label: String,
    pub lines: Vec<Line>,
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
fn ranges(panels: &[&Panel]) -> ((f64, f64), Vec<(f64, f64)>) {
    let mut t = (f64::INFINITY, f64::NEG_INFINITY);
    let mut ys = Vec::new();
    for p in panels {
        let mut y = (f64::INFINITY, f64::NEG_INFINITY);
        for l in &p.lines {
            for &(tt, v) in &l.points {
                if tt.is_finite() {
                    t = (t.0.min(tt), t.1.max(tt));
                }
                if v.is_finite() {
                    y = (y.0.min(v), y.1.max(v));
                }
            }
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
fn draw_panel(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    panel: &Panel,
    t_range: (f64, f64),
    y_range: (f64, f64),
    x_desc: Option<&str>,
) -> Result<(), OutputError> {
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(if x_desc.is_some() { 40 } else { 25 })
        .y_label_area_size(80)
        .build_cartesian_2d(t_range.0..t_range.1, y_range.0..y_range.1)
        .map_err(err)?;
    let fmt = |v: &f64| format_tick(*v);
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(panel.y_label.as_str())
        .x_label_formatter(&fmt)
        .y_label_formatter(&fmt)
        .light_line_style(RGBColor(235, 235, 235));
    if let Some(x) = x_desc {
        mesh.x_desc(x);
    }
    mesh.draw().map_err(err)?;
    for (k, line) in panel.lines.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        let pts: Vec<(f64, f64)> = thin(&line.points, MAX_BUCKETS)
            .into_iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))
            .map_err(err)?
            .label(line.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    if panel.lines.len() > 1 {
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}

/// A tick label: plain decimals for ordinary magnitudes, scientific notation otherwise.
pub fn format_tick(v: f64) -> String {
    // A tick at zero can arrive as -5.6e-17 from the tick arithmetic: show it as zero.
    if v.abs() < 1e-15 {
        return "0".to_string();
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let s = format!("{v:.6}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{v:.3e}")
    }
}

/// The SVG of one panel whose x axis is not time: `x_label` names it, with its unit.
pub fn xy_panel_svg(panel: &Panel, size: (u32, u32), x_label: &str) -> Result<String, OutputError> {
    let (x, ys) = ranges(&[panel]);
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw_panel(&root, panel, x, ys[0], Some(x_label))?;
        root.present().map_err(err)?;
    }
    Ok(buf)
}

/// The SVG of a profile along a position axis: the panel's lines against position over
/// `[0, length]`, with a dashed vertical line and a label at each mark (race boundaries,
/// sprockets). `x_label` names the axis, with its unit.
pub fn profile_svg(
    panel: &Panel,
    size: (u32, u32),
    x_label: &str,
    length: f64,
    marks: &[(f64, String)],
) -> Result<String, OutputError> {
    let (_, ys) = ranges(&[panel]);
    let y_range = ys[0];
    let x_range = (0.0, if length > 0.0 && length.is_finite() { length } else { 1.0 });
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
            .map_err(err)?;
        let fmt = |v: &f64| format_tick(*v);
        chart
            .configure_mesh()
            .y_desc(panel.y_label.as_str())
            .x_desc(x_label)
            .x_label_formatter(&fmt)
            .y_label_formatter(&fmt)
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        let grey = RGBColor(110, 110, 110);
        for (m, label) in marks {
            // A dashed line: short segments from the bottom to the top of the axes.
            let n = 40;
            let dy = (y_range.1 - y_range.0) / n as f64;
            for k in (0..n).step_by(2) {
                let a = y_range.0 + k as f64 * dy;
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(*m, a), (*m, a + dy)],
                        grey.stroke_width(1),
                    )))
                    .map_err(err)?;
            }
            let y = y_range.1 - 0.04 * (y_range.1 - y_range.0);
            chart
                .draw_series(std::iter::once(Text::new(
                    label.clone(),
                    (*m, y),
                    ("sans-serif", 13).into_font().color(&grey),
                )))
                .map_err(err)?;
        }
        for (k, line) in panel.lines.iter().enumerate() {
            let color = COLORS[k % COLORS.len()];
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
                let series = chart.draw_series(LineSeries::new(run, color.stroke_width(2))).map_err(err)?;
                if j == 0 {
                    series.label(line.label.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
                }
            }
        }
        if panel.lines.len() > 1 {
            draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        }
        root.present().map_err(err)?;
    }
    Ok(buf)
}

/// The SVG of one panel.
pub fn panel_svg(panel: &Panel, size: (u32, u32)) -> Result<String, OutputError> {
    let (t, ys) = ranges(&[panel]);
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw_panel(&root, panel, t, ys[0], Some("time [s]"))?;
        root.present().map_err(err)?;
    }
    Ok(buf)
}

/// The SVG of all panels stacked vertically on one time axis, under `title`.
pub fn overview_svg(
    title: &str,
    panels: &[Panel],
    width: u32,
    panel_height: u32,
) -> Result<String, OutputError> {
    let refs: Vec<&Panel> = panels.iter().collect();
    let (t, ys) = ranges(&refs);
    let n = panels.len().max(1);
    let title_height = 40;
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (width, title_height + panel_height * n as u32))
            .into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let body = root.titled(title, ("sans-serif", 22)).map_err(err)?;
        let areas = body.split_evenly((n, 1));
        for (k, (area, panel)) in areas.iter().zip(panels).enumerate() {
            draw_panel(area, panel, t, ys[k], (k + 1 == panels.len()).then_some("time [s]"))?;
        }
        root.present().map_err(err)?;
    }
    Ok(buf)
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
        };
        let svg = panel_svg(&p, (640, 360)).unwrap();
        assert!(svg.starts_with("<svg"));
        assert!(svg.contains("Motor torque") && svg.contains("time [s]") && svg.contains("T_e [N*m]"));
        let o = overview_svg("run", &[p.clone(), p], 800, 240).unwrap();
        assert!(o.contains("run") && o.matches("Motor torque").count() == 2);
    }

    #[test]
    fn flat_and_empty_lines_still_draw() {
        let p = Panel {
            title: "flat".into(),
            y_label: "x".into(),
            lines: vec![Line { label: "x".into(), points: vec![(0.0, 3.0), (1.0, 3.0)] }],
        };
        assert!(panel_svg(&p, (400, 300)).is_ok());
        let p = Panel {
            title: "empty".into(),
            y_label: "x".into(),
            lines: vec![Line { label: "x".into(), points: vec![] }],
        };
        assert!(panel_svg(&p, (400, 300)).is_ok());
    }

    #[test]
    fn tick_labels() {
        assert_eq!(format_tick(0.0), "0");
        assert_eq!(format_tick(2.5), "2.5");
        assert_eq!(format_tick(1500.0), "1500");
        assert_eq!(format_tick(77000.0), "77000");
        assert_eq!(format_tick(2.6e9), "2.600e9");
    }
}
