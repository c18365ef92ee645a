//! Motion-capture exports as their systems write them: one rigid body's poses become a flight.
//!
//! * **OptiTrack Motive CSV**: a first row of `key,value` pairs (`Format Version`, `Rotation
//!   Type`, `Length Units`, …), a blank row, then rows labelled `Type`, `Name`, `ID` (label in
//!   the first or second column), a row naming `Rotation` / `Position` per column, and
//!   `Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,…`. Quaternion rotations only (W last); lengths in
//!   `Meters`, `Centimeters` or `Millimeters`; blank cells where tracking was lost. Motive's
//!   frame is Y-up; it is turned to wespr's Z-up by +90° about X, OptiTrack's own mapping
//!   (X → X, Y → −Z, Z → Y: docs.optitrack.com, "Data Export: C3D"). An export already set to a
//!   Z-up axis convention does not say so in the file: it would be turned twice.
//! * **Qualisys QTM 6D TSV** (`*_6D.tsv`): tab-separated `KEY value` header lines
//!   (`FREQUENCY`, `DATA_INCLUDED 6D`, `BODY_NAMES …`), then `Frame Time <body> X Y Z Roll
//!   Pitch Yaw Residual Rot[0]…Rot[8]` (16 columns per body, in `BODY_NAMES` order), positions
//!   in mm, angles in degrees, applied roll about X, then pitch about Y, then yaw about Z in
//!   the body's axes (QTM manual, "Rotation angles in QTM"). A row of blanks, NaN or zeros is a
//!   lost frame.
//! * **Vicon CSV** (Nexus/Tracker `Segments`): the section name, the frame rate, a row of
//!   `Subject:Segment` names (optionally `Global Angle Subject:Segment`), `Frame,Sub
//!   Frame,RX,RY,RZ,TX,TY,TZ` per segment and a units row (`deg`/`rad`, `mm`/`m`); blank cells
//!   are gaps. RX, RY, RZ are read as a helical (axis-angle) vector, Tracker's "Global Angle";
//!   the metrics use only the positions.
//!
//! A file with several rigid bodies needs [`ImportOptions::body`](crate::logs::ImportOptions);
//! with one, it is used. Errors name the line and column, as the CSV importers' do.

use nalgebra::{UnitQuaternion, Vector3};

use crate::flight::PoseSample;
use crate::logs::Imported;
use crate::logs::csv::{CsvError, MocapPoses, at, decode, import_poses, imported_meta, number};
use crate::logs::variables::orientation_from_quaternion;

/// Importer names in [`crate::flight::Source::Imported::format`].
pub const MOTIVE_FORMAT: &str = "motive_csv";
pub const QUALISYS_FORMAT: &str = "qualisys_tsv";
pub const VICON_FORMAT: &str = "vicon_csv";

/// Non-blank lines as (1-based line number, trimmed cells split on `separator`).
fn lines(text: &str, separator: char) -> Vec<(usize, Vec<&str>)> {
    text.split('\n')
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r').split(separator).map(str::trim).collect::<Vec<_>>()))
        .filter(|(_, cells)| cells.iter().any(|c| !c.is_empty()))
        .collect()
}

/// The one body to import: `wanted`, or the only one there is.
fn pick_body<'a>(bodies: &'a [String], wanted: Option<&str>, line: usize, what: &str) -> Result<&'a str, CsvError> {
    let listed = || bodies.iter().map(|b| format!("{b:?}")).collect::<Vec<_>>().join(", ");
    match (wanted, bodies) {
        (_, []) => Err(at(line, 1, format!("no {what} in the file"))),
        (None, [only]) => Ok(only),
        (None, _) => Err(at(line, 1, format!("the file has {} {what}s ({}): pick one with --body NAME", bodies.len(), listed()))),
        (Some(name), _) => bodies
            .iter()
            .find(|b| *b == name || b.rsplit(':').next() == Some(name))
            .map(String::as_str)
            .ok_or_else(|| at(line, 1, format!("no {what} named {name:?}: the file has {}", listed()))),
    }
}

/// A cell as a number; `None` when blank (tracking lost).
fn cell(line: usize, cells: &[&str], column: usize, what: &str) -> Result<Option<f64>, CsvError> {
    match cells.get(column).copied().unwrap_or("") {
        "" => Ok(None),
        c => number(line, column + 1, c, what).map(Some),
    }
}

