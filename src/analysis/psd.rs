//! `afc psd`: the power spectral density of a recorded signal by Welch's method, with the polygon
//! frequency and the chain's natural frequencies marked (thesis §7.4.1, Figs. 7.11-7.17, Table 7.2).
//!
//! Method. The signal (its SI column of `signals.csv`) is cut to a time window (default: the last
//! half of the run), checked for uniform sampling (`fs = 1/dt`), and its mean over the window is
//! removed. The window is split into segments of `L` samples overlapping by 50 %; each segment is
//! multiplied by a periodic Hann window `w`, transformed (rustfft), and
//!
//! ```text
//! P[k] = c_k |X[k]|^2 / (fs * sum w^2),   c_k = 2 for 0 < k < L/2, 1 for k = 0 and k = L/2,
//! ```
//!
//! averaged over the segments: the one-sided density in `unit^2/Hz`, `f_k = k fs/L`,
//! `k = 0..=L/2`. With this scaling `sum_k P[k] df` (`df = fs/L`) is, by Parseval, the mean over the
//! segments of `sum (w x)^2 / sum w^2`: the window-weighted mean square, which for a stationary
//! signal is its variance. The summary reports both and their ratio.
//!
//! Peaks are the local maxima of `P` above the zero-frequency bin and up to `--max-freq`, the largest
//! first, each with a refined frequency from a parabola through the logarithms of the three bins
//! around it.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use plotters::prelude::*;
use rustfft::num_complex::Complex;
use rustfft::FftPlanner;

use super::modes::{THESIS_POLYGON_HZ, THESIS_TABLE_7_2_HZ};
pub use super::results::{read_signal, Series};
use super::AnalysisError;
use crate::output::plot::{draw_legend, err};
use crate::output::write_atomically;

/// The number of peaks reported.
pub const PEAK_COUNT: usize = 10;
/// The default upper frequency of the plot and of the peak search, Hz.
pub const DEFAULT_MAX_FREQ_HZ: f64 = 40.0;

/// What to analyse.
#[derive(Clone, Debug)]
pub struct PsdOptions {
    /// The result folder holding `signals.csv`.
    pub result_dir: PathBuf,
    /// The signal name (`w_m`), or a full column name (`w_m [pu]`).
    pub signal: String,
    /// The time window; `None`: the last half of the run.
    pub from: Option<f64>,
    pub to: Option<f64>,
    /// The segment length in seconds; `None`: a quarter of the window (seven half-overlapping segments).
    pub segment: Option<f64>,
    /// Mark the model's chain natural frequencies (eigen-analysis of `chain`, as `afc modes`).
    pub mark_modes: bool,
    /// The polygon frequency marker, Hz.
    pub polygon_hz: f64,
    /// The upper frequency of the plot and the peak search, Hz.
    pub max_freq: f64,
    /// The output folder; `None`: `<result_dir>/psd_<signal>`.
    pub out: Option<PathBuf>,
}

impl PsdOptions {
    pub fn new(result_dir: impl Into<PathBuf>, signal: &str) -> PsdOptions {
        PsdOptions {
            result_dir: result_dir.into(),
            signal: signal.to_string(),
            from: None,
            to: None,
            segment: None,
            mark_modes: false,
            polygon_hz: THESIS_POLYGON_HZ,
            max_freq: DEFAULT_MAX_FREQ_HZ,
            out: None,
        }
    }
}

/// A one-sided power spectral density.
#[derive(Clone, Debug)]
pub struct Spectrum {
    /// `k fs/L`, Hz, `k = 0..=L/2`.
    pub freqs: Vec<f64>,
    /// unit^2/Hz.
    pub psd: Vec<f64>,
    /// Segment length in samples, number of segments, hop in samples.
    pub segment_len: usize,
    pub segments: usize,
    pub hop: usize,
    /// Samples after the last segment that no segment covers.
    pub unused: usize,
    /// `fs/L`, Hz.
    pub resolution: f64,
}

