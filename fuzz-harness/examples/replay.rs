//! Runs one fuzz target on the given files, to reproduce and minimise a finding on stable Rust:
//!   cargo run --release -p fuzz-harness --example replay -- TARGET FILE...

fn main() {
    let mut args = std::env::args().skip(1);
    let target = args.next().unwrap_or_default();
    let Some((_, run)) = fuzz_harness::TARGETS.iter().find(|(name, _)| *name == target) else {
        let names: Vec<&str> = fuzz_harness::TARGETS.iter().map(|(name, _)| *name).collect();
        eprintln!("usage: replay TARGET FILE... (targets: {})", names.join(", "));
        std::process::exit(2);
    };
    for file in args {
        let data = std::fs::read(&file).unwrap_or_else(|e| panic!("cannot read {file}: {e}"));
        let start = std::time::Instant::now();
        run(&data);
        eprintln!("{target} {file}: ok in {:.3} s", start.elapsed().as_secs_f64());
    }
}
