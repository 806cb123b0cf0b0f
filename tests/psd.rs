//! `afc psd`: Welch's PSD of a recorded signal. A synthetic signals.csv (two sines at the thesis'
//! first chain frequency 2.8 Hz and polygon frequency 5.4 Hz, plus deterministic noise): the peaks,
//! Parseval, the density level of a sine, the uniform-sampling check and the missing-signal message;
//! then the command end to end on a real run.

use std::f64::consts::PI;
use std::path::Path;

use afc::analysis::psd::{analyse, hann, welch, PsdOptions};

/// A deterministic generator: xorshift64*, uniform in (0, 1).
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Standard normal by Box-Muller.
    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    }
}

const FS: f64 = 200.0;
const T_END: f64 = 60.0;
const A1: f64 = 1.0; // at 2.8 Hz
const A2: f64 = 0.7; // at 5.4 Hz
const NOISE: f64 = 0.3;

/// Writes a signals.csv like a run's: `time_s`, `w_m [rad/s]`, `w_m [pu]`, `T_e [N*m]`.
/// `edit` may change the times (row index, time) before writing.
fn write_synthetic(dir: &Path, edit: impl Fn(usize, f64) -> f64) {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let n = (T_END * FS) as usize + 1;
    let mut s = String::from("time_s,w_m [rad/s],w_m [pu],T_e [N*m]\n");
    for i in 0..n {
        let t = i as f64 / FS;
        let w = 150.0
            + A1 * (2.0 * PI * 2.8 * t).sin()
            + A2 * (2.0 * PI * 5.4 * t + 0.3).sin()
            + NOISE * rng.normal();
        s.push_str(&format!("{},{},{},{}\n", edit(i, t), w, w / 157.0, 1000.0 + t));
    }
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("signals.csv"), s).unwrap();
    std::fs::write(dir.join("summary.json"), "{}").unwrap();
}

fn synthetic() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    write_synthetic(dir.path(), |_, t| t);
    dir
}

#[test]
fn the_two_largest_peaks_are_the_two_sines() {
    let dir = synthetic();
    // The default segment (a quarter of the last half: 7.5 s, 0.133 Hz) and a 10 s segment (0.1 Hz).
    for segment in [None, Some(10.0)] {
        let mut opts = PsdOptions::new(dir.path(), "w_m");
        opts.segment = segment;
        let p = analyse(&opts).unwrap();
        assert_eq!(p.column, "w_m [rad/s]", "the SI column");
        assert!(
            p.window.default && (p.window.from - 30.0).abs() < 1e-9 && (p.window.to - 60.0).abs() < 1e-9,
            "{:?}",
            p.window
        );
        let df = p.spectrum.resolution;
        if let Some(s) = segment {
            assert!((df - 1.0 / s).abs() < 1e-12);
            assert_eq!(p.spectrum.segments, 5, "30 s in 10 s segments with 50 % overlap");
        } else {
            assert_eq!(p.spectrum.segments, 7);
        }
        assert!(p.peaks.len() >= 2);
        let mut two: Vec<f64> = p.peaks[..2].iter().map(|k| k.freq).collect();
        two.sort_by(f64::total_cmp);
        assert!((two[0] - 2.8).abs() <= df * (1.0 + 1e-9), "first peak {} Hz, bin {df} Hz", two[0]);
        assert!((two[1] - 5.4).abs() <= df * (1.0 + 1e-9), "second peak {} Hz, bin {df} Hz", two[1]);
        // The larger sine is the larger peak, and both stand far above the noise floor.
        assert!((p.peaks[0].freq - 2.8).abs() <= df * (1.0 + 1e-9));
        assert!(p.peaks[1].psd > 20.0 * p.peaks[2].psd, "{:?}", &p.peaks[..3]);
        // The refined frequencies are closer still.
        assert!((p.peaks[0].freq_refined - 2.8).abs() < 0.25 * df, "{}", p.peaks[0].freq_refined);
    }
}

#[test]
fn parseval_the_integral_of_the_psd_is_the_variance() {
    let dir = synthetic();
    for segment in [None, Some(10.0), Some(2.0)] {
        let mut opts = PsdOptions::new(dir.path(), "w_m");
        opts.segment = segment;
        let p = analyse(&opts).unwrap();
        // Variance of the window: A1^2/2 + A2^2/2 + NOISE^2 = 0.835 in expectation.
        let expected = 0.5 * A1 * A1 + 0.5 * A2 * A2 + NOISE * NOISE;
        assert!((p.variance / expected - 1.0).abs() < 0.02, "variance {} vs {expected}", p.variance);
        let ratio = p.spectrum.integral() / p.variance;
        assert!((ratio - 1.0).abs() < 0.02, "segment {segment:?}: integral / variance = {ratio}");
        assert!((p.parseval_ratio() - ratio).abs() < 1e-15);
    }
    // Also the whole run with an explicit window, and the per-unit column (variance / 157^2).
    let mut opts = PsdOptions::new(dir.path(), "w_m [pu]");
    opts.from = Some(0.0);
    opts.to = Some(60.0);
    let p = analyse(&opts).unwrap();
    assert_eq!(p.column, "w_m [pu]");
    assert!((p.parseval_ratio() - 1.0).abs() < 0.02, "{}", p.parseval_ratio());
    assert!((p.variance * 157.0 * 157.0 / 0.835 - 1.0).abs() < 0.02);
}

