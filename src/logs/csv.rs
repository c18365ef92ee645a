//! CSV logs: cfclient logs and motion-capture poses.
//!
//! * **cfclient** (the Crazyflie PC client's log-to-file): a header `Timestamp,<group.var>,…`,
//!   then one row per sample; `Timestamp` in milliseconds on the Crazyflie clock. A blank cell
//!   means the variable was not logged at that row. Mapped by the shared [`variables`] rules.
//! * **motion capture**: a header `t,x,y,z,qx,qy,qz,qw`, `t` in seconds, position in metres,
//!   orientation as a quaternion (normalized on import). Becomes poses only. A row with a blank
//!   or non-finite value, or a zero quaternion (tracking lost), is skipped and counted.
//!
//! Both are split simply, on `,`: quoted fields are not supported (a `"` is an error). Cells
//! are trimmed; blank lines are ignored; `\r\n` line ends and a UTF-8 byte-order mark are
//! accepted; a row (or the header) may end with one extra empty field (a trailing comma).
//! Errors name the 1-based line and column. Imported times are seconds from the earliest row.

use std::collections::HashSet;

use nalgebra::Vector3;
use thiserror::Error;

use crate::flight::{FlightLog, FlightMeta, PoseSample, Source};
use crate::logs::Imported;
use crate::logs::variables::{self, Series, orientation_from_quaternion};

/// Importer names in [`Source::Imported::format`].
pub const CFCLIENT_FORMAT: &str = "cfclient_csv";
pub const MOCAP_FORMAT: &str = "mocap_csv";
pub const CFCLIENT_TIMESTAMP: &str = "Timestamp";
pub const MOCAP_HEADER: [&str; 8] = ["t", "x", "y", "z", "qx", "qy", "qz", "qw"];
/// The range of a log packet's timestamp: 24 bits of milliseconds (cflib `log.py` unpacks three
/// bytes).
pub const TIMESTAMP_RANGE_MS: f64 = 16_777_216.0;

#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum CsvError {
    #[error("line {line}, column {column}: {message}")]
    At { line: usize, column: usize, message: String },
    #[error("invalid UTF-8 on line {line} (byte offset {offset})")]
    InvalidUtf8 { line: usize, offset: usize },
    #[error("empty file: expected a header line")]
    Empty,
}

pub(crate) fn at(line: usize, column: usize, message: impl Into<String>) -> CsvError {
    CsvError::At { line, column, message: message.into() }
}

pub(crate) fn decode(bytes: &[u8]) -> Result<&str, CsvError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let offset = e.valid_up_to();
        CsvError::InvalidUtf8 { line: bytes[..offset].iter().filter(|&&b| b == b'\n').count() + 1, offset }
    })?;
    Ok(text.strip_prefix('\u{FEFF}').unwrap_or(text))
}

/// Non-blank lines as (1-based line number, trimmed cells).
fn rows(text: &str) -> impl Iterator<Item = Result<(usize, Vec<&str>), CsvError>> {
    text.split('\n').enumerate().filter(|(_, l)| !l.trim().is_empty()).map(|(i, l)| {
        let line = i + 1;
        let cells: Vec<&str> = l.split(',').map(str::trim).collect();
        if let Some(column) = cells.iter().position(|c| c.contains('"')) {
            return Err(at(line, column + 1, "quoted fields are not supported (found '\"'); write plain comma-separated values"));
        }
        Ok((line, cells))
    })
}

/// The header's cells, without a trailing empty one.
fn header_cells(mut cells: Vec<&str>) -> Vec<&str> {
    if cells.len() > 1 && cells.last() == Some(&"") {
        cells.pop();
    }
    cells
}

