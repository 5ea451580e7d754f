//! Reference data and analytic measures that the verification cases and the comparison
//! studies share: the embedded published data (`verification/reference/`) and the hydrostatic
//! error of a state.

use crate::error::{Error, Result};
use crate::scene::Scene;
use faer::sparse::Triplet;

/// The settled pressure against ρ0 g (H − y) over the fluid below H − (support radius): the
/// worst and rms error relative to ρ0 g H, and the particle count.
pub fn hydrostatic_error(
    scene: &Scene,
    p: &crate::particles::Particles<2>,
    depth: f64,
) -> (f64, f64, usize) {
    let g = scene.gravity_magnitude();
    let rho0 = scene.fluid.rho0;
    let support = scene.particles.kernel.support() * scene.h();
    // Interior: away from the free surface by one support radius (the pressure there is set by
    // the surface condition, not by the hydrostatic balance).
    let mut worst: f64 = 0.0;
    let mut sum2 = 0.0;
    let mut n = 0;
    for i in 0..p.n_fluid {
        let y = p.position[i][1];
        if y < depth - support {
            let exact = rho0 * g * (depth - y);
            let e = (p.pressure[i] - exact).abs() / (rho0 * g * depth);
            worst = worst.max(e);
            sum2 += e * e;
            n += 1;
        }
    }
    if n == 0 {
        // No particle qualifies: nothing was measured, which must not read as a perfect match.
        return (f64::INFINITY, f64::INFINITY, 0);
    }
    (worst, (sum2 / n as f64).sqrt(), n)
}

/// The dam-break front against Martin & Moyce: the SPH front T = n t √(g/a) + shift,
/// Z = x_front/a (their scaling, analytic.md §7; the shift stands for the gate opening, which the
/// simulation does not have), interpolated at each experimental T in `window`.
#[derive(Clone, Debug)]
pub struct FrontError {
    /// max |Z_SPH − Z_exp| / Z_exp; infinite when an experimental point in the window lies
    /// outside the SPH run's time range (a run that ended early), or none lies in the window.
    pub worst: f64,
    /// (T, Z_SPH, Z_exp) per experimental point in the window (Z_SPH NaN where not reached).
    pub points: Vec<(f64, f64, f64)>,
}

/// The studies' front comparison on a scene with `reference.a` and `reference.n2` (None
/// without them): the window 1 ≤ T ≤ 3 and the gate-opening shift 0.175 of the
/// `solver.dam-break.front` case, against the embedded reference `file`.
/// The Martin & Moyce series for a scene's column: the n² = 2 table (Ocellaris) or the n² = 1
/// series (a square column).
pub fn martin_moyce_file(scene: &Scene) -> &'static str {
    if scene.reference_number("n2").is_some_and(|n2| n2 > 1.5) {
        "dambreak_front_martin_moyce_1952_n2-2_table2_ocellaris.csv"
    } else {
        "dambreak_front_martin_moyce_1952_n2-1_jaxsph.csv"
    }
}

/// The gate-opening shift of the Martin & Moyce comparison (T_SPH = n t √(g/a) + shift): the
/// experiment's gate took time to open, the simulation has none.
pub const GATE_SHIFT: f64 = 0.175;

pub fn scene_front_error(
    scene: &Scene,
    rows: &[crate::diagnostics::Row],
    file: &str,
) -> Result<Option<f64>> {
    let (Some(a), Some(n2)) = (scene.reference_number("a"), scene.reference_number("n2")) else {
        return Ok(None);
    };
    let data = reference_data(file)?;
    let g = scene.gravity_magnitude();
    Ok(Some(
        front_error(rows, a, n2, g, &data, [1.0, 3.0], GATE_SHIFT).worst,
    ))
}

/// The Martin & Moyce front of a scene's column (`reference.a`, `reference.n2`) in the scene's
/// units, (t [s], x_front [m]), for the plots that draw the reference: the inverse of
/// [`front_error`]'s scaling, t = (T − GATE_SHIFT)/(n √(g/a)), x = Z a (None without a column).
pub fn front_reference_points(scene: &Scene) -> Result<Option<NamedSeries>> {
    let (Some(a), Some(n2)) = (scene.reference_number("a"), scene.reference_number("n2")) else {
        return Ok(None);
    };
    let file = martin_moyce_file(scene);
    let g = scene.gravity_magnitude();
    let pts = reference_data(file)?
        .into_iter()
        .map(|(t, z)| ((t - GATE_SHIFT) / (n2.sqrt() * (g / a).sqrt()), z * a))
        .filter(|(t, _)| *t >= 0.0)
        .collect();
    Ok(Some((format!("Martin & Moyce 1952 ({file})"), pts)))
}