#[test]
fn density_level_of_a_sine() {
    // A sine of amplitude A holds A^2/2 around its frequency: the Hann main lobe is +-2 bins.
    let fs = 100.0;
    let x: Vec<f64> = (0..10_000).map(|i| 2.0 * (2.0 * PI * 7.3 * i as f64 / fs).sin()).collect();
    let s = welch(&x, fs, 1000).unwrap();
    let k = (7.3 / s.resolution).round() as usize;
    let power: f64 = s.psd[k - 3..=k + 3].iter().sum::<f64>() * s.resolution;
    assert!((power / 2.0 - 1.0).abs() < 1e-3, "{power}");
    assert_eq!(s.freqs.len(), 501);
    assert!((s.freqs[500] - 50.0).abs() < 1e-12);
    assert_eq!(s.segments, 19);
    // The periodic Hann window: w[0] = 0, w[n/2] = 1, sum w^2 = 3n/8.
    let w = hann(16);
    assert!(w[0] == 0.0 && (w[8] - 1.0).abs() < 1e-15);
    assert!((w.iter().map(|v| v * v).sum::<f64>() - 6.0).abs() < 1e-12);
}

#[test]
fn non_uniform_sampling_names_the_row() {
    let dir = tempfile::tempdir().unwrap();
    // Data row 9001 (0-based sample 9000, t = 45 s) is late by a third of an interval.
    write_synthetic(dir.path(), |i, t| if i == 9000 { t + 0.3 / FS } else { t });
    let e = analyse(&PsdOptions::new(dir.path(), "w_m")).unwrap_err().to_string();
    assert!(e.contains("not uniform") && e.contains("row 9001"), "{e}");
    // A window before the bad row is fine.
    let mut opts = PsdOptions::new(dir.path(), "w_m");
    opts.from = Some(10.0);
    opts.to = Some(40.0);
    assert!(analyse(&opts).is_ok());
    // A missing row (a gap of two intervals) is named too.
    let dir = tempfile::tempdir().unwrap();
    write_synthetic(dir.path(), |i, t| if i >= 10_000 { t + 1.0 / FS } else { t });
    let e = analyse(&PsdOptions::new(dir.path(), "w_m")).unwrap_err().to_string();
    assert!(e.contains("row 10001"), "{e}");
}

#[test]
fn a_missing_signal_lists_the_available_ones() {
    let dir = synthetic();
    let e = analyse(&PsdOptions::new(dir.path(), "w_s")).unwrap_err().to_string();
    assert!(e.contains("no signal `w_s`") && e.contains("w_m") && e.contains("T_e"), "{e}");
    let e = analyse(&PsdOptions::new(dir.path().join("nope"), "w_m")).unwrap_err().to_string();
    assert!(e.contains("signals.csv"), "{e}");
    // A segment longer than the window is refused.
    let mut opts = PsdOptions::new(dir.path(), "w_m");
    opts.segment = Some(31.0);
    assert!(analyse(&opts).unwrap_err().to_string().contains("longer than the window"));
}