/// Poses from `rows` of cells: `read` gives a row's (t, position, orientation) or `None` for a
/// lost frame (a blank, non-finite value).
fn poses<'a>(
    rows: impl Iterator<Item = &'a (usize, Vec<&'a str>)>,
    mut read: impl FnMut(usize, &[&str]) -> Result<Option<(f64, Vector3<f64>, UnitQuaternion<f64>)>, CsvError>,
) -> Result<MocapPoses, CsvError> {
    let mut out = MocapPoses { pose: Vec::new(), skipped_lines: Vec::new() };
    for (line, cells) in rows {
        match read(*line, cells)? {
            Some((t, position, orientation)) if t.is_finite() && position.iter().all(|v| v.is_finite()) => {
                out.pose.push(PoseSample { t, position, orientation })
            }
            _ => out.skipped_lines.push(*line),
        }
    }
    Ok(out)
}

/// Motive → wespr: Y-up to Z-up, +90° about X.
fn motive_to_z_up(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.z, v.y)
}

/// Parse an OptiTrack Motive CSV take: the poses of rigid body `body` and the notes.
pub fn parse_motive(text: &str, body: Option<&str>) -> Result<(MocapPoses, Vec<String>), CsvError> {
    let rows = lines(text, ',');
    let Some((first_line, meta)) = rows.first() else { return Err(CsvError::Empty) };
    if meta.first() != Some(&"Format Version") {
        return Err(at(*first_line, 1, format!("expected Motive's first row to start with `Format Version`, found {:?}", meta[0])));
    }
    let setting = |key: &str| meta.chunks(2).find(|kv| kv[0] == key).and_then(|kv| kv.get(1).copied());
    match setting("Rotation Type") {
        Some("Quaternion") | None => {}
        Some(other) => {
            return Err(at(*first_line, 1, format!("Rotation Type {other:?} is not supported: export the take with Rotation Type Quaternion")));
        }
    }
    let scale = match setting("Length Units").unwrap_or("Meters") {
        "Meters" => 1.0,
        "Centimeters" => 0.01,
        "Millimeters" => 0.001,
        other => return Err(at(*first_line, 1, format!("Length Units {other:?}: expected Meters, Centimeters or Millimeters"))),
    };
    // A header row by its label, in the first or second column; its cells from column 2 on.
    let labelled = |label: &str| rows.iter().find(|(_, c)| c.first() == Some(&label) || c.get(1) == Some(&label));
    let header =
        labelled("Frame").ok_or_else(|| at(*first_line, 1, "no `Frame,Time (Seconds),…` row: is this a Motive CSV export with its header?"))?;
    let (Some(types), Some(names)) = (labelled("Type"), labelled("Name")) else {
        return Err(at(header.0, 1, "the `Type` and `Name` rows are missing above the `Frame` row"));
    };
    // The row naming Rotation / Position sits right above `Frame`.
    let kinds = rows.iter().rev().skip_while(|r| r.0 != header.0).nth(1).filter(|r| r.1.contains(&"Position"));
    let Some(kinds) = kinds else { return Err(at(header.0, 1, "no `Rotation`/`Position` row above the `Frame` row")) };
    fn at_col<'a>(row: &(usize, Vec<&'a str>), k: usize) -> &'a str {
        row.1.get(k).copied().unwrap_or("")
    }
    let mut bodies: Vec<String> = Vec::new();
    for k in 2..header.1.len() {
        if at_col(types, k) == "Rigid Body" && !bodies.iter().any(|b| b == at_col(names, k)) {
            bodies.push(at_col(names, k).to_owned());
        }
    }
    let body = pick_body(&bodies, body, names.0, "rigid body")?;
    let column = |kind: &str, axis: &str| {
        (2..header.1.len())
            .find(|&k| at_col(types, k) == "Rigid Body" && at_col(names, k) == body && at_col(kinds, k) == kind && at_col(header, k) == axis)
            .ok_or_else(|| at(header.0, 1, format!("rigid body {body:?} has no {kind} {axis} column")))
    };
    let q = [column("Rotation", "X")?, column("Rotation", "Y")?, column("Rotation", "Z")?, column("Rotation", "W")?];
    let p = [column("Position", "X")?, column("Position", "Y")?, column("Position", "Z")?];
    let data = rows.iter().skip_while(|r| r.0 != header.0).skip(1);
    let poses = poses(data, |line, cells| {
        let Some(t) = cell(line, cells, 1, "Time (Seconds)")? else { return Err(at(line, 2, "blank time")) };
        let (mut v, mut w) = ([0.0; 3], [0.0; 4]);
        for (slot, &k) in v.iter_mut().zip(&p) {
            let Some(x) = cell(line, cells, k, "a position")? else { return Ok(None) };
            *slot = x * scale;
        }
        for (slot, &k) in w.iter_mut().zip(&q) {
            let Some(x) = cell(line, cells, k, "a rotation")? else { return Ok(None) };
            *slot = x;
        }
        let axis = motive_to_z_up(Vector3::new(w[0], w[1], w[2]));
        Ok(Some((t, motive_to_z_up(Vector3::from(v)), orientation_from_quaternion(axis.x, axis.y, axis.z, w[3]))))
    })?;
    let notes =
        vec![format!("Motive rigid body {body:?}; Y-up turned to Z-up (x, −z, y); lengths in {}", setting("Length Units").unwrap_or("Meters"))];
    Ok((poses, notes))
}

