//! `afc export fmu`: a model as an FMI 2.0 Model Exchange FMU for other tools (FMPy, Modelica tools,
//! Simulink).
//!
//! The FMU's shared library is made from the same Rust that the build emits for `models/` (the model
//! compiled by `codegen`, no interpreter inside), the run-time crate it links and the FMI interface
//! crate `afc-fmi`, whose sources this program carries ([`sources`]). They are written to a build
//! folder as a small cargo workspace and built there offline (they depend on nothing else); the
//! build also makes a `describe` program that prints the model's `modelDescription.xml` from the
//! same code, so the description and the library number the variables alike. The archive is
//! written beside its destination and renamed onto it, so a killed export leaves the old file or
//! the new one.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

pub use error::ExportError;

use crate::system::{is_model_path, model_search_path, parse_assignment, Assignment};

mod error;
pub mod sources;

/// What `afc export fmu` is asked for.
#[derive(Clone, Debug, Default)]
pub struct FmuOptions {
    /// A model in the search path (`fc_bench`) or a path to a model file.
    pub model: String,
    /// `NAME=VALUE` or `NAME[K]=VALUE`: parameter values the FMU starts from (sizes become fixed).
    pub sets: Vec<String>,
    /// The archive to write; `NAME.fmu` in the current folder by default.
    pub out: Option<PathBuf>,
    /// A folder for the build, kept and reused by later exports (a temporary folder otherwise).
    pub build_dir: Option<PathBuf>,
}

/// A written FMU.
#[derive(Clone, Debug)]
pub struct FmuExport {
    pub path: PathBuf,
    pub model: String,
    pub file: PathBuf,
    pub guid: String,
    pub n_states: usize,
    pub n_event_indicators: usize,
    pub n_variables: usize,
    /// FMI's name for this platform's binaries folder: `linux64`, `darwin64`, `win64`.
    pub platform: &'static str,
    /// Wall time of the cargo build, seconds.
    pub build_seconds: f64,
}

/// The FMI platform folder and the shared library's file name pattern of this machine.
fn platform() -> (&'static str, &'static str, &'static str) {
    if cfg!(target_os = "windows") {
        ("win64", "", "dll")
    } else if cfg!(target_os = "macos") {
        ("darwin64", "lib", "dylib")
    } else {
        ("linux64", "lib", "so")
    }
}

/// Exports the model: compiles and emits it, checks the parameters, builds the library and writes
/// the archive. `progress` hears what takes time before it starts (the cargo build).
pub fn fmu(opts: &FmuOptions, progress: &mut dyn FnMut(&str)) -> Result<FmuExport, ExportError> {
    let file = model_file(&opts.model)?;
    let compiled = codegen::compile_file_in(&file, &model_search_path()).map_err(ExportError::Codegen)?;
    let name = compiled.model.name.clone();
    let sets = checked_sets(&compiled, &opts.sets)?;
    let code = codegen::emit(&compiled).map_err(ExportError::Codegen)?;
    let out = match &opts.out {
        Some(p) => p.clone(),
        None => PathBuf::from(format!("{name}.fmu")),
    };
    check_out(&out)?;
    let guid = afc_fmi::guid_of(&format!("{code}\n{sets:?}"));
    let temporary;
    let build = match &opts.build_dir {
        Some(dir) => dir.clone(),
        None => {
            temporary = tempfile::Builder::new().prefix("afc-fmu-").tempdir().map_err(|source| {
                ExportError::Io { what: "creating a build folder in", path: std::env::temp_dir(), source }
            })?;
            temporary.path().to_path_buf()
        }
    };
    write_workspace(
        &build,
        &Package {
            name: &name,
            doc: &compiled.model.doc,
            file: &file,
            code: &code,
            guid: &guid,
            sets: &sets,
        },
    )?;
    progress(&format!("building the FMU's shared library with cargo in {}", build.display()));
    let started = Instant::now();
    cargo_build(&build)?;
    let build_seconds = started.elapsed().as_secs_f64();
    let description = describe(&build)?;
    let (platform, prefix, ext) = platform();
    let library = build.join("target").join("release").join(format!("{prefix}{name}.{ext}"));
    let library_bytes = std::fs::read(&library).map_err(|source| ExportError::Io {
        what: "reading the built library",
        path: library.clone(),
        source,
    })?;
    let model_text = std::fs::read_to_string(&file).map_err(|source| ExportError::Io {
        what: "reading",
        path: file.clone(),
        source,
    })?;
    let entries: Vec<(String, Vec<u8>)> = vec![
        ("modelDescription.xml".to_string(), description.clone().into_bytes()),
        (format!("binaries/{platform}/{name}.{ext}"), library_bytes),
        (
            format!("resources/{}", file.file_name().map_or("model".into(), |f| f.to_string_lossy())),
            model_text.into_bytes(),
        ),
    ];
    write_archive(&out, &entries)?;
    Ok(FmuExport {
        path: out,
        model: name,
        file,
        guid,
        n_states: count(&description, "derivative=\""),
        n_event_indicators: compiled_events(&description),
        n_variables: count(&description, "<ScalarVariable "),
        platform,
        build_seconds,
    })
}

