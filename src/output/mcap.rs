//! MCAP recording: channel `/particles` (one [`Frame`] per output time) and `/diagnostics`
//! (one [`Row`] per output time), JSON-encoded with JSON schemas, `log_time` = simulated time in
//! ns. Each frame ends its chunk (`Writer::flush`), so an interrupted run leaves a file whose
//! complete chunks [`read`] recovers; a finished run has the usual summary and footer.

use super::Frame;
use crate::diagnostics::Row;
use crate::error::{Error, Result};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

const FRAME_SCHEMA: &str = r#"{"type":"object","properties":{"t":{"type":"number"},"step":{"type":"integer"},"x":{"type":"array","items":{"type":"number"}},"y":{"type":"array","items":{"type":"number"}},"vx":{"type":"array","items":{"type":"number"}},"vy":{"type":"array","items":{"type":"number"}},"density":{"type":"array","items":{"type":"number"}},"pressure":{"type":"array","items":{"type":"number"}},"kind":{"type":"array","items":{"type":"integer"}}}}"#;
const ROW_SCHEMA: &str =
    r#"{"type":"object","description":"verisph diagnostics row (see README: diagnostics.csv)"}"#;

pub struct Recorder {
    path: PathBuf,
    writer: ::mcap::Writer<BufWriter<std::fs::File>>,
    frames: u16,
    rows: u16,
    /// `/probe/<name>` and `/gauge/<name>` channels, in scene order.
    probes: Vec<u16>,
    gauges: Vec<u16>,
    seq: u32,
}

const PROBE_SCHEMA: &str = r#"{"type":"object","properties":{"t":{"type":"number"},"pressure":{"type":"number"},"velocity":{"type":"array","items":{"type":"number"}},"fluid_fraction":{"type":"number"}}}"#;
const GAUGE_SCHEMA: &str = r#"{"type":"object","properties":{"t":{"type":"number"},"x":{"type":"number"},"height":{"type":"number"},"wet":{"type":"boolean"}}}"#;

fn err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(e.to_string()),
    }
}

impl Recorder {
    /// A recording with the `/particles` and `/diagnostics` channels, and one `/probe/<name>`
    /// and `/gauge/<name>` channel per probe and gauge named.
    pub fn create(path: &Path, probes: &[&str], gauges: &[&str]) -> Result<Self> {
        let file = std::fs::File::create(path).map_err(|e| Error::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        let mut writer = ::mcap::WriteOptions::new()
            .profile("verisph")
            .create(BufWriter::new(file))
            .map_err(|e| err(path, e))?;
        let fs = writer
            .add_schema("verisph.Frame", "jsonschema", FRAME_SCHEMA.as_bytes())
            .map_err(|e| err(path, e))?;
        let rs = writer
            .add_schema("verisph.Diagnostics", "jsonschema", ROW_SCHEMA.as_bytes())
            .map_err(|e| err(path, e))?;
        let frames = writer
            .add_channel(fs, "/particles", "json", &BTreeMap::new())
            .map_err(|e| err(path, e))?;
        let rows = writer
            .add_channel(rs, "/diagnostics", "json", &BTreeMap::new())
            .map_err(|e| err(path, e))?;
        let mut series = |schema: &str, body: &str, topic: String| -> Result<u16> {
            let id = writer
                .add_schema(schema, "jsonschema", body.as_bytes())
                .map_err(|e| err(path, e))?;
            writer
                .add_channel(id, &topic, "json", &BTreeMap::new())
                .map_err(|e| err(path, e))
        };
        let probes = probes
            .iter()
            .map(|n| series("verisph.Probe", PROBE_SCHEMA, format!("/probe/{n}")))
            .collect::<Result<Vec<_>>>()?;
        let gauges = gauges
            .iter()
            .map(|n| series("verisph.Gauge", GAUGE_SCHEMA, format!("/gauge/{n}")))
            .collect::<Result<Vec<_>>>()?;
        Ok(Recorder {
            path: path.to_path_buf(),
            writer,
            frames,
            rows,
            probes,
            gauges,
            seq: 0,
        })
    }

    fn write(&mut self, channel: u16, t: f64, data: &[u8]) -> Result<()> {
        let ns = (t * 1e9).round().max(0.0) as u64;
        self.seq += 1;
        let header = ::mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.seq,
            log_time: ns,
            publish_time: ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| err(&self.path, e))
    }