impl Spectrum {
    /// `sum_k P[k] df`: by Parseval the window-weighted mean square of the signal.
    pub fn integral(&self) -> f64 {
        self.psd.iter().sum::<f64>() * self.resolution
    }
}

/// The periodic Hann window of `n` samples.
pub fn hann(n: usize) -> Vec<f64> {
    (0..n).map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / n as f64).cos()).collect()
}

/// Welch's estimate of the one-sided PSD of `x` sampled at `fs`: segments of `segment_len` samples,
/// 50 % overlap, Hann window, density scaling. `x` is used as given (remove the mean first).
pub fn welch(x: &[f64], fs: f64, segment_len: usize) -> Result<Spectrum, AnalysisError> {
    if segment_len < 8 {
        return Err(AnalysisError::Invalid(format!(
            "the segment has {segment_len} samples; it needs at least 8"
        )));
    }
    if segment_len > x.len() {
        return Err(AnalysisError::Invalid(format!(
            "the segment ({segment_len} samples) is longer than the signal ({} samples)",
            x.len()
        )));
    }
    let hop = segment_len / 2;
    let segments = (x.len() - segment_len) / hop + 1;
    let unused = x.len() - ((segments - 1) * hop + segment_len);
    let w = hann(segment_len);
    let s2: f64 = w.iter().map(|v| v * v).sum();
    let fft = FftPlanner::<f64>::new().plan_fft_forward(segment_len);
    let half = segment_len / 2;
    let mut acc = vec![0.0; half + 1];
    let mut buf = vec![Complex::new(0.0, 0.0); segment_len];
    for s in 0..segments {
        let seg = &x[s * hop..s * hop + segment_len];
        for ((b, v), wi) in buf.iter_mut().zip(seg).zip(&w) {
            *b = Complex::new(v * wi, 0.0);
        }
        fft.process(&mut buf);
        for (k, a) in acc.iter_mut().enumerate() {
            *a += buf[k].norm_sqr();
        }
    }
    let scale = 1.0 / (fs * s2 * segments as f64);
    let psd: Vec<f64> = acc
        .iter()
        .enumerate()
        .map(|(k, a)| {
            let one_sided = if k == 0 || (segment_len.is_multiple_of(2) && k == half) { 1.0 } else { 2.0 };
            one_sided * a * scale
        })
        .collect();
    let resolution = fs / segment_len as f64;
    let freqs = (0..=half).map(|k| k as f64 * resolution).collect();
    Ok(Spectrum { freqs, psd, segment_len, segments, hop, unused, resolution })
}

/// A local maximum of the PSD.
#[derive(Clone, Debug, PartialEq)]
pub struct Peak {
    pub bin: usize,
    /// The bin's frequency, Hz.
    pub freq: f64,
    /// Refined by a parabola through the log PSD of the three bins around the peak, Hz.
    pub freq_refined: f64,
    pub psd: f64,
}

/// The local maxima of `spec` in `(0, max_freq]`, largest first, at most `count`.
pub fn peaks(spec: &Spectrum, max_freq: f64, count: usize) -> Vec<Peak> {
    let p = &spec.psd;
    let mut out: Vec<Peak> = Vec::new();
    for k in 1..p.len() {
        if spec.freqs[k] > max_freq {
            break;
        }
        let left = p[k - 1];
        let right = p.get(k + 1).copied().unwrap_or(f64::NEG_INFINITY);
        if p[k] > left && p[k] >= right && p[k] > 0.0 {
            let mut refined = spec.freqs[k];
            if k + 1 < p.len() && left > 0.0 && right > 0.0 {
                let (a, b, c) = (left.ln(), p[k].ln(), right.ln());
                let den = a - 2.0 * b + c;
                if den < 0.0 {
                    let d = (0.5 * (a - c) / den).clamp(-0.5, 0.5);
                    refined += d * spec.resolution;
                }
            }
            out.push(Peak { bin: k, freq: spec.freqs[k], freq_refined: refined, psd: p[k] });
        }
    }
    out.sort_by(|a, b| b.psd.total_cmp(&a.psd));
    out.truncate(count);
    out
}

