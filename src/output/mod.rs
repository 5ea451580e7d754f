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
    pub fn from_particles(t: f64, step: u64, p: &crate::particles::Particles<2>) -> Self {
        Frame {
            t,
            step,
            x: p.position.iter().map(|x| x[0]).collect(),
            y: p.position.iter().map(|x| x[1]).collect(),
            vx: p.velocity.iter().map(|v| v[0]).collect(),
            vy: p.velocity.iter().map(|v| v[1]).collect(),
            density: p.density.clone(),
            pressure: p.pressure.clone(),
            kind: p.kind.iter().map(|k| *k as u8).collect(),
        }
    }
}