    /// Record a frame and its diagnostics row, and finish the chunk.
    pub fn record(&mut self, frame: &Frame, row: &Row) -> Result<()> {
        let f = serde_json::to_vec(frame).map_err(|e| err(&self.path, e))?;
        let r = serde_json::to_vec(row).map_err(|e| err(&self.path, e))?;
        self.write(self.frames, frame.t, &f)?;
        self.write(self.rows, frame.t, &r)?;
        self.writer.flush().map_err(|e| err(&self.path, e))
    }

    /// Record the `k`-th probe's sample (it lands in the chunk the next frame finishes).
    pub fn probe(&mut self, k: usize, sample: &crate::probes::ProbeSample) -> Result<()> {
        let d = serde_json::to_vec(sample).map_err(|e| err(&self.path, e))?;
        self.write(self.probes[k], sample.t, &d)
    }

    /// Record the `k`-th gauge's sample.
    pub fn gauge(&mut self, k: usize, sample: &crate::probes::GaugeSample) -> Result<()> {
        let d = serde_json::to_vec(sample).map_err(|e| err(&self.path, e))?;
        self.write(self.gauges[k], sample.t, &d)
    }

    /// Leave the file as an interrupted process leaves it: the complete chunks written by
    /// [`Recorder::record`], no summary or footer ([`read`] recovers it). The writer would
    /// finish the file when dropped, so it is forgotten (its buffers are already flushed).
    pub fn abandon(self) {
        std::mem::forget(self.writer);
    }

    pub fn finish(mut self) -> Result<()> {
        self.writer.finish().map_err(|e| err(&self.path, e))?;
        Ok(())
    }
}

/// What [`read`] recovered.
pub struct Recording {
    pub frames: Vec<Frame>,
    pub rows: Vec<Row>,
    /// The samples of each `/probe/<name>` and `/gauge/<name>` channel, by name.
    pub probes: BTreeMap<String, Vec<crate::probes::ProbeSample>>,
    pub gauges: BTreeMap<String, Vec<crate::probes::GaugeSample>>,
    /// False when the file ended early (an interrupted run); the frames are those of its
    /// complete chunks.
    pub complete: bool,
    pub error: Option<String>,
}

/// Read a recording, finished or not.
pub fn read(path: &Path) -> Result<Recording> {
    let bytes = std::fs::read(path).map_err(|e| Error::Io {
        path: path.display().to_string(),
        source: e,
    })?;
    let stream = ::mcap::MessageStream::new(&bytes).map_err(|e| err(path, e))?;
    let mut rec = Recording {
        frames: Vec::new(),
        rows: Vec::new(),
        probes: BTreeMap::new(),
        gauges: BTreeMap::new(),
        complete: true,
        error: None,
    };
    for m in stream {
        match m {
            Ok(m) => match m.channel.topic.as_str() {
                "/particles" => rec
                    .frames
                    .push(serde_json::from_slice(&m.data).map_err(|e| err(path, e))?),
                "/diagnostics" => rec
                    .rows
                    .push(serde_json::from_slice(&m.data).map_err(|e| err(path, e))?),
                topic => {
                    if let Some(name) = topic.strip_prefix("/probe/") {
                        rec.probes
                            .entry(name.to_string())
                            .or_default()
                            .push(serde_json::from_slice(&m.data).map_err(|e| err(path, e))?);
                    } else if let Some(name) = topic.strip_prefix("/gauge/") {
                        rec.gauges
                            .entry(name.to_string())
                            .or_default()
                            .push(serde_json::from_slice(&m.data).map_err(|e| err(path, e))?);
                    }
                }
            },
            Err(e) => {
                rec.complete = false;
                rec.error = Some(e.to_string());
                break;
            }
        }
    }
    // A frame is usable only with its diagnostics row (both end the same chunk).
    let n = rec.frames.len().min(rec.rows.len());
    rec.frames.truncate(n);
    rec.rows.truncate(n);
    Ok(rec)
}