/// The analysed window of the signal.
#[derive(Clone, Debug)]
pub struct Window {
    pub from: f64,
    pub to: f64,
    /// Data rows (1-based, as in signals.csv after the header) of the first and last samples.
    pub first_row: usize,
    pub last_row: usize,
    pub samples: usize,
    pub dt: f64,
    /// True when the default window (last half of the run) was used.
    pub default: bool,
    /// True when a shorter final interval of the file (the run's end time off the recording grid) was dropped.
    pub dropped_short_end: bool,
}

/// Selects the window of `series` and checks that it is sampled uniformly.
pub fn select_window(series: &Series, from: Option<f64>, to: Option<f64>) -> Result<Window, AnalysisError> {
    let t = &series.times;
    if t.len() < 2 {
        return Err(AnalysisError::Invalid(format!(
            "signals.csv has {} rows; a spectrum needs many more",
            t.len()
        )));
    }
    for r in 1..t.len() {
        if t[r].partial_cmp(&t[r - 1]) != Some(std::cmp::Ordering::Greater) {
            return Err(AnalysisError::Invalid(format!(
                "signals.csv row {} (t = {} s): the times do not increase (row {} has t = {} s)",
                r + 1,
                t[r],
                r,
                t[r - 1]
            )));
        }
    }
    // The integrator records t_end even when it is off the grid: a shorter last interval.
    let mut n = t.len();
    let mut dropped_short_end = false;
    if n >= 3 {
        let last = t[n - 1] - t[n - 2];
        let before = t[n - 2] - t[n - 3];
        if last < before * (1.0 - 1e-6) {
            n -= 1;
            dropped_short_end = true;
        }
    }
    let (t_first, t_last) = (t[0], t[n - 1]);
    let default = from.is_none() && to.is_none();
    let from_v = from.unwrap_or(if default { t_first + 0.5 * (t_last - t_first) } else { t_first });
    let to_v = to.unwrap_or(t_last);
    if !(from_v.is_finite() && to_v.is_finite()) || from_v >= to_v {
        return Err(AnalysisError::Invalid(format!(
            "the window --from {from_v} --to {to_v} is empty: --from must be before --to"
        )));
    }
    if to_v < t_first || from_v > t_last {
        return Err(AnalysisError::Invalid(format!(
            "the window {from_v} s to {to_v} s is outside the run ({t_first} s to {t_last} s)"
        )));
    }
    let lo = t[..n].iter().position(|&ti| ti >= from_v - 1e-9 * (t_last - t_first).abs()).unwrap_or(n);
    let hi = t[..n].iter().rposition(|&ti| ti <= to_v + 1e-9 * (t_last - t_first).abs()).unwrap_or(0);
    if hi <= lo || hi - lo + 1 < 16 {
        return Err(AnalysisError::Invalid(format!(
            "the window {from_v} s to {to_v} s holds {} samples; a spectrum needs at least 16",
            (hi + 1).saturating_sub(lo)
        )));
    }
    // The reference interval is the median step, so that one bad row is the one named.
    let mut steps: Vec<f64> = (lo + 1..=hi).map(|r| t[r] - t[r - 1]).collect();
    steps.sort_by(f64::total_cmp);
    let median = steps[steps.len() / 2];
    for r in lo + 1..=hi {
        let step = t[r] - t[r - 1];
        if (step - median).abs() > 1e-6 * median {
            return Err(AnalysisError::Invalid(format!(
                "the sampling is not uniform: signals.csv row {} (line {}, t = {} s) follows row {} (t = {} s) after {:e} s, but the sampling interval is {:e} s (the median); a PSD needs uniform samples (record with a fixed interval)",
                r + 1,
                r + 2,
                t[r],
                r,
                t[r - 1],
                step,
                median
            )));
        }
    }
    let dt = (t[hi] - t[lo]) / (hi - lo) as f64;
    // `r` indexes the times and the values alike, and names the row in the message.
    #[allow(clippy::needless_range_loop)]
    for r in lo..=hi {
        if !series.values[r].is_finite() {
            return Err(AnalysisError::Invalid(format!(
                "signals.csv row {} (t = {} s): `{}` is {}",
                r + 1,
                t[r],
                series.column,
                series.values[r]
            )));
        }
    }
    Ok(Window {
        from: t[lo],
        to: t[hi],
        first_row: lo + 1,
        last_row: hi + 1,
        samples: hi - lo + 1,
        dt,
        default,
        dropped_short_end,
    })
}