/// The model file a name or path stands for: a path as given, a name as `NAME.model` in the first
/// folder of the model search path that has it.
fn model_file(model: &str) -> Result<PathBuf, ExportError> {
    if is_model_path(model) {
        let path = PathBuf::from(model);
        return if path.is_file() { Ok(path) } else { Err(crate::system::missing_model_file(path).into()) };
    }
    let search = model_search_path();
    let found = search.folders().iter().map(|f| f.join(format!("{model}.model"))).find(|p| p.is_file());
    // Relative to the current folder where it can be, as the build writes `models/NAME.model`:
    // the path is the model's `source` in the FMU and in its messages.
    let cwd = std::env::current_dir().unwrap_or_default();
    let found = found.map(|p| p.strip_prefix(&cwd).map(Path::to_path_buf).unwrap_or(p));
    found.ok_or_else(|| ExportError::NotFound {
        name: model.to_string(),
        folders: search.folders().iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", "),
    })
}

/// Parses the `--set`s and applies them to the interpreter's parameters, so that a wrong name, a
/// structural parameter or a value out of range is reported before anything is built (the emitted
/// code refuses the same values with the same messages).
fn checked_sets(
    compiled: &codegen::Compiled,
    sets: &[String],
) -> Result<Vec<(String, Option<usize>, f64)>, ExportError> {
    let model = codegen::interp::Interpreted::new(compiled.model.clone()).map_err(ExportError::Codegen)?;
    let mut params = model.default_params();
    let mut out = Vec::new();
    for text in sets {
        let a: Assignment = parse_assignment(text, "`drive.gb.J_2=3.5` or `chain.m_load[3]=10`")?;
        if !model.model.params.iter().any(|p| p.name == a.name) {
            return Err(ExportError::SetRejected {
                name: a.key.clone(),
                message: format!(
                    "`{}` has no parameter `{}` (an FMU's inputs and states are set by its importer)",
                    model.model.name, a.name
                ),
            });
        }
        model
            .set_param(&mut params, &a.name, a.index, a.value)
            .map_err(|message| ExportError::SetRejected { name: a.key.clone(), message })?;
        out.push((a.name, a.index, a.value));
    }
    model.validate(&params).map_err(ExportError::Invalid)?;
    Ok(out)
}

fn check_out(out: &Path) -> Result<(), ExportError> {
    if out.extension().and_then(|e| e.to_str()) != Some("fmu") {
        return Err(ExportError::Out {
            path: out.to_path_buf(),
            why: "an FMU's file name ends in .fmu".into(),
        });
    }
    if out.is_dir() {
        return Err(ExportError::Out { path: out.to_path_buf(), why: "is a folder".into() });
    }
    let dir = out.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(ExportError::Out {
            path: out.to_path_buf(),
            why: format!("the folder {} does not exist", dir.display()),
        });
    }
    Ok(())
}

/// What the build workspace is made of.
struct Package<'a> {
    name: &'a str,
    doc: &'a str,
    file: &'a Path,
    code: &'a str,
    guid: &'a str,
    sets: &'a [(String, Option<usize>, f64)],
}

