//! The dashboard in a real browser: headless Chromium driven through
//! ChromeDriver (WebDriver), against a real server on port 0 with a token.
//!
//! One test walks what a person does: enter the token, upload a scene with
//! a texture through the form, watch the job reach 100 % and show its final
//! image, see a scene error with its file and line, follow a second job's
//! live preview, change its priority, cancel it, delete it, filter the
//! list, and submit a sequence from a folder with a frame pattern, watching
//! its filmstrip fill in, viewing one frame and downloading it and the tar. The job page's screenshot is kept as an artifact
//! (`target/tmp/dashboard.png`; `SUNFARM_UPDATE_SCREENSHOT=1` also writes
//! `docs/dashboard.png`).
//!
//! Needs `chromium` and `chromedriver` (Debian packages `chromium`,
//! `chromium-driver`; `.ci/run` installs them). Without them the test says so
//! loudly and skips, except in CI (the environment variable `CI` set, as
//! `.ci/run` and CI services do, and not `0` or `false`), where it fails.
//! `SUNFARM_CHROMIUM` / `SUNFARM_CHROMEDRIVER` override the paths.
use crate::common;

use common::*;
use fantoccini::{key::Key, Client, ClientBuilder, Locator};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use sunfarm::api::ApiConfig;

const TOKEN: &str = "e2e-secret-token";

/// Running in CI: `CI` is set to anything but empty, `0` or `false` (CI
/// services set `CI=true`; `.ci/run` sets `CI=1`). A missing browser then
/// fails the test instead of skipping it.
fn in_ci() -> bool {
    std::env::var("CI")
        .is_ok_and(|v| !matches!(v.trim().to_ascii_lowercase().as_str(), "" | "0" | "false"))
}

fn find_program(env: &str, names: &[&str]) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(env) {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    for dir in std::env::split_paths(&path) {
        for name in names {
            let candidate = dir.join(name);
            if candidate.is_file() {
                return Some(candidate);
            }
        }
    }
    None
}

/// A ChromeDriver process, killed on drop.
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

