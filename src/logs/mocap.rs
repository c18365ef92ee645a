//! Motion-capture exports as their systems write them: one rigid body's poses become a flight.
//!
//! * **OptiTrack Motive CSV**, format versions 1.2 to 1.25 (Motive 1.x to 3.x): a first row of
//!   `key,value` pairs (`Format Version`, `Rotation Type`, `Length Units`, …), then the header
//!   rows, each with its label (`Type`, `Name`, `ID`, `Parent`, …) in the first or second cell
//!   or, in older exports, none (`,,Rigid Body,…`): the asset type per column (`Rigid Body`,
//!   `Rigid Body Marker`, `Marker`, `Bone`, …), the asset name, its ID, optional rows such as
//!   `Parent` (written for bones), a row naming `Rotation` / `Position` per column, and
//!   `Frame,Time,X,Y,Z,W,X,Y,Z,…` (`Time (Seconds)` in newer versions). Labelled rows are found
//!   by label; unlabelled, the type row is the first header row naming a `Rigid Body` column and
//!   the name row the one below it, as every version writes them. Quaternion rotations only (W
//!   last); lengths in `Meters`, `Centimeters` or `Millimeters`; blank cells (or an all-zero
//!   quaternion) where tracking was lost. Sources: OptiTrack, "Data Export: CSV"
//!   (docs.optitrack.com/motive/data-export/data-export-csv and v21.wiki.optitrack.com: blank
//!   cells for occlusions), the 1.2/1.21 layout row by row in cmuphyscomp/hmv-s16
//!   `python/optitrack/csv_reader.py`, and public 1.22–1.25 exports (`Parent` rows for bones).
//!   Motive's frame is Y-up; it is turned to wespr's Z-up by +90° about X, OptiTrack's own
//!   mapping (X → X, Y → −Z, Z → Y: docs.optitrack.com, "Data Export: C3D"). An export already
//!   set to a Z-up axis convention does not say so in the file: it would be turned twice.
//! * **Qualisys QTM 6D TSV** (`*_6D.tsv`): tab-separated `KEY value` header lines
//!   (`FREQUENCY`, `DATA_INCLUDED 6D`, `BODY_NAMES …`), then `Frame Time <body> X Y Z Roll
//!   Pitch Yaw Residual Rot[0]…Rot[8]` (16 columns per body, in `BODY_NAMES` order), positions
//!   in mm, angles in degrees, applied roll about X, then pitch about Y, then yaw about Z in
//!   the body's axes (QTM manual, "Rotation angles in QTM"). A row of blanks, NaN or zeros is a
//!   lost frame.
//! * **Vicon CSV**, Tracker's `Objects` section and Nexus's `Segments` (or `Model Outputs`): the
//!   section name (alone or followed by commas), the frame rate, a row of names
//!   (`Subject:Segment`, or `Global Angle Object:Object` as Tracker writes them), `Frame,Sub
//!   Frame,RX,RY,RZ,TX,TY,TZ` per object and a units row (`deg`/`rad`, `mm`/`m`). Other
//!   sections (Nexus's `Devices` first, `Trajectories`) are passed over. An occluded object's
//!   cells are blank, or its position all zeros: a lost frame. RX, RY, RZ are read as a helical
//!   (axis-angle) vector, Tracker's "Global Angle"; the metrics use only the positions. Sources:
//!   Vicon Tracker help, "Exporting data to CSV" (vicon-help.atlassian.net, Tracker 4.1: how to
//!   export), and the layout as public readers of real exports take it (AG6GR/Vicon_CSV
//!   `import_vicon_csv.py`: section, rate, `Global Angle` names every 6 columns, columns,
//!   units; Nexus/Lock+ files with a `Devices` section before `Trajectories`).
//!
//! A file with several rigid bodies needs [`ImportOptions::body`](crate::logs::ImportOptions);
//! with one, it is used. Errors name the line and column, as the CSV importers' do.

use nalgebra::{UnitQuaternion, Vector3};

use crate::flight::PoseSample;
use crate::logs::Imported;
use crate::logs::csv::{CsvError, MocapPoses, at, decode, import_poses, imported_meta, number};
use crate::logs::variables::orientation_from_quaternion;
use crate::text::count;