/// Parse a Qualisys QTM 6D TSV export: the poses of body `body` and the notes.
pub fn parse_qualisys(text: &str, body: Option<&str>) -> Result<(MocapPoses, Vec<String>), CsvError> {
    let rows = lines(text, '\t');
    let Some(header) = rows.iter().find(|r| r.1[0] == "Frame") else {
        return Err(at(rows.first().map_or(1, |r| r.0), 1, "no `Frame\tTime\t…` column row: export the 6D data with its TSV header"));
    };
    let key = |k: &str| rows.iter().take_while(|r| r.0 < header.0).find(|r| r.1[0] == k);
    if let Some((line, cells)) = key("DATA_INCLUDED").filter(|r| r.1.get(1) != Some(&"6D")) {
        return Err(at(*line, 2, format!("DATA_INCLUDED {:?}: expected 6D (export 6DOF data, the `_6D.tsv` file)", cells.get(1).unwrap_or(&""))));
    }
    let Some((names_line, names)) = key("BODY_NAMES") else { return Err(at(header.0, 1, "no BODY_NAMES line in the header")) };
    let bodies: Vec<String> = names[1..].iter().filter(|n| !n.is_empty()).map(|n| n.to_string()).collect();
    let body = pick_body(&bodies, body, *names_line, "body")?;
    let index = bodies.iter().position(|b| b == body).expect("picked from the list");
    let first = 2 + 16 * index;
    if header.1.get(first).is_none_or(|c| !c.ends_with('X')) {
        return Err(at(header.0, first + 1, format!("expected body {body:?}'s `X` column here (16 columns per body after Frame and Time)")));
    }
    let mm = 0.001;
    let data = rows.iter().filter(|r| r.0 > header.0 && r.1[0] != "EVENT");
    let poses = poses(data, |line, cells| {
        let Some(t) = cell(line, cells, 1, "Time")? else { return Err(at(line, 2, "blank time")) };
        let mut v = [0.0; 6];
        for (k, slot) in v.iter_mut().enumerate() {
            let Some(x) = cell(line, cells, first + k, ["X", "Y", "Z", "Roll", "Pitch", "Yaw"][k])? else { return Ok(None) };
            *slot = x;
        }
        if v.iter().all(|x| *x == 0.0) {
            return Ok(None);
        }
        let [roll, pitch, yaw] = [v[3], v[4], v[5]].map(f64::to_radians);
        let orientation = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        Ok(Some((t, Vector3::new(v[0], v[1], v[2]) * mm, orientation)))
    })?;
    Ok((poses, vec![format!("Qualisys body {body:?}; positions in mm, roll–pitch–yaw in degrees")]))
}