/// Writes the build workspace: `runtime/` and `fmi/` from the embedded sources, and `model/`,
/// whose library is the FMU (a `cdylib`, and an `rlib` for `describe`).
///
/// Long because it is the text of four files, written in one place so that their names agree.
fn write_workspace(dir: &Path, package: &Package) -> Result<(), ExportError> {
    let Package { name, doc, file, code, guid, sets } = *package;
    let version = env!("CARGO_PKG_VERSION");
    let manifest = |package: &str, lib: &str, extra: &str| {
        format!(
            "[package]\nname = \"{package}\"\nversion = \"{version}\"\nedition = \"2021\"\npublish = false\n\n[lib]\nname = \"{lib}\"\n{extra}"
        )
    };
    let mut files: Vec<(PathBuf, String)> = vec![(
        PathBuf::from("Cargo.toml"),
        "# Written by `afc export fmu`: the FMU's shared library and the program that describes it.\n\
         [workspace]\nmembers = [\"runtime\", \"fmi\", \"model\"]\nresolver = \"2\"\n\n\
         [profile.release]\nopt-level = 3\n"
            .to_string(),
    )];
    files.push(("runtime/Cargo.toml".into(), manifest("afc-runtime", "afc_runtime", "")));
    for (path, text) in sources::RUNTIME {
        files.push((Path::new("runtime").join(path), text.to_string()));
    }
    files.push((
        "fmi/Cargo.toml".into(),
        manifest("afc-fmi", "afc_fmi", "\n[dependencies]\nafc-runtime = { path = \"../runtime\" }\n"),
    ));
    for (path, text) in sources::FMI {
        files.push((Path::new("fmi").join(path), text.to_string()));
    }
    // The package and its library are named after the model, a Rust identifier already; the
    // library file is then `libNAME.so`, renamed to the model identifier in the archive.
    files.push((
        "model/Cargo.toml".into(),
        manifest(
            name,
            name,
            "crate-type = [\"cdylib\", \"rlib\"]\n\n[dependencies]\nafc-runtime = { path = \"../runtime\" }\nafc-fmi = { path = \"../fmi\" }\n",
        ),
    ));
    let settings: Vec<String> = sets
        .iter()
        .map(|(n, i, v)| {
            format!("    ({n:?}, {}, {v:?}),", i.map_or("None".to_string(), |i| format!("Some({i})")))
        })
        .collect();
    let description = doc;
    let lib = format!(
        "//! The FMU of `{name}`, exported by afc {version} (`afc export fmu`) from {file}.\n\
         #![allow(rustdoc::broken_intra_doc_links)]\n\n\
         pub use afc_runtime::{{meta, Model}};\n\n\
         include!(\"model.rs\");\n\n\
         /// The GUID of this export's modelDescription.xml.\n\
         pub const GUID: &str = {guid:?};\n\n\
         /// The parameters given when the FMU was exported.\n\
         pub const SETTINGS: &[(&str, Option<usize>, f64)] = &[\n{}\n];\n\n\
         /// The model with the exported parameters, or why they were refused.\n\
         pub fn checked() -> Result<Box<dyn Model>, String> {{\n\
         \x20   let mut m = {name}::Model::default();\n\
         \x20   for (n, i, v) in SETTINGS {{\n\
         \x20       m.set(n, *i, *v).map_err(|e| format!(\"{{n}}: {{e}}\"))?;\n\
         \x20   }}\n\
         \x20   m.validate()?;\n\
         \x20   Ok(Box::new(m))\n\
         }}\n\n\
         /// The model for each FMU instance (`describe` has checked the parameters).\n\
         pub fn make() -> Box<dyn Model> {{\n\
         \x20   checked().expect(\"the exported parameters were checked when the FMU was built\")\n\
         }}\n\n\
         /// This FMU's modelDescription.xml.\n\
         pub fn describe() -> Result<String, String> {{\n\
         \x20   let model = checked()?;\n\
         \x20   let info = afc_fmi::Info {{\n\
         \x20       guid: GUID,\n\
         \x20       identifier: {name:?},\n\
         \x20       description: {description:?},\n\
         \x20       generation_tool: \"afc {version}\",\n\
         \x20       settings: SETTINGS,\n\
         \x20   }};\n\
         \x20   Ok(afc_fmi::model_description(&*model, &info))\n\
         }}\n\n\
         afc_fmi::export_fmi2!(make, GUID);\n",
        settings.join("\n"),
        file = file.display(),
    );
    files.push(("model/src/lib.rs".into(), lib));
    files.push(("model/src/model.rs".into(), code.to_string()));
    files.push((
        "model/src/bin/describe.rs".into(),
        format!(
            "//! Prints the FMU's modelDescription.xml, or why its parameters were refused.\n\
             fn main() -> std::process::ExitCode {{\n\
             \x20   match {}::describe() {{\n\
             \x20       Ok(xml) => {{\n\
             \x20           print!(\"{{xml}}\");\n\
             \x20           std::process::ExitCode::SUCCESS\n\
             \x20       }}\n\
             \x20       Err(e) => {{\n\
             \x20           eprintln!(\"{{e}}\");\n\
             \x20           std::process::ExitCode::FAILURE\n\
             \x20       }}\n\
             \x20   }}\n\
             }}\n",
            name
        ),
    ));
    for (path, text) in files {
        let path = dir.join(path);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|source| ExportError::Io {
                what: "creating",
                path: parent.to_path_buf(),
                source,
            })?;
        }
        // Unchanged files keep their time, so a kept build folder rebuilds only what changed.
        if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
            std::fs::write(&path, text).map_err(|source| ExportError::Io {
                what: "writing",
                path,
                source,
            })?;
        }
    }
    Ok(())
}