/// Marker frequencies for the plot and the summary.
#[derive(Clone, Debug)]
pub struct Markers {
    pub polygon_hz: f64,
    pub thesis_hz: Vec<f64>,
    /// The model's distinct chain natural frequencies up to the plot's upper frequency (`--mark-modes`).
    pub model_hz: Option<Vec<f64>>,
    /// What the model frequencies came from.
    pub model_note: Option<String>,
}

/// The result of the analysis.
#[derive(Clone, Debug)]
pub struct Psd {
    pub result_dir: PathBuf,
    pub signal: String,
    pub column: String,
    pub unit: String,
    pub window: Window,
    pub mean: f64,
    pub variance: f64,
    pub spectrum: Spectrum,
    pub peaks: Vec<Peak>,
    pub markers: Markers,
    pub max_freq: f64,
}

impl Psd {
    pub fn fs(&self) -> f64 {
        1.0 / self.window.dt
    }

    pub fn psd_unit(&self) -> String {
        if self.unit.is_empty() {
            "1/Hz".to_string()
        } else {
            format!("({})^2/Hz", self.unit)
        }
    }

    /// `integral of PSD / variance`.
    pub fn parseval_ratio(&self) -> f64 {
        self.spectrum.integral() / self.variance
    }

    pub fn csv(&self) -> String {
        let mut s = format!("f [Hz],PSD [{}]\n", self.psd_unit());
        for (f, p) in self.spectrum.freqs.iter().zip(&self.spectrum.psd) {
            s.push_str(&format!(
                "{},{}\n",
                crate::output::format::format_number(*f),
                crate::output::format::format_number(*p)
            ));
        }
        s
    }

    pub fn summary(&self) -> serde_json::Value {
        let sp = &self.spectrum;
        serde_json::json!({
            "result_dir": self.result_dir.display().to_string(),
            "signal": self.signal,
            "column": self.column,
            "unit": self.unit,
            "psd_unit": self.psd_unit(),
            "window": {
                "from_s": self.window.from,
                "to_s": self.window.to,
                "duration_s": self.window.to - self.window.from,
                "rows": [self.window.first_row, self.window.last_row],
                "samples": self.window.samples,
                "default_last_half": self.window.default,
                "dropped_short_final_interval": self.window.dropped_short_end,
            },
            "sampling": { "dt_s": self.window.dt, "fs_Hz": self.fs(), "nyquist_Hz": 0.5 * self.fs() },
            "method": "Welch: mean removed over the window, periodic Hann window, 50 % overlap, one-sided density (unit^2/Hz)",
            "segment": {
                "seconds": sp.segment_len as f64 * self.window.dt,
                "samples": sp.segment_len,
                "count": sp.segments,
                "hop_samples": sp.hop,
                "unused_samples": sp.unused,
            },
            "resolution_Hz": sp.resolution,
            "mean": self.mean,
            "variance": self.variance,
            "psd_integral": sp.integral(),
            "parseval_ratio": self.parseval_ratio(),
            "max_freq_Hz": self.max_freq,
            "peaks": self.peaks.iter().map(|p| serde_json::json!({
                "f_Hz": p.freq, "f_refined_Hz": p.freq_refined, "psd": p.psd, "bin": p.bin
            })).collect::<Vec<_>>(),
            "markers": {
                "polygon_Hz": self.markers.polygon_hz,
                "thesis_table_7_2_Hz": self.markers.thesis_hz,
                "model_chain_modes_Hz": self.markers.model_hz,
                "model_chain_modes_source": self.markers.model_note,
            }
        })
    }

