//! What the commands print when they finish.

use std::process::ExitCode;

use crate::analysis::metrics;
use crate::output::csv::split_csv;
use crate::output::format::{aligned, format_sig, shorten, SignalText, SIG_DIGITS};
use crate::run::Report;
use crate::solve::VERLET_SAFETY;
use crate::sweep::SweepReport;

/// The table of a run's metrics, in the scenario's order: name, value at four significant digits
/// with its unit (SI prefixes: `586.9 kW`) and what it is; empty without metrics.
pub fn metrics_table(report: &Report) -> String {
    if report.metrics.is_empty() {
        return String::new();
    }
    let rows: Vec<(String, String, String, String)> = report
        .metrics
        .iter()
        .map(|(spec, v)| {
            let (value, unit) = metrics::display(spec, v);
            (spec.name.clone(), value, unit, spec.description.clone())
        })
        .collect();
    let w0 = rows.iter().map(|r| r.0.len()).max().unwrap_or(0);
    let w1 = rows.iter().map(|r| r.1.len()).max().unwrap_or(0);
    let w2 = rows.iter().map(|r| r.2.len()).max().unwrap_or(0);
    let mut out = String::from("metrics:\n");
    for (name, value, unit, what) in rows {
        out.push_str(&format!("  {name:<w0$}  {value:>w1$} {unit:<w2$}  {what}\n"));
    }
    out
}

/// A few lines for the terminal at the end of a run: the metrics first, then the result folder,
/// the integrator's statistics, every signal's final value and extremes, and the events.
pub fn describe_run(report: &Report) -> String {
    let s = &report.summary;
    let mut out = metrics_table(report);
    out.push_str(&format!(
        "wrote {} (the page for a report: {})\n  {} samples to t = {} s in {} s wall time: {} steps ({} rejected), {} rhs evaluations, {} events\n",
        report.out_dir.display(),
        report.out_dir.join("report.html").display(),
        report.samples,
        s["t_end"],
        format_sig(report.wall_time, SIG_DIGITS),
        report.outcome.stats.steps,
        report.outcome.stats.rejected,
        report.outcome.stats.rhs_evals,
        report.outcome.stats.events
    ));
    // Verlet's step, when its stability bound made it smaller than the one asked for.
    if let (Some(h), Some(step), Some("verlet")) =
        (report.outcome.fixed_step, s["integrator"]["step"].as_f64(), s["integrator"]["method"].as_str())
    {
        if h < step {
            let bound = report.outcome.stability_bound.unwrap_or(f64::NAN);
            out.push_str(&format!(
                "  verlet step {h:.3e} s, not the {step:e} s asked for: {} of the stability bound {bound:.3e} s (from the Jacobian at the start)\n",
                VERLET_SAFETY
            ));
        }
    }
    if let Some(sig) = s["signals"].as_object() {
        // Every signal, up to a screenful: a jam's `T_max_pu` must not hide behind the others.
        let shown = 40;
        for (name, v) in sig.iter().take(shown) {
            let t = SignalText::of(v);
            out.push_str(&format!(
                "  {name:<16} final {} {}  (min {}, max {} at t = {} s)\n",
                t.last, t.unit, t.min, t.max, t.t_max
            ));
            if let Some(bad) = v["non_finite"].as_u64().filter(|&b| b > 0) {
                out.push_str(&format!(
                    "  {:<16} warning: {bad} samples are not finite (left out of min and max)\n",
                    ""
                ));
            }
        }
        if sig.len() > shown {
            out.push_str(&format!("  ... and {} more signals in summary.json\n", sig.len() - shown));
        }
    }
    // Events are what an engineer looks for first (a trip, the slip leaving its range): list them.
    let events = &report.outcome.events;
    let shown = 10;
    // Event times to the millisecond, finer than four digits: the CST's trip 8 ms after its step
    // at 20 s would read 20.01 s.
    for e in events.iter().take(shown) {
        out.push_str(&format!("  event at t = {:.3} s: {}\n", e.time, e.description));
    }
    if events.len() > shown {
        out.push_str(&format!("  ... and {} more events in summary.json\n", events.len() - shown));
    }
    out
}

