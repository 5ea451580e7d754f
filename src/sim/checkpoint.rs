//! Checkpoints: everything a run needs to go on bit for bit as if it had not stopped (the
//! particle state, the rates a leapfrog step carries into the next, the counters, the
//! implicit mode's state, the driver's position in its output cadence and the rows and sensor
//! samples so far), in `checkpoint.json` of the run folder, written atomically. JSON with
//! round-trip floats (serde_json `float_roundtrip`): every f64 reads back to the same bits.

use super::{Limiter, Simulation};
use crate::diagnostics::Row;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file name in the run folder.
pub const FILE: &str = "checkpoint.json";
/// Bumped when the layout changes: an older checkpoint is refused, not misread.
pub const FORMAT: u32 = 2;

/// The driver's state between steps.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DriverState {
    pub end: f64,
    pub every: f64,
    pub next: f64,
    /// The smallest Δt since the last frame (none right after a frame: JSON has no ∞).
    pub dt_min: Option<f64>,
    pub counts: Vec<(Limiter, u64)>,
    pub warned_c0: bool,
    pub rows: Vec<Row>,
    pub series: crate::probes::Series,
    pub next_probe: Vec<f64>,
    pub next_gauge: Vec<f64>,
    /// The VTK series so far (time, file).
    pub pvd: Vec<(f64, String)>,
    pub last_checkpoint: f64,
}