    /// The printed report.
    pub fn report(&self) -> String {
        let sp = &self.spectrum;
        let mut r = format!(
            "{}: `{}` from {} s to {} s ({} samples at {} Hz{}), mean {:.6e} {}, variance {:.6e} {}^2\n",
            self.result_dir.display(),
            self.column,
            self.window.from,
            self.window.to,
            self.window.samples,
            crate::output::plot::format_tick(self.fs()),
            if self.window.default { "; the last half of the run" } else { "" },
            self.mean,
            self.unit,
            self.variance,
            self.unit
        );
        r.push_str(&format!(
            "  Welch: {} Hann segment{} of {} s ({} samples), 50 % overlap, resolution {:.4} Hz; integral of PSD / variance = {:.4}\n",
            sp.segments,
            if sp.segments == 1 { "" } else { "s" },
            crate::output::plot::format_tick(sp.segment_len as f64 * self.window.dt),
            sp.segment_len,
            sp.resolution,
            self.parseval_ratio()
        ));
        r.push_str(&format!(
            "  largest peaks up to {} Hz:\n   f [Hz]     refined [Hz]   PSD [{}]\n",
            self.max_freq,
            self.psd_unit()
        ));
        if self.peaks.is_empty() {
            r.push_str("   (none: the PSD has no local maximum in this range)\n");
        }
        for p in &self.peaks {
            r.push_str(&format!("   {:<10.4} {:<14.4} {:.4e}\n", p.freq, p.freq_refined, p.psd));
        }
        r.push_str(&format!(
            "  markers: polygon {} Hz; Table 7.2 {:?} Hz",
            self.markers.polygon_hz, self.markers.thesis_hz
        ));
        if let Some(m) = &self.markers.model_hz {
            let list: Vec<String> = m.iter().map(|f| format!("{f:.3}")).collect();
            r.push_str(&format!("; model chain modes [{}] Hz", list.join(", ")));
        }
        r.push('\n');
        r
    }
}

/// Reads `signals.csv` of the result folder, windows, checks and analyses; no files are written.
pub fn analyse(opts: &PsdOptions) -> Result<Psd, AnalysisError> {
    check_options(opts)?;
    let csv_path = opts.result_dir.join("signals.csv");
    if !csv_path.is_file() {
        return Err(AnalysisError::Invalid(format!(
            "`{}` does not exist: RESULT_DIR must be an afc result folder (from `afc run` or `afc simulate`)",
            csv_path.display()
        )));
    }
    let series = read_signal(&csv_path, &opts.signal)?;
    analyse_series(opts, series)
}

/// Checks the frequencies of the options (the messages name the command-line flags, which the
/// scenario's `[[psd]]` keys mirror).
pub fn check_options(opts: &PsdOptions) -> Result<(), AnalysisError> {
    if !(opts.max_freq > 0.0 && opts.max_freq.is_finite()) {
        return Err(AnalysisError::Invalid(format!(
            "--max-freq {}: must be a positive frequency in Hz",
            opts.max_freq
        )));
    }
    if !(opts.polygon_hz > 0.0 && opts.polygon_hz.is_finite()) {
        return Err(AnalysisError::Invalid(format!(
            "--polygon {}: must be a positive frequency in Hz",
            opts.polygon_hz
        )));
    }
    Ok(())
}

