//! A wind field as legacy VTK (`# vtk DataFile Version 3.0`), for ParaView, VisIt and meshio.
//!
//! The dataset is `STRUCTURED_POINTS`: one point per cell centre (`DIMENSIONS nx ny 1`,
//! `ORIGIN` the centre of cell (0, 0), `SPACING` the resolution, all in metres), so the points
//! are exactly the cells of the `wespr.field` table and its values are point data, not
//! interpolated. VTK orders points x fastest, then y: the field's row-major order from the south
//! row, so the columns are written as they are stored.
//!
//! The data are `BINARY` (big-endian, as the legacy format defines it), not `ASCII`: a reader
//! gets the solver's float32 values bit for bit, with no decimal round trip to trust, and the
//! file is about half the size (1.5 MB rather than ~2.9 MB for env2 at 1 cm) and loads faster.
//! The header stays plain text. Arrays, in this order:
//!
//! * `VECTORS velocity float`: (ux, uy, 0), m/s
//! * `SCALARS speed float 1`, `SCALARS rms float 1` (m/s), `SCALARS density float 1` (lattice)
//! * `SCALARS solid int 1`: 1 in obstacle cells, else 0
//!
//! Each block of binary values ends with one `\n` before the next keyword line.

use std::io::{self, Write};
use std::path::Path;

use anyhow::{Context, Result, bail};

use crate::grid::centre_offset;
use crate::store::write_atomic;
use crate::wind::WindField;

/// The legacy format's limit on the title line.
const MAX_TITLE: usize = 255;

/// Writes `field` as legacy VTK to `out`. Fails (InvalidInput) only on a field whose columns
/// do not have `nx × ny` values; otherwise only if `out` does.
pub fn write_vtk(field: &WindField, out: &mut impl Write) -> io::Result<()> {
    let n = field.nx * field.ny;
    let lengths = [
        ("solid", field.solid.len()),
        ("ux", field.ux.len()),
        ("uy", field.uy.len()),
        ("speed", field.speed.len()),
        ("rms", field.rms.len()),
        ("density", field.density.len()),
    ];
    if let Some((name, len)) = lengths.into_iter().find(|&(_, len)| len != n) {
        let msg = format!("the field's {name} has {len} values for {} × {} = {n} cells", field.nx, field.ny);
        return Err(io::Error::new(io::ErrorKind::InvalidInput, msg));
    }
    let res = field.resolution;
    let x0 = field.origin.x + centre_offset(0, res);
    let y0 = field.origin.y + centre_offset(0, res);
    write!(
        out,
        "# vtk DataFile Version 3.0\n{}\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS {} {} 1\nORIGIN {x0} {y0} 0\nSPACING {res} {res} {res}\nPOINT_DATA {n}\n",
        title(field),
        field.nx,
        field.ny
    )?;
    out.write_all(b"VECTORS velocity float\n")?;
    block(out, field.ux.iter().zip(&field.uy).flat_map(|(&x, &y)| [x, y, 0.0]).map(f32::to_be_bytes))?;
    for (name, values) in [("speed", &field.speed), ("rms", &field.rms), ("density", &field.density)] {
        write!(out, "SCALARS {name} float 1\nLOOKUP_TABLE default\n")?;
        block(out, values.iter().map(|v| v.to_be_bytes()))?;
    }
    out.write_all(b"SCALARS solid int 1\nLOOKUP_TABLE default\n")?;
    block(out, field.solid.iter().map(|&s| i32::from(s).to_be_bytes()))
}

/// Renders the field and writes it to `path` atomically (a reader sees the old file or the
/// new one), creating missing parent directories. The file is left readable by all (0644), as
/// a file to hand to other tools.
pub fn write_vtk_file(field: &WindField, path: &Path) -> Result<()> {
    if path.is_dir() {
        bail!("{} is a directory; give the path of the .vtk file to write, e.g. {}", path.display(), path.join("field.vtk").display());
    }
    let n = field.nx * field.ny;
    let mut bytes = Vec::with_capacity(1024 + n * 4 * (3 + 3 + 1) + 8);
    write_vtk(field, &mut bytes).context("cannot render the field as VTK")?;
    write_atomic(path, &bytes).with_context(|| format!("cannot write the VTK file {}", path.display()))
}

/// One line saying what the file holds (newlines and other control characters replaced).
fn title(field: &WindField) -> String {
    let info = &field.info;
    let converged = if info.converged { "converged".to_owned() } else { format!("not converged, residual {:.2e}", info.residual) };
    let text = format!(
        "wespr.field: wind (m/s) at {} x {} cell centres, {} m; solver {}, {} steps, {converged}",
        field.nx, field.ny, field.resolution, info.solver, info.steps
    );
    text.chars().map(|c| if c.is_control() { ' ' } else { c }).take(MAX_TITLE).collect()
}

fn block(out: &mut impl Write, words: impl Iterator<Item = [u8; 4]>) -> io::Result<()> {
    let bytes: Vec<u8> = words.flatten().collect();
    out.write_all(&bytes)?;
    out.write_all(b"\n")
}

#[cfg(test)]
pub(crate) mod tests {
    use nalgebra::Point2;

    use super::*;
    use crate::lbm::{Collision, LatticeParams};
    use crate::wind::FieldInfo;