/// `cargo build --release --offline` in the build folder, with its own target folder.
fn cargo_build(dir: &Path) -> Result<(), ExportError> {
    let program = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let output = Command::new(&program)
        .args(["build", "--release", "--offline", "--quiet", "--manifest-path"])
        .arg(dir.join("Cargo.toml"))
        .arg("--target-dir")
        .arg(dir.join("target"))
        .env_remove("CARGO_TARGET_DIR")
        .env_remove("CARGO_BUILD_TARGET")
        .output()
        .map_err(|source| ExportError::NoCargo { program: program.clone(), source })?;
    if output.status.success() {
        Ok(())
    } else {
        let log = String::from_utf8_lossy(&output.stderr);
        let tail: Vec<&str> = log.lines().rev().take(60).collect();
        Err(ExportError::Build {
            dir: dir.to_path_buf(),
            log: tail.into_iter().rev().collect::<Vec<_>>().join("\n"),
        })
    }
}

/// Runs the built `describe` program: the modelDescription.xml of the library just built.
fn describe(dir: &Path) -> Result<String, ExportError> {
    let exe = dir.join("target").join("release").join(format!("describe{}", std::env::consts::EXE_SUFFIX));
    let output = Command::new(&exe).output().map_err(|source| ExportError::Io {
        what: "running",
        path: exe.clone(),
        source,
    })?;
    if !output.status.success() {
        return Err(ExportError::Describe(String::from_utf8_lossy(&output.stderr).trim().to_string()));
    }
    String::from_utf8(output.stdout).map_err(|_| ExportError::Describe("the description is not UTF-8".into()))
}

fn count(text: &str, needle: &str) -> usize {
    text.matches(needle).count()
}

fn compiled_events(description: &str) -> usize {
    description
        .split("numberOfEventIndicators=\"")
        .nth(1)
        .and_then(|rest| rest.split('"').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0)
}

/// Writes the zip archive beside `out` and renames it onto `out`.
fn write_archive(out: &Path, entries: &[(String, Vec<u8>)]) -> Result<(), ExportError> {
    let zip_error = |message: String| ExportError::Zip { path: out.to_path_buf(), message };
    let dir = out.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let mut tmp = tempfile::Builder::new()
        .prefix(".afc-fmu-")
        .tempfile_in(dir)
        .map_err(|source| ExportError::Io { what: "creating a file in", path: dir.to_path_buf(), source })?;
    {
        let mut zip = zip::ZipWriter::new(tmp.as_file_mut());
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .unix_permissions(0o644);
        for (name, bytes) in entries {
            zip.start_file(name.as_str(), options).map_err(|e| zip_error(e.to_string()))?;
            zip.write_all(bytes).map_err(|e| zip_error(e.to_string()))?;
        }
        zip.finish().map_err(|e| zip_error(e.to_string()))?;
    }
    // A temporary file is private to its owner; the archive is an ordinary file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = tmp.as_file().set_permissions(std::fs::Permissions::from_mode(0o644));
    }
    tmp.persist(out).map_err(|e| ExportError::Io {
        what: "writing",
        path: out.to_path_buf(),
        source: e.error,
    })?;
    Ok(())
}
