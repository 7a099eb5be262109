//! The one-page HTML report: it references only its own figures (no network, no script),
//! lists the design's certificates and the Monte Carlo histogram, and renders in headless
//! Chromium with no console error and every figure at a non-zero size.
//!
//! The browser test is `#[ignore]`d in `cargo test --workspace` (a machine without
//! Chromium) and run by `scripts/browser-check.sh` (from `.ci/run`), which installs
//! Chromium and passes its path in `TWSBR_CHROMIUM`; asked to run, it fails when the
//! browser cannot be started. It talks Chromium's DevTools protocol over
//! `--remote-debugging-pipe` (JSON messages separated by NUL on file descriptors 3 and 4,
//! which `sh` maps onto the child's stdin and stdout), so it needs no crate and no port.

mod common;

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::OnceLock;
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::{Duration, Instant};

use common::Linked;
use serde_json::{Value, json};
use verify::directory::OutputDirectory;
use verify::suite::{SuiteOptions, run_suite};

/// Monte Carlo draws of the test report: enough for a histogram with some shape.
const DRAWS: usize = 40;

/// The report directory of this test binary, written once (the test's own directory under
/// cargo's temporary directory, removed first so that a screenshot of an earlier run, a
/// file the report did not write, cannot make it refuse the directory).
fn report() -> &'static Path {
    static DIRECTORY: OnceLock<PathBuf> = OnceLock::new();
    DIRECTORY.get_or_init(|| {
        let (spec, design) = common::bundled();
        let options = SuiteOptions {
            monte_carlo: DRAWS,
            ..SuiteOptions::default()
        };
        let result = run_suite(&Linked, spec, design, &options, &|| {}).expect("the suite runs");
        let directory = Path::new(env!("CARGO_TARGET_TMPDIR")).join("html-report");
        let _ = std::fs::remove_dir_all(&directory);
        let claimed = OutputDirectory::claim(&directory, "verify", false).expect("a new directory");
        verify::output::write_report(&result, &design.certificates, &claimed).expect("written");
        directory
    })
}

/// Every `src="..."` and `href="..."` of the page.
fn references(page: &str) -> Vec<String> {
    ["src=\"", "href=\""]
        .iter()
        .flat_map(|attribute| {
            page.match_indices(attribute).filter_map(|(at, _)| {
                let rest = &page[at + attribute.len()..];
                rest.find('"').map(|end| rest[..end].to_string())
            })
        })
        .collect()
}

#[test]
fn the_page_references_only_its_own_figures_and_lists_the_certificates() {
    let directory = report();
    let page = std::fs::read_to_string(directory.join("report.html")).expect("report.html");
    let (spec, design) = common::bundled();
    assert!(!page.contains("<script"), "no script");
    assert!(
        !page.contains("http://") && !page.contains("https://"),
        "no network"
    );
    let referenced = references(&page);
    let expected = spec.scenarios.len() + 2; // the scenarios, erratum 1, the histogram
    assert_eq!(referenced.len(), expected, "{referenced:?}");
    for reference in &referenced {
        assert!(
            reference.starts_with("figures/") && reference.ends_with(".svg"),
            "{reference}"
        );
        let file = directory.join(reference);
        assert!(file.metadata().map_or(0, |m| m.len()) > 1000, "{file:?}");
    }
    assert!(referenced.contains(&format!("figures/{}.svg", verify::output::HISTOGRAM_FIGURE)));
    for certificate in &design.certificates {
        assert!(
            page.contains(&verify::html::escape(&certificate.name)),
            "{}",
            certificate.name
        );
    }
    // The histogram counts every draw of every controller, settled or not.
    let histogram = std::fs::read_to_string(
        directory
            .join("figures")
            .join(format!("{}.svg", verify::output::HISTOGRAM_FIGURE)),
    )
    .expect("the histogram's SVG");
    for kind in verify::ControllerKind::PAPER {
        assert!(histogram.contains(kind.name()), "{kind}");
    }
}

#[test]
fn html_escapes_what_html_gives_a_meaning() {
    assert_eq!(
        verify::html::escape("a<b & \"c\" 'd'>"),
        "a&lt;b &amp; &quot;c&quot; &#39;d&#39;&gt;"
    );
}

/// A DevTools-protocol connection to a headless Chromium over its debugging pipe.
struct Browser {
    child: Child,
    commands: ChildStdin,
    messages: Receiver<Value>,
    next_id: u64,
    /// Every event received so far, in order.
    events: Vec<Value>,
    profile: PathBuf,
}

/// How long one protocol command may take.
const COMMAND_TIMEOUT: Duration = Duration::from_secs(60);