    /// 3 × 2 cells of 0.5 m from (1, 2); every value distinct, so order errors show.
    pub(crate) fn field() -> WindField {
        let k = |scale: f32, offset: f32| (0..6).map(|k| k as f32 * scale + offset).collect::<Vec<_>>();
        WindField {
            nx: 3,
            ny: 2,
            resolution: 0.5,
            origin: Point2::new(1.0, 2.0),
            solid: vec![false, true, false, false, false, true],
            ux: vec![0.1, -1.25, 2.0, 3.5, 4.0, -5.75],
            uy: k(10.0, 0.125),
            speed: k(1.0, 100.0),
            rms: k(-1.0, 0.3),
            density: k(0.001, 1.0),
            info: FieldInfo {
                solver: "cpu".into(),
                solver_params: serde_json::to_value(LatticeParams::new(Collision::Trt, 0.1, 250.0, 40.0, 3.0 / 16.0, None).unwrap()).unwrap(),
                metres_per_second_per_lattice: 55.0,
                steps: 2000,
                residual: 5e-4,
                converged: true,
                wall_s: 0.1,
            },
        }
    }

    /// The file as text lines and the binary blocks after `VECTORS` and `LOOKUP_TABLE` lines,
    /// each block checked to end with one newline.
    fn parse(bytes: &[u8], points: usize) -> (Vec<String>, Vec<Vec<[u8; 4]>>) {
        let (mut lines, mut blocks, mut at) = (Vec::new(), Vec::new(), 0);
        while at < bytes.len() {
            let end = at + bytes[at..].iter().position(|&b| b == b'\n').expect("a header line ends with a newline");
            let line = std::str::from_utf8(&bytes[at..end]).expect("header lines are text").to_owned();
            at = end + 1;
            let words = match line.as_str() {
                l if l.starts_with("VECTORS ") => 3 * points,
                "LOOKUP_TABLE default" => points,
                _ => 0,
            };
            lines.push(line);
            if words > 0 {
                let data = &bytes[at..at + 4 * words];
                blocks.push(data.chunks_exact(4).map(|c| c.try_into().unwrap()).collect());
                at += 4 * words;
                assert_eq!(bytes[at], b'\n', "block {} does not end with a newline", blocks.len());
                at += 1;
            }
        }
        (lines, blocks)
    }

    #[test]
    fn a_tiny_field_has_the_exact_header_and_values_in_row_major_order() {
        let f = field();
        let mut bytes = Vec::new();
        write_vtk(&f, &mut bytes).unwrap();
        let (lines, blocks) = parse(&bytes, 6);
        let expected = [
            "# vtk DataFile Version 3.0",
            "wespr.field: wind (m/s) at 3 x 2 cell centres, 0.5 m; solver cpu, 2000 steps, converged",
            "BINARY",
            "DATASET STRUCTURED_POINTS",
            "DIMENSIONS 3 2 1",
            "ORIGIN 1.25 2.25 0",
            "SPACING 0.5 0.5 0.5",
            "POINT_DATA 6",
            "VECTORS velocity float",
            "SCALARS speed float 1",
            "LOOKUP_TABLE default",
            "SCALARS rms float 1",
            "LOOKUP_TABLE default",
            "SCALARS density float 1",
            "LOOKUP_TABLE default",
            "SCALARS solid int 1",
            "LOOKUP_TABLE default",
        ];
        assert_eq!(lines, expected);

        let floats = |b: &Vec<[u8; 4]>| b.iter().map(|w| f32::from_be_bytes(*w)).collect::<Vec<_>>();
        let velocity: Vec<f32> = (0..6).flat_map(|k| [f.ux[k], f.uy[k], 0.0]).collect();
        assert_eq!(floats(&blocks[0]), velocity);
        // Bit for bit, not to a tolerance: binary has no decimal round trip.
        assert_eq!(blocks[0][0], 0.1f32.to_be_bytes());
        assert_eq!(floats(&blocks[1]), f.speed);
        assert_eq!(floats(&blocks[2]), f.rms);
        assert_eq!(floats(&blocks[3]), f.density);
        let solid: Vec<i32> = blocks[4].iter().map(|w| i32::from_be_bytes(*w)).collect();
        assert_eq!(solid, [0, 1, 0, 0, 0, 1]);
    }

    #[test]
    fn an_unconverged_field_says_so_in_the_title() {
        let mut f = field();
        f.info.converged = false;
        f.info.residual = 0.41571;
        f.info.solver = "cpu\nsecond line".into();
        let mut bytes = Vec::new();
        write_vtk(&f, &mut bytes).unwrap();
        let (lines, _) = parse(&bytes, 6);
        let title = &lines[1];
        assert!(title.ends_with("solver cpu second line, 2000 steps, not converged, residual 4.16e-1"), "{title}");
    }

    #[test]
    fn columns_of_the_wrong_length_are_refused() {
        let mut f = field();
        f.rms.pop();
        let err = write_vtk(&f, &mut Vec::new()).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
        assert!(err.to_string().contains("rms has 5 values for 3 × 2 = 6 cells"), "{err}");
    }

    #[test]
    fn files_are_written_whole_and_directories_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/field.vtk");
        write_vtk_file(&field(), &path).unwrap();
        let mut expected = Vec::new();
        write_vtk(&field(), &mut expected).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), expected);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            assert_eq!(std::fs::metadata(&path).unwrap().permissions().mode() & 0o777, 0o644);
        }
        let err = format!("{:#}", write_vtk_file(&field(), dir.path()).unwrap_err());
        assert!(err.contains("is a directory"), "{err}");
    }
}
