//! The sources an FMU's shared library is built from besides the model's own emitted code: the
//! run-time crate that emitted code links (`runtime/`) and the FMI interface (`fmi/`), embedded in
//! the program so that an export needs no checkout of afc, only cargo.

/// A crate's files: its path inside the crate and its text.
pub type Files = &'static [(&'static str, &'static str)];

/// `afc-runtime`'s sources.
pub const RUNTIME: Files = &[
    ("src/lib.rs", include_str!("../../runtime/src/lib.rs")),
    ("src/meta.rs", include_str!("../../runtime/src/meta.rs")),
    ("src/model.rs", include_str!("../../runtime/src/model.rs")),
    ("src/table.rs", include_str!("../../runtime/src/table.rs")),
];

/// `afc-fmi`'s sources.
pub const FMI: Files = &[
    ("src/lib.rs", include_str!("../../fmi/src/lib.rs")),
    ("src/description.rs", include_str!("../../fmi/src/description.rs")),
    ("src/ffi.rs", include_str!("../../fmi/src/ffi.rs")),
    ("src/instance.rs", include_str!("../../fmi/src/instance.rs")),
    ("src/variables.rs", include_str!("../../fmi/src/variables.rs")),
];

#[cfg(test)]
mod tests {
    use std::path::Path;

    /// Every `.rs` file of the crate's `src/` is embedded, with the text it has now: a new file in
    /// runtime/ or fmi/ must be added here, or exported FMUs would not build.
    fn check(crate_dir: &str, files: super::Files) {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(crate_dir).join("src");
        let mut on_disk: Vec<String> = std::fs::read_dir(&src)
            .expect("the crate's sources are readable")
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".rs"))
            .map(|n| format!("src/{n}"))
            .collect();
        on_disk.sort();
        let mut embedded: Vec<String> = files.iter().map(|(p, _)| p.to_string()).collect();
        embedded.sort();
        assert_eq!(embedded, on_disk, "{crate_dir}/src has files that are not embedded (or the reverse)");
        for (path, text) in files {
            let disk = std::fs::read_to_string(src.join(path.trim_start_matches("src/"))).expect("readable");
            assert_eq!(&disk, text, "{crate_dir}/{path}");
        }
    }

    #[test]
    fn every_runtime_source_is_embedded() {
        check("runtime", super::RUNTIME);
    }

    #[test]
    fn every_fmi_source_is_embedded() {
        check("fmi", super::FMI);
    }
}
