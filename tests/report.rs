//! `verisph report` (issue 14): one self-contained HTML page, opened in headless Chromium
//! (Debian's `chromium`; `.ci/run` installs it). The page's inline script records on `<body>`
//! how many images decoded and how many case rows rendered; `--dump-dom` reads them back after
//! the load event, and `--screenshot` must give a non-blank picture.

use std::process::Command;

fn chromium() -> &'static str {
    for c in ["chromium", "chromium-browser", "google-chrome"] {
        if Command::new(c)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
        {
            return c;
        }
    }
    panic!("tests/report.rs needs Chromium: `apt-get install chromium` (.ci/run installs it)");
}

fn attr(dom: &str, name: &str) -> usize {
    let key = format!("{name}=\"");
    let at = dom
        .find(&key)
        .unwrap_or_else(|| panic!("no {name} on <body>: the load script did not run"));
    let rest = &dom[at + key.len()..];
    rest[..rest.find('"').unwrap()].parse().unwrap()
}

#[test]
fn the_report_renders_in_a_browser_with_every_image_and_row() {
    let dir = std::env::temp_dir().join(format!("verisph-report-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    let html = dir.join("report.html");
    let names = ["kernel.published", "catenary.spacing"];
    let o = Command::new(env!("CARGO_BIN_EXE_verisph"))
        .arg("report")
        .args(names)
        .args(["--quick", "--out"])
        .arg(&html)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    println!("{out}");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    let cases = verisph::verify::select(verisph::verify::all_cases().unwrap(), &names)
        .unwrap()
        .len();
    let figures: usize = verisph::paper::figures()
        .unwrap()
        .iter()
        .map(|(_, s)| s.figs.len())
        .sum();
    let text = std::fs::read_to_string(&html).unwrap();
    // Self-contained: no reference to another file or address.
    assert!(
        !text.contains("src=\"http")
            && !text.contains("src=\"file")
            && !text.contains("href=\"http")
    );
    let url = format!("file://{}", html.display());
    let browser = chromium();
    let dom = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--dump-dom",
            &url,
        ])
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&dom.stdout);
    let (loaded, broken, rows) = (
        attr(&dom, "data-images-loaded"),
        attr(&dom, "data-images-broken"),
        attr(&dom, "data-case-rows"),
    );
    println!("Chromium: {loaded} images decoded, {broken} broken, {rows} case rows ({cases} cases, {figures} figures)");
    assert_eq!((loaded, broken, rows), (figures, 0, cases));
    assert!(
        dom.contains("<h2>Errata</h2>") && dom.matches("<tr class=\"erratum pass\">").count() >= 12
    );
    let shot = dir.join("shot.png");
    let st = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--window-size=1400,2400",
        ])
        .arg(format!("--screenshot={}", shot.display()))
        .arg(&url)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let img = image::open(&shot).unwrap().to_rgb8();
    let colours: std::collections::HashSet<[u8; 3]> =
        img.pixels().step_by(5).map(|p| p.0).collect();
    println!(
        "screenshot {}×{}, {} colours",
        img.width(),
        img.height(),
        colours.len()
    );
    assert!(img.width() == 1400 && colours.len() > 50);
    std::fs::remove_dir_all(&dir).ok();
}