impl Browser {
    /// Starts `chromium` headless with a fresh profile directory.
    fn start(chromium: &str, profile: PathBuf) -> Browser {
        let _ = std::fs::remove_dir_all(&profile);
        std::fs::create_dir_all(&profile).expect("a profile directory");
        let flags = [
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-extensions",
            "--hide-scrollbars",
            "--remote-debugging-pipe",
        ];
        // fd 3 (the browser reads commands) is our pipe into stdin, fd 4 (it writes
        // replies) our pipe out of stdout; its own stdout goes to stderr.
        let script = format!(
            "exec \"$0\" {} --user-data-dir=\"$1\" about:blank 3<&0 4>&1 </dev/null 1>&2",
            flags.join(" ")
        );
        let mut child = Command::new("sh")
            .arg("-c")
            .arg(script)
            .arg(chromium)
            .arg(&profile)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|error| panic!("cannot start sh for {chromium}: {error}"));
        let commands = child.stdin.take().expect("piped stdin");
        let replies = child.stdout.take().expect("piped stdout");
        let (sender, messages) = channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(replies);
            let mut message = Vec::new();
            while reader.read_until(0, &mut message).is_ok_and(|n| n > 0) {
                if message.last() == Some(&0) {
                    message.pop();
                }
                if let Ok(value) = serde_json::from_slice::<Value>(&message)
                    && sender.send(value).is_err()
                {
                    return;
                }
                message.clear();
            }
        });
        Browser {
            child,
            commands,
            messages,
            next_id: 0,
            events: Vec::new(),
            profile,
        }
    }

    /// Sends a command (to the page's session when given) and waits for its reply;
    /// events that arrive meanwhile are kept.
    fn call(&mut self, session: Option<&str>, method: &str, params: Value) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        let mut message = json!({"id": id, "method": method, "params": params});
        if let Some(session) = session {
            message["sessionId"] = json!(session);
        }
        let mut bytes = serde_json::to_vec(&message).expect("JSON");
        bytes.push(0);
        self.commands
            .write_all(&bytes)
            .and_then(|()| self.commands.flush())
            .unwrap_or_else(|error| {
                panic!("the browser does not take commands ({method}): {error}")
            });
        let deadline = Instant::now() + COMMAND_TIMEOUT;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let message = match self.messages.recv_timeout(left) {
                Ok(message) => message,
                Err(RecvTimeoutError::Timeout) => {
                    panic!("no reply to {method} in {COMMAND_TIMEOUT:?}")
                }
                Err(RecvTimeoutError::Disconnected) => {
                    panic!("the browser closed its pipe before replying to {method}")
                }
            };
            if message["id"] == json!(id) {
                assert!(
                    message["error"].is_null(),
                    "{method} failed: {}",
                    message["error"]
                );
                return message["result"].clone();
            }
            self.events.push(message);
        }
    }

    /// Waits for an event of the given method (keeping every event).
    fn wait_for(&mut self, method: &str) {
        if self.events.iter().any(|e| e["method"] == json!(method)) {
            return;
        }
        let deadline = Instant::now() + COMMAND_TIMEOUT;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let message = self
                .messages
                .recv_timeout(left)
                .unwrap_or_else(|error| panic!("no {method} event: {error}"));
            let found = message["method"] == json!(method);
            self.events.push(message);
            if found {
                return;
            }
        }
    }

    /// Collects the events that are already on their way.
    fn drain(&mut self, quiet: Duration) {
        while let Ok(message) = self.messages.recv_timeout(quiet) {
            self.events.push(message);
        }
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.profile);
    }
}

/// Standard base64 (the screenshot's encoding).
fn base64_decode(text: &str) -> Vec<u8> {
    let value = |c: u8| -> u32 {
        match c {
            b'A'..=b'Z' => u32::from(c - b'A'),
            b'a'..=b'z' => u32::from(c - b'a') + 26,
            b'0'..=b'9' => u32::from(c - b'0') + 52,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("not base64: {c}"),
        }
    };
    let digits: Vec<u8> = text.bytes().filter(|&c| c != b'=').collect();
    let mut out = Vec::with_capacity(digits.len() * 3 / 4);
    for chunk in digits.chunks(4) {
        let bits = chunk
            .iter()
            .enumerate()
            .fold(0u32, |acc, (i, &c)| acc | (value(c) << (18 - 6 * i)));
        let bytes = bits.to_be_bytes();
        out.extend_from_slice(&bytes[1..chunk.len()]);
    }
    out
}

#[test]
fn base64_decodes_the_screenshot_encoding() {
    assert_eq!(base64_decode("aGVsbG8="), b"hello");
    assert_eq!(base64_decode("aGk="), b"hi");
    assert_eq!(base64_decode("YWJj"), b"abc");
}