pub fn front_error(
    rows: &[crate::diagnostics::Row],
    a: f64,
    n2: f64,
    g: f64,
    data: &[(f64, f64)],
    window: [f64; 2],
    shift: f64,
) -> FrontError {
    let sph: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (n2.sqrt() * r.t * (g / a).sqrt() + shift, r.front_x / a))
        .collect();
    series_error(&sph, data, window)
}

/// A simulated series (t, y), interpolated linearly at each reference point (t, y_ref) with t in
/// `window`, against the reference: the points (t, y_sim, y_ref), y_sim NaN where the series does
/// not cover t, and the largest |y_sim − y_ref|/y_ref, ∞ if a point was not covered or none lies
/// in the window.
pub fn series_error(sim: &[(f64, f64)], data: &[(f64, f64)], window: [f64; 2]) -> FrontError {
    let interp = |t: f64| -> f64 {
        for w in sim.windows(2) {
            if t >= w[0].0 && t <= w[1].0 {
                let f = (t - w[0].0) / (w[1].0 - w[0].0);
                return w[0].1 + f * (w[1].1 - w[0].1);
            }
        }
        f64::NAN
    };
    let points: Vec<(f64, f64, f64)> = data
        .iter()
        .filter(|(t, _)| *t >= window[0] && *t <= window[1])
        .map(|&(t, z)| (t, interp(t), z))
        .collect();
    let worst = if points.is_empty() {
        f64::INFINITY
    } else {
        points
            .iter()
            .map(|&(_, zs, z)| {
                let rel = ((zs - z) / z).abs();
                if rel.is_nan() {
                    f64::INFINITY
                } else {
                    rel
                }
            })
            .fold(0.0, f64::max)
    };
    FrontError { worst, points }
}

/// Published data, copied verbatim (with their provenance headers) from ../shared/reference/.
const REFERENCE: &[(&str, &str)] = &[
    (
        "dambreak_front_martin_moyce_1952_n2-2_table2_ocellaris.csv",
        include_str!(
            "../verification/reference/dambreak_front_martin_moyce_1952_n2-2_table2_ocellaris.csv"
        ),
    ),
    (
        "dambreak_front_martin_moyce_1952_n2-1_jaxsph.csv",
        include_str!("../verification/reference/dambreak_front_martin_moyce_1952_n2-1_jaxsph.csv"),
    ),
    (
        "dambreak_height_martin_moyce_1952_n2-2_table6_ocellaris.csv",
        include_str!(
            "../verification/reference/dambreak_height_martin_moyce_1952_n2-2_table6_ocellaris.csv"
        ),
    ),
    (
        "buchner2002_pressure_digitized_pysph.csv",
        include_str!("../verification/reference/buchner2002_pressure_digitized_pysph.csv"),
    ),
    (
        "buchner2002_pressure_digitized_jaxsph.csv",
        include_str!("../verification/reference/buchner2002_pressure_digitized_jaxsph.csv"),
    ),
    (
        "buchner2002_pressure_P1_P2_digitized_trixiparticles.csv",
        include_str!(
            "../verification/reference/buchner2002_pressure_P1_P2_digitized_trixiparticles.csv"
        ),
    ),
    (
        "buchner2002_P1_delta_sph_marrone2011_trixiparticles.csv",
        include_str!(
            "../verification/reference/buchner2002_P1_delta_sph_marrone2011_trixiparticles.csv"
        ),
    ),
    (
        "buchner2002_P1_wcsph_h40_trixiparticles.csv",
        include_str!("../verification/reference/buchner2002_P1_wcsph_h40_trixiparticles.csv"),
    ),
    (
        "buchner2002_P1_decourcy2024_trixiparticles.csv",
        include_str!("../verification/reference/buchner2002_P1_decourcy2024_trixiparticles.csv"),
    ),
];

/// A named series of (x, y) points.
pub type NamedSeries = (String, Vec<(f64, f64)>);

