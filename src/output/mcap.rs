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

/// Foxglove's `foxglove.PointCloud` in its JSON encoding (the schema name is what Foxglove
/// matches; the fields follow its published definition: timestamp {sec, nsec}, frame_id, pose,
/// point_stride, fields [{name, offset, type: NumericType}], data as base64). Each point packs,
/// little-endian: x, y, z (= 0), vx, vy, pressure, density as FLOAT64 (type 8) at offsets 0–48
/// and kind (0 fluid, 1 wall) as UINT8 (type 1) at 56: a stride of 57 bytes.
const POINTCLOUD_SCHEMA: &str = r#"{"title":"foxglove.PointCloud","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}},"frame_id":{"type":"string"},"pose":{"type":"object","properties":{"position":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"orientation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}},"point_stride":{"type":"integer","minimum":0},"fields":{"type":"array","items":{"type":"object","properties":{"name":{"type":"string"},"offset":{"type":"integer","minimum":0},"type":{"type":"integer"}}}},"data":{"type":"string","contentEncoding":"base64"}}}"#;

/// The packed layout: (name, offset, Foxglove NumericType).
pub const POINT_FIELDS: &[(&str, u32, u8)] = &[
    ("x", 0, 8),
    ("y", 8, 8),
    ("z", 16, 8),
    ("vx", 24, 8),
    ("vy", 32, 8),
    ("pressure", 40, 8),
    ("density", 48, 8),
    ("kind", 56, 1),
];
pub const POINT_STRIDE: usize = 57;

#[derive(serde::Serialize, serde::Deserialize)]
struct Time {
    sec: u64,
    nsec: u32,
}
#[derive(serde::Serialize, serde::Deserialize)]
struct Vec3 {
    x: f64,
    y: f64,
    z: f64,
}
#[derive(serde::Serialize, serde::Deserialize)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}
#[derive(serde::Serialize, serde::Deserialize)]
struct Pose {
    position: Vec3,
    orientation: Quat,
}
#[derive(serde::Serialize, serde::Deserialize)]
struct Field {
    name: String,
    offset: u32,
    #[serde(rename = "type")]
    kind: u8,
}
/// A `foxglove.PointCloud` message.
#[derive(serde::Serialize, serde::Deserialize)]
struct PointCloud {
    timestamp: Time,
    frame_id: String,
    pose: Pose,
    point_stride: u32,
    fields: Vec<Field>,
    data: String,
}

/// A frame as a `foxglove.PointCloud` (JSON), the simulated time as its timestamp.
fn point_cloud(frame: &Frame) -> PointCloud {
    use base64::Engine;
    let n = frame.x.len();
    let mut data = Vec::with_capacity(n * POINT_STRIDE);
    for i in 0..n {
        for v in [
            frame.x[i],
            frame.y[i],
            0.0,
            frame.vx[i],
            frame.vy[i],
            frame.pressure[i],
            frame.density[i],
        ] {
            data.extend_from_slice(&v.to_le_bytes());
        }
        data.push(frame.kind[i]);
    }
    let ns = (frame.t * 1e9).round().max(0.0) as u64;
    PointCloud {
        timestamp: Time {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        },
        frame_id: "verisph".into(),
        pose: Pose {
            position: Vec3 {
                x: 0.0,
                y: 0.0,
                z: 0.0,
            },
            orientation: Quat {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            },
        },
        point_stride: POINT_STRIDE as u32,
        fields: POINT_FIELDS
            .iter()
            .map(|(name, offset, kind)| Field {
                name: name.to_string(),
                offset: *offset,
                kind: *kind,
            })
            .collect(),
        data: base64::engine::general_purpose::STANDARD.encode(&data),
    }
}

