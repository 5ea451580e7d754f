//! Drawing a paper figure (PNG and SVG from the same description) and the CSV of the data
//! behind it. A figure is panels side by side; a panel holds lines, marker sets, particles
//! coloured by a value (with a colour bar), a heat map, circles, shaded cells and vertical marks.

use crate::error::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    Line,
    Dashed,
    /// Filled circles of this radius in pixels.
    Markers(u32),
}

#[derive(Clone, Debug)]
pub struct Series {
    pub name: String,
    pub points: Vec<[f64; 2]>,
    pub style: Style,
    /// A fixed colour (RGB) instead of the palette's next.
    pub color: Option<(u8, u8, u8)>,
}

impl Series {
    pub fn line(name: impl Into<String>, points: Vec<[f64; 2]>) -> Self {
        Series {
            name: name.into(),
            points,
            style: Style::Line,
            color: None,
        }
    }
    pub fn markers(name: impl Into<String>, points: Vec<[f64; 2]>, r: u32) -> Self {
        Series {
            name: name.into(),
            points,
            style: Style::Markers(r),
            color: None,
        }
    }
    pub fn colored(mut self, c: (u8, u8, u8)) -> Self {
        self.color = Some(c);
        self
    }
    pub fn dashed(mut self) -> Self {
        self.style = Style::Dashed;
        self
    }
}

/// Points coloured by a value, with a colour bar.
#[derive(Clone, Debug)]
pub struct Coloured {
    pub name: String,
    /// (x, y, value).
    pub points: Vec<[f64; 3]>,
    pub label: String,
    pub range: (f64, f64),
    pub radius: u32,
}

/// Values on a regular grid over [x0, x1] × [y0, y1] (row-major, y outer).
#[derive(Clone, Debug)]
pub struct Heat {
    pub nx: usize,
    pub ny: usize,
    pub x: (f64, f64),
    pub y: (f64, f64),
    pub values: Vec<f64>,
    pub label: String,
}

#[derive(Clone, Debug, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub coloured: Option<Coloured>,
    pub heat: Option<Heat>,
    /// Circles (centre, radius in data units), drawn as outlines.
    pub circles: Vec<([f64; 2], f64)>,
    /// Shaded rectangles (lo, hi).
    pub cells: Vec<([f64; 2], [f64; 2])>,
    /// Grid lines at these x and y values.
    pub grid: Option<(Vec<f64>, Vec<f64>)>,
    /// Vertical marks (label, x).
    pub vlines: Vec<(String, f64)>,
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    /// Same scale on both axes (geometry, particles).
    pub equal: bool,
}

#[derive(Clone, Debug)]
pub struct Figure {
    pub title: String,
    pub panels: Vec<Panel>,
}

fn plot_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Plot {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

const PANEL_W: u32 = 620;
const PANEL_H: u32 = 500;

fn size(fig: &Figure) -> (u32, u32) {
    (PANEL_W * fig.panels.len().max(1) as u32, PANEL_H + 40)
}

/// Write `stem.png`, `stem.svg` and `stem.csv` (each atomically).
pub fn write(stem: &Path, fig: &Figure) -> Result<()> {
    crate::plot::register_font();
    let (w, h) = size(fig);
    let png = stem.with_extension("png");
    let tmp = stem.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, (w, h)).into_drawing_area();
        draw(&root, fig).map_err(|e| plot_err(&png, e))?;
        root.present().map_err(|e| plot_err(&png, e))?;
    }
    std::fs::rename(&tmp, &png).map_err(|e| Error::Io {
        path: png.display().to_string(),
        source: e,
    })?;
    let svg_path = stem.with_extension("svg");
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        draw(&root, fig).map_err(|e| plot_err(&svg_path, e))?;
        root.present().map_err(|e| plot_err(&svg_path, e))?;
    }
    crate::output::write_atomic(&svg_path, svg.as_bytes())?;
    crate::output::write_atomic(&stem.with_extension("csv"), csv(fig).as_bytes())
}

/// The data behind the figure: one row per plotted point.
pub fn csv(fig: &Figure) -> String {
    let mut s = String::from("panel,series,x,y,value\n");
    for (k, p) in fig.panels.iter().enumerate() {
        let name = |n: &str| n.replace(',', ";");
        for se in &p.series {
            for q in &se.points {
                let _ = writeln!(s, "{k},{},{:e},{:e},", name(&se.name), q[0], q[1]);
            }
        }
        if let Some(c) = &p.coloured {
            for q in &c.points {
                let _ = writeln!(s, "{k},{},{:e},{:e},{:e}", name(&c.name), q[0], q[1], q[2]);
            }
        }
        if let Some(hm) = &p.heat {
            for j in 0..hm.ny {
                for i in 0..hm.nx {
                    let (x, y) = heat_node(hm, i, j);
                    let _ = writeln!(
                        s,
                        "{k},{},{x:e},{y:e},{:e}",
                        name(&hm.label),
                        hm.values[j * hm.nx + i]
                    );
                }
            }
        }
    }
    s
}