impl DriverState {
    /// The driver at the start of a run to `end` with frames every `every` (tests that capture
    /// a checkpoint of a simulation they step by hand).
    #[cfg(test)]
    pub(crate) fn at_start(end: f64, every: f64) -> Self {
        DriverState {
            end,
            every,
            next: every,
            dt_min: None,
            counts: Vec::new(),
            warned_c0: false,
            rows: Vec::new(),
            series: Default::default(),
            next_probe: Vec::new(),
            next_gauge: Vec::new(),
            pvd: Vec::new(),
            last_checkpoint: 0.0,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ImplicitState {
    pub stats: crate::implicit::IsphStats,
    pub v0: Option<f64>,
    pub total0: Option<f64>,
    pub q: Vec<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: u32,
    /// The scene as run, TOML (its `time.end` is the run's end time).
    pub scene: String,
    pub t: f64,
    pub step: u64,
    pub dissipated: f64,
    pub dt_first: Option<f64>,
    pub position: Vec<[f64; 2]>,
    pub velocity: Vec<[f64; 2]>,
    pub density: Vec<f64>,
    pub pressure: Vec<f64>,
    pub mass: Vec<f64>,
    pub rates_valid: bool,
    pub accel: Vec<[f64; 2]>,
    pub drho: Vec<f64>,
    pub visc: Vec<[f64; 2]>,
    pub xsph: Vec<[f64; 2]>,
    pub hs: Vec<f64>,
    pub omega: Vec<f64>,
    pub crossed: Vec<bool>,
    /// The open top's removals (replayed on the fresh simulation before the arrays are put
    /// back).
    #[serde(default)]
    pub outflow: super::state::Outflow,
    pub warnings: Vec<String>,
    pub implicit: Option<ImplicitState>,
    /// The explicit solver's Verlet list: the positions it was built at and its radii (the
    /// list is rebuilt from them on resume, so its order, and the sums over it, are the same).
    pub verlet_at: Vec<[f64; 2]>,
    pub verlet_support: f64,
    pub verlet_skin: f64,
    /// The Verlet scheme's v^(n−1), ρ^(n−1) (empty under the other schemes).
    #[serde(default)]
    pub two_step: super::state::TwoStep,
    pub driver: DriverState,
}

impl Checkpoint {
    pub fn capture(sim: &Simulation, scene_toml: String, driver: DriverState) -> Self {
        let p = &sim.parts;
        Checkpoint {
            format: FORMAT,
            scene: scene_toml,
            t: sim.t,
            step: sim.step,
            dissipated: sim.dissipated,
            dt_first: sim.dt_first,
            position: p.position.clone(),
            velocity: p.velocity.clone(),
            density: p.density.clone(),
            pressure: p.pressure.clone(),
            mass: p.mass.clone(),
            rates_valid: sim.rates_valid,
            accel: sim.rates.accel.clone(),
            drho: sim.rates.drho.clone(),
            visc: sim.rates.visc.clone(),
            xsph: sim.xsph.clone(),
            hs: sim.hs.clone(),
            omega: sim.omega.clone(),
            crossed: sim.crossed.clone(),
            outflow: sim.outflow.clone(),
            warnings: sim.warnings.clone(),
            implicit: sim.isph.as_ref().map(|st| ImplicitState {
                stats: st.stats.clone(),
                v0: st.stats.v0,
                total0: st.stats.total0,
                q: st.q.clone(),
            }),
            verlet_at: sim.verlet.at.clone(),
            verlet_support: sim.verlet.support,
            verlet_skin: sim.verlet.skin,
            two_step: sim.two_step.clone(),
            driver,
        }
    }

    /// Put the saved state into a simulation freshly built from the same scene. The Verlet
    /// list is rebuilt where it was built, then the rates are evaluated once (the walls'
    /// prepared state follows from the positions and that list), then every saved array overwrites what that evaluation produced: a leapfrog
    /// step carries the rates of v^(n+½) into the next step, not those of v^(n+1).
    pub fn restore(&self, sim: &mut Simulation) -> Result<()> {
        sim.replay_outflow(&self.outflow);
        // A sorted run's particles in the checkpoint's order (each one's initial index).
        sim.put_in_order(&self.outflow.origin)?;
        let n = sim.parts.len();
        if self.position.len() != n || self.mass != sim.parts.mass {
            return Err(Error::Setting {
                field: "--resume".into(),
                reason: format!(
                    "the checkpoint holds {} particles but the scene builds {n} (or other masses): it is not this scene's",
                    self.position.len()
                ),
            });
        }
        sim.parts.position.clone_from(&self.position);
        sim.parts.velocity.clone_from(&self.velocity);
        sim.parts.density.clone_from(&self.density);
        sim.parts.pressure.clone_from(&self.pressure);
        sim.hs.clone_from(&self.hs);
        sim.omega.clone_from(&self.omega);
        sim.t = self.t;
        sim.step = self.step;
        if !self.verlet_at.is_empty() && self.verlet_at.len() == n {
            sim.nl = crate::neighbours::find_neighbours(
                &sim.domain,
                self.verlet_support + self.verlet_skin,
                &self.verlet_at,
            )?;
            sim.verlet.at.clone_from(&self.verlet_at);
            sim.verlet.support = self.verlet_support;
            sim.verlet.skin = self.verlet_skin;
        }
        if sim.isph.is_none() {
            sim.rates_valid = false;
            sim.ensure_rates()?;
        }
        sim.parts.density.clone_from(&self.density);
        sim.parts.pressure.clone_from(&self.pressure);
        sim.hs.clone_from(&self.hs);
        sim.omega.clone_from(&self.omega);
        sim.rates.accel.clone_from(&self.accel);
        sim.rates.drho.clone_from(&self.drho);
        sim.rates.visc.clone_from(&self.visc);
        sim.xsph.clone_from(&self.xsph);
        sim.rates_valid = self.rates_valid;
        sim.dissipated = self.dissipated;
        sim.dt_first = self.dt_first;
        sim.crossed.clone_from(&self.crossed);
        sim.two_step = self.two_step.clone();
        sim.two_step.fresh = false;
        sim.warnings.clone_from(&self.warnings);
        if let (Some(st), Some(saved)) = (sim.isph.as_mut(), &self.implicit) {
            st.stats = saved.stats.clone();
            st.stats.v0 = saved.v0;
            st.stats.total0 = saved.total0;
            st.q.clone_from(&saved.q);
        }
        Ok(())
    }

    pub fn write(&self, dir: &Path) -> Result<()> {
        let text = serde_json::to_vec(self).map_err(|e| Error::Io {
            path: dir.join(FILE).display().to_string(),
            source: std::io::Error::other(e.to_string()),
        })?;
        crate::output::write_atomic(&dir.join(FILE), &text)
    }

    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(FILE);
        let io = |e: std::io::Error| Error::Io {
            path: path.display().to_string(),
            source: e,
        };
        let bytes = std::fs::read(&path).map_err(io)?;
        let cp: Checkpoint = serde_json::from_slice(&bytes).map_err(|e| {
            io(std::io::Error::other(format!(
                "not a verisph checkpoint: {e}"
            )))
        })?;
        if cp.format != FORMAT {
            return Err(io(std::io::Error::other(format!(
                "checkpoint format {} (this verisph reads format {FORMAT})",
                cp.format
            ))));
        }
        Ok(cp)
    }
}

/// The settings that differ between two scenes' TOML texts, as `key: a → b` lines (dotted
/// keys, arrays of tables by index).
pub fn scene_differences(a: &str, b: &str) -> Vec<String> {
    fn walk(prefix: &str, a: Option<&toml::Value>, b: Option<&toml::Value>, out: &mut Vec<String>) {
        match (a, b) {
            (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => {
                let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
                for k in keys {
                    let p = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&p, x.get(k), y.get(k), out);
                }
            }
            (Some(toml::Value::Array(x)), Some(toml::Value::Array(y)))
                if x.len() == y.len() && x.iter().all(|v| v.is_table()) =>
            {
                for (k, (u, v)) in x.iter().zip(y).enumerate() {
                    walk(&format!("{prefix}[{k}]"), Some(u), Some(v), out);
                }
            }
            (x, y) if x == y => {}
            (x, y) => {
                let show =
                    |v: Option<&toml::Value>| v.map_or("(absent)".to_string(), |v| v.to_string());
                out.push(format!("{prefix}: {} → {}", show(x), show(y)));
            }
        }
    }
    let parse = |t: &str| {
        toml::from_str::<toml::Table>(t)
            .ok()
            .map(toml::Value::Table)
    };
    let mut out = Vec::new();
    walk("", parse(a).as_ref(), parse(b).as_ref(), &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::scene_differences;

    /// A resume that changed one field of the second block names that field, not the whole
    /// array of blocks; arrays of tables of different lengths, and plain keys, are one line.
    #[test]
    fn differences_name_the_field_inside_an_array_of_tables() {
        let a = "[fluid]\nc0 = 20.0\n[[block]]\nhi = [0.1, 0.2]\n[[block]]\nhi = [0.1, 0.6]\n";
        let b = "[fluid]\nc0 = 20.0\n[[block]]\nhi = [0.1, 0.2]\n[[block]]\nhi = [0.1, 0.7]\n";
        assert_eq!(
            scene_differences(a, b),
            vec!["block[1].hi: [0.1, 0.6] → [0.1, 0.7]".to_string()]
        );
        let c = "[fluid]\nc0 = 30.0\n[[block]]\nhi = [0.1, 0.2]\n";
        let d = scene_differences(a, c);
        assert_eq!(d.len(), 2, "{d:?}");
        assert_eq!(d[1], "fluid.c0: 20.0 → 30.0");
        assert!(d[0].starts_with("block: "), "{d:?}");
        assert!(scene_differences(a, a).is_empty());
    }
}