/// Check a row has `width` cells (or one more, empty: a trailing comma) and drop the extra one.
fn check_width(line: usize, cells: &mut Vec<&str>, width: usize) -> Result<(), CsvError> {
    if cells.len() == width + 1 && cells[width].is_empty() {
        cells.pop();
    }
    if cells.len() == width {
        Ok(())
    } else {
        let column = cells.len().min(width) + 1;
        Err(at(line, column, format!("expected {width} fields (as in the header), found {}", cells.len())))
    }
}

pub(crate) fn number(line: usize, column: usize, cell: &str, what: &str) -> Result<f64, CsvError> {
    cell.parse::<f64>().map_err(|_| at(line, column, format!("cannot read {cell:?} as a number ({what})")))
}

/// Parse a cfclient CSV log into named series, times in seconds on the Crazyflie clock
/// (`Timestamp` / 1000). Blank cells are skipped.
pub fn parse_cfclient(text: &str) -> Result<Vec<(String, Series)>, CsvError> {
    let mut vars = parse_cfclient_ms(text)?;
    for (_, series) in &mut vars {
        for p in series.iter_mut() {
            p.0 /= 1000.0;
        }
    }
    Ok(vars)
}

/// [`parse_cfclient`] with times in milliseconds, as logged.
fn parse_cfclient_ms(text: &str) -> Result<Vec<(String, Series)>, CsvError> {
    let mut rows = rows(text);
    let (line, header) = rows.next().ok_or(CsvError::Empty)??;
    let header = header_cells(header);
    if header[0] != CFCLIENT_TIMESTAMP {
        return Err(at(line, 1, format!("expected the header to start with `{CFCLIENT_TIMESTAMP}`, found {:?}", header[0])));
    }
    let mut seen = HashSet::new();
    for (k, name) in header.iter().enumerate().skip(1) {
        if name.is_empty() {
            return Err(at(line, k + 1, "empty variable name in the header"));
        }
        if !seen.insert(*name) {
            return Err(at(line, k + 1, format!("variable {name:?} appears twice in the header")));
        }
    }
    let mut vars: Vec<(String, Series)> = header[1..].iter().map(|n| (n.to_string(), Vec::new())).collect();
    let (mut previous, mut wraps) = (f64::NEG_INFINITY, 0.0);
    for row in rows {
        let (line, mut cells) = row?;
        check_width(line, &mut cells, header.len())?;
        if cells[0].is_empty() {
            return Err(at(line, 1, "blank Timestamp"));
        }
        let logged = number(line, 1, cells[0], "Timestamp in milliseconds")?;
        if !logged.is_finite() {
            return Err(at(line, 1, format!("Timestamp {logged} is not finite")));
        }
        // The Crazyflie's log timestamp is 24 bits of milliseconds: a drop of more than half
        // its range is the counter wrapping (every 4.66 h), not time going back.
        if logged + wraps < previous - TIMESTAMP_RANGE_MS / 2.0 {
            wraps += TIMESTAMP_RANGE_MS;
        }
        let ms = logged + wraps;
        previous = ms;
        for (k, cell) in cells.iter().enumerate().skip(1) {
            if !cell.is_empty() {
                let value = number(line, k + 1, cell, &vars[k - 1].0)?;
                vars[k - 1].1.push((ms, value));
            }
        }
    }
    Ok(vars)
}

pub(crate) fn imported_meta(bytes: &[u8], file_name: &str, format: &str) -> FlightMeta {
    let source = Source::imported(file_name, format, bytes);
    FlightMeta { planner: None, condition: None, trial: None, source }
}

/// Import a cfclient CSV log ([`parse_cfclient`] + the [`variables`] mapping).
pub fn import_cfclient(bytes: &[u8], file_name: &str) -> Result<Imported, CsvError> {
    Ok(cfclient_flight(parse_cfclient_block(bytes)?, imported_meta(bytes, file_name, CFCLIENT_FORMAT)))
}