fn heat_node(hm: &Heat, i: usize, j: usize) -> (f64, f64) {
    let fx = |a: f64, b: f64, k: usize, n: usize| a + (b - a) * k as f64 / (n.max(2) - 1) as f64;
    (fx(hm.x.0, hm.x.1, i, hm.nx), fx(hm.y.0, hm.y.1, j, hm.ny))
}

fn rgb(c: (u8, u8, u8)) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

fn bounds(p: &Panel) -> ((f64, f64), (f64, f64)) {
    let mut xs = (f64::INFINITY, f64::NEG_INFINITY);
    let mut ys = (f64::INFINITY, f64::NEG_INFINITY);
    let mut add = |x: f64, y: f64| {
        if x.is_finite() && y.is_finite() {
            xs = (xs.0.min(x), xs.1.max(x));
            ys = (ys.0.min(y), ys.1.max(y));
        }
    };
    for s in &p.series {
        for q in &s.points {
            add(q[0], q[1]);
        }
    }
    if let Some(c) = &p.coloured {
        for q in &c.points {
            add(q[0], q[1]);
        }
    }
    if let Some(h) = &p.heat {
        add(h.x.0, h.y.0);
        add(h.x.1, h.y.1);
    }
    for (c, r) in &p.circles {
        add(c[0] - r, c[1] - r);
        add(c[0] + r, c[1] + r);
    }
    for (lo, hi) in &p.cells {
        add(lo[0], lo[1]);
        add(hi[0], hi[1]);
    }
    for (_, x) in &p.vlines {
        add(*x, 0.0);
    }
    if !xs.0.is_finite() {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    let pad = |(a, b): (f64, f64)| {
        let d = (b - a).abs().max(1e-12 * a.abs().max(b.abs()).max(1.0));
        (a - 0.04 * d, b + 0.04 * d)
    };
    let (mut x, mut y) = (pad(xs), pad(ys));
    // Room for the legend above the data of a line plot (it sits in the upper right).
    let named = p.series.iter().any(|s| !s.name.is_empty()) || !p.vlines.is_empty();
    if named && !p.equal {
        y.1 += 0.3 * (y.1 - y.0);
    }
    if let Some(r) = p.x_range {
        x = r;
    }
    if let Some(r) = p.y_range {
        y = r;
    }
    if p.equal {
        // Widen the shorter side so one metre is as long on both axes of the plot area.
        let (pw, ph) = (PANEL_W as f64 - 150.0, PANEL_H as f64 - 110.0);
        let (sx, sy) = ((x.1 - x.0) / pw, (y.1 - y.0) / ph);
        if sx > sy {
            let c = 0.5 * (y.0 + y.1);
            let half = 0.5 * sx * ph;
            y = (c - half, c + half);
        } else {
            let c = 0.5 * (x.0 + x.1);
            let half = 0.5 * sy * pw;
            x = (c - half, c + half);
        }
    }
    (x, y)
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(&fig.title, ("sans-serif", 22)).map_err(e)?;
    let areas = root.split_evenly((1, fig.panels.len().max(1)));
    for (area, p) in areas.iter().zip(&fig.panels) {
        let has_bar = p.coloured.is_some() || p.heat.is_some();
        let (plot_area, bar_area) = if has_bar {
            let (a, b) = area.split_horizontally(PANEL_W as i32 - 100);
            (a, Some(b))
        } else {
            (area.clone(), None)
        };
        let (xr, yr) = bounds(p);
        let mut chart = ChartBuilder::on(&plot_area)
            .caption(&p.title, ("sans-serif", 17))
            .margin(10)
            .x_label_area_size(42)
            .y_label_area_size(64)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(p.x_label.as_str())
            .y_desc(p.y_label.as_str())
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(e)?;
        if let Some(hm) = &p.heat {
            let (lo, hi) = value_range(&hm.values);
            let (dx, dy) = (
                (hm.x.1 - hm.x.0) / (hm.nx.max(2) - 1) as f64,
                (hm.y.1 - hm.y.0) / (hm.ny.max(2) - 1) as f64,
            );
            chart
                .draw_series((0..hm.ny).flat_map(|j| {
                    (0..hm.nx).map(move |i| {
                        let (x, y) = heat_node(hm, i, j);
                        let v = hm.values[j * hm.nx + i];
                        let c = ViridisRGB.get_color_normalized(v, lo, hi);
                        Rectangle::new(
                            [(x - 0.5 * dx, y - 0.5 * dy), (x + 0.5 * dx, y + 0.5 * dy)],
                            c.filled(),
                        )
                    })
                }))
                .map_err(e)?;
        }
        for (lo, hi) in &p.cells {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(lo[0], lo[1]), (hi[0], hi[1])],
                    RGBColor(255, 236, 130).filled(),
                )))
                .map_err(e)?;
        }
        if let Some((gx, gy)) = &p.grid {
            let style = RGBColor(150, 150, 150).stroke_width(1);
            for &x in gx {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(x, yr.0), (x, yr.1)],
                        style,
                    )))
                    .map_err(e)?;
            }
            for &y in gy {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(xr.0, y), (xr.1, y)],
                        style,
                    )))
                    .map_err(e)?;
            }
        }
        let mut palette = 0usize;
        for s in &p.series {
            let color = match s.color {
                Some(c) => rgb(c).to_rgba(),
                None => {
                    palette += 1;
                    Palette99::pick(palette - 1).to_rgba()
                }
            };
            let pts = s
                .points
                .iter()
                .filter(|q| q[0].is_finite() && q[1].is_finite())
                .map(|q| (q[0], q[1]));
            match s.style {
                Style::Line => {
                    chart
                        .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                        .map_err(e)?
                        .label(s.name.as_str())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                        });
                }
                Style::Dashed => {
                    chart
                        .draw_series(DashedLineSeries::new(pts, 6, 4, color.stroke_width(2)))
                        .map_err(e)?
                        .label(s.name.as_str())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(1))
                        });
                }
                Style::Markers(r) => {
                    chart
                        .draw_series(pts.map(move |(x, y)| Circle::new((x, y), r, color.filled())))
                        .map_err(e)?
                        .label(s.name.as_str())
                        .legend(move |(x, y)| Circle::new((x + 9, y), 4, color.filled()));
                }
            }
        }
        if let Some(c) = &p.coloured {
            let (lo, hi) = c.range;
            let r = c.radius;
            chart
                .draw_series(c.points.iter().map(|q| {
                    Circle::new(
                        (q[0], q[1]),
                        r,
                        ViridisRGB
                            .get_color_normalized(q[2].clamp(lo, hi), lo, hi)
                            .filled(),
                    )
                }))
                .map_err(e)?;
        }
        for (ctr, rad) in &p.circles {
            let n = 180;
            let pts: Vec<(f64, f64)> = (0..=n)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / n as f64;
                    (ctr[0] + rad * a.cos(), ctr[1] + rad * a.sin())
                })
                .collect();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    pts,
                    RGBColor(200, 30, 30).stroke_width(2),
                )))
                .map_err(e)?;
        }
        for (label, x) in &p.vlines {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(*x, yr.0), (*x, yr.1)],
                    5,
                    5,
                    BLACK.stroke_width(1),
                ))
                .map_err(e)?
                .label(label.as_str())
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
        }
        let named = p.series.iter().any(|s| !s.name.is_empty()) || !p.vlines.is_empty();
        if named {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 13))
                .draw()
                .map_err(e)?;
        }
        if let Some(bar) = bar_area {
            let (label, lo, hi) = match (&p.coloured, &p.heat) {
                (Some(c), _) => (c.label.as_str(), c.range.0, c.range.1),
                (None, Some(h)) => {
                    let (lo, hi) = value_range(&h.values);
                    (h.label.as_str(), lo, hi)
                }
                _ => ("", 0.0, 1.0),
            };
            let hi = if hi > lo { hi } else { lo + 1.0 };
            let mut cb = ChartBuilder::on(&bar)
                .margin_top(40)
                .margin_bottom(52)
                .margin_right(8)
                .right_y_label_area_size(62)
                .caption(label, ("sans-serif", 13))
                .build_cartesian_2d(0.0..1.0, lo..hi)
                .map_err(e)?;
            cb.configure_mesh()
                .disable_mesh()
                .disable_x_axis()
                .y_label_formatter(&|v| tick(*v))
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(e)?;
            let n = 100;
            cb.draw_series((0..n).map(|k| {
                let a = lo + (hi - lo) * k as f64 / n as f64;
                let b = lo + (hi - lo) * (k + 1) as f64 / n as f64;
                Rectangle::new(
                    [(0.0, a), (1.0, b)],
                    ViridisRGB
                        .get_color_normalized(0.5 * (a + b), lo, hi)
                        .filled(),
                )
            }))
            .map_err(e)?;
        }
    }
    Ok(())
}

/// The finite range of a set of values (0..1 when there is none).
pub fn value_range(v: &[f64]) -> (f64, f64) {
    let (lo, hi) = v
        .iter()
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi > lo {
        (lo, hi)
    } else {
        (lo, lo + 1.0)
    }
}

/// An axis label with four significant digits and no needless zeros: 10000, 2.5, 0.998,
/// 1.004, 1.5e-5.
pub fn tick(v: f64) -> String {
    let a = v.abs();
    if a < 1e-12 {
        return "0".into();
    }
    if !(1e-3..1e6).contains(&a) {
        return format!("{v:.1e}");
    }
    let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::tick;

    #[test]
    fn ticks_keep_four_significant_digits() {
        for (v, t) in [
            (10000.0, "10000"),
            (2450.0, "2450"),
            (2.5, "2.5"),
            (0.998, "0.998"),
            (1.004, "1.004"),
            (0.125, "0.125"),
            (-2.2e-16, "0"),
            (1.5e-5, "1.5e-5"),
            (-0.5, "-0.5"),
        ] {
            assert_eq!(tick(v), t, "{v}");
        }
    }
}
