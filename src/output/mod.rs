//! Run output: the diagnostics CSV, an MCAP recording (particle frames and diagnostics) and VTK
//! files with a `.pvd` series for ParaView. Whole files are written to a temporary name and
//! renamed; the MCAP recording is append-only with one finished chunk per frame, and its reader
//! recovers every complete chunk of an unfinished file.

pub mod mcap;
pub mod vtk;

use crate::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// Write `bytes` to `path` atomically: a temporary file in the same folder, then rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |e: std::io::Error| Error::Io {
        path: path.display().to_string(),
        source: e,
    };
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })();
    if let Err(e) = written {
        // A full disk: the previous version of the file stays, the partial copy goes.
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    std::fs::rename(&tmp, path).map_err(io)
}

/// One particle frame, as recorded.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct Frame {
    pub t: f64,
    pub step: u64,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub density: Vec<f64>,
    pub pressure: Vec<f64>,
    /// 0 = fluid, 1 = wall.
    pub kind: Vec<u8>,
}

impl Frame {
    /// The frame of `p` at (t, step), its particles in their initial order: `origin` is each
    /// particle's initial index (empty, or ascending, when the run has not sorted its
    /// particles, [`crate::sim::reorder`]), so a frame's particle k is the same particle in
    /// every frame.
    pub fn from_particles(
        t: f64,
        step: u64,
        p: &crate::particles::Particles<2>,
        origin: &[u32],
    ) -> Self {
        let n = p.len();
        let order: Vec<usize> = if origin.len() == n && !origin.is_sorted() {
            let mut o: Vec<usize> = (0..n).collect();
            o.sort_unstable_by_key(|&i| origin[i]);
            o
        } else {
            (0..n).collect()
        };
        let of = |f: &dyn Fn(usize) -> f64| order.iter().map(|&i| f(i)).collect::<Vec<f64>>();
        Frame {
            t,
            step,
            x: of(&|i| p.position[i][0]),
            y: of(&|i| p.position[i][1]),
            vx: of(&|i| p.velocity[i][0]),
            vy: of(&|i| p.velocity[i][1]),
            density: of(&|i| p.density[i]),
            pressure: of(&|i| p.pressure[i]),
            kind: order.iter().map(|&i| p.kind[i] as u8).collect(),
        }
    }
}