/// The sweep table for the terminal: `sweep.csv` (which keeps every digit) aligned in columns,
/// its numbers at four significant digits; the run numbers and whole counts as written.
pub fn sweep_table(csv: &str) -> String {
    let rows: Vec<Vec<String>> = csv
        .lines()
        .enumerate()
        .map(|(r, line)| {
            split_csv(line)
                .into_iter()
                .enumerate()
                .map(|(c, cell)| match cell.parse::<f64>() {
                    Ok(v)
                        if r > 0
                            && c > 0
                            && !(v.fract() == 0.0 && !cell.contains('.') && !cell.contains('e')) =>
                    {
                        format_sig(v, SIG_DIGITS)
                    }
                    _ => cell,
                })
                .collect()
        })
        .collect();
    aligned(&rows, &[])
}

/// What the command prints: the work done, then the table at four significant digits
/// (`sweep.csv` has every digit).
pub fn describe_sweep(r: &SweepReport) -> String {
    let shard = match r.shard {
        Some((s, total)) => format!(" (shard {}/{} of {total} runs)", s.index, s.count),
        None => String::new(),
    };
    format!(
        "wrote {}{shard}\n  {} runs on {} worker{}{} in {} s wall time (the runs' own wall times add up to {} s: {}x)\n{}",
        r.out_dir.display(),
        r.runs,
        r.jobs,
        if r.jobs == 1 { "" } else { "s" },
        match r.jobs_capped_from {
            Some(asked) => format!(
                " (capped from {asked}: at most the number of runs and {} per core)",
                crate::sweep::MAX_JOBS_PER_CORE
            ),
            None => String::new(),
        },
        format_sig(r.wall_time, SIG_DIGITS),
        format_sig(r.run_wall_sum, SIG_DIGITS),
        format_sig(if r.wall_time > 0.0 { r.run_wall_sum / r.wall_time } else { 0.0 }, 3),
        sweep_table(&r.csv)
    )
}