/// Decode a `foxglove.PointCloud` message of this layout back into a frame (its `t` from the
/// message's timestamp field is not used: the caller gives the exact time; `step` is 0 until
/// the caller sets it from the diagnostics row).
fn frame_of(cloud: &PointCloud, t: f64) -> std::result::Result<Frame, String> {
    use base64::Engine;
    let layout: Vec<(String, u32, u8)> = cloud
        .fields
        .iter()
        .map(|f| (f.name.clone(), f.offset, f.kind))
        .collect();
    let expected: Vec<(String, u32, u8)> = POINT_FIELDS
        .iter()
        .map(|(n, o, k)| (n.to_string(), *o, *k))
        .collect();
    if layout != expected || cloud.point_stride as usize != POINT_STRIDE {
        return Err("a point cloud with another field layout".into());
    }
    let data = base64::engine::general_purpose::STANDARD
        .decode(&cloud.data)
        .map_err(|e| e.to_string())?;
    if data.len() % POINT_STRIDE != 0 {
        return Err(format!(
            "{} bytes is not a whole number of points",
            data.len()
        ));
    }
    let n = data.len() / POINT_STRIDE;
    let f = |i: usize, k: usize| {
        let o = i * POINT_STRIDE + 8 * k;
        f64::from_le_bytes(data[o..o + 8].try_into().unwrap_or([0; 8]))
    };
    Ok(Frame {
        t,
        step: 0,
        x: (0..n).map(|i| f(i, 0)).collect(),
        y: (0..n).map(|i| f(i, 1)).collect(),
        vx: (0..n).map(|i| f(i, 3)).collect(),
        vy: (0..n).map(|i| f(i, 4)).collect(),
        pressure: (0..n).map(|i| f(i, 5)).collect(),
        density: (0..n).map(|i| f(i, 6)).collect(),
        kind: (0..n).map(|i| data[i * POINT_STRIDE + 56]).collect(),
    })
}

const ROW_SCHEMA: &str =
    r#"{"type":"object","description":"verisph diagnostics row (see README: diagnostics.csv)"}"#;