/// The columns of an embedded CSV with a header row (`time,exp,h40,...`) after its `#` lines:
/// (the header names, the rows of numbers).
pub fn reference_table(file: &str) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    let text = REFERENCE
        .iter()
        .find(|(n, _)| *n == file)
        .map(|(_, t)| *t)
        .ok_or_else(|| Error::MissingReference(file.to_string()))?;
    let mut header = Vec::new();
    let mut rows = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let cells: Vec<&str> = l.split(',').map(|x| x.trim()).collect();
        if header.is_empty() {
            header = cells.iter().map(|c| c.to_string()).collect();
            continue;
        }
        let row = cells
            .iter()
            .map(|c| c.parse::<f64>())
            .collect::<std::result::Result<Vec<f64>, _>>()
            .map_err(|e| Error::Parse {
                file: format!("verification/reference/{file}:{}", n + 1),
                message: format!("not a number: {e}"),
            })?;
        if row.len() != header.len() {
            return Err(Error::Parse {
                file: format!("verification/reference/{file}:{}", n + 1),
                message: format!("{} values for {} columns", row.len(), header.len()),
            });
        }
        rows.push(row);
    }
    Ok((header, rows))
}

/// Column `name` of an embedded table against its first column, sorted by time.
fn reference_column(file: &str, name: &str) -> Result<Vec<(f64, f64)>> {
    let (header, rows) = reference_table(file)?;
    let k = header
        .iter()
        .position(|h| h == name)
        .ok_or_else(|| Error::MissingReference(format!("{file}: column {name}")))?;
    let mut out: Vec<(f64, f64)> = rows.iter().map(|r| (r[0], r[k])).collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(out)
}

/// Buchner 2002's sensor P1 (centre 0.160 m on the downstream wall) in T = t√(g/H) and
/// p/(ρ0 g H): the experiment as TrixiParticles digitised it beside Marrone et al.'s curves,
/// then the published SPH results at that sensor: Marrone et al. 2011's δ-SPH at H/dx = 40, 80,
/// 320, TrixiParticles' WCSPH at H/40 and De Courcy et al. 2024's δ-SPH at H/400. Names are
/// what the validation cases list.
pub fn buchner_sensor_p1() -> Result<Vec<NamedSeries>> {
    let marrone = "buchner2002_P1_delta_sph_marrone2011_trixiparticles.csv";
    Ok(vec![
        ("experiment".to_string(), reference_column(marrone, "exp")?),
        ("marrone-h40".to_string(), reference_column(marrone, "h40")?),
        ("marrone-h80".to_string(), reference_column(marrone, "h80")?),
        (
            "marrone-h320".to_string(),
            reference_column(marrone, "h320")?,
        ),
        (
            "trixiparticles-h40".to_string(),
            reference_column("buchner2002_P1_wcsph_h40_trixiparticles.csv", "pressure")?,
        ),
        (
            "decourcy-h400".to_string(),
            reference_column("buchner2002_P1_decourcy2024_trixiparticles.csv", "pressure")?,
        ),
    ])
}

/// Buchner 2002's wall pressure, (T = t√(g/H), p/(ρ0 g H)), in its three digitisations: PySPH's
/// and jax-sph's (of Adami et al. 2012 Fig. 15; probe at 0.2H) and TrixiParticles' sensor P1
/// (centre 0.160 m = 0.267H), each sorted by time.
pub fn buchner_pressure() -> Result<Vec<NamedSeries>> {
    let mut out = vec![
        (
            "experiment (PySPH digitisation)".to_string(),
            reference_data("buchner2002_pressure_digitized_pysph.csv")?,
        ),
        (
            "experiment (jax-sph, Adami 2012 Fig. 15)".to_string(),
            reference_data("buchner2002_pressure_digitized_jaxsph.csv")?,
        ),
    ];
    let file = "buchner2002_pressure_P1_P2_digitized_trixiparticles.csv";
    let text = REFERENCE
        .iter()
        .find(|(n, _)| *n == file)
        .map(|(_, t)| *t)
        .ok_or_else(|| Error::MissingReference(file.to_string()))?;
    let mut p1 = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let v: Vec<&str> = line.split(',').map(|x| x.trim()).collect();
        if v.len() == 4 && v[0] == "P1" {
            let num = |s: &str| {
                s.parse::<f64>().map_err(|e| Error::Parse {
                    file: format!("verification/reference/{file}:{}", n + 1),
                    message: format!("not a number: {e}"),
                })
            };
            p1.push((num(v[2])?, num(v[3])?));
        }
    }
    out.push((
        "experiment P1 (TrixiParticles digitisation)".to_string(),
        p1,
    ));
    for (_, s) in out.iter_mut() {
        s.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    Ok(out)
}