/// Importer names in [`crate::flight::Source::Imported::format`].
pub const MOTIVE_FORMAT: &str = "motive_csv";
pub const QUALISYS_FORMAT: &str = "qualisys_tsv";
pub const VICON_FORMAT: &str = "vicon_csv";

/// Vicon sections holding poses, most wanted first, with what their rows are called.
const VICON_POSE_SECTIONS: [(&str, [&str; 2]); 3] =
    [("Objects", ["object", "objects"]), ("Segments", ["segment", "segments"]), ("Model Outputs", ["model output", "model outputs"])];

/// The sections a Vicon CSV export can open with, for [`Format::guess`](crate::logs::Format::guess):
/// the pose sections, and those Nexus or Tracker may write before them.
pub(crate) const VICON_SECTIONS: [&str; 5] = ["Objects", "Segments", "Model Outputs", "Devices", "Trajectories"];

/// A non-blank line: its 1-based number and its trimmed cells.
type Row<'a> = (usize, Vec<&'a str>);

/// Non-blank lines as (1-based line number, trimmed cells split on `separator`).
fn lines(text: &str, separator: char) -> Vec<Row<'_>> {
    text.split('\n')
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r').split(separator).map(str::trim).collect::<Vec<_>>()))
        .filter(|(_, cells)| cells.iter().any(|c| !c.is_empty()))
        .collect()
}