/// One cfclient log block's file as named series, times in milliseconds as logged (the 24-bit
/// counter unwrapped). cfclient writes one file per log block (26 bytes of variables each), so
/// a session is several of these, merged by [`cfclient_flight`].
pub fn parse_cfclient_block(bytes: &[u8]) -> Result<Vec<(String, Series)>, CsvError> {
    parse_cfclient_ms(decode(bytes)?)
}

/// A flight from the series of one or more log blocks of one session, times in seconds from
/// the earliest sample of any.
pub fn cfclient_flight(mut vars: Vec<(String, Series)>, meta: FlightMeta) -> Imported {
    // Shift in milliseconds, then scale: (ms − ms0) / 1000 is as exact as f64 allows.
    let ms0 = variables::earliest_time(&vars).unwrap_or(0.0);
    for (_, series) in &mut vars {
        for p in series.iter_mut() {
            p.0 = (p.0 - ms0) / 1000.0;
        }
    }
    let mut imported = variables::to_flight(vars, meta, 0.0);
    if ms0 != 0.0 {
        imported.notes.insert(0, format!("times are seconds from the first sample, at Timestamp {ms0} ms"));
    }
    imported
}

/// Motion-capture poses, as logged (times not shifted, rows in file order).
#[derive(Debug, Clone, PartialEq)]
pub struct MocapPoses {
    pub pose: Vec<PoseSample>,
    /// Line numbers of rows skipped for a blank or non-finite value or a zero quaternion.
    pub skipped_lines: Vec<usize>,
}

/// Parse a motion-capture CSV (`t,x,y,z,qx,qy,qz,qw`).
pub fn parse_mocap(text: &str) -> Result<MocapPoses, CsvError> {
    let mut rows = rows(text);
    let (line, header) = rows.next().ok_or(CsvError::Empty)??;
    let header = header_cells(header);
    for (k, expected) in MOCAP_HEADER.iter().enumerate() {
        match header.get(k) {
            Some(name) if name == expected => {}
            found => {
                return Err(at(
                    line,
                    k + 1,
                    format!("expected the header `{}`, found {:?} in this column", MOCAP_HEADER.join(","), found.unwrap_or(&"")),
                ));
            }
        }
    }
    if header.len() > MOCAP_HEADER.len() {
        return Err(at(line, MOCAP_HEADER.len() + 1, format!("unexpected column {:?}: expected only `{}`", header[8], MOCAP_HEADER.join(","))));
    }
    let mut out = MocapPoses { pose: Vec::new(), skipped_lines: Vec::new() };
    for row in rows {
        let (line, mut cells) = row?;
        check_width(line, &mut cells, MOCAP_HEADER.len())?;
        if cells[0].is_empty() {
            return Err(at(line, 1, "blank time t"));
        }
        let t = number(line, 1, cells[0], "t in seconds")?;
        if !t.is_finite() {
            return Err(at(line, 1, format!("time t = {t} is not finite")));
        }
        let mut v = [0.0; 7];
        let mut usable = true;
        for k in 1..8 {
            if cells[k].is_empty() {
                usable = false;
            } else {
                v[k - 1] = number(line, k + 1, cells[k], MOCAP_HEADER[k])?;
                usable &= v[k - 1].is_finite();
            }
        }
        let q = nalgebra::Quaternion::new(v[6], v[3], v[4], v[5]).norm();
        if !usable || q < 1e-9 {
            out.skipped_lines.push(line);
            continue;
        }
        out.pose.push(PoseSample { t, position: Vector3::new(v[0], v[1], v[2]), orientation: orientation_from_quaternion(v[3], v[4], v[5], v[6]) });
    }
    Ok(out)
}

/// Import a motion-capture CSV: poses only, sorted by time, times from the earliest row.
pub fn import_mocap(bytes: &[u8], file_name: &str) -> Result<Imported, CsvError> {
    Ok(import_poses(parse_mocap(decode(bytes)?)?, imported_meta(bytes, file_name, MOCAP_FORMAT), Vec::new()))
}