/// Parse a Vicon CSV export's `Segments` section: the poses of segment `body` and the notes.
pub fn parse_vicon(text: &str, body: Option<&str>) -> Result<(MocapPoses, Vec<String>), CsvError> {
    let rows = lines(text, ',');
    let Some(start) = rows.iter().position(|r| r.1[0] == "Segments" || r.1[0] == "Model Outputs") else {
        return Err(at(rows.first().map_or(1, |r| r.0), 1, "no `Segments` section: export the segments (Tracker: global angles and positions)"));
    };
    let section = &rows[start..];
    let [_, (rate_line, rate), (names_line, names), (columns_line, columns), (units_line, units), ..] = section else {
        return Err(at(section[0].0, 1, "the section ends before its rate, names, columns and units rows"));
    };
    let rate = number(*rate_line, 1, rate[0], "the frame rate in Hz")?;
    if !(rate.is_finite() && rate > 0.0) {
        return Err(at(*rate_line, 1, format!("frame rate {rate} Hz: expected a positive number")));
    }
    if columns.first() != Some(&"Frame") || columns.get(1) != Some(&"Sub Frame") {
        return Err(at(*columns_line, 1, "expected the columns row to start `Frame,Sub Frame`"));
    }
    let name_of = |cell: &str| cell.strip_prefix("Global Angle ").unwrap_or(cell).to_owned();
    let groups: Vec<(usize, String)> = names.iter().enumerate().skip(2).filter(|(_, c)| !c.is_empty()).map(|(k, c)| (k, name_of(c))).collect();
    let bodies: Vec<String> = groups.iter().map(|g| g.1.clone()).collect();
    let body = pick_body(&bodies, body, *names_line, "segment")?;
    let first = groups.iter().find(|g| g.1 == body).expect("picked from the list").0;
    let expected = ["RX", "RY", "RZ", "TX", "TY", "TZ"];
    for (k, name) in expected.iter().enumerate() {
        if columns.get(first + k) != Some(name) {
            return Err(at(*columns_line, first + k + 1, format!("expected {name} for segment {body:?} (RX,RY,RZ,TX,TY,TZ)")));
        }
    }
    let unit = |k: usize, options: &[(&str, f64)]| {
        let u = units.get(first + k).copied().unwrap_or("");
        options.iter().find(|o| o.0 == u).map(|o| o.1).ok_or_else(|| {
            at(*units_line, first + k + 1, format!("unit {u:?}: expected one of {}", options.iter().map(|o| o.0).collect::<Vec<_>>().join(", ")))
        })
    };
    let angle = unit(0, &[("deg", 1f64.to_radians()), ("rad", 1.0)])?;
    let length = unit(3, &[("mm", 0.001), ("m", 1.0)])?;
    // The section's data: up to the next section (a row whose first cell is not a frame number).
    let data = section[5..].iter().take_while(|r| r.1[0].parse::<f64>().is_ok());
    let poses = poses(data, |line, cells| {
        // Sub Frame counts device samples within a frame; segments have one per frame.
        let frame = number(line, 1, cells[0], "Frame")?;
        let mut v = [0.0; 6];
        for (k, slot) in v.iter_mut().enumerate() {
            let Some(x) = cell(line, cells, first + k, expected[k])? else { return Ok(None) };
            *slot = x;
        }
        let orientation = UnitQuaternion::from_scaled_axis(Vector3::new(v[0], v[1], v[2]) * angle);
        Ok(Some((frame / rate, Vector3::new(v[3], v[4], v[5]) * length, orientation)))
    })?;
    Ok((poses, vec![format!("Vicon segment {body:?} at {rate} Hz; RX, RY, RZ read as a helical (axis-angle) vector")]))
}

/// Import one of the vendor formats ([`MOTIVE_FORMAT`], [`QUALISYS_FORMAT`], [`VICON_FORMAT`]).
pub fn import(bytes: &[u8], file_name: &str, format: &str, body: Option<&str>) -> Result<Imported, CsvError> {
    let text = decode(bytes)?;
    let (poses, notes) = match format {
        MOTIVE_FORMAT => parse_motive(text, body)?,
        QUALISYS_FORMAT => parse_qualisys(text, body)?,
        _ => parse_vicon(text, body)?,
    };
    Ok(import_poses(poses, imported_meta(bytes, file_name, format), notes))
}