/// The (T, Z) pairs of an embedded reference file.
pub fn reference_data(file: &str) -> Result<Vec<(f64, f64)>> {
    let path = std::path::PathBuf::from("verification/reference").join(file);
    let text = REFERENCE
        .iter()
        .find(|(n, _)| *n == file)
        .map(|(_, t)| t.to_string())
        .ok_or_else(|| Error::MissingReference(file.to_string()))?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') || l.chars().next().is_some_and(|c| c.is_alphabetic())
        {
            continue;
        }
        let v: Vec<f64> = l
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| Error::Parse {
                file: format!("{}:{}", path.display(), n + 1),
                message: format!("not a number pair: {e}"),
            })?;
        if v.len() >= 2 {
            out.push((v[0], v[1]));
        }
    }
    Ok(out)
}

/// The viscous decay rate of the Taylor–Green vortex's velocity, 8π²ν/L² (analytic.md §1), from
/// the scene's `reference.nu` and `reference.length` (0.01 and 1 when absent).
pub fn taylor_green_rate(scene: &Scene) -> f64 {
    let nu = scene.reference_number("nu").unwrap_or(0.01);
    let l = scene.reference_number("length").unwrap_or(1.0);
    8.0 * std::f64::consts::PI.powi(2) * nu / (l * l)
}

/// The velocity decay rate of a run over t ∈ [t0, t1]: kinetic energy decays as
/// exp(−2·rate·t), so rate = −½ × the least-squares slope of ln E_kin against t (NaN when the
/// window holds fewer than two rows).
pub fn decay_rate(rows: &[crate::diagnostics::Row], t0: f64, t1: f64) -> f64 {
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.t >= t0 - 1e-12 && r.t <= t1 + 1e-12)
        .map(|r| (r.t, r.kinetic_energy.ln()))
        .collect();
    if pts.len() < 2 {
        return f64::NAN;
    }
    let n = pts.len() as f64;
    let mt = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let me = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let slope = pts.iter().map(|p| (p.0 - mt) * (p.1 - me)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mt).powi(2)).sum::<f64>();
    -0.5 * slope
}

/// Monaghan's elliptical-drop ODE (analytic.md §6) by RK4: returns a(t) (x semi-axis factor).
pub fn elliptical_ode(t_end: f64, steps: usize) -> f64 {
    let f = |s: [f64; 2]| {
        let (big_a, a) = (s[0], s[1]);
        let a4 = a.powi(4);
        [big_a * big_a * (a4 - 1.0) / (a4 + 1.0), -a * big_a]
    };
    let mut s = [100.0, 1.0];
    let h = t_end / steps as f64;
    for _ in 0..steps {
        let k1 = f(s);
        let k2 = f([s[0] + 0.5 * h * k1[0], s[1] + 0.5 * h * k1[1]]);
        let k3 = f([s[0] + 0.5 * h * k2[0], s[1] + 0.5 * h * k2[1]]);
        let k4 = f([s[0] + h * k3[0], s[1] + h * k3[1]]);
        for k in 0..2 {
            s[k] += h / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k]);
        }
    }
    s[1]
}

/// The elliptical drop's extent against Monaghan's ODE at the run's last row.
#[derive(Clone, Copy, Debug)]
pub struct EllipticalError {
    pub t: f64,
    /// a(t) of the ODE.
    pub a: f64,
    /// max y of the initial and the final fluid particles.
    pub y0: f64,
    pub y_end: f64,
    /// y0 / a(t).
    pub expected: f64,
    /// (y_end − expected) / expected.
    pub relative: f64,
}

/// The outermost particle on each axis is a material point of the linear flow: it moves from
/// (0, y0) to (0, y0/a(t)); compare the particle set's extent with that image. `initial` is the
/// scene the run started from (its particles are rebuilt to read y0).
pub fn elliptical_error(initial: &Scene, s: &crate::sim::RunSummary) -> Result<EllipticalError> {
    let t = s.rows.last().map(|r| r.t).unwrap_or(0.0);
    let a = elliptical_ode(t, 100_000);
    let init = crate::sim::build_particles(initial)?;
    let y0 = init
        .parts
        .position
        .iter()
        .map(|x| x[1])
        .fold(f64::NEG_INFINITY, f64::max);
    let y_end = s.final_state.position[..s.n_fluid]
        .iter()
        .map(|x| x[1])
        .fold(f64::NEG_INFINITY, f64::max);
    let expected = y0 / a;
    Ok(EllipticalError {
        t,
        a,
        y0,
        y_end,
        expected,
        relative: (y_end - expected) / expected,
    })
}

