//! `afc export fmu` as a user runs it: the archive's layout, its modelDescription.xml against the
//! FMI crate's description of the compiled model (the FMU is built from the embedded copies of
//! runtime/ and fmi/, which must describe the model as the workspace's crates do), and the
//! refusals before anything is built. FMPy's validation and simulation of the FMU are in
//! python/tests/test_fmu.py.

mod common;

use std::io::Read;

use afc_runtime::Model;
use common::{afc_command, text};

fn archive(path: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut z =
        zip::ZipArchive::new(std::fs::File::open(path).expect("the FMU exists")).expect("a zip archive");
    (0..z.len())
        .map(|i| {
            let mut f = z.by_index(i).expect("an entry");
            let mut bytes = Vec::new();
            f.read_to_end(&mut bytes).expect("readable");
            (f.name().expect("a UTF-8 name").to_string(), bytes)
        })
        .collect()
}

#[test]
fn the_fc_bench_fmu_holds_the_description_of_the_compiled_model() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bench.fmu");
    let o = afc_command().args(["export", "fmu", "fc_bench", "--out"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("9 states, 2 event indicators"), "{said}");

    let entries = archive(&out);
    let names: Vec<&str> = entries.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["modelDescription.xml", "binaries/linux64/fc_bench.so", "resources/fc_bench.model"]);
    let library = &entries[1].1;
    assert_eq!(&library[..4], b"\x7fELF", "a shared library for this platform");

    let xml = String::from_utf8(entries[0].1.clone()).unwrap();
    let guid = xml.split("guid=\"").nth(1).and_then(|r| r.split('"').next()).expect("a guid");
    let model = generated::fc_bench::Model::default();
    let doc = xml.split(" description=\"").nth(1).and_then(|r| r.split('"').next()).unwrap();
    let info = afc_fmi::Info {
        guid,
        identifier: "fc_bench",
        description: doc,
        generation_tool: &format!("afc {}", env!("CARGO_PKG_VERSION")),
        settings: &[],
    };
    assert_eq!(xml, afc_fmi::model_description(&model, &info));
    assert!(doc.starts_with("Decoupled fluid coupling drive"), "{doc}");
    assert_eq!(xml.matches("causality=\"parameter\"").count(), model.params().len(), "every parameter");
}

#[test]
fn bad_requests_are_refused_before_the_build() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&[&str], &str); 5] = [
        (&["fc_bench", "--set", "drive.gb.J_2"], "--set"),
        (&["fc_bench", "--set", "V=3000"], "`fc_bench` has no parameter `V`"),
        (&["fc_bench", "--out", "bench.zip"], "--out bench.zip: an FMU's file name ends in .fmu"),
        (&["fc_bench", "--out", "missing/bench.fmu"], "the folder missing does not exist"),
        (&["no_such_model"], "no model file `no_such_model.model` in the model search path"),
    ];
    for (args, expected) in cases {
        let o = afc_command().current_dir(dir.path()).args(["export", "fmu"]).args(args).output().unwrap();
        assert!(!o.status.success(), "{args:?} was accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(expected), "{args:?}: {err}");
        assert!(!err.contains("building"), "{args:?} started a build: {err}");
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "nothing written");
}
