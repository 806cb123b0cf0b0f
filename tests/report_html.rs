//! `report.html` in a real browser: headless Chromium (Debian's `chromium` and `chromium-driver`,
//! which `.ci/run` installs) opens the page of a run through WebDriver and the test fails on any
//! console message of level SEVERE (a script error, a resource that did not load) and on any image
//! that did not decode. The page's tables are read back from the DOM and compared with what the run
//! wrote to summary.json. A screenshot of the page is kept as the test's artefact in
//! `target/tmp/report_html.png` (Cargo's CARGO_TARGET_TMPDIR).
//!
//! Without Chromium the test fails and says how to install it; `AFC_SKIP_BROWSER=1` skips it on
//! purpose (printed, never silent).

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine as _;
use serde_json::{json, Value};

/// chromedriver, killed when the test ends however it ends.
struct Driver {
    child: Child,
    url: String,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn find(program: &str) -> Option<PathBuf> {
    std::env::var_os("PATH")?.to_str()?.split(':').map(|d| Path::new(d).join(program)).find(|p| p.is_file())
}

fn start_driver(chromedriver: &Path) -> Driver {
    // A free port: bound by the OS, released, then given to chromedriver.
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let child = Command::new(chromedriver)
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("chromedriver starts");
    let driver = Driver { child, url: format!("http://127.0.0.1:{port}") };
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let ready = ureq::get(&format!("{}/status", driver.url))
            .call()
            .ok()
            .and_then(|mut r| r.body_mut().read_json::<Value>().ok())
            .is_some_and(|v| v["value"]["ready"] == json!(true));
        if ready {
            return driver;
        }
        assert!(Instant::now() < deadline, "chromedriver did not become ready within 30 s");
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn post(url: &str, body: Value) -> Value {
    let mut response = ureq::post(url).send_json(body).unwrap_or_else(|e| panic!("POST {url}: {e}"));
    response.body_mut().read_json::<Value>().unwrap()["value"].take()
}

fn get(url: &str) -> Value {
    let mut response = ureq::get(url).call().unwrap_or_else(|e| panic!("GET {url}: {e}"));
    response.body_mut().read_json::<Value>().unwrap()["value"].take()
}

#[test]
fn report_opens_in_chromium_without_errors_or_missing_images() {
    if std::env::var_os("AFC_SKIP_BROWSER").is_some_and(|v| v == "1") {
        eprintln!("report_html: skipped on purpose (AFC_SKIP_BROWSER=1)");
        return;
    }
    let (Some(chromium), Some(chromedriver)) = (find("chromium"), find("chromedriver")) else {
        panic!(
            "this test needs Chromium and its WebDriver: `apt-get install chromium chromium-driver` \
             (Debian), or set AFC_SKIP_BROWSER=1 to skip it on purpose"
        );
    };

    // A run with metrics, events and several figures: the CST bench's large step trips once, and
    // a metric is added on the command line's scenario file.
    let tmp = tempfile::tempdir().unwrap();
    let scenario = tmp.path().join("trip.toml");
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/cst_bench_large_step.toml"),
    )
    .unwrap();
    std::fs::write(
        &scenario,
        format!(
            "{base}\n[[metric]]\nname = \"i_s_peak\"\nsignal = \"i_s\"\nstat = \"max\"\nwindow = [29.0, 32.0]\n"
        ),
    )
    .unwrap();
    let out = tmp.path().join("result");
    let run = Command::new(env!("CARGO_BIN_EXE_afc"))
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let page = out.join("report.html");
    let html = std::fs::read_to_string(&page).unwrap();
    // Self-contained: nothing is fetched from anywhere.
    for needle in ["http://", "https://", "<script", "<link"] {
        assert!(!html.contains(needle), "report.html contains `{needle}`");
    }
    let svgs = std::fs::read_dir(out.join("plots"))
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "svg"))
        .count();
    // Every plot is there as PNG too, the same figure in pixels (src/output/plot.rs tests the
    // pixels).
    for e in std::fs::read_dir(out.join("plots")).unwrap() {
        let path = e.unwrap().path();
        if path.extension().is_some_and(|x| x == "svg") {
            let png = std::fs::read(path.with_extension("png"))
                .unwrap_or_else(|_| panic!("no PNG beside {path:?}"));
            assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "{path:?}");
        }
    }

    let driver = start_driver(&chromedriver);
    let profile = tempfile::tempdir().unwrap();
    let session = post(
        &format!("{}/session", driver.url),
        json!({"capabilities": {"alwaysMatch": {
            "goog:chromeOptions": {
                "binary": chromium,
                "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                         "--disable-background-networking", "--disable-component-update", "--disable-sync",
                         "--no-first-run", "--window-size=1200,1600",
                         format!("--user-data-dir={}", profile.path().display())]
            },
            "goog:loggingPrefs": {"browser": "ALL"}
        }}}),
    );
    let id = session["sessionId"].as_str().unwrap_or_else(|| panic!("no session: {session}")).to_string();
    let s = format!("{}/session/{id}", driver.url);
    post(&format!("{s}/url"), json!({"url": format!("file://{}", page.display())}));
    let script = |js: &str| post(&format!("{s}/execute/sync"), json!({"script": js, "args": []}));

    // Every image decoded, with its size; as many as the run wrote SVG plots.
    let images = script(
        "return Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth, i.naturalHeight])",
    );
    let images = images.as_array().unwrap();
    assert_eq!(images.len(), svgs, "one image per plot: {images:?}");
    for i in images {
        assert!(
            i[1] == json!(true) && i[2].as_u64() > Some(100) && i[3].as_u64() > Some(100),
            "image not shown: {i}"
        );
    }
    // No console errors, no failed loads.
    let log = post(&format!("{s}/se/log"), json!({"type": "browser"}));
    let severe: Vec<&Value> = log.as_array().unwrap().iter().filter(|e| e["level"] == "SEVERE").collect();
    assert!(severe.is_empty(), "console errors: {severe:?}");

    // The tables as the browser shows them: the metric's printed value, the trip event, the title.
    let cells = |section: &str| {
        script(&format!(
            "return Array.from(document.querySelectorAll('h2#{section} + table tbody tr')).map(r => Array.from(r.cells).map(c => c.textContent))"
        ))
    };
    let metrics = cells("metrics");
    let rows = metrics.as_array().unwrap();
    assert_eq!(rows.len(), summary["metrics"].as_object().unwrap().len(), "{metrics}");
    for name in ["i_s_peak", "t_trip"] {
        let row = rows.iter().find(|r| r[0] == name).unwrap_or_else(|| panic!("no metric {name}: {metrics}"));
        assert_eq!(row[1], summary["metrics"][name]["text"], "{metrics}");
    }
    let events = cells("events");
    let logged = summary["events"].as_array().unwrap();
    assert_eq!(events.as_array().unwrap().len(), logged.len());
    let t: f64 = events[0][0].as_str().unwrap().parse().unwrap();
    assert!((t - logged[0]["time"].as_f64().unwrap()).abs() < 1e-6, "{events}");
    let signals = cells("signals");
    assert_eq!(signals.as_array().unwrap().len(), summary["signals"].as_object().unwrap().len());
    assert_eq!(script("return document.querySelector('h1').textContent"), summary["scenario"]);

    // The same checks catch a broken page: a figure whose file is missing.
    let broken = tmp.path().join("broken.html");
    let cut = html.find("data:image/svg+xml;base64,").unwrap();
    let end = cut + html[cut..].find('"').unwrap();
    std::fs::write(&broken, format!("{}missing.svg{}", &html[..cut], &html[end..])).unwrap();
    post(&format!("{s}/url"), json!({"url": format!("file://{}", broken.display())}));
    let shown = script("return Array.from(document.images).filter(i => i.naturalWidth > 0).length");
    assert_eq!(shown, json!(svgs - 1));
    let log = post(&format!("{s}/se/log"), json!({"type": "browser"}));
    assert!(log.as_array().unwrap().iter().any(|e| e["level"] == "SEVERE"), "{log}");
    post(&format!("{s}/url"), json!({"url": format!("file://{}", page.display())}));

    // The artefact: a screenshot of the page's first screen.
    let png = get(&format!("{s}/screenshot"));
    let bytes = base64::engine::general_purpose::STANDARD.decode(png.as_str().unwrap()).unwrap();
    assert!(bytes.starts_with(b"\x89PNG"));
    let artefact = Path::new(env!("CARGO_TARGET_TMPDIR")).join("report_html.png");
    std::fs::write(&artefact, bytes).unwrap();
    eprintln!("report_html: screenshot in {}", artefact.display());
    let _ = ureq::delete(&s).call();
}