/// The page's figures as the browser laid them out.
const FIGURES_SCRIPT: &str = "JSON.stringify([...document.querySelectorAll('img, svg')].map(e => { const r = e.getBoundingClientRect(); return { tag: e.tagName, src: e.getAttribute('src'), loaded: e.tagName !== 'IMG' || (e.complete && e.naturalWidth > 0), width: r.width, height: r.height }; }))";

#[test]
#[ignore = "needs Chromium: scripts/browser-check.sh installs it and runs this test"]
fn the_page_renders_in_headless_chromium_with_every_figure_and_no_console_error() {
    let chromium = std::env::var("TWSBR_CHROMIUM").unwrap_or_else(|_| "chromium".into());
    let directory = report().canonicalize().expect("the report directory");
    let page = directory.join("report.html");
    let mut browser = Browser::start(&chromium, directory.with_file_name("html-report-profile"));
    let version = browser.call(None, "Browser.getVersion", json!({}));
    println!("browser: {}", version["product"]);
    let target = browser.call(None, "Target.createTarget", json!({"url": "about:blank"}));
    let attached = browser.call(
        None,
        "Target.attachToTarget",
        json!({"targetId": target["targetId"], "flatten": true}),
    );
    let session = attached["sessionId"]
        .as_str()
        .expect("a session id")
        .to_string();
    let session = Some(session.as_str());
    for domain in ["Page", "Runtime", "Log", "Network"] {
        browser.call(session, &format!("{domain}.enable"), json!({}));
    }
    browser.call(
        session,
        "Emulation.setDeviceMetricsOverride",
        json!({"width": 1200, "height": 900, "deviceScaleFactor": 1, "mobile": false}),
    );
    let url = format!("file://{}", page.display());
    let navigated = browser.call(session, "Page.navigate", json!({"url": url}));
    assert!(
        navigated["errorText"].is_null(),
        "{}",
        navigated["errorText"]
    );
    browser.wait_for("Page.loadEventFired");
    browser.drain(Duration::from_millis(500));

    let problems: Vec<String> = browser
        .events
        .iter()
        .filter_map(|event| {
            let params = &event["params"];
            match event["method"].as_str()? {
                "Runtime.consoleAPICalled"
                    if matches!(params["type"].as_str(), Some("error" | "assert")) =>
                {
                    Some(format!("console.{}: {}", params["type"], params["args"]))
                }
                "Runtime.exceptionThrown" => {
                    Some(format!("exception: {}", params["exceptionDetails"]))
                }
                "Log.entryAdded" if params["entry"]["level"] == json!("error") => {
                    Some(format!("log: {}", params["entry"]["text"]))
                }
                "Network.requestWillBeSent" => {
                    let url = params["request"]["url"].as_str().unwrap_or_default();
                    (!url.starts_with("file://")).then(|| format!("network request: {url}"))
                }
                "Network.loadingFailed" => Some(format!("load failed: {}", params["errorText"])),
                _ => None,
            }
        })
        .collect();
    assert!(problems.is_empty(), "{problems:#?}");

    let evaluated = browser.call(
        session,
        "Runtime.evaluate",
        json!({"expression": FIGURES_SCRIPT, "returnByValue": true}),
    );
    let figures: Vec<Value> = serde_json::from_str(
        evaluated["result"]["value"]
            .as_str()
            .expect("the figures as JSON"),
    )
    .expect("valid JSON");
    let expected = references(&std::fs::read_to_string(&page).expect("the page"));
    assert_eq!(figures.len(), expected.len(), "{figures:#?}");
    for figure in &figures {
        assert_eq!(figure["loaded"], json!(true), "{figure}");
        let size = |key: &str| figure[key].as_f64().unwrap_or(0.0);
        assert!(size("width") > 0.0 && size("height") > 0.0, "{figure}");
    }
    println!("{} figures rendered, no console error", figures.len());

    let metrics = browser.call(session, "Page.getLayoutMetrics", json!({}));
    let content = &metrics["cssContentSize"];
    let (width, height) = (
        content["width"].as_f64().unwrap_or(1200.0),
        content["height"].as_f64().unwrap_or(900.0),
    );
    let shot = browser.call(
        session,
        "Page.captureScreenshot",
        json!({
            "format": "png",
            "captureBeyondViewport": true,
            "clip": {"x": 0, "y": 0, "width": width, "height": height, "scale": 0.5}
        }),
    );
    let png = base64_decode(shot["data"].as_str().expect("the screenshot's data"));
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "a PNG");
    let screenshot = directory.join("screenshot.png");
    std::fs::write(&screenshot, &png).expect("the screenshot written");
    println!(
        "screenshot: {} ({} bytes, page {width}x{height} CSS px at half scale)",
        screenshot.display(),
        png.len()
    );
}