/// What `afc timestep` prints: the folder, the reference, the table at four significant digits
/// (`timestep.csv` has every digit and the absolute errors) and the observed orders.
pub fn describe_timestep(r: &crate::sweep::timestep::Report) -> String {
    let fmt = |v: Option<f64>| v.map(|v| format_sig(v, SIG_DIGITS)).unwrap_or_else(|| "-".into());
    let mut head: Vec<String> = [
        "method",
        "step/rtol",
        "step taken",
        "status",
        "wall [s]",
        "rhs evals",
        "steps",
        "signal error",
        "worst signal",
        "order",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    head.extend(r.metrics.iter().map(|(m, _)| format!("{m} rel err")));
    let mut rows = vec![head];
    for row in &r.rows {
        let mut f = vec![
            format!("{}{}", row.setting.method.name(), if row.is_reference { " (ref)" } else { "" }),
            format_sig(row.setting.value, SIG_DIGITS),
            fmt(row.step_taken),
            row.status.name().to_string(),
            fmt(row.wall_time),
            row.rhs_evals.map(|v| v.to_string()).unwrap_or_else(|| "-".into()),
            row.steps.map(|v| v.to_string()).unwrap_or_else(|| "-".into()),
            fmt(row.signal_error),
            row.worst_signal.clone().unwrap_or_else(|| "-".into()),
            fmt(row.order),
        ];
        f.extend(row.metrics.iter().map(|e| fmt(e.rel_error)));
        rows.push(f);
    }
    let mut out = format!(
        "wrote {}\n  {}, t_end = {} s: {} runs on {} worker{} in {} s wall time; errors against {}\n",
        r.out_dir.display(),
        r.scenario,
        format_sig(r.t_end, SIG_DIGITS),
        r.rows.len(),
        r.jobs,
        if r.jobs == 1 { "" } else { "s" },
        format_sig(r.wall_time, SIG_DIGITS),
        r.reference.label()
    );
    // The method and the worst signal (columns 0 and 8) are names, left-aligned.
    out.push_str(&aligned(&rows, &[0, 8]));
    for row in r.rows.iter().filter(|row| row.status != crate::sweep::timestep::Status::Ok) {
        out.push_str(&format!(
            "  {} {}: {}\n",
            row.setting.label(),
            row.status.name(),
            crate::output::format::shorten(row.status.message(), 200)
        ));
    }
    for (m, o) in &r.orders {
        out.push_str(&format!(
            "  observed order of {}: {}\n",
            m.name(),
            o.map(|o| format_sig(o, 3)).unwrap_or_else(|| "none (fewer than two runs with an error)".into())
        ));
    }
    out
}

/// What `afc sweep --merge` prints: the folder, the shards joined and the table.
pub fn describe_merge(r: &crate::sweep::MergeReport) -> String {
    format!(
        "wrote {}\n  {} runs from {} shards\n{}",
        r.out_dir.display(),
        r.runs,
        r.shards,
        sweep_table(&r.csv)
    )
}

/// `afc run --list`: the built-in scenarios with their descriptions.
pub fn list_scenarios() -> ExitCode {
    let dir = crate::scenario::builtin_dir();
    let all = crate::scenario::builtin();
    if all.is_empty() {
        println!("no built-in scenarios in {}", dir.display());
        return ExitCode::SUCCESS;
    }
    println!("built-in scenarios in {}:", dir.display());
    let width = all.iter().map(|b| b.name.len()).max().unwrap_or(0);
    for b in &all {
        match &b.error {
            None => println!("  {:<width$}  {}", b.name, shorten(&b.description, 100)),
            Some(e) => println!("  {:<width$}  (does not parse: {})", b.name, e.lines().next().unwrap_or("")),
        }
    }
    ExitCode::SUCCESS
}

/// Prints `afc validate`'s table; names every row outside its tolerance (or in error) on stderr and
/// then exits 1.
pub fn describe_validation(r: &crate::validate::Report) -> ExitCode {
    print!("{}", crate::validate::table(r));
    let failures = r.failures();
    if failures.is_empty() {
        return ExitCode::SUCCESS;
    }
    for f in &failures {
        let row = &f.row;
        match &f.status {
            crate::validate::Status::Error(e) => eprintln!("afc validate: row `{}`: {e}", row.id),
            _ => eprintln!(
                "afc validate: row `{}` is outside its tolerance: afc {} against {} ({}), difference {}",
                row.id,
                f.afc.map(|v| crate::validate::value_text(v, &row.unit)).unwrap_or_default(),
                f.reference.map(|v| crate::validate::value_text(v, &row.unit)).unwrap_or_default(),
                crate::validate::tolerance_text(row),
                crate::validate::difference_text(f)
            ),
        }
    }
    eprintln!("afc validate: {} of {} rows failed", failures.len(), r.results.len());
    ExitCode::FAILURE
}

/// `afc export fmu`'s summary of the FMU it wrote.
pub fn describe_fmu(e: &crate::export::FmuExport) -> ExitCode {
    println!(
        "wrote {}: FMI 2.0 Model Exchange FMU of `{}` ({})",
        e.path.display(),
        e.model,
        e.file.display()
    );
    println!(
        "  {} states, {} event indicators, {} variables; binaries/{}; guid {}",
        e.n_states, e.n_event_indicators, e.n_variables, e.platform, e.guid
    );
    println!("  shared library built in {:.1} s", e.build_seconds);
    ExitCode::SUCCESS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sweep_table_shows_four_digits_and_keeps_run_numbers() {
        let csv = "run,drive.J_s,\"T_e max [N*m]\",T_e non_finite [samples]\n001,100.0,29503.123456789,0\n002,300.0,-1698070.1740867645,0\n";
        let t = sweep_table(csv);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 3, "{t}");
        assert!(lines[0].contains("T_e max [N*m]"), "{t}");
        assert!(lines[1].contains("001") && lines[1].contains("100.0") && lines[1].contains("29503"), "{t}");
        assert!(lines[2].contains("-1.698e6") && !t.contains("1698070.17"), "{t}");
    }
}