/// An open recording. It is complete only when [`Recorder::finish`] closes it: a recorder
/// dropped without that (an error path that returned early, a panic) leaves the file as an
/// interrupted process leaves it, its complete chunks and no summary or footer, so that
/// [`read`] says `complete = false` instead of a run that did not end well passing as one
/// that did. (mcap's own `Writer` would write the footer when dropped.)
pub struct Recorder {
    path: PathBuf,
    /// `None` once finished or abandoned.
    writer: Option<::mcap::Writer<BufWriter<std::fs::File>>>,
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
            .add_schema(
                "foxglove.PointCloud",
                "jsonschema",
                POINTCLOUD_SCHEMA.as_bytes(),
            )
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
            writer: Some(writer),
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
        self.open()?
            .write_to_known_channel(&header, data)
            .map_err(|e| err(&self.path, e))
    }

    /// Record a frame and its diagnostics row, and finish the chunk.
    pub fn record(&mut self, frame: &Frame, row: &Row) -> Result<()> {
        let f = serde_json::to_vec(&point_cloud(frame)).map_err(|e| err(&self.path, e))?;
        let r = serde_json::to_vec(row).map_err(|e| err(&self.path, e))?;
        self.write(self.frames, frame.t, &f)?;
        self.write(self.rows, frame.t, &r)?;
        self.open()?.flush().map_err(|e| err(&self.path, e))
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

    fn open(&mut self) -> Result<&mut ::mcap::Writer<BufWriter<std::fs::File>>> {
        self.writer
            .as_mut()
            .ok_or_else(|| err(&self.path, "the recording is already closed"))
    }

    /// Leave the file as an interrupted process leaves it: the complete chunks written by
    /// [`Recorder::record`], no summary or footer ([`read`] recovers it). What dropping an
    /// unfinished recorder does too.
    pub fn abandon(mut self) {
        self.close_unfinished();
    }

    /// Write the summary and footer: the recording is complete.
    pub fn finish(mut self) -> Result<()> {
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| err(&self.path, e))?;
        }
        Ok(())
    }

    /// The stream without the summary (`into_inner` writes none), its buffer flushed.
    fn close_unfinished(&mut self) {
        if let Some(w) = self.writer.take() {
            let mut stream = w.into_inner();
            let _ = std::io::Write::flush(&mut stream);
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.close_unfinished();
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
    let io = |e: std::io::Error| Error::Io {
        path: path.display().to_string(),
        source: e,
    };
    // Only a regular file that starts with the MCAP magic (a device such as /dev/zero would be
    // read forever, any other file would pass as an "unfinished" recording).
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(io(std::io::Error::other(
            "not a regular file (give a run folder or its run.mcap)",
        )));
    }
    let mut head = [0u8; 8];
    let n = {
        use std::io::Read;
        let mut f = std::fs::File::open(path).map_err(io)?;
        let mut n = 0;
        while n < head.len() {
            match f.read(&mut head[n..]).map_err(io)? {
                0 => break,
                k => n += k,
            }
        }
        n
    };
    if n < head.len() || head != *::mcap::MAGIC {
        return Err(io(std::io::Error::other(
            "not an MCAP file (it does not start with the MCAP magic bytes 0x89 M C A P 0 \\r \\n)",
        )));
    }
    let bytes = std::fs::read(path).map_err(io)?;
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
                "/particles" => {
                    let t = m.log_time as f64 * 1e-9;
                    let frame = match m.channel.schema.as_ref().map(|s| s.name.as_str()) {
                        // Recordings before 2026-12-15: the JSON frame.
                        Some("verisph.Frame") => {
                            serde_json::from_slice(&m.data).map_err(|e| err(path, e))?
                        }
                        _ => {
                            let cloud: PointCloud =
                                serde_json::from_slice(&m.data).map_err(|e| err(path, e))?;
                            frame_of(&cloud, t).map_err(|e| err(path, e))?
                        }
                    };
                    rec.frames.push(frame);
                }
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
    // The exact time and the step come with the row (the point cloud's timestamp is in ns).
    for (f, r) in rec.frames.iter_mut().zip(&rec.rows) {
        f.t = r.t;
        f.step = r.step;
    }
    Ok(rec)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A recorded frame is a `foxglove.PointCloud` as Foxglove defines it (schema name, JSON
    /// message encoding, the fields' names, offsets and NumericTypes, stride, base64 data), its
    /// packed buffer decodes by hand to the particles' values, and `read` gives the frame back
    /// bit for bit.
    #[test]
    fn frames_are_foxglove_point_clouds() {
        use base64::Engine;
        let dir = std::env::temp_dir().join(format!("verisph-pc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        let frame = Frame {
            t: 0.125,
            step: 7,
            x: vec![0.1, -2.5],
            y: vec![0.3, 1e-9],
            vx: vec![1.5, -0.25],
            vy: vec![0.0, 3.0],
            density: vec![1000.5, 999.0],
            pressure: vec![12.75, -3.5],
            kind: vec![0, 1],
        };
        let row = Row {
            t: 0.125,
            step: 7,
            ..Default::default()
        };
        let mut rec = Recorder::create(&path, &[], &[]).unwrap();
        rec.record(&frame, &row).unwrap();
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let msg = ::mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .find(|m| m.channel.topic == "/particles")
            .unwrap();
        assert_eq!(msg.channel.message_encoding, "json");
        let schema = msg.channel.schema.as_ref().unwrap();
        assert_eq!(
            (schema.name.as_str(), schema.encoding.as_str()),
            ("foxglove.PointCloud", "jsonschema")
        );
        let v: serde_json::Value = serde_json::from_slice(&msg.data).unwrap();
        assert_eq!(v["timestamp"]["sec"], 0);
        assert_eq!(v["timestamp"]["nsec"], 125_000_000);
        assert_eq!(v["point_stride"], 57);
        let names: Vec<&str> = v["fields"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f["name"].as_str().unwrap())
            .collect();
        assert_eq!(
            names,
            ["x", "y", "z", "vx", "vy", "pressure", "density", "kind"]
        );
        assert_eq!(v["fields"][7]["type"], 1);
        assert_eq!(v["fields"][5]["type"], 8);
        let data = base64::engine::general_purpose::STANDARD
            .decode(v["data"].as_str().unwrap())
            .unwrap();
        assert_eq!(data.len(), 2 * 57);
        // Particle 1: pressure at byte 57 + 40, kind at 57 + 56.
        let p1 = f64::from_le_bytes(data[57 + 40..57 + 48].try_into().unwrap());
        assert_eq!((p1, data[57 + 56]), (-3.5, 1));
        let z0 = f64::from_le_bytes(data[16..24].try_into().unwrap());
        assert_eq!(z0, 0.0);
        let back = read(&path).unwrap();
        assert!(back.complete);
        assert_eq!(back.frames.len(), 1);
        let f = &back.frames[0];
        assert_eq!((f.t, f.step), (0.125, 7));
        assert_eq!(
            (&f.x, &f.y, &f.vx, &f.vy),
            (&frame.x, &frame.y, &frame.vx, &frame.vy)
        );
        assert_eq!(
            (&f.density, &f.pressure, &f.kind),
            (&frame.density, &frame.pressure, &frame.kind)
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A point cloud of another layout is refused, not misread: another point stride, a field
    /// renamed, or a buffer that is not a whole number of points each give an error; the
    /// layout `point_cloud` writes decodes.
    #[test]
    fn a_point_cloud_of_another_layout_is_refused() {
        use base64::Engine;
        let frame = Frame {
            t: 1.5,
            step: 3,
            x: vec![0.25, 0.5],
            y: vec![1.0, 2.0],
            vx: vec![0.0, 1.0],
            vy: vec![-1.0, 0.0],
            density: vec![1000.0, 1001.0],
            pressure: vec![5.0, 6.0],
            kind: vec![0, 2],
        };
        let good = point_cloud(&frame);
        assert_eq!((good.timestamp.sec, good.timestamp.nsec), (1, 500_000_000));
        let back = frame_of(&good, 1.5).unwrap();
        assert_eq!((back.x, back.kind), (frame.x.clone(), frame.kind.clone()));
        let mut stride = point_cloud(&frame);
        stride.point_stride += 1;
        let e = frame_of(&stride, 1.5).expect_err("another stride is refused");
        assert!(e.contains("layout"), "{e}");
        let mut renamed = point_cloud(&frame);
        renamed.fields[5].name = "p".into();
        let e = frame_of(&renamed, 1.5).expect_err("a renamed field is refused");
        assert!(e.contains("layout"), "{e}");
        let mut short = point_cloud(&frame);
        let mut bytes = base64::engine::general_purpose::STANDARD
            .decode(&short.data)
            .unwrap();
        bytes.pop();
        short.data = base64::engine::general_purpose::STANDARD.encode(&bytes);
        let e = frame_of(&short, 1.5).expect_err("a partial point is refused");
        assert!(e.contains("113 bytes"), "{e}");
    }

    /// A recorder dropped without `finish` leaves the file as an interrupted run does (its
    /// recorded frame readable, `complete = false`); `finish` makes it complete. So a run that
    /// forgot to close its recording (or a `finish` that does nothing) is not taken for one
    /// that ended well.
    #[test]
    fn a_recording_is_complete_only_when_finished() {
        let dir = std::env::temp_dir().join(format!("verisph-finish-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let frame = Frame {
            t: 0.5,
            step: 3,
            x: vec![0.25],
            y: vec![0.75],
            vx: vec![1.0],
            vy: vec![-1.0],
            density: vec![1000.0],
            pressure: vec![2.0],
            kind: vec![0],
        };
        let row = Row::default();
        let outcome = |finish: bool| {
            let path = dir.join(format!("{finish}.mcap"));
            let mut rec = Recorder::create(&path, &["p"], &[]).unwrap();
            rec.record(&frame, &row).unwrap();
            if finish {
                rec.finish().unwrap();
            } else {
                drop(rec);
            }
            let back = read(&path).unwrap();
            println!(
                "finish = {finish}: complete = {}, {} frame(s)",
                back.complete,
                back.frames.len()
            );
            (back.complete, back.frames.len())
        };
        assert_eq!(outcome(true), (true, 1));
        assert_eq!(outcome(false), (false, 1));
        std::fs::remove_dir_all(&dir).ok();
    }
}