/// A flight of motion-capture poses (any vendor's): sorted by time, times from the earliest
/// row, the skipped rows counted in the notes (after `notes`).
pub(crate) fn import_poses(poses: MocapPoses, meta: FlightMeta, mut notes: Vec<String>) -> Imported {
    let MocapPoses { mut pose, skipped_lines } = poses;
    if !skipped_lines.is_empty() {
        let first: Vec<String> = skipped_lines.iter().take(10).map(usize::to_string).collect();
        let more = if skipped_lines.len() > 10 { ", …" } else { "" };
        notes.push(format!(
            "skipped {} rows where tracking was lost: blank, non-finite or zero values (lines {}{more})",
            skipped_lines.len(),
            first.join(", ")
        ));
    }
    if !pose.is_sorted_by(|a, b| a.t <= b.t) {
        pose.sort_by(|a, b| a.t.total_cmp(&b.t));
        notes.push("rows were not in time order: sorted by t".into());
    }
    let t0 = pose.first().map_or(0.0, |p| p.t);
    if t0 != 0.0 {
        notes.push(format!("times are seconds from the first row, at t = {t0} s"));
        for p in &mut pose {
            p.t -= t0;
        }
    }
    let mut flight = FlightLog::empty(meta);
    flight.pose = pose;
    Imported { flight, notes }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn cfclient_rows_blank_cells_and_milliseconds() {
        let text = "Timestamp,stateEstimate.x,pm.vbat\r\n1000,0.5,3.9\r\n1010,,3.8\r\n\r\n1020,0.7,\r\n";
        let vars = parse_cfclient(text).unwrap();
        assert_eq!(
            vars,
            vec![("stateEstimate.x".to_string(), vec![(1.0, 0.5), (1.02, 0.7)]), ("pm.vbat".to_string(), vec![(1.0, 3.9), (1.01, 3.8)])]
        );
    }

    #[test]
    fn cfclient_trailing_commas_and_bom_are_accepted() {
        let imported = import_cfclient("\u{FEFF}Timestamp,stateEstimate.x,\n0,1,\n5,2\n".as_bytes(), "a.csv").unwrap();
        assert_eq!(imported.flight.pose.len(), 2);
        assert_eq!(imported.flight.pose[1].t, 0.005);
        assert!(matches!(&imported.flight.meta.source, Source::Imported { format, .. } if format == "cfclient_csv"));
    }

    #[test]
    fn cfclient_import_rebases_time_and_maps_variables() {
        let text = "Timestamp,stateEstimate.x,stateEstimate.y,stateEstimate.z,stabilizer.yaw,motor.m1\n2000,1,2,3,90,100\n2100,1.5,2,3,90,200\n";
        let imported = import_cfclient(text.as_bytes(), "f.csv").unwrap();
        let f = &imported.flight;
        assert_eq!(f.pose.iter().map(|p| p.t).collect::<Vec<_>>(), vec![0.0, 0.1]);
        assert_eq!(f.pose[1].position, Vector3::new(1.5, 2.0, 3.0));
        assert!((f.pose[0].orientation.angle_to(&UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2))) < 1e-12);
        assert_eq!(f.motors[1].motors, [200.0, 0.0, 0.0, 0.0]);
        assert_eq!(f.motor_unit, "pwm");
        assert!(imported.notes[0].contains("2000 ms"), "{:?}", imported.notes);
    }

    #[test]
    fn cfclient_errors_name_line_and_column() {
        let err = |t: &str| parse_cfclient(t).unwrap_err();
        assert_eq!(err(""), CsvError::Empty);
        assert_eq!(err("\n  \n"), CsvError::Empty);
        assert!(matches!(err("time,a.b\n"), CsvError::At { line: 1, column: 1, .. }));
        assert!(matches!(err("Timestamp,a.b,,c.d\n"), CsvError::At { line: 1, column: 3, .. }));
        assert!(matches!(err("Timestamp,a.b,a.b\n"), CsvError::At { line: 1, column: 3, .. }));
        assert!(matches!(err("Timestamp,a.b\n1,2\n2,x\n"), CsvError::At { line: 3, column: 2, .. }));
        assert!(matches!(err("Timestamp,a.b\n1,2\n\n3,4,5\n"), CsvError::At { line: 4, column: 3, .. }));
        assert!(matches!(err("Timestamp,a.b,c.d\n1\n"), CsvError::At { line: 2, column: 2, .. }));
        assert!(matches!(err("Timestamp,a.b\n,2\n"), CsvError::At { line: 2, column: 1, .. }));
        assert!(matches!(err("Timestamp,a.b\ninf,2\n"), CsvError::At { line: 2, column: 1, .. }));
        let quoted = err("Timestamp,a.b\n1,\"2\"\n");
        assert!(matches!(quoted, CsvError::At { line: 2, column: 2, .. }));
        assert!(quoted.to_string().contains("quoted fields are not supported"), "{quoted}");
        assert_eq!(err("Timestamp,a.b\n1,x\n").to_string(), "line 2, column 2: cannot read \"x\" as a number (a.b)");
    }

    #[test]
    fn invalid_utf8_names_the_line() {
        assert_eq!(import_cfclient(b"Timestamp,a.b\n1,2\n\xFF\n", "x").unwrap_err(), CsvError::InvalidUtf8 { line: 3, offset: 18 });
    }

    #[test]
    fn mocap_poses_normalized_sorted_and_rebased() {
        let text = "t,x,y,z,qx,qy,qz,qw\n10.5,1,2,3,0,0,0,2\n10.0,0,0,0,0,0,1,1\n10.7,,,,,,,\n10.8,1,1,1,nan,0,0,1\n10.9,1,1,1,0,0,0,0\n";
        let parsed = parse_mocap(text).unwrap();
        assert_eq!(parsed.pose.len(), 2);
        assert_eq!(parsed.skipped_lines, vec![4, 5, 6]);
        let imported = import_mocap(text.as_bytes(), "m.csv").unwrap();
        let f = &imported.flight;
        assert_eq!(f.pose.iter().map(|p| p.t).collect::<Vec<_>>(), vec![0.0, 0.5]);
        assert_eq!(f.pose[1].position, Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(f.pose[1].orientation, UnitQuaternion::identity());
        assert!((f.pose[0].orientation.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(f.velocity.is_empty() && f.setpoint.is_empty() && f.motors.is_empty() && f.extra.is_empty());
        let notes = imported.notes.join("\n");
        assert!(notes.contains("skipped 3 rows") && notes.contains("sorted") && notes.contains("t = 10 s"), "{notes}");
    }

    #[test]
    fn mocap_errors_name_line_and_column() {
        let err = |t: &str| parse_mocap(t).unwrap_err();
        assert!(matches!(err("t,x,y,z,qx,qy,qw,qz\n"), CsvError::At { line: 1, column: 7, .. }));
        assert!(matches!(err("t,x,y,z\n"), CsvError::At { line: 1, column: 5, .. }));
        assert!(matches!(err("t,x,y,z,qx,qy,qz,qw,extra\n"), CsvError::At { line: 1, column: 9, .. }));
        assert!(matches!(err("t,x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,0,1\n1,0,0,zero,0,0,0,1\n"), CsvError::At { line: 3, column: 4, .. }));
        assert!(matches!(err("t,x,y,z,qx,qy,qz,qw\n,0,0,0,0,0,0,1\n"), CsvError::At { line: 2, column: 1, .. }));
        assert!(matches!(err("t,x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,0\n"), CsvError::At { line: 2, column: 8, .. }));
        assert!(matches!(err("\"t\",x,y,z,qx,qy,qz,qw\n"), CsvError::At { line: 1, column: 1, .. }));
        assert_eq!(err(""), CsvError::Empty);
    }
}