#[test]
fn the_command_on_a_real_run() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_afc"))
        .args(["run", "fc_bench_small_step", "--method", "adaptive", "--out"])
        .arg(&run)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_afc"))
        .arg("psd")
        .arg(&run)
        .args(["--signal", "w_m"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    let out = run.join("psd_w_m");
    for f in ["psd.csv", "summary.json", "plots/psd.svg"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["column"], "w_m [rad/s]");
    assert_eq!(s["window"]["from_s"], 12.5);
    assert_eq!(s["window"]["to_s"], 25.0);
    assert!((s["parseval_ratio"].as_f64().unwrap() - 1.0).abs() < 0.05, "{}", s["parseval_ratio"]);
    assert_eq!(s["markers"]["polygon_Hz"], 5.4);
    assert_eq!(s["markers"]["thesis_table_7_2_Hz"].as_array().unwrap().len(), 10);
    let csv = std::fs::read_to_string(out.join("psd.csv")).unwrap();
    assert!(csv.starts_with("f [Hz],PSD [(rad/s)^2/Hz]\n"), "{}", &csv[..40]);
    let svg = std::fs::read_to_string(out.join("plots/psd.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("polygon frequency 5.4 Hz") && svg.contains("Table 7.2"));

    // --mark-modes: the model's chain frequencies from the eigen-analysis (afc modes), up to 40 Hz.
    let out2 = dir.path().join("psd_modes");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_afc"))
        .arg("psd")
        .arg(&run)
        .args([
            "--signal",
            "w_m",
            "--from",
            "20.5",
            "--segment",
            "1",
            "--mark-modes",
            "--polygon",
            "5.0",
            "--out",
        ])
        .arg(&out2)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out2.join("summary.json")).unwrap()).unwrap();
    let m: Vec<f64> = s["markers"]["model_chain_modes_Hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(m.len(), 10, "{m:?}");
    assert!((m[0] - 3.9528).abs() < 1e-3, "{m:?}");
    assert_eq!(s["markers"]["polygon_Hz"], 5.0);
    assert!((s["resolution_Hz"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    assert!(std::fs::read_to_string(out2.join("plots/psd.svg")).unwrap().contains("model (afc modes)"));
    // A result folder without signals.csv is refused with exit code 1.
    let o =
        std::process::Command::new(env!("CARGO_BIN_EXE_afc")).arg("psd").arg(dir.path()).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn a_scenario_psd_table_writes_the_spectrum_with_the_results() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    // `[[psd]]` in a scenario analyses the recording in memory; the result must equal `afc psd` on
    // the signals.csv the same run wrote (the CSV holds every digit), and bad keys are refused
    // before the run with the key named.
    let dir = tempfile::tempdir().unwrap();
    let base =
        std::fs::read_to_string(afc::scenario::builtin_dir().join("fc_bench_small_step.toml")).unwrap();
    let scenario = dir.path().join("with_psd.toml");
    let text = format!("{base}\n[[psd]]\nsignal = \"w_m\"\nfrom = 20.5\nsegment = 1.0\npolygon = 5.0\n");
    std::fs::write(&scenario, text).unwrap();
    let run = dir.path().join("run");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_afc"))
        .arg("run")
        .arg(&scenario)
        .args(["--method", "adaptive", "--out"])
        .arg(&run)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    for f in ["psd.csv", "summary.json", "plots/psd.svg"] {
        assert!(run.join("psd_w_m").join(f).is_file(), "psd_w_m/{f} missing");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["psd"]["w_m"]["folder"], "psd_w_m");
    assert_eq!(summary["psd"]["w_m"]["markers"]["polygon_Hz"], 5.0);
    assert_eq!(summary["psd"]["w_m"]["window"]["from_s"], 20.5);
    let again = dir.path().join("again");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_afc"))
        .arg("psd")
        .arg(&run)
        .args(["--signal", "w_m", "--from", "20.5", "--segment", "1", "--polygon", "5", "--out"])
        .arg(&again)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(run.join("psd_w_m/psd.csv")).unwrap(),
        std::fs::read_to_string(again.join("psd.csv")).unwrap(),
        "the scenario's PSD differs from afc psd on the written signals"
    );

    // A shorter trial run (--t-end before the window) leaves the spectrum out instead of failing.
    let short = dir.path().join("short");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_afc"))
        .arg("run")
        .arg(&scenario)
        .args(["--method", "adaptive", "--t-end", "10", "--out"])
        .arg(&short)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is left out: its window ends after --t-end 10"));
    assert!(short.join("summary.json").is_file() && !short.join("psd_w_m").exists());

    for (table, expect) in [
        ("signal = \"nope\"", "[[psd]] #1 \"nope\": signal = \"nope\": not a recorded signal"),
        ("signal = \"w_m\"\nfrom = 99.0", "from = 99: must be a time in s from 0 to t_end"),
        ("signal = \"w_m\"\nfrom = 10.0\nto = 5.0", "the window must end after it starts"),
        ("signal = \"w_m\"\nsegment = -1.0", "segment = -1: must be a positive number"),
        ("signal = \"w_m\"\nbins = 3", "unknown field `bins`"),
    ] {
        std::fs::write(&scenario, format!("{base}\n[[psd]]\n{table}\n")).unwrap();
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_afc"))
            .arg("run")
            .arg(&scenario)
            .args(["--out"])
            .arg(dir.path().join("bad"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{table}: {err}");
        assert!(err.contains(expect), "{table}: expected `{expect}` in:\n{err}");
        assert!(!dir.path().join("bad").exists(), "{table}: a result folder was written");
    }
}