/// The incompressible pressure at the instant of release of a column of width `a` and height
/// `height` (left wall x = 0 and floor y = 0 rigid, top and front free): ∇²P = 0, P = 0 on the
/// free surfaces, ∂P/∂x = 0 on the wall, ∂P/∂y = −ρ0 g on the floor (the floor holds the fluid
/// up); cell-centred 5-point finite differences with `n` cells across `a`, sparse LU. Returns
/// the cell pressures (row-major, n × m) and the cell size.
pub fn release_pressure(
    a: f64,
    height: f64,
    n: usize,
    rho_g: f64,
) -> Result<(Vec<f64>, usize, f64)> {
    let hx = a / n as f64;
    let m = (height / hx).round() as usize;
    let id = |i: usize, j: usize| j * n + i;
    let mut trips = Vec::new();
    let mut b = vec![0.0; n * m];
    for j in 0..m {
        for i in 0..n {
            let k = id(i, j);
            let mut diag = 0.0;
            // Left wall: no flux. Right and top: P = 0 on the face (ghost value −P).
            if i > 0 {
                trips.push(Triplet::new(k, id(i - 1, j), 1.0));
                diag -= 1.0;
            }
            if i + 1 < n {
                trips.push(Triplet::new(k, id(i + 1, j), 1.0));
                diag -= 1.0;
            } else {
                diag -= 2.0;
            }
            if j + 1 < m {
                trips.push(Triplet::new(k, id(i, j + 1), 1.0));
                diag -= 1.0;
            } else {
                diag -= 2.0;
            }
            if j > 0 {
                trips.push(Triplet::new(k, id(i, j - 1), 1.0));
                diag -= 1.0;
            } else {
                // Floor: P_ghost = P + ρ0 g hx.
                b[k] -= rho_g * hx;
            }
            trips.push(Triplet::new(k, k, diag));
        }
    }
    let p = crate::implicit::lu_solve(n * m, &trips, &b)?;
    Ok((p, m, hx))
}

/// Bilinear interpolation of cell-centred values (n × m cells of size hx), clamped to the
/// outermost centres.
fn bilinear(p: &[f64], n: usize, m: usize, hx: f64, x: [f64; 2]) -> f64 {
    let fx = (x[0] / hx - 0.5).clamp(0.0, (n - 1) as f64);
    let fy = (x[1] / hx - 0.5).clamp(0.0, (m - 1) as f64);
    let (i, j) = ((fx as usize).min(n - 2), (fy as usize).min(m - 2));
    let (tx, ty) = (fx - i as f64, fy - j as f64);
    let v = |i: usize, j: usize| p[j * n + i];
    (1.0 - ty) * ((1.0 - tx) * v(i, j) + tx * v(i + 1, j))
        + ty * ((1.0 - tx) * v(i, j + 1) + tx * v(i + 1, j + 1))
}

/// The release pressure's error ([`release_pressure_error`]): max and rms of |P − P_FD| / ρ0 g H
/// over the fluid, and the printed detail.
pub struct ReleaseError {
    pub worst: f64,
    pub rms: f64,
    pub detail: String,
}