/// Windows, checks and analyses a series already in memory (a run's recording); no files are written.
pub fn analyse_series(opts: &PsdOptions, series: Series) -> Result<Psd, AnalysisError> {
    check_options(opts)?;
    let window = select_window(&series, opts.from, opts.to)?;
    let x = &series.values[window.first_row - 1..window.last_row];
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let x: Vec<f64> = x.iter().map(|v| v - mean).collect();
    let variance = x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64;
    let fs = 1.0 / window.dt;
    let duration = window.samples as f64 * window.dt;
    let segment_len = match opts.segment {
        Some(s) => {
            if !(s > 0.0 && s.is_finite()) {
                return Err(AnalysisError::Invalid(format!(
                    "--segment {s}: must be a positive duration in s"
                )));
            }
            let len = (s * fs).round() as usize;
            if len > window.samples {
                return Err(AnalysisError::Invalid(format!(
                    "--segment {s} s is longer than the window ({} s, {} samples); choose a shorter segment or a longer window",
                    crate::output::plot::format_tick(duration),
                    window.samples
                )));
            }
            len
        }
        None => (window.samples / 4).max(8.min(window.samples)),
    };
    let spectrum = welch(&x, fs, segment_len)?;
    if variance == 0.0 {
        return Err(AnalysisError::Invalid(format!(
            "`{}` is constant from {} s to {} s: it has no spectrum",
            series.column, window.from, window.to
        )));
    }
    let peaks = peaks(&spectrum, opts.max_freq, PEAK_COUNT);
    let (model_hz, model_note) = if opts.mark_modes {
        let modes = super::modes::analyse(&super::modes::ModesOptions::new("chain"))?;
        let f: Vec<f64> = modes.harmonics(modes.n).into_iter().filter(|f| *f <= opts.max_freq).collect();
        (
            Some(f),
            Some(format!(
                "eigen-analysis of `{}` (afc modes), default parameters, n = {}",
                modes.system, modes.n
            )),
        )
    } else {
        (None, None)
    };
    Ok(Psd {
        result_dir: opts.result_dir.clone(),
        signal: opts.signal.clone(),
        column: series.column,
        unit: series.unit,
        window,
        mean,
        variance,
        spectrum,
        peaks,
        markers: Markers {
            polygon_hz: opts.polygon_hz,
            thesis_hz: THESIS_TABLE_7_2_HZ.to_vec(),
            model_hz,
            model_note,
        },
        max_freq: opts.max_freq,
    })
}

/// The plot of a PSD on a log scale against frequency up to `psd.max_freq`, with vertical markers
/// at the polygon frequency, Table 7.2 and (if computed) the model's chain modes.
pub struct PsdPlot<'a> {
    pub psd: &'a Psd,
    pub size: (u32, u32),
}

