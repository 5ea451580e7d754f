//! VTK output for ParaView: one `.vtu` (unstructured grid of vertices) per frame, written with
//! vtkio, and a `.pvd` collection indexing them by time (rewritten atomically each frame).

use super::{write_atomic, Frame};
use crate::error::{Error, Result};
use std::path::Path;
use vtkio::model::*;

pub fn write_frame(dir: &Path, index: usize, frame: &Frame) -> Result<String> {
    let n = frame.x.len();
    let points: Vec<f64> = (0..n).flat_map(|i| [frame.x[i], frame.y[i], 0.0]).collect();
    let velocity: Vec<f64> = (0..n)
        .flat_map(|i| [frame.vx[i], frame.vy[i], 0.0])
        .collect();
    let scalar = |name: &str, v: Vec<f64>| {
        Attribute::DataArray(DataArray {
            name: name.into(),
            elem: ElementType::Scalars {
                num_comp: 1,
                lookup_table: None,
            },
            data: IOBuffer::F64(v),
        })
    };
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        title: String::from("verisph frame"),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::inline(UnstructuredGridPiece {
            points: IOBuffer::F64(points),
            cells: Cells {
                cell_verts: VertexNumbers::XML {
                    connectivity: (0..n as u64).collect(),
                    offsets: (1..=n as u64).collect(),
                },
                types: vec![CellType::Vertex; n],
            },
            data: Attributes {
                point: vec![
                    Attribute::DataArray(DataArray {
                        name: "velocity".into(),
                        elem: ElementType::Vectors,
                        data: IOBuffer::F64(velocity),
                    }),
                    scalar("density", frame.density.clone()),
                    scalar("pressure", frame.pressure.clone()),
                    scalar("kind", frame.kind.iter().map(|k| *k as f64).collect()),
                ],
                cell: vec![],
            },
        }),
    };
    let name = format!("frame_{index:05}.vtu");
    let mut text: Vec<u8> = Vec::new();
    vtk.write_xml(&mut text).map_err(|e| Error::Io {
        path: dir.join(&name).display().to_string(),
        source: std::io::Error::other(e.to_string()),
    })?;
    write_atomic(&dir.join(&name), &text)?;
    Ok(name)
}

pub fn write_pvd(dir: &Path, entries: &[(f64, String)]) -> Result<()> {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n",
    );
    for (t, f) in entries {
        s.push_str(&format!(
            "    <DataSet timestep=\"{t:.9e}\" part=\"0\" file=\"{f}\"/>\n"
        ));
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    write_atomic(&dir.join("particles.pvd"), s.as_bytes())
}
