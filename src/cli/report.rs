//! What the commands print when they finish.

use std::process::ExitCode;

use crate::output::format::{format_number, shorten};
use crate::run::Report;
use crate::solve::VERLET_SAFETY;
use crate::sweep::SweepReport;

/// A few lines for the terminal at the end of a run.
pub fn describe_run(report: &Report) -> String {
    let s = &report.summary;
    let mut out = format!(
        "wrote {}\n  {} samples to t = {} s in {:.2} s wall time: {} steps ({} rejected), {} rhs evaluations, {} events\n",
        report.out_dir.display(),
        report.samples,
        s["t_end"],
        report.wall_time,
        report.outcome.stats.steps,
        report.outcome.stats.rejected,
        report.outcome.stats.rhs_evals,
        report.outcome.stats.events
    );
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
        let shown = 8;
        for (name, v) in sig.iter().take(shown) {
            let unit = v["unit"].as_str().filter(|u| *u != "1").unwrap_or("");
            let f = |k: &str| v[k].as_f64().map_or("-".to_string(), format_number);
            out.push_str(&format!(
                "  {name:<16} final {} {unit}  (min {}, max {} at t = {} s)\n",
                f("final"),
                f("min"),
                f("max"),
                f("t_max")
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
    for e in events.iter().take(shown) {
        out.push_str(&format!("  event at t = {} s: {}\n", format_number(e.time), e.description));
    }
    if events.len() > shown {
        out.push_str(&format!("  ... and {} more events in summary.json\n", events.len() - shown));
    }
    out
}

/// What the command prints.
pub fn describe_sweep(r: &SweepReport) -> String {
    let shard = match r.shard {
        Some((s, total)) => format!(" (shard {}/{} of {total} runs)", s.index, s.count),
        None => String::new(),
    };
    format!(
        "wrote {}{shard}\n  {} runs on {} worker{}{} in {:.2} s wall time (the runs' own wall times add up to {:.2} s: {:.2}x)\n{}",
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
        r.wall_time,
        r.run_wall_sum,
        if r.wall_time > 0.0 { r.run_wall_sum / r.wall_time } else { 0.0 },
        r.csv
    )
}

/// What `afc sweep --merge` prints: the folder, the shards joined and the table.
pub fn describe_merge(r: &crate::sweep::MergeReport) -> String {
    format!("wrote {}\n  {} runs from {} shards\n{}", r.out_dir.display(), r.runs, r.shards, r.csv)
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