impl crate::output::plot::Figure for PsdPlot<'_> {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    // One drawing: the axes, three sets of markers and the spectrum, in the order they overlap.
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<(), crate::output::OutputError> {
        let psd = self.psd;
        let sp = &psd.spectrum;
        let pts: Vec<(f64, f64)> = sp
            .freqs
            .iter()
            .zip(&sp.psd)
            .filter(|(f, _)| **f <= psd.max_freq)
            .map(|(f, p)| (*f, *p))
            .collect();
        let hi = pts.iter().map(|p| p.1).fold(0.0_f64, f64::max);
        let hi = if hi > 0.0 { hi * 3.0 } else { 1.0 };
        let floor = hi * 1e-14;
        let lo = pts.iter().map(|p| p.1).filter(|v| *v > floor).fold(hi, f64::min) / 3.0;
        let lo = lo.max(floor);
        {
            let title = format!(
                "PSD of {} ({} s to {} s, Welch, {} segments of {} s)",
                psd.column,
                crate::output::plot::format_tick(psd.window.from),
                crate::output::plot::format_tick(psd.window.to),
                sp.segments,
                crate::output::plot::format_tick(sp.segment_len as f64 * psd.window.dt)
            );
            let mut chart = ChartBuilder::on(root)
                .caption(title, ("sans-serif", 18))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(90)
                .build_cartesian_2d(0.0..psd.max_freq, (lo..hi).log_scale())
                .map_err(err)?;
            let fmt = |v: &f64| crate::output::plot::format_tick(*v);
            // Decades as 1e-4, not 9.999999999999999e-5 (the log axis' tick arithmetic) nor 1.000e-4.
            let log_fmt = |v: &f64| crate::output::plot::format_tick(*v);
            let y_desc = format!("PSD [{}]", psd.psd_unit());
            chart
                .configure_mesh()
                .x_desc("frequency [Hz]")
                .y_desc(y_desc.as_str())
                .x_label_formatter(&fmt)
                .y_label_formatter(&log_fmt)
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(err)?;
            let mut marker_set = |freqs: &[f64],
                                  label: &str,
                                  color: RGBColor,
                                  width: u32|
             -> Result<(), crate::output::OutputError> {
                let mut first = true;
                for &f in freqs.iter().filter(|f| **f <= psd.max_freq) {
                    let s = chart
                        .draw_series(LineSeries::new(vec![(f, lo), (f, hi)], color.stroke_width(width)))
                        .map_err(err)?;
                    if first {
                        s.label(label).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(width))
                        });
                        first = false;
                    }
                }
                Ok(())
            };
            marker_set(
                &psd.markers.thesis_hz,
                "chain natural frequencies, thesis Table 7.2",
                RGBColor(150, 150, 150),
                1,
            )?;
            if let Some(m) = &psd.markers.model_hz {
                marker_set(m, "chain natural frequencies, model (afc modes)", RGBColor(44, 160, 44), 1)?;
            }
            marker_set(
                &[psd.markers.polygon_hz],
                &format!("polygon frequency {} Hz", psd.markers.polygon_hz),
                RGBColor(214, 39, 40),
                2,
            )?;
            let color = RGBColor(31, 119, 180);
            chart
                .draw_series(LineSeries::new(pts.iter().map(|&(f, p)| (f, p.max(lo))), color.stroke_width(2)))
                .map_err(err)?
                .label(psd.column.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}

/// Runs `afc psd` and writes `<result_dir>/psd_<signal>/` (or `--out`): `psd.csv`, `summary.json`
/// and `plots/psd.svg`.
pub fn run(opts: &PsdOptions) -> Result<String, AnalysisError> {
    let psd = analyse(opts)?;
    let dest = opts.out.clone().unwrap_or_else(|| opts.result_dir.join(default_folder(&opts.signal)));
    let files = psd.files()?;
    write_atomically(&dest, |dir| files.write(dir))?;
    let mut report = psd.report();
    report.push_str(&format!("wrote {}\n", dest.display()));
    Ok(report)
}

/// The folder name of a signal's PSD inside a result folder: `psd_<signal>`.
pub fn default_folder(signal: &str) -> String {
    format!("psd_{}", crate::output::format::slug(signal))
}

/// The rendered files of one PSD: `psd.csv`, `summary.json` and `plots/psd.svg` with its PNG.
pub struct PsdFiles {
    pub csv: String,
    pub summary: String,
    pub plot: crate::output::plot::Rendered,
}

impl PsdFiles {
    /// Writes the three files under `dir` (a folder being written atomically).
    pub fn write(&self, dir: &Path) -> Result<(), crate::output::OutputError> {
        crate::output::write_file(dir, "psd.csv", &self.csv)?;
        crate::output::write_file(dir, "summary.json", &self.summary)?;
        self.plot.write(dir, "plots/psd")
    }
}

impl Psd {
    /// Renders the files of this PSD.
    pub fn files(&self) -> Result<PsdFiles, AnalysisError> {
        Ok(PsdFiles {
            csv: self.csv(),
            summary: serde_json::to_string_pretty(&self.summary())?,
            plot: crate::output::plot::render(&PsdPlot { psd: self, size: (1000, 560) })?,
        })
    }
}