async fn start_driver(chromedriver: &Path) -> Driver {
    // ChromeDriver wants a port number: take a free one from the kernel.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let child = Command::new(chromedriver)
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("starting chromedriver");
    let driver = Driver {
        child,
        url: format!("http://127.0.0.1:{port}"),
    };
    let http = reqwest::Client::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        if let Ok(r) = http.get(format!("{}/status", driver.url)).send().await {
            if r.status() == 200 {
                return driver;
            }
        }
        assert!(Instant::now() < deadline, "chromedriver did not start");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

async fn open_browser(
    driver: &Driver,
    chromium: &Path,
    profile: &Path,
    downloads: &Path,
) -> Client {
    let args = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
        "--window-size=1280,900",
        "--lang=en-US",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([format!("--user-data-dir={}", profile.display())])
    .collect::<Vec<_>>();
    let caps = json!({
        "browserName": "chrome",
        "goog:chromeOptions": {
            "binary": chromium,
            "args": args,
            "prefs": {
                "download.default_directory": downloads,
                "download.prompt_for_download": false,
            },
        },
    });
    let caps = caps.as_object().unwrap().clone();
    ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
        .capabilities(caps)
        .connect(&driver.url)
        .await
        .expect("starting a Chromium session")
}

/// Evaluates `expr` in the page.
async fn js(browser: &Client, expr: &str) -> Value {
    browser
        .execute(&format!("return ({expr});"), vec![])
        .await
        .unwrap_or_else(|e| panic!("evaluating {expr}: {e}"))
}

/// Waits until `expr` is truthy in the page; returns its value.
async fn wait_js(browser: &Client, expr: &str, timeout: Duration) -> Value {
    let deadline = Instant::now() + timeout;
    loop {
        let v = js(browser, expr).await;
        let truthy = match &v {
            Value::Null => false,
            Value::Bool(b) => *b,
            Value::Number(n) => n.as_f64() != Some(0.0),
            Value::String(s) => !s.is_empty(),
            _ => true,
        };
        if truthy {
            return v;
        }
        if Instant::now() > deadline {
            let body = js(browser, "document.body.innerText").await;
            panic!(
                "timed out waiting for `{expr}`; page text:\n{}",
                body.as_str().unwrap_or("")
            );
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

async fn css(browser: &Client, selector: &str) -> fantoccini::elements::Element {
    browser
        .find(Locator::Css(selector))
        .await
        .unwrap_or_else(|e| panic!("finding {selector}: {e}"))
}

/// Runs `$op` on the element `$selector` names. The pages re-render rows on
/// live events, so an element found a moment ago may have been replaced: a
/// stale reference is found again (for up to 5 s) instead of failing.
macro_rules! on_element {
    ($browser:expr, $selector:expr, |$el:ident| $op:expr) => {{
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            let $el = css($browser, $selector).await;
            match $op.await {
                Ok(v) => break v,
                Err(fantoccini::error::CmdError::Standard(e))
                    if e.error == fantoccini::error::ErrorStatus::StaleElementReference
                        && Instant::now() < deadline =>
                {
                    tokio::time::sleep(Duration::from_millis(50)).await;
                }
                Err(e) => panic!("{}: {e}", $selector),
            }
        }
    }};
}

async fn click(browser: &Client, selector: &str) {
    on_element!(browser, selector, |el| el.click())
}

async fn text_of(browser: &Client, selector: &str) -> String {
    on_element!(browser, selector, |el| el.text())
}

fn save_png(path: &Path, png: &[u8]) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, png).unwrap();
    eprintln!("screenshot: {}", path.display());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dashboard_in_headless_chromium() {
    let (Some(chromium), Some(chromedriver)) = (
        find_program("SUNFARM_CHROMIUM", &["chromium", "chromium-browser"]),
        find_program("SUNFARM_CHROMEDRIVER", &["chromedriver"]),
    ) else {
        let missing = "chromium and chromedriver are not installed \
                       (apt-get install chromium chromium-driver)";
        assert!(
            !in_ci(),
            "dashboard_in_headless_chromium cannot run in CI (CI={:?}): {missing}",
            std::env::var("CI").unwrap_or_default()
        );
        eprintln!("\n!!!!!!!! SKIPPED dashboard_in_headless_chromium: {missing} !!!!!!!!\n");
        return;
    };
    let server = TestServer::start_with(
        |_| {},
        ApiConfig {
            token: Some(TOKEN.into()),
            ..ApiConfig::default()
        },
    )
    .await;
    // The example sequence under shot/ (its files as they are in the repo).
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/sequence");
    let mut shot: Vec<(String, Vec<u8>)> = ["orbit.inc.sc", "textures/brick.jpg"]
        .iter()
        .map(|f| f.to_string())
        .chain((1..=12).map(|n| format!("shot.{n:04}.sc")))
        .map(|f| {
            (
                format!("shot/{f}"),
                std::fs::read(example.join(&f)).unwrap(),
            )
        })
        .collect();
    shot.push(("shot/.hidden".into(), b"not sent".to_vec()));
    let (textured, checker) = (textured_scene(), checker_png());
    let mut listed: Vec<(&str, &[u8])> = vec![
        ("floor.sc", textured.as_bytes()),
        ("tex/checker.png", &checker),
        ("broken.sc", b"image {\n  resolution 64 abc\n}\n"),
        ("project/floor.sc", textured.as_bytes()),
        ("project/tex/checker.png", &checker),
        ("project/.hidden", b"not sent"),
    ];
    listed.extend(shot.iter().map(|(p, b)| (p.as_str(), &b[..])));
    let files = write_scene_folder(&listed);
    let profile = tempfile::tempdir().unwrap();
    let downloads = tempfile::tempdir().unwrap();
    let driver = start_driver(&chromedriver).await;
    let browser = open_browser(&driver, &chromium, profile.path(), downloads.path()).await;
    let result = walk_through(&browser, &server, files.path(), downloads.path()).await;
    if result.is_err() {
        if let Ok(png) = browser.screenshot().await {
            save_png(
                &Path::new(env!("CARGO_TARGET_TMPDIR")).join("dashboard-failure.png"),
                &png,
            );
        }
    }
    let _ = browser.close().await;
    drop(driver);
    server.stop().await;
    if let Err(panic) = result {
        std::panic::resume_unwind(panic);
    }
}

/// The steps; a panic is caught so the browser still closes.
async fn walk_through(
    browser: &Client,
    server: &TestServer,
    files: &Path,
    downloads: &Path,
) -> Result<(), Box<dyn std::any::Any + Send>> {
    use futures_util::FutureExt;
    std::panic::AssertUnwindSafe(steps(browser, server, files, downloads))
        .catch_unwind()
        .await
}

async fn steps(browser: &Client, server: &TestServer, files: &Path, downloads: &Path) {
    let long = Duration::from_secs(60);
    let short = Duration::from_secs(10);
    browser.goto(&server.url("/")).await.unwrap();
    assert_eq!(browser.title().await.unwrap(), "sunfarm");

    // Without the token the list answers 401 and the page asks for it.
    wait_js(browser, "!document.getElementById('notice').hidden", short).await;
    assert!(text_of(browser, "#notice").await.contains("API token"));
    // Keyboard only: type the token and press Enter.
    let token_input = css(browser, "#token").await;
    token_input
        .send_keys(&format!("{TOKEN}{}", char::from(Key::Enter)))
        .await
        .unwrap();
    wait_js(browser, "document.getElementById('notice').hidden", short).await;
    assert_eq!(
        js(browser, "localStorage.getItem('sunfarm.token')").await,
        TOKEN
    );
    assert!(text_of(browser, "#token-state").await.contains("saved"));

    // Upload the scene and its texture as separate files: the page guesses
    // the texture's path from the scene text.
    css(browser, "#scene-input")
        .await
        .send_keys(files.join("floor.sc").to_str().unwrap())
        .await
        .unwrap();
    css(browser, "#asset-input")
        .await
        .send_keys(files.join("tex/checker.png").to_str().unwrap())
        .await
        .unwrap();
    wait_js(
        browser,
        "document.querySelector('#asset-table tbody input')?.value === 'tex/checker.png'",
        short,
    )
    .await;
    css(browser, "#job-name-input")
        .await
        .send_keys("textured floor")
        .await
        .unwrap();
    click(browser, "#submit-button").await;

    // The form leads to the job page, which follows the job to the end.
    let hash = wait_js(
        browser,
        "location.hash.startsWith('#/jobs/') && location.hash",
        short,
    )
    .await;
    let id = hash
        .as_str()
        .unwrap()
        .trim_start_matches("#/jobs/")
        .to_string();
    wait_js(
        browser,
        "document.getElementById('job-view').dataset.status === 'completed'",
        long,
    )
    .await;
    assert_eq!(text_of(browser, "#job-percent").await, "100 %");
    assert_eq!(
        js(browser, "document.getElementById('job-progress').value").await,
        1.0
    );
    assert_eq!(text_of(browser, "#job-name").await, "textured floor");
    // The final image, decoded by the browser at the scene's size.
    wait_js(
        browser,
        "(() => { const i = document.getElementById('job-image'); \
         return i.dataset.kind === 'final' && i.complete && i.naturalWidth === 64 && i.naturalHeight === 48; })()",
        short,
    )
    .await;
    assert!(text_of(browser, "#image-caption")
        .await
        .contains("Final image"));
    let facts = text_of(browser, "#job-facts").await;
    assert!(facts.contains("64 × 48"), "{facts}");
    assert!(facts.contains(&id), "{facts}");
    // The render-cost heatmap of the finished job: every bucket drawn.
    click(browser, "#heatmap-toggle").await;
    wait_js(
        browser,
        "(() => { const c = document.getElementById('bucket-map'); \
         return !c.hidden && c.dataset.mode === 'heatmap' && c.dataset.done === '12'; })()",
        short,
    )
    .await;
    assert!(text_of(browser, "#bucket-legend")
        .await
        .contains("render time per bucket"));
    click(browser, "#heatmap-toggle").await;
    for (link, route) in [
        ("#download-exr", "image.exr"),
        ("#download-png", "image.png"),
    ] {
        let a = css(browser, link).await;
        assert!(a.is_displayed().await.unwrap(), "{link} hidden");
        let href = a.prop("href").await.unwrap().unwrap();
        assert_eq!(href, server.url(&format!("/v1/jobs/{id}/{route}")));
    }
    assert_eq!(
        css(browser, "#cancel-button")
            .await
            .prop("disabled")
            .await
            .unwrap()
            .as_deref(),
        Some("true")
    );
    // The server agrees, and the texture really went along: the floor is
    // not one flat colour.
    let job = server.job(&id).await;
    assert_eq!(job["status"], "completed");
    assert_eq!(job["name"], "textured floor");
    assert!(server.data_dir().join(format!("jobs/{id}")).exists());
    let (status, exr) = server.get_bytes(&format!("/v1/jobs/{id}/image.exr")).await;
    assert_eq!(status, 200);
    let (_, _, pixels) = decode_exr(&exr);
    let reference = reference_render(&files.join("floor.sc"));
    assert_eq!(
        pixels, reference.2,
        "served image differs from a local render"
    );

    // The download link, token and all: the saved file is the served EXR.
    click(browser, "#download-exr").await;
    let saved = downloads.join("textured floor.exr");
    let deadline = Instant::now() + short;
    while std::fs::read(&saved).ok().as_deref() != Some(&exr[..]) {
        assert!(
            Instant::now() < deadline,
            "no download; folder holds {:?}",
            std::fs::read_dir(downloads).unwrap().collect::<Vec<_>>()
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }

    let shot = browser.screenshot().await.unwrap();
    assert!(shot.starts_with(b"\x89PNG"));
    save_png(
        &Path::new(env!("CARGO_TARGET_TMPDIR")).join("dashboard.png"),
        &shot,
    );
    if std::env::var_os("SUNFARM_UPDATE_SCREENSHOT").is_some() {
        save_png(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/dashboard.png"),
            &shot,
        );
    }

    // Back to the list (a real link), where the job is listed as completed.
    click(browser, "a[href='#/']").await;
    let row = format!("#jobs tr[data-id='{id}']");
    wait_js(
        browser,
        &format!("document.querySelector(\"{row}\")?.dataset.status === 'completed'"),
        short,
    )
    .await;
    assert!(text_of(browser, &row).await.contains("100 %"));
    // Its thumbnail is the preview.
    wait_js(
        browser,
        &format!("document.querySelector(\"{row} img.thumb\")?.naturalWidth > 0"),
        short,
    )
    .await;

    // A scene error shows its file, line and column.
    css(browser, "#scene-input")
        .await
        .send_keys(files.join("broken.sc").to_str().unwrap())
        .await
        .unwrap();
    click(browser, "#submit-button").await;
    let error = wait_js(
        browser,
        "!document.getElementById('upload-error').hidden && document.getElementById('upload-error').textContent",
        short,
    )
    .await;
    let error = error.as_str().unwrap();
    assert!(error.starts_with("broken.sc:2:17: "), "{error}");
    assert!(error.contains("abc"), "{error}");
    assert!(js(browser, "location.hash").await.as_str().unwrap() != format!("#/jobs/{id}"));
    let list_shot = browser.screenshot().await.unwrap();
    save_png(
        &Path::new(env!("CARGO_TARGET_TMPDIR")).join("dashboard-list.png"),
        &list_shot,
    );

    // The folder picker: the scene and every file under its folder, with
    // paths relative to it (hidden files left out).
    css(browser, "#folder-input")
        .await
        .send_keys(files.join("project").to_str().unwrap())
        .await
        .unwrap();
    let paths = wait_js(
        browser,
        "[...document.querySelectorAll('#asset-table tbody input')].map((i) => i.value).join(',')",
        short,
    )
    .await;
    assert_eq!(paths, "tex/checker.png");
    assert_eq!(
        js(browser, "document.getElementById('folder-scene').value").await,
        "project/floor.sc"
    );
    assert_eq!(
        js(browser, "document.getElementById('upload-error').hidden").await,
        true
    );
    click(browser, "#submit-button").await;
    let hash = wait_js(
        browser,
        "location.hash.startsWith('#/jobs/') && location.hash",
        short,
    )
    .await;
    let folder_id = hash
        .as_str()
        .unwrap()
        .trim_start_matches("#/jobs/")
        .to_string();
    wait_js(
        browser,
        "document.getElementById('job-view').dataset.status === 'completed'",
        long,
    )
    .await;
    let job = server.job(&folder_id).await;
    assert_eq!(job["name"], "floor.sc");
    let uploaded = server.data_dir().join(format!("jobs/{folder_id}/scene"));
    assert!(uploaded.join("tex/checker.png").is_file());
    assert!(!uploaded.join(".hidden").exists());
    click(browser, "a[href='#/']").await;

    // A second, slower job: follow its live preview, raise its priority, cancel it.
    // 960x720 at 256 samples per pixel: tens of seconds on two threads, so
    // it is still rendering when the test cancels it a few buckets in.
    let slow_scene = scene_with_floor(960, 720, (4, 4), "diff 0.5 0.5 0.5");
    let slow = server.submit_ok(&slow_scene, "?name=slow").await;
    let slow_id = slow["id"].as_str().unwrap().to_string();
    let slow_row = format!("#jobs tr[data-id='{slow_id}'] a");
    wait_js(
        browser,
        &format!("document.querySelector(\"{slow_row}\")"),
        short,
    )
    .await;
    click(browser, &slow_row).await;
    wait_js(
        browser,
        "document.getElementById('job-view').dataset.status === 'rendering'",
        long,
    )
    .await;
    // Buckets arrive over the event stream and the preview fills in.
    let done = wait_js(
        browser,
        "(() => { const i = document.getElementById('job-image'); \
         const m = document.getElementById('job-facts').textContent.match(/Buckets(\\d+) of/); \
         return i.dataset.kind === 'preview' && i.naturalWidth === 960 && m && Number(m[1]) >= 2 && Number(m[1]); })()",
        long,
    )
    .await;
    assert!(done.as_f64().unwrap() >= 2.0);
    // ...and keeps filling in: a later preview holds more buckets.
    let caption_buckets = "Number((document.getElementById('image-caption').textContent.match(/Preview: (\\d+) of/) || [])[1] || 0)";
    let first = wait_js(browser, caption_buckets, short)
        .await
        .as_f64()
        .unwrap();
    wait_js(browser, &format!("{caption_buckets} > {first}"), long).await;
    let percent = text_of(browser, "#job-percent").await;
    assert_ne!(percent, "100 %");
    let priority = css(browser, "#job-priority").await;
    priority.clear().await.unwrap();
    priority.send_keys("80").await.unwrap();
    click(browser, "#priority-form button").await;
    wait_js(
        browser,
        "document.getElementById('job-facts').textContent.includes('Priority80')",
        short,
    )
    .await;
    assert_eq!(server.job(&slow_id).await["priority"], 80);

    // The live bucket map shows the buckets rendering and on which worker;
    // the ETA shows once buckets are done.
    let map = wait_js(
        browser,
        "(() => { const c = document.getElementById('bucket-map'); \
         return !c.hidden && c.dataset.mode === 'live' && Number(c.dataset.rendering) > 0 && \
         document.getElementById('bucket-legend').textContent; })()",
        long,
    )
    .await;
    assert!(map.as_str().unwrap().contains("serve:"), "{map}");
    wait_js(
        browser,
        "/\\d+ (s|min|h)/.test(document.getElementById('job-eta')?.textContent || '')",
        long,
    )
    .await;
    // Pause holds it, resume goes on.
    click(browser, "#pause-button").await;
    wait_js(
        browser,
        "document.getElementById('job-view').dataset.status === 'paused' && \
         document.getElementById('resume-button').disabled === false && \
         document.getElementById('pause-button').disabled === true",
        short,
    )
    .await;
    assert_eq!(server.job(&slow_id).await["status"], "paused");
    click(browser, "#resume-button").await;
    wait_js(
        browser,
        "document.getElementById('job-view').dataset.status === 'rendering'",
        short,
    )
    .await;
    assert_eq!(server.job(&slow_id).await["status"], "rendering");

    click(browser, "#cancel-button").await;
    wait_js(
        browser,
        "document.getElementById('job-view').dataset.status === 'canceled'",
        short,
    )
    .await;
    let canceled = server.job(&slow_id).await;
    assert_eq!(canceled["status"], "canceled");
    assert!(canceled["buckets_done"].as_i64() < canceled["buckets_total"].as_i64());
    assert!(!css(browser, "#download-exr")
        .await
        .is_displayed()
        .await
        .unwrap());
    // Requeued from the page, then canceled again.
    click(browser, "#requeue-button").await;
    wait_js(
        browser,
        "['queued', 'rendering'].includes(document.getElementById('job-view').dataset.status)",
        short,
    )
    .await;
    assert_eq!(server.job(&slow_id).await["attempts"], 2);
    click(browser, "#cancel-button").await;
    wait_js(
        browser,
        "document.getElementById('job-view').dataset.status === 'canceled'",
        short,
    )
    .await;

    // Delete it through the confirmation dialog; the page returns to the list.
    click(browser, "#delete-button").await;
    wait_js(
        browser,
        "document.getElementById('delete-dialog').open",
        short,
    )
    .await;
    click(browser, "#delete-confirm").await;
    wait_js(browser, "location.hash === '#/'", short).await;
    wait_js(
        browser,
        "document.getElementById('notice').textContent === 'Job deleted.'",
        short,
    )
    .await;
    let (status, _) = server.get_bytes(&format!("/v1/jobs/{slow_id}")).await;
    assert_eq!(status, 404);
    wait_js(
        browser,
        &format!("!document.querySelector(\"#jobs tr[data-id='{slow_id}']\")"),
        short,
    )
    .await;

    // The status filter.
    css(browser, "#status-filter")
        .await
        .select_by_value("canceled")
        .await
        .unwrap();
    wait_js(
        browser,
        "!document.getElementById('jobs-empty').hidden",
        short,
    )
    .await;
    css(browser, "#status-filter")
        .await
        .select_by_value("completed")
        .await
        .unwrap();
    wait_js(
        browser,
        &format!(
            "(() => {{ const rows = [...document.querySelectorAll('#jobs tbody tr')]; \
             return rows.length === 2 && rows.every((r) => r.dataset.status === 'completed') && \
             rows[0].dataset.id === '{folder_id}' && rows[1].dataset.id === '{id}'; }})()"
        ),
        short,
    )
    .await;
    sequence_steps(browser, server, files, downloads).await;
    workers_page(browser, server).await;
}

/// A sequence from the upload form (a folder, a pattern, a frame set): the
/// job page shows a filmstrip whose frames fill in as they finish, a viewer
/// for the picked frame, and downloads of that frame and of every frame.
async fn sequence_steps(browser: &Client, server: &TestServer, files: &Path, downloads: &Path) {
    let (long, short) = (Duration::from_secs(90), Duration::from_secs(10));
    browser.goto(&server.url("/#/")).await.unwrap();
    css(browser, "#pattern-input")
        .await
        .send_keys("shot.####.sc")
        .await
        .unwrap();
    css(browser, "#frames-input")
        .await
        .send_keys("1-3")
        .await
        .unwrap();
    css(browser, "#folder-input")
        .await
        .send_keys(files.join("shot").to_str().unwrap())
        .await
        .unwrap();
    click(browser, "#submit-button").await;
    let hash = wait_js(
        browser,
        "location.hash.startsWith('#/jobs/') && location.hash",
        short,
    )
    .await;
    let id = hash
        .as_str()
        .unwrap()
        .trim_start_matches("#/jobs/")
        .to_string();
    let job = server.job(&id).await;
    assert_eq!(job["frames"]["count"], 3, "{job}");
    assert!(!server
        .data_dir()
        .join(format!("jobs/{id}/scene/.hidden"))
        .exists());
    wait_js(
        browser,
        "document.querySelectorAll('#filmstrip li').length === 3",
        short,
    )
    .await;
    // Every frame turns done with its thumbnail, without a reload.
    wait_js(
        browser,
        "(() => { const li = [...document.querySelectorAll('#filmstrip li')]; \
         return li.length === 3 && li.every((l) => l.dataset.status === 'done' && \
         l.querySelector('img').src.startsWith('blob:') && \
         l.querySelector('progress').value === 1); })()",
        long,
    )
    .await;
    assert!(text_of(browser, "#frames-count").await.contains("3 of 3"));
    // The viewer shows the picked frame; the downloads follow it.
    click(browser, "#filmstrip li[data-frame='2'] button").await;
    wait_js(
        browser,
        "(() => { const i = document.getElementById('job-image'); \
         return i.dataset.frame === '2' && i.dataset.kind === 'final'; })()",
        short,
    )
    .await;
    // The bucket map follows the picked frame: its heatmap covers that
    // frame's buckets, drawn over that frame's image.
    let frame_buckets = server
        .get_json(&format!("/v1/jobs/{id}/buckets?frame=2"))
        .await["buckets"]
        .as_array()
        .unwrap()
        .len();
    assert!(frame_buckets > 0);
    click(browser, "#heatmap-toggle").await;
    wait_js(
        browser,
        &format!(
            "(() => {{ const c = document.getElementById('bucket-map'); \
             return !c.hidden && c.dataset.mode === 'heatmap' && c.dataset.frame === '2' && \
             c.dataset.done === '{frame_buckets}'; }})()"
        ),
        short,
    )
    .await;
    click(browser, "#heatmap-toggle").await;
    let href = js(browser, "document.getElementById('download-exr').href").await;
    assert!(
        href.as_str()
            .unwrap()
            .ends_with(&format!("/v1/jobs/{id}/frames/2/image.exr")),
        "{href}"
    );
    assert_eq!(
        js(browser, "document.getElementById('download-tar').hidden").await,
        false
    );
    let (status, exr) = server
        .get_bytes(&format!("/v1/jobs/{id}/frames/2/image.exr"))
        .await;
    assert_eq!(status, 200);
    click(browser, "#download-exr").await;
    let saved = downloads.join("shot.0002.exr");
    let deadline = Instant::now() + short;
    while std::fs::read(&saved).ok().as_deref() != Some(&exr[..]) {
        assert!(
            Instant::now() < deadline,
            "no frame download; folder holds {:?}",
            std::fs::read_dir(downloads).unwrap().collect::<Vec<_>>()
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    click(browser, "#download-tar").await;
    let tar = downloads.join("shot.tar");
    let (_, served) = server.get_bytes(&format!("/v1/jobs/{id}/images.tar")).await;
    let deadline = Instant::now() + short;
    while std::fs::read(&tar).ok().as_deref() != Some(&served[..]) {
        assert!(Instant::now() < deadline, "no tar download");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let shot = browser.screenshot().await.unwrap();
    save_png(
        &Path::new(env!("CARGO_TARGET_TMPDIR")).join("dashboard-sequence.png"),
        &shot,
    );
}

/// The farm summary header and the live workers page: drain the server's
/// pool, see a job wait, undrain it and watch it render.
async fn workers_page(browser: &Client, server: &TestServer) {
    let long = Duration::from_secs(60);
    let short = Duration::from_secs(10);
    wait_js(
        browser,
        "document.getElementById('sum-workers').textContent.includes('1 idle') && \
         /\\d+ completed/.test(document.getElementById('sum-jobs').textContent)",
        short,
    )
    .await;
    click(browser, "a[href='#/workers']").await;
    wait_js(
        browser,
        "!document.getElementById('workers-view').hidden",
        short,
    )
    .await;
    let listed = server.get_json("/v1/workers").await;
    let me = listed["workers"][0]["id"].as_str().unwrap().to_string();
    let row = format!("#workers tr[data-id='{me}']");
    let status =
        |want: &str| format!("document.querySelector(\"{row}\")?.dataset.status === '{want}'");
    wait_js(browser, &status("idle"), short).await;
    let text = text_of(browser, &row).await;
    assert!(text.contains("serve") && text.contains("Drain"), "{text}");
    click(browser, &format!("{row} button")).await;
    wait_js(browser, &status("draining"), short).await;
    assert_eq!(
        server.get_json("/v1/workers").await["workers"][0]["draining"],
        true
    );
    // Drained: a new job waits.
    let held = server
        .submit_ok(
            &scene_with_floor(480, 360, (2, 3), "diff 0.5 0.5 0.5"),
            "?name=held",
        )
        .await;
    let held_id = held["id"].as_str().unwrap().to_string();
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert_eq!(server.job(&held_id).await["buckets_done"], 0);
    assert!(text_of(browser, &row).await.contains("Undrain"));
    click(browser, &format!("{row} button")).await;
    // Live: the page sees the pool start rendering the held job, then idle.
    wait_js(browser, &status("rendering"), long).await;
    server.wait_status(&held_id, "completed").await;
    wait_js(browser, &status("idle"), short).await;
    click(browser, "a[href='#/']").await;
    wait_js(
        browser,
        "!document.getElementById('list-view').hidden",
        short,
    )
    .await;
}

/// With a users file: the page names the signed-in user and role, shows
/// usage against the quotas, and hides what the role may not do (a viewer
/// neither submits nor changes jobs; a submitter does both).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dashboard_shows_the_user_and_hides_what_the_role_cannot_do() {
    let (Some(chromium), Some(chromedriver)) = (
        find_program("SUNFARM_CHROMIUM", &["chromium", "chromium-browser"]),
        find_program("SUNFARM_CHROMEDRIVER", &["chromedriver"]),
    ) else {
        assert!(!in_ci(), "chromium and chromedriver are needed in CI");
        eprintln!(
            "\n!!!!!!!! SKIPPED dashboard_shows_the_user…: no chromium/chromedriver !!!!!!!!\n"
        );
        return;
    };
    let users = tempfile::tempdir().unwrap();
    let path = common::users::write_users(
        users.path(),
        &common::users::entry("sam", "submitter", "tok-sam", "max_active_jobs = 5"),
    );
    let server =
        TestServer::start_with(|f| f.threads = 0, common::users::api_with_users(&path)).await;
    let job: Value = server
        .client
        .post(server.url("/v1/jobs"))
        .bearer_auth("tok-sam")
        .header("content-type", "text/plain")
        .body(tiny_scene())
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let id = job["id"].as_str().unwrap().to_string();
    let profile = tempfile::tempdir().unwrap();
    let downloads = tempfile::tempdir().unwrap();
    let driver = start_driver(&chromedriver).await;
    let browser = open_browser(&driver, &chromium, profile.path(), downloads.path()).await;
    let short = Duration::from_secs(10);
    let result = {
        use futures_util::FutureExt;
        std::panic::AssertUnwindSafe(async {
            for (token, name, role, may_change) in [
                (common::users::token_of("vic"), "vic", "viewer", false),
                ("tok-sam", "sam", "submitter", true),
            ] {
                browser.goto(&server.url("/")).await.unwrap();
                js(
                    &browser,
                    &format!("localStorage.setItem('sunfarm.token', '{token}')"),
                )
                .await;
                browser
                    .goto(&server.url(&format!("/#/jobs/{id}")))
                    .await
                    .unwrap();
                browser.refresh().await.unwrap();
                wait_js(&browser, "!document.getElementById('whoami').hidden", short).await;
                let who = text_of(&browser, "#whoami").await;
                assert!(who.contains(name) && who.contains(role), "{who}");
                if role == "submitter" {
                    assert!(who.contains("active jobs 1 of 5"), "{who}");
                }
                wait_js(
                    &browser,
                    "document.getElementById('job-name').textContent",
                    short,
                )
                .await;
                for id in ["upload", "cancel-button", "delete-button", "priority-form"] {
                    let hidden =
                        js(&browser, &format!("document.getElementById('{id}').hidden")).await;
                    assert_eq!(hidden, Value::Bool(!may_change), "{role}: #{id}");
                }
            }
        })
        .catch_unwind()
        .await
    };
    let _ = browser.close().await;
    drop(driver);
    server.stop().await;
    if let Err(panic) = result {
        std::panic::resume_unwind(panic);
    }
}
