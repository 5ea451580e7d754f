//! `verisph report`: one self-contained HTML page (images embedded as data URIs, no external
//! file or script) with the verification table — every selected case, its measured figure,
//! bound, verdict and detail, grouped by family —, the dissertation's figures and the errata,
//! so that a reader can check the whole toolkit in one place. A small inline script records on
//! `<body>` how many images decoded (`data-images-loaded`, `data-images-broken`) and how many
//! case rows rendered (`data-case-rows`), which the browser test reads back.

use super::errata;
use crate::error::Result;
use crate::verify::{all_cases, run_cases, select, CaseResult};
use base64::Engine as _;
use std::fmt::Write as _;
use std::path::Path;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The family of a case: its name up to the first dot (`kernel`, `ops`, `solver`, ...).
pub fn family(name: &str) -> &str {
    name.split(['.', '[']).next().unwrap_or(name)
}

/// What the page holds.
#[derive(Clone, Debug, Default)]
pub struct Summary {
    pub cases: usize,
    pub failed: usize,
    pub figures: usize,
    pub errata: usize,
}

/// Build the page: run the cases whose names contain one of `names` (all when empty; `full`
/// for their full-resolution versions), make the figures into `figures_dir` (`quick` for the
/// coarse runs) and run the errata's cases.
pub fn html(
    names: &[String],
    full: bool,
    quick: bool,
    figures_dir: &Path,
    mut progress: impl FnMut(&str),
) -> Result<(String, Summary)> {
    let cases = select(all_cases()?, names)?;
    let report = run_cases(&cases, full, |r| {
        progress(&format!(
            "{} {}",
            if r.passed { "pass" } else { "FAIL" },
            r.name
        ))
    });
    let made = super::make(&[], quick, figures_dir, &mut progress)?;
    let rows = errata::rows(|r| progress(&format!("erratum case {}", r.name)))?;
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>verisph report</title><style>\
         body{{font-family:sans-serif;margin:2em;max-width:1400px}}\
         table{{border-collapse:collapse;margin:0.5em 0 1.5em 0;font-size:13px}}\
         td,th{{border:1px solid #bbb;padding:3px 6px;vertical-align:top}}\
         th{{background:#eee}} tr.fail td{{background:#fdd}} td.num{{text-align:right;white-space:nowrap}}\
         figure{{margin:1em 0}} img{{max-width:100%;border:1px solid #ddd}}\
         </style></head>\n<body>\n<h1>verisph report</h1>\n<p>{} verification cases: {} passed, {} failed{}. \
         {} figures of the dissertation ({}), {} errata cases. Made by <code>verisph report</code>; \
         the cases are those of <code>verification/*.toml</code>, the figures those of \
         <code>paper/figures/</code>, the errata those of <code>paper/errata.toml</code>.</p>\n",
        report.cases.len(),
        report.passed,
        report.failed,
        if names.is_empty() {
            String::new()
        } else {
            format!(" (cases matching {})", esc(&names.join(", ")))
        },
        made.len(),
        if quick { "--quick runs" } else { "full runs" },
        rows.len()
    );
    s.push_str("<h2>Verification cases</h2>\n");
    let mut families: Vec<&str> = report.cases.iter().map(|r| family(&r.name)).collect();
    families.dedup();
    let mut seen = std::collections::BTreeSet::new();
    families.retain(|f| seen.insert(*f));
    for fam in families {
        let in_family: Vec<&CaseResult> = report
            .cases
            .iter()
            .filter(|r| family(&r.name) == fam)
            .collect();
        let failed = in_family.iter().filter(|r| !r.passed).count();
        let _ = write!(
            s,
            "<h3 id=\"family-{0}\">{0} ({1} cases, {2} failed)</h3>\n<table class=\"cases\">\
             <tr><th>case</th><th>measured</th><th>bound</th><th>verdict</th><th>detail</th></tr>\n",
            esc(fam),
            in_family.len(),
            failed
        );
        for r in in_family {
            let _ = writeln!(
                s,
                "<tr class=\"case {}\"><td><code>{}</code></td><td class=\"num\">{}</td><td class=\"num\">{}</td><td>{}</td><td>{}</td></tr>",
                if r.passed { "pass" } else { "fail" },
                esc(&r.name),
                crate::verify::fmt_num(r.measured),
                crate::verify::fmt_num(r.bound),
                if r.passed { "pass" } else { "FAIL" },
                esc(&r.detail)
            );
        }
        s.push_str("</table>\n");
    }
    s.push_str("<h2>Figures of the dissertation</h2>\n");
    for m in &made {
        let png = m.stem.with_extension("png");
        let bytes = std::fs::read(&png).map_err(|e| crate::error::Error::Io {
            path: png.display().to_string(),
            source: e,
        })?;
        let _ = writeln!(
            s,
            "<figure id=\"fig-{}\"><img alt=\"Fig. {}\" src=\"data:image/png;base64,{}\"><figcaption>{}</figcaption></figure>",
            m.fig,
            m.fig,
            base64::engine::general_purpose::STANDARD.encode(&bytes),
            esc(&m.title)
        );
    }
    s.push_str(
        "<h2>Errata</h2>\n<table class=\"errata\"><tr><th>equation</th><th>topic</th><th>printed</th>\
         <th>correct</th><th>case</th><th>measured</th><th>bound</th><th>verdict</th><th>detail</th></tr>\n",
    );
    for row in &rows {
        let (e, r) = (&row.erratum, &row.result);
        let _ = writeln!(
            s,
            "<tr class=\"erratum {}\"><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td><code>{}</code></td><td class=\"num\">{}</td><td class=\"num\">{}</td><td>{}</td><td>{}</td></tr>",
            if r.passed { "pass" } else { "fail" },
            esc(&e.equation),
            esc(&e.topic),
            esc(&e.printed),
            esc(&e.correct),
            esc(&r.name),
            crate::verify::fmt_num(r.measured),
            crate::verify::fmt_num(r.bound),
            if r.passed { "refuted" } else { "case FAILS" },
            esc(&format!("{}. {}", e.reading, r.detail))
        );
    }
    s.push_str("</table>\n");
    s.push_str(
        "<script>window.addEventListener('load',function(){var im=document.images,ok=0,bad=0;\
         for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0){ok++}else{bad++}}\
         var b=document.body;b.setAttribute('data-images-loaded',ok);b.setAttribute('data-images-broken',bad);\
         b.setAttribute('data-case-rows',document.querySelectorAll('table.cases tr.case').length);});</script>\n\
         </body></html>\n",
    );
    let summary = Summary {
        cases: report.cases.len(),
        failed: report.failed,
        figures: made.len(),
        errata: rows.len(),
    };
    Ok((s, summary))
}