/// The one body to import: `wanted`, or the only one there is; `[what, whats]` names them.
fn pick_body<'a>(bodies: &'a [String], wanted: Option<&str>, line: usize, [what, whats]: [&str; 2]) -> Result<&'a str, CsvError> {
    let listed = || bodies.iter().map(|b| format!("{b:?}")).collect::<Vec<_>>().join(", ");
    match (wanted, bodies) {
        (_, []) => Err(at(line, 1, format!("no {what} in the file"))),
        (None, [only]) => Ok(only),
        (None, _) => Err(at(line, 1, format!("the file has {} ({}): pick one with --body NAME", count(bodies.len(), what, whats), listed()))),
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

/// Motive's header rows, wherever the version put them (see the module doc).
struct MotiveHeader<'r, 'a> {
    types: &'r Row<'a>,
    names: &'r Row<'a>,
    kinds: &'r Row<'a>,
    /// `Frame,Time,X,Y,Z,…`; the data follow it.
    axes: &'r Row<'a>,
}

/// Find the header rows below the settings row `rows[0]`: `Frame,Time…` (or `Time (Seconds)`),
/// the `Rotation`/`Position` row right above it, and above that the type and name rows, by
/// label if they have one, else by content and position, so that 1.x exports (no labels) and
/// 2.x/3.x ones (labels, `Parent` rows) are read alike.
fn motive_header<'r, 'a>(rows: &'r [Row<'a>]) -> Result<MotiveHeader<'r, 'a>, CsvError> {
    let first_line = rows.first().map_or(1, |r| r.0);
    let Some(frame) = rows.iter().position(|r| r.1[0] == "Frame") else {
        return Err(at(first_line, 1, "no `Frame,Time,…` row: is this a Motive CSV export with its header?"));
    };
    let axes = &rows[frame];
    if !axes.1.get(1).is_some_and(|c| c.starts_with("Time")) {
        return Err(at(axes.0, 2, "expected `Time` or `Time (Seconds)` after `Frame`: export the take with its header"));
    }
    let Some(kinds) = frame.checked_sub(1).filter(|&k| k > 0).map(|k| &rows[k]).filter(|r| r.1.contains(&"Position")) else {
        return Err(at(axes.0, 1, "no `Rotation`/`Position` row right above the `Frame` row"));
    };
    // The rows between the settings and the `Rotation`/`Position` row.
    let above = &rows[1..frame - 1];
    let labelled = |label: &str| above.iter().position(|r| r.1[0] == label || r.1.get(1) == Some(&label));
    let types = labelled("Type").or_else(|| above.iter().position(|r| r.1.iter().skip(2).any(|c| *c == "Rigid Body")));
    let Some(types) = types else {
        let message = format!(
            "no `Type` row naming `Rigid Body` columns between the `Format Version` row (line {first_line}) and this one: \
             export the take with Rigid Bodies and its header"
        );
        return Err(at(kinds.0, 1, message));
    };
    let names = labelled("Name").unwrap_or(types + 1);
    if names >= above.len() {
        return Err(at(above[types].0, 1, "no `Name` row between the `Type` row and the `Rotation`/`Position` row"));
    }
    Ok(MotiveHeader { types: &above[types], names: &above[names], kinds, axes })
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
    let MotiveHeader { types, names, kinds, axes } = motive_header(&rows)?;
    fn at_col<'a>(row: &Row<'a>, k: usize) -> &'a str {
        row.1.get(k).copied().unwrap_or("")
    }
    let mut bodies: Vec<String> = Vec::new();
    for k in 2..axes.1.len() {
        if at_col(types, k) == "Rigid Body" && !bodies.iter().any(|b| b == at_col(names, k)) {
            bodies.push(at_col(names, k).to_owned());
        }
    }
    let body = pick_body(&bodies, body, names.0, ["rigid body", "rigid bodies"])?;
    let column = |kind: &str, axis: &str| {
        (2..axes.1.len())
            .find(|&k| at_col(types, k) == "Rigid Body" && at_col(names, k) == body && at_col(kinds, k) == kind && at_col(axes, k) == axis)
            .ok_or_else(|| at(axes.0, 1, format!("rigid body {body:?} has no {kind} {axis} column")))
    };
    let q = [column("Rotation", "X")?, column("Rotation", "Y")?, column("Rotation", "Z")?, column("Rotation", "W")?];
    let p = [column("Position", "X")?, column("Position", "Y")?, column("Position", "Z")?];
    let time = axes.1[1];
    let data = rows.iter().skip_while(|r| r.0 != axes.0).skip(1);
    let poses = poses(data, |line, cells| {
        let Some(t) = cell(line, cells, 1, time)? else { return Err(at(line, 2, "blank time")) };
        let (mut v, mut w) = ([0.0; 3], [0.0; 4]);
        for (slot, &k) in v.iter_mut().zip(&p) {
            let Some(x) = cell(line, cells, k, "a position")? else { return Ok(None) };
            *slot = x * scale;
        }
        for (slot, &k) in w.iter_mut().zip(&q) {
            let Some(x) = cell(line, cells, k, "a rotation")? else { return Ok(None) };
            *slot = x;
        }
        if w == [0.0; 4] {
            return Ok(None);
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
    let body = pick_body(&bodies, body, *names_line, ["body", "bodies"])?;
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

/// Parse a Vicon CSV export's `Objects` (Tracker) or `Segments` (Nexus) section, else its
/// `Model Outputs`: the poses of object `body` and the notes.
pub fn parse_vicon(text: &str, body: Option<&str>) -> Result<(MocapPoses, Vec<String>), CsvError> {
    let rows = lines(text, ',');
    let found = VICON_POSE_SECTIONS.iter().find_map(|(name, what)| rows.iter().position(|r| r.1[0] == *name).map(|start| (start, *what)));
    let Some((start, what)) = found else {
        return Err(at(
            rows.first().map_or(1, |r| r.0),
            1,
            "no `Objects`, `Segments` or `Model Outputs` section: export the objects' (Tracker) or segments' (Nexus) global angles and positions",
        ));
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
    let body = pick_body(&bodies, body, *names_line, what)?;
    let first = groups.iter().find(|g| g.1 == body).expect("picked from the list").0;
    let expected = ["RX", "RY", "RZ", "TX", "TY", "TZ"];
    for (k, name) in expected.iter().enumerate() {
        if columns.get(first + k) != Some(name) {
            return Err(at(*columns_line, first + k + 1, format!("expected {name} for {} {body:?} (RX,RY,RZ,TX,TY,TZ)", what[0])));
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
        // Sub Frame counts device samples within a frame; objects have one per frame.
        let frame = number(line, 1, cells[0], "Frame")?;
        let mut v = [0.0; 6];
        for (k, slot) in v.iter_mut().enumerate() {
            let Some(x) = cell(line, cells, first + k, expected[k])? else { return Ok(None) };
            *slot = x;
        }
        // An occluded object is written at the origin.
        if v[3..] == [0.0; 3] {
            return Ok(None);
        }
        let orientation = UnitQuaternion::from_scaled_axis(Vector3::new(v[0], v[1], v[2]) * angle);
        Ok(Some((frame / rate, Vector3::new(v[3], v[4], v[5]) * length, orientation)))
    })?;
    let section_name = section[0].1[0];
    Ok((poses, vec![format!("Vicon {section_name} {} {body:?} at {rate} Hz; RX, RY, RZ read as a helical (axis-angle) vector", what[0])]))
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

#[cfg(test)]
mod tests {
    use super::*;

    const SETTINGS: &str = "Format Version,1.21,Rotation Type,Quaternion,Length Units,Meters\n\n";

    /// The (line, second data cell) of the type and name rows `motive_header` picks.
    fn picked(header: &str) -> Result<[(usize, String); 2], CsvError> {
        let text = format!("{SETTINGS}{header}");
        let rows = lines(&text, ',');
        let h = motive_header(&rows)?;
        Ok([h.types, h.names].map(|r| (r.0, r.1[2].to_owned())))
    }

    #[test]
    fn motive_header_rows_by_label_or_by_position() {
        let kinds_and_axes = ",,Rotation,Position\nFrame,Time,X,X\n";
        let expect = Ok([(3, "Rigid Body".to_owned()), (4, "cf".to_owned())]);
        // 1.2x, no labels; 2.x/3.x labelled in either cell, with Parent and ActiveID rows.
        assert_eq!(picked(&format!(",,Rigid Body,Rigid Body\n,,cf,cf\n,,1,1\n{kinds_and_axes}")), expect);
        assert_eq!(picked(&format!(",Type,Rigid Body,Rigid Body\n,Name,cf,cf\n,ID,1,1\n,Parent,,\n{kinds_and_axes}")), expect);
        assert_eq!(picked(&format!("Type,,Rigid Body,Rigid Body\nName,,cf,cf\nID,,1,1\nActiveID,,7,7\n{kinds_and_axes}")), expect);
        // Unlabelled with a Parent row: the name row is still the one below the type row.
        assert_eq!(picked(&format!(",,Rigid Body,Rigid Body\n,,cf,cf\n,,1,1\n,,wand,wand\n{kinds_and_axes}")), expect);
        let err = picked(&format!(",,Rigid Body,Rigid Body\n{kinds_and_axes}")).unwrap_err().to_string();
        assert!(err.starts_with("line 3, column 1: no `Name` row"), "{err}");
        let err = picked(&format!(",,Marker,Marker\n,,m1,m1\n{kinds_and_axes}")).unwrap_err().to_string();
        assert!(err.starts_with("line 5, column 1: no `Type` row naming `Rigid Body` columns"), "{err}");
        let err = picked("Frame,Time,X\n").unwrap_err().to_string();
        assert!(err.starts_with("line 3, column 1: no `Rotation`/`Position` row"), "{err}");
    }

    #[test]
    fn motive_zero_quaternion_is_a_lost_frame() {
        let text = format!(
            "{SETTINGS},,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body\n,,cf,cf,cf,cf,cf,cf,cf\n\
             ,,Rotation,Rotation,Rotation,Rotation,Position,Position,Position\nFrame,Time,X,Y,Z,W,X,Y,Z\n\
             0,0.00,0,0,0,1,1,2,3\n1,0.01,0,0,0,0,1,2,3\n2,0.02,,,,,,,\n"
        );
        let (poses, _) = parse_motive(&text, None).unwrap();
        assert_eq!(poses.pose.len(), 1);
        assert_eq!(poses.skipped_lines, vec![8, 9]);
    }

    #[test]
    fn plurals() {
        let err = pick_body(&["a".into(), "b".into()], None, 3, ["segment", "segments"]).unwrap_err().to_string();
        assert_eq!(err, "line 3, column 1: the file has 2 segments (\"a\", \"b\"): pick one with --body NAME");
    }
}