/// The implicit mode's pressure one step after the release of the dam-break column against
/// the incompressible potential problem of [`release_pressure`] (Penney & Thornhill 1952 solve
/// it by series; here by finite differences at `fd_cells` and twice that across a, whose
/// difference bounds the reference's own error). Measured: max over the fluid particles of
/// |P_i − P_FD(x_i)| / ρ0 g H, H the column height.
pub fn release_pressure_error(
    scene: &Scene,
    s: &crate::sim::RunSummary,
    cells: usize,
) -> Result<ReleaseError> {
    let a = scene
        .reference_number("a")
        .ok_or(Error::NoSceneReference { key: "a" })?;
    let n2 = scene.reference_number("n2").unwrap_or(1.0);
    let height = a * n2;
    let rho_g = scene.fluid.rho0 * scene.gravity_magnitude();
    let (coarse, mc, hc) = release_pressure(a, height, cells, rho_g)?;
    let (fine, mf, hf) = release_pressure(a, height, 2 * cells, rho_g)?;
    let p = &s.final_state;
    let (mut worst, mut sum2, mut fd_diff) = (0.0f64, 0.0, 0.0f64);
    let mut at_corner = (f64::INFINITY, 0.0, 0.0);
    let mut worst_at = [0.0; 2];
    for i in 0..p.n_fluid {
        let x = p.position[i];
        let exact = bilinear(&fine, 2 * cells, mf, hf, x);
        fd_diff =
            fd_diff.max((exact - bilinear(&coarse, cells, mc, hc, x)).abs() / (rho_g * height));
        let e = (p.pressure[i] - exact).abs() / (rho_g * height);
        if e > worst {
            worst_at = x;
        }
        worst = worst.max(e);
        sum2 += e * e;
        let d = x[0] * x[0] + x[1] * x[1];
        if d < at_corner.0 {
            at_corner = (d, p.pressure[i], exact);
        }
    }
    let rms = (sum2 / p.n_fluid.max(1) as f64).sqrt();
    let detail = format!(
        "after {} step(s) (t = {:.1e} s): max |P − P_FD| / ρ0 g H {worst:.3e} (at x = {:.4}, y = {:.4}), rms {rms:.3e} over {} fluid particles; at the far bottom corner P = {:.1} Pa against {:.1} Pa (hydrostatic {:.1}); FD reference at {} and {} cells across a differ by {fd_diff:.1e}",
        s.steps,
        s.rows.last().map(|r| r.t).unwrap_or(0.0),
        worst_at[0],
        worst_at[1],
        p.n_fluid,
        at_corner.1,
        at_corner.2,
        rho_g * height,
        cells,
        2 * cells
    );
    Ok(ReleaseError { worst, rms, detail })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnostics::Row;

    fn rows(ts: &[f64], speed: f64) -> Vec<Row> {
        ts.iter()
            .map(|&t| Row {
                t,
                front_x: 1.0 + speed * t,
                ..Default::default()
            })
            .collect()
    }

    /// A run that ends before the window's last experimental point fails (infinite error)
    /// instead of being compared on the points it reached; an exact front scores 0.
    #[test]
    fn front_error_fails_a_run_that_ended_early() {
        // Unit scaling (a = 1, n² = 1, g = 1, no shift): T = t, Z = x_front.
        let data = vec![(1.0, 2.0), (2.0, 3.0), (3.0, 4.0)];
        let full = front_error(
            &rows(&[0.0, 1.5, 3.5], 1.0),
            1.0,
            1.0,
            1.0,
            &data,
            [1.0, 3.0],
            0.0,
        );
        assert_eq!(full.worst, 0.0, "{full:?}");
        let short = front_error(
            &rows(&[0.0, 1.5, 2.5], 1.0),
            1.0,
            1.0,
            1.0,
            &data,
            [1.0, 3.0],
            0.0,
        );
        assert_eq!(short.worst, f64::INFINITY, "{short:?}");
        assert!(short.points[2].1.is_nan());
        let none = front_error(
            &rows(&[0.0, 1.5, 3.5], 1.0),
            1.0,
            1.0,
            1.0,
            &data,
            [5.0, 6.0],
            0.0,
        );
        assert_eq!(none.worst, f64::INFINITY);
    }

    /// The plotted reference front is the inverse of the comparison's scaling: a run whose front
    /// passes through the plotted points has zero front error against the same data.
    #[test]
    fn plotted_front_points_are_the_compared_data() {
        let (scene, _) = Scene::load("dam-break", &[]).unwrap();
        let (_, pts) = front_reference_points(&scene).unwrap().unwrap();
        assert!(pts.len() > 5);
        let rows: Vec<crate::diagnostics::Row> = pts
            .iter()
            .map(|&(t, x)| crate::diagnostics::Row {
                t,
                front_x: x,
                ..Default::default()
            })
            .collect();
        let a = scene.reference_number("a").unwrap();
        let n2 = scene.reference_number("n2").unwrap();
        let data = reference_data(martin_moyce_file(&scene)).unwrap();
        let e = front_error(
            &rows,
            a,
            n2,
            scene.gravity_magnitude(),
            &data,
            [1.0, 3.0],
            0.175,
        );
        assert!(e.worst < 1e-12, "{}", e.worst);
    }
}
