//! CSV logs: Crazyflie logs (the cfclient's log-to-file, a cflib script's CSV, any CSV through a
//! column mapping) and motion-capture poses.
//!
//! * **Crazyflie log**: a header naming a time column and the logged variables, then one row per
//!   sample. A blank cell means the variable was not logged at that row. Mapped by the shared
//!   [`variables`] rules. Read by default:
//!   - the time column is the one named `Timestamp` (cfclient), `timestamp` (the first argument
//!     of cflib's `data_received_cb`), `time` or `t`, in any case, anywhere in the header.
//!     `timestamp` is milliseconds on the Crazyflie clock (the log packet's 24-bit counter,
//!     unwrapped); `time` and `t` are seconds. A unit suffix says otherwise: `time_ms`, `t_s`,
//!     `timestamp_us`, `time (s)`, `t[ms]`.
//!   - the variables wespr maps (`stateEstimate.x`, `stabilizer.yaw`, `ctrltarget.z`,
//!     `motor.m1`, …) match in any case (`StateEstimate.X`): their names are unique without case
//!     in the Crazyflie firmware. Other columns keep their names (they end up in `extra`).
//! * **Mapped Crazyflie log** ([`Columns`], `--columns t=time_ms,x=pos_x,y=pos_y,z=pos_z`):
//!   the mapping names the columns of wespr's quantities (time, position, velocity, orientation)
//!   and their units; what it does not map is read by default, as above. A column that the
//!   mapping replaces (a `stateEstimate.x` beside a mapped `x`) is not read, and said so.
//! * **motion capture**: a header `t,x,y,z,qx,qy,qz,qw`, `t` in seconds, position in metres,
//!   orientation as a quaternion (normalized on import). Becomes poses only. A row with a blank
//!   or non-finite value, or a zero quaternion (tracking lost), is skipped and counted.
//!
//! All are split simply, on `,`: quoted fields are not supported (a `"` is an error), and every
//! cell of a Crazyflie log is a number or blank. Cells are trimmed; blank lines are ignored;
//! `\r\n` line ends and a UTF-8 byte-order mark are accepted; a row (or the header) may end with
//! one extra empty field (a trailing comma). Errors name the 1-based line and column. Imported
//! times are seconds from the earliest row.

use std::collections::HashSet;
use std::fmt;
use std::str::FromStr;

use nalgebra::Vector3;
use thiserror::Error;

use crate::flight::{FlightLog, FlightMeta, PoseSample, Source};
use crate::logs::Imported;
use crate::logs::variables::{self, Series, orientation_from_quaternion};
use crate::text::printable;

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
    /// A column mapping names a column the header does not have (no column to point at).
    #[error("line {line}: no column {column:?} for {quantity} (mapped {quantity}={column}); the header has {}", .header.join(", "))]
    MissingColumn { line: usize, quantity: String, column: String, header: Vec<String> },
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
    cell.parse::<f64>().map_err(|_| at(line, column, format!("cannot read {:?} as a number ({what})", printable(cell))))
}

/// What a quantity is, which fixes its units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Time,
    Position,
    Velocity,
    Quaternion,
    Euler,
}

/// A unit: a logged value divided by `per` is in the unit wespr's variable has (seconds,
/// metres, m/s, degrees: what the Crazyflie logs).
#[derive(Debug, PartialEq)]
struct Unit {
    kind: Kind,
    name: &'static str,
    per: f64,
}

/// cfclient's `Timestamp` unit.
const MILLISECONDS: Unit = Unit { kind: Kind::Time, name: "ms", per: 1e3 };

/// Every unit, each kind's default first (time has none).
static UNITS: [Unit; 10] = [
    Unit { kind: Kind::Time, name: "s", per: 1.0 },
    MILLISECONDS,
    Unit { kind: Kind::Time, name: "us", per: 1e6 },
    Unit { kind: Kind::Position, name: "m", per: 1.0 },
    Unit { kind: Kind::Position, name: "mm", per: 1e3 },
    Unit { kind: Kind::Velocity, name: "m/s", per: 1.0 },
    Unit { kind: Kind::Velocity, name: "mm/s", per: 1e3 },
    Unit { kind: Kind::Euler, name: "deg", per: 1.0 },
    Unit { kind: Kind::Euler, name: "rad", per: std::f64::consts::PI / 180.0 },
    Unit { kind: Kind::Quaternion, name: "", per: 1.0 },
];

/// The unit of `kind` named `name` (any case; `µs` for `us`).
fn unit(kind: Kind, name: &str) -> Option<&'static Unit> {
    let name = if name == "µs" { "us" } else { name };
    UNITS.iter().find(|u| u.kind == kind && u.name.eq_ignore_ascii_case(name))
}

fn unit_names(kind: Kind) -> String {
    UNITS.iter().filter(|u| u.kind == kind).map(|u| u.name).collect::<Vec<_>>().join(" or ")
}

/// Time columns read without a mapping, and the unit each name implies: cflib hands its log
/// callback the packet's timestamp in milliseconds (cfclient writes it as `Timestamp`); a
/// script's own `time` or `t` is seconds (Python's `time.time()`, wespr's mocap CSV).
const TIME_NAMES: [(&str, &str); 3] = [("timestamp", "ms"), ("time", "s"), ("t", "s")];

/// A column name without its unit suffix, and the suffix: `time_ms` → (`time`, `ms`),
/// `t (s)` → (`t`, `s`), `t[us]`; (`name`, `None`) without one.
fn split_unit(name: &str) -> (&str, Option<&str>) {
    let name = name.trim();
    for (open, close) in [('(', ')'), ('[', ']')] {
        if let Some(inner) = name.strip_suffix(close)
            && let Some((base, unit)) = inner.rsplit_once(open)
        {
            return (base.trim(), Some(unit.trim()));
        }
    }
    match name.rsplit_once(['_', '-', ' ']) {
        Some((base, unit)) if !base.is_empty() => (base.trim(), Some(unit)),
        _ => (name, None),
    }
}

/// The unit of a time column read without a mapping (see [`TIME_NAMES`]), `None` for a column
/// that is not one.
fn default_time_unit(name: &str) -> Option<&'static Unit> {
    let named = |name: &str| TIME_NAMES.iter().find(|(n, _)| n.eq_ignore_ascii_case(name)).and_then(|(_, u)| unit(Kind::Time, u));
    match split_unit(name) {
        (base, Some(suffix)) if named(base).is_some() => unit(Kind::Time, suffix).or_else(|| named(name)),
        _ => named(name),
    }
}

/// The unit a column's name implies for a mapped quantity: its suffix's, if that is a unit of
/// `kind` (`pos_x_mm`); else a time column's default unit; else the kind's default (metres,
/// m/s, degrees). `None` for a time column whose name says nothing.
fn implied_unit(kind: Kind, column: &str) -> Option<&'static Unit> {
    if let (_, Some(suffix)) = split_unit(column)
        && let Some(unit) = unit(kind, suffix)
    {
        return Some(unit);
    }
    match kind {
        Kind::Time => default_time_unit(column),
        _ => UNITS.iter().find(|u| u.kind == kind),
    }
}

/// A wespr quantity a column mapping can name, and the Crazyflie variable it becomes.
#[derive(Debug, PartialEq)]
struct Quantity {
    name: &'static str,
    variable: &'static str,
    kind: Kind,
}

const fn quantity(name: &'static str, variable: &'static str, kind: Kind) -> Quantity {
    Quantity { name, variable, kind }
}

static QUANTITIES: [Quantity; 14] = [
    quantity("t", "", Kind::Time),
    quantity("x", variables::POSITION[0], Kind::Position),
    quantity("y", variables::POSITION[1], Kind::Position),
    quantity("z", variables::POSITION[2], Kind::Position),
    quantity("vx", variables::VELOCITY[0], Kind::Velocity),
    quantity("vy", variables::VELOCITY[1], Kind::Velocity),
    quantity("vz", variables::VELOCITY[2], Kind::Velocity),
    quantity("qx", variables::QUATERNION[0], Kind::Quaternion),
    quantity("qy", variables::QUATERNION[1], Kind::Quaternion),
    quantity("qz", variables::QUATERNION[2], Kind::Quaternion),
    quantity("qw", variables::QUATERNION[3], Kind::Quaternion),
    quantity("roll", variables::ESTIMATE_EULER[0], Kind::Euler),
    quantity("pitch", variables::ESTIMATE_EULER[1], Kind::Euler),
    quantity("yaw", variables::ESTIMATE_EULER[2], Kind::Euler),
];

/// The syntax of a column mapping, for its errors and help.
const COLUMNS_SYNTAX: &str = "QUANTITY=COLUMN[:UNIT],… (e.g. t=time_ms,x=pos_x,y=pos_y,z=pos_z)";

/// Which CSV columns hold wespr's quantities, and in what units: `--columns` of `wespr import`
/// and `columns` in a pipeline's `[replay]`, written `QUANTITY=COLUMN[:UNIT],…`
/// (`t=time_ms,x=pos_x:mm,y=pos_y:mm,z=pos_z:mm`).
///
/// | quantity | becomes | units |
/// |---|---|---|
/// | `t` | time | `s`, `ms`, `us`: no default; the column's name may imply it (`timestamp` and a `_ms` suffix ms, `time`, `t` and `_s` s, `_us` µs), else it must be written |
/// | `x`, `y`, `z` | `stateEstimate.x/y/z` | `m` (default), `mm` (or a `_mm` suffix) |
/// | `vx`, `vy`, `vz` | `stateEstimate.vx/vy/vz` | `m/s` (default), `mm/s` |
/// | `qx`, `qy`, `qz`, `qw` | `stateEstimate.qx/qy/qz/qw` | none |
/// | `roll`, `pitch`, `yaw` | `stateEstimate.roll/pitch/yaw` | `deg` (default), `rad`; as the Crazyflie logs them (its pitch is positive nose up) |
///
/// Quantities and units are matched in any case; a column by its exact name, else by the one
/// header cell equal to it without case. x, y, z go together, as do vx, vy, vz and the
/// quaternion; the orientation is a quaternion or Euler angles, not both. A column name that
/// holds a `:` takes its unit after it (`x=body:x:m`).
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(try_from = "String")]
pub struct Columns(Vec<Mapped>);

/// One `QUANTITY=COLUMN:UNIT` of a [`Columns`].
#[derive(Debug, Clone, PartialEq)]
struct Mapped {
    quantity: &'static Quantity,
    column: String,
    unit: &'static Unit,
}

impl FromStr for Columns {
    type Err = String;

    fn from_str(s: &str) -> Result<Columns, String> {
        let mut mapped: Vec<Mapped> = Vec::new();
        for entry in s.split(',').map(str::trim) {
            let Some((name, target)) = entry.split_once('=') else {
                return Err(format!("{entry:?} is not QUANTITY=COLUMN[:UNIT]: expected {COLUMNS_SYNTAX}"));
            };
            let name = name.trim();
            let Some(quantity) = QUANTITIES.iter().find(|q| q.name.eq_ignore_ascii_case(name)) else {
                let names: Vec<&str> = QUANTITIES.iter().map(|q| q.name).collect();
                return Err(format!("unknown quantity {name:?} in {entry:?}: expected one of {}", names.join(", ")));
            };
            if mapped.iter().any(|m| std::ptr::eq(m.quantity, quantity)) {
                return Err(format!("{} is mapped twice", quantity.name));
            }
            let (column, unit_name) = match target.rsplit_once(':') {
                Some((column, unit)) => (column.trim(), Some(unit.trim())),
                None => (target.trim(), None),
            };
            if column.is_empty() {
                return Err(format!("{entry:?} names no column: expected {COLUMNS_SYNTAX}"));
            }
            let q = quantity.name;
            let unit = match unit_name {
                Some(u) if quantity.kind == Kind::Quaternion && !u.is_empty() => return Err(format!("{entry:?}: {q} has no unit (found {u:?})")),
                Some(u) => unit(quantity.kind, u).ok_or_else(|| {
                    format!("{entry:?}: {u:?} is not a unit of {q}: expected {} (a column name with ':' takes its unit after it: {q}={target}:UNIT)", unit_names(quantity.kind))
                })?,
                None => implied_unit(quantity.kind, column).ok_or_else(|| {
                    format!("{entry:?}: the name {column:?} does not say the time unit: write {q}={column}:ms (cflib's log timestamp), {q}={column}:s or {q}={column}:us")
                })?,
            };
            mapped.push(Mapped { quantity, column: column.to_owned(), unit });
        }
        let has = |kind: Kind| mapped.iter().filter(|m| m.quantity.kind == kind).count();
        for (kind, together) in [(Kind::Position, "x, y, z"), (Kind::Velocity, "vx, vy, vz"), (Kind::Quaternion, "qx, qy, qz, qw")] {
            let all = QUANTITIES.iter().filter(|q| q.kind == kind).count();
            if (1..all).contains(&has(kind)) {
                return Err(format!("{together} are mapped together: {s:?} maps only some of them"));
            }
        }
        if has(Kind::Quaternion) > 0 && has(Kind::Euler) > 0 {
            return Err("map the orientation as qx, qy, qz, qw or as roll, pitch, yaw, not both".into());
        }
        Ok(Columns(mapped))
    }
}

impl TryFrom<String> for Columns {
    type Error = String;

    fn try_from(s: String) -> Result<Columns, String> {
        s.parse()
    }
}

/// `t=time_ms:ms,x=pos_x:m,…`: every unit written, so two spellings of one mapping are equal.
impl fmt::Display for Columns {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, m) in self.0.iter().enumerate() {
            let comma = if k == 0 { "" } else { "," };
            let colon = if m.unit.name.is_empty() && !m.column.contains(':') { "" } else { ":" };
            write!(f, "{comma}{}={}{colon}{}", m.quantity.name, m.column, m.unit.name)?;
        }
        Ok(())
    }
}

/// The variable wespr maps that `name` is, in any case (`StateEstimate.X` → `stateEstimate.x`).
fn known_variable(name: &str) -> Option<&'static str> {
    use variables::{ESTIMATE_EULER, MOTORS, POSITION, QUATERNION, SETPOINT, STABILIZER_EULER, VELOCITY};
    let known: [&[&'static str]; 7] = [&POSITION, &QUATERNION, &ESTIMATE_EULER, &STABILIZER_EULER, &VELOCITY, &SETPOINT, &MOTORS];
    known.into_iter().flatten().find(|v| v.eq_ignore_ascii_case(name)).copied()
}

/// The header cell that is `column`: the exact one, else the only one equal without case.
fn find_column(header: &[&str], column: &str) -> Option<usize> {
    header.iter().position(|c| *c == column).or_else(|| {
        let mut without_case = header.iter().enumerate().filter(|(_, c)| c.eq_ignore_ascii_case(column)).map(|(k, _)| k);
        without_case.next().filter(|_| without_case.next().is_none())
    })
}

/// How to read a log whose header wespr does not recognise, listing the header's cells.
fn mapping_fix(header: &[&str]) -> String {
    const SHOWN: usize = 40;
    let more = if header.len() > SHOWN { ", …" } else { "" };
    let cells: Vec<_> = header.iter().take(SHOWN).map(|c| printable(c)).collect();
    format!(
        "name its columns with `--columns x=…,y=…,z=…,t=…` (`columns = \"…\"` in [replay]; e.g. t=time_ms,x=pos_x,y=pos_y,z=pos_z); its header: {}{more}",
        cells.join(", ")
    )
}

/// For a text file no format claims: how to read it as a CSV log with a column mapping. `None`
/// when its first line is not comma-separated text.
pub(crate) fn mapping_hint(bytes: &[u8]) -> Option<String> {
    let text = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let first = text.split(|&b| b == b'\n').find(|l| !l.trim_ascii().is_empty())?;
    let first = std::str::from_utf8(first).ok().filter(|l| l.contains(',') && !l.contains('\0'))?;
    Some(mapping_fix(&header_cells(first.split(',').map(str::trim).collect())))
}

/// Whether a file's first bytes start a Crazyflie CSV log read by default: a first cell naming
/// a time column (`Timestamp`, `timestamp`, `time`, `t`, any case, with or without a unit
/// suffix), then a comma; wespr's mocap CSV (`t,x,y,z,…`) is not one.
pub(crate) fn is_crazyflie_header(first_bytes: &[u8]) -> bool {
    let text = first_bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(first_bytes);
    let Some(comma) = text.iter().position(|&b| b == b',') else { return false };
    let first = std::str::from_utf8(&text[..comma]).ok().filter(|cell| !cell.contains('\n'));
    !text.starts_with(MOCAP_HEADER[..4].join(",").as_bytes()) && first.is_some_and(|cell| default_time_unit(cell).is_some())
}

/// The time column of a Crazyflie log.
#[derive(Debug)]
struct TimeColumn {
    index: usize,
    name: String,
    unit: &'static Unit,
}

/// A column read as a variable: values over `per` are in the variable's unit.
#[derive(Debug)]
struct VarColumn {
    index: usize,
    variable: String,
    per: f64,
}

/// Which columns of a Crazyflie log are read, and as what: from its header (on `line`) and a
/// mapping.
#[derive(Debug)]
struct Layout<'m> {
    line: usize,
    time: TimeColumn,
    vars: Vec<VarColumn>,
    /// The mapping's entries with the header cell each found.
    mapped: Vec<(&'m Mapped, usize)>,
    /// Header cells the mapping replaced.
    ignored: Vec<String>,
    header: Vec<String>,
}

/// The layout of a Crazyflie log with this `header` (on `line`): the mapping's columns first,
/// then the time column and variables read by default (see the module docs).
fn layout<'m>(line: usize, header: &[&str], columns: Option<&'m Columns>) -> Result<Layout<'m>, CsvError> {
    let mut used: Vec<Option<&str>> = vec![None; header.len()];
    let mut mapped = Vec::new();
    for m in columns.map_or(&[][..], |c| &c.0) {
        let quantity = m.quantity.name;
        let index = find_column(header, &m.column).ok_or_else(|| CsvError::MissingColumn {
            line,
            quantity: quantity.into(),
            column: m.column.clone(),
            header: header.iter().map(|c| printable(c).into_owned()).collect(),
        })?;
        if let Some(other) = used[index] {
            return Err(at(line, index + 1, format!("column {:?} is mapped twice, to {other} and to {quantity}", printable(header[index]))));
        }
        used[index] = Some(quantity);
        mapped.push((m, index));
    }
    let time = match mapped.iter().find(|(m, _)| m.quantity.kind == Kind::Time) {
        Some((m, index)) => TimeColumn { index: *index, name: header[*index].into(), unit: m.unit },
        None => default_time(line, header, &used)?,
    };
    let mut vars: Vec<VarColumn> = mapped
        .iter()
        .filter(|(m, _)| m.quantity.kind != Kind::Time)
        .map(|(m, index)| VarColumn { index: *index, variable: m.quantity.variable.into(), per: m.unit.per })
        .collect();
    let mut ignored = Vec::new();
    for (index, name) in header.iter().enumerate() {
        if used[index].is_some() || index == time.index {
            continue;
        }
        if name.is_empty() {
            return Err(at(line, index + 1, "empty variable name in the header"));
        }
        let variable = known_variable(name).unwrap_or(name);
        if mapped.iter().any(|(m, _)| m.quantity.variable == variable) {
            ignored.push(name.to_string());
        } else {
            vars.push(VarColumn { index, variable: variable.into(), per: 1.0 });
        }
    }
    vars.sort_by_key(|v| v.index);
    let mut seen = HashSet::new();
    for v in &vars {
        if !seen.insert(v.variable.as_str()) {
            return Err(at(line, v.index + 1, format!("variable {:?} appears twice in the header", printable(&v.variable))));
        }
    }
    let header = header.iter().map(|c| c.to_string()).collect();
    Ok(Layout { line, time, vars, mapped, ignored, header })
}

/// The one column named as a time column (see [`TIME_NAMES`]) that no mapping took.
fn default_time(line: usize, header: &[&str], used: &[Option<&str>]) -> Result<TimeColumn, CsvError> {
    let mut found = header.iter().enumerate().filter(|(k, _)| used[*k].is_none()).filter_map(|(k, name)| Some((k, default_time_unit(name)?)));
    match (found.next(), found.next()) {
        (Some((index, unit)), None) => Ok(TimeColumn { index, name: header[index].into(), unit }),
        (Some((first, _)), Some((second, _))) => Err(at(
            line,
            second + 1,
            format!(
                "two time columns, {:?} and {:?}: choose one with `--columns t=…` (`columns` in [replay])",
                printable(header[first]),
                printable(header[second])
            ),
        )),
        (None, _) => Err(at(
            line,
            1,
            format!("no time column (`Timestamp`, `timestamp`, `time` or `t`, in any case, or with a unit: `time_ms`); {}", mapping_fix(header)),
        )),
    }
}

/// A Crazyflie log's series and layout, times in the time column's unit; a millisecond time is
/// taken to be the log packet's 24-bit counter and unwrapped.
fn read<'m>(text: &str, columns: Option<&'m Columns>) -> Result<(Layout<'m>, Vec<(String, Series)>), CsvError> {
    let mut rows = rows(text);
    let (line, header) = rows.next().ok_or(CsvError::Empty)??;
    let header = header_cells(header);
    let layout = layout(line, &header, columns)?;
    let time = &layout.time;
    let (column, what) = (time.index + 1, format!("{} in {}", printable(&time.name), time.unit.name));
    let wraps_every = (*time.unit == MILLISECONDS).then_some(TIMESTAMP_RANGE_MS);
    let mut vars: Vec<(String, Series)> = layout.vars.iter().map(|v| (v.variable.clone(), Vec::new())).collect();
    let (mut previous, mut wraps) = (f64::NEG_INFINITY, 0.0);
    for row in rows {
        let (line, mut cells) = row?;
        check_width(line, &mut cells, header.len())?;
        let cell = cells[time.index];
        if cell.is_empty() {
            return Err(at(line, column, format!("blank {}", printable(&time.name))));
        }
        let logged = number(line, column, cell, &what)?;
        if !logged.is_finite() {
            return Err(at(line, column, format!("{} {logged} is not finite", printable(&time.name))));
        }
        // The Crazyflie's log timestamp is 24 bits of milliseconds: a drop of more than half
        // its range is the counter wrapping (every 4.66 h), not time going back.
        if let Some(range) = wraps_every
            && logged + wraps < previous - range / 2.0
        {
            wraps += range;
        }
        let t = logged + wraps;
        previous = t;
        for (v, (_, series)) in layout.vars.iter().zip(&mut vars) {
            let cell = cells[v.index];
            if !cell.is_empty() {
                series.push((t, number(line, v.index + 1, cell, &printable(header[v.index]))? / v.per));
            }
        }
    }
    Ok((layout, vars))
}

/// Parse a Crazyflie CSV log read by default (see the module docs) into named series, times in
/// seconds on the log's clock (`Timestamp` / 1000 for cfclient's). Blank cells are skipped.
pub fn parse_cfclient(text: &str) -> Result<Vec<(String, Series)>, CsvError> {
    series_in(text, 1.0)
}

/// A Crazyflie CSV log read by default as named series, times in units of 1/`per` s (1:
/// seconds, 1000: milliseconds), converted from the time column's unit where it differs.
fn series_in(text: &str, per: f64) -> Result<Vec<(String, Series)>, CsvError> {
    let (layout, mut vars) = read(text, None)?;
    let logged = layout.time.unit.per;
    if logged != per {
        for (_, series) in &mut vars {
            for p in series.iter_mut() {
                p.0 = p.0 / logged * per;
            }
        }
    }
    Ok(vars)
}

pub(crate) fn imported_meta(bytes: &[u8], file_name: &str, format: &str) -> FlightMeta {
    let source = Source::imported(file_name, format, bytes);
    FlightMeta { planner: None, condition: None, trial: None, source }
}

/// Import a cfclient CSV log, or any Crazyflie CSV log read by default ([`import_csv`] without
/// a mapping).
pub fn import_cfclient(bytes: &[u8], file_name: &str) -> Result<Imported, CsvError> {
    import_csv(bytes, file_name, None)
}

/// Import a Crazyflie CSV log, its columns read by `columns` and by default (see the module
/// docs), through the [`variables`] mapping. The notes say which column was read as what; a
/// header none of whose columns is a variable wespr maps is refused, with the fix.
pub fn import_csv(bytes: &[u8], file_name: &str, columns: Option<&Columns>) -> Result<Imported, CsvError> {
    let (layout, vars) = read(decode(bytes)?, columns)?;
    let Layout { line, time, vars: read_as, mapped, ignored, header } = layout;
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    if !read_as.iter().any(|v| known_variable(&v.variable).is_some()) {
        let message = format!("no column is a variable wespr reads (stateEstimate.x, …, ctrltarget.x, …, motor.m1, …); {}", mapping_fix(&header));
        return Err(at(line, 1, message));
    }
    let mut imported = flight(vars, imported_meta(bytes, file_name, CFCLIENT_FORMAT), &time.name, time.unit);
    let mut notes = Vec::new();
    if columns.is_some() || time.name != CFCLIENT_TIMESTAMP {
        let time_note = format!("t = {} ({})", printable(&time.name), time.unit.name);
        let rest = mapped.iter().filter(|(m, _)| m.quantity.kind != Kind::Time).map(|(m, index)| {
            let unit = if m.unit.name.is_empty() { String::new() } else { format!(" ({})", m.unit.name) };
            format!("{} = {}{unit}", m.quantity.name, printable(header[*index]))
        });
        notes.push(format!("columns read as {}", std::iter::once(time_note).chain(rest).collect::<Vec<_>>().join(", ")));
    }
    if !ignored.is_empty() {
        notes.push(format!("not read, the column mapping replaces them: {}", ignored.iter().map(|c| printable(c)).collect::<Vec<_>>().join(", ")));
    }
    if imported.flight.pose.is_empty() {
        notes.push(format!("no position: no column is stateEstimate.x, .y or .z; {}", mapping_fix(&header)));
    }
    notes.append(&mut imported.notes);
    imported.notes = notes;
    Ok(imported)
}

/// One cfclient log block's file as named series, times in milliseconds as logged (the 24-bit
/// counter unwrapped; a block timed in other units is converted). cfclient writes one file per
/// log block (26 bytes of variables each), so a session is several of these, merged by
/// [`cfclient_flight`].
pub fn parse_cfclient_block(bytes: &[u8]) -> Result<Vec<(String, Series)>, CsvError> {
    series_in(decode(bytes)?, MILLISECONDS.per)
}

/// A flight from the series of one or more log blocks of one session, times in milliseconds:
/// seconds from the earliest sample of any.
pub fn cfclient_flight(vars: Vec<(String, Series)>, meta: FlightMeta) -> Imported {
    flight(vars, meta, CFCLIENT_TIMESTAMP, &MILLISECONDS)
}

/// A flight from series timed in `unit` (of the column `time_name`), times in seconds from the
/// earliest sample.
fn flight(mut vars: Vec<(String, Series)>, meta: FlightMeta, time_name: &str, unit: &Unit) -> Imported {
    // Shift in the logged unit, then scale: (ms − ms0) / 1000 is as exact as f64 allows.
    let t0 = variables::earliest_time(&vars).unwrap_or(0.0);
    for (_, series) in &mut vars {
        for p in series.iter_mut() {
            p.0 = (p.0 - t0) / unit.per;
        }
    }
    let mut imported = variables::to_flight(vars, meta, 0.0);
    if t0 != 0.0 {
        imported.notes.insert(0, format!("times are seconds from the first sample, at {} {t0} {}", printable(time_name), unit.name));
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
        assert!(matches!(err("stamp,a.b\n"), CsvError::At { line: 1, column: 1, .. }));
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

    fn columns(s: &str) -> Columns {
        s.parse().unwrap_or_else(|e| panic!("{s}: {e}"))
    }

    #[test]
    fn column_mappings_parse_with_their_units() {
        assert_eq!(columns("x=pos_x,y=pos_y,z=pos_z,t=time_ms").to_string(), "x=pos_x:m,y=pos_y:m,z=pos_z:m,t=time_ms:ms");
        assert_eq!(columns(" T = Stamp : US , X=a:MM,y=b:mm,z=c_mm ").to_string(), "t=Stamp:us,x=a:mm,y=b:mm,z=c_mm:mm");
        // A time column's name implies its unit: cflib's timestamp is ms, time and t are s.
        for (name, unit) in [("timestamp", "ms"), ("Time", "s"), ("t", "s"), ("t_us", "us"), ("time (s)", "s"), ("clock[ms]", "ms")] {
            assert_eq!(columns(&format!("t={name}")).to_string(), format!("t={name}:{unit}"));
        }
        let all = "t=t:s,x=a,y=b,z=c,vx=d:mm/s,vy=e,vz=f,yaw=g:rad,roll=h";
        assert_eq!(columns(all).to_string(), "t=t:s,x=a:m,y=b:m,z=c:m,vx=d:mm/s,vy=e:m/s,vz=f:m/s,yaw=g:rad,roll=h:deg");
        assert_eq!(columns("qx=a,qy=b,qz=c,qw=w:x:").to_string(), "qx=a,qy=b,qz=c,qw=w:x:");
        assert_eq!(columns("x=body:x:m,y=b,z=c").0[0].column, "body:x");
        let err = |s: &str| s.parse::<Columns>().unwrap_err();
        assert!(err("t=stamp").contains("t=stamp:ms (cflib's log timestamp)"), "{}", err("t=stamp"));
        assert!(err("x").contains("QUANTITY=COLUMN[:UNIT]"), "{}", err("x"));
        assert!(err("").contains("QUANTITY=COLUMN[:UNIT]"));
        assert!(err("t=a:s,").contains("QUANTITY=COLUMN[:UNIT]"));
        assert!(err("x=").contains("names no column"));
        assert!(err("w=a").contains("unknown quantity \"w\"") && err("w=a").contains("roll, pitch, yaw"));
        assert!(err("t=a:s,T=b:s").contains("t is mapped twice"));
        assert!(err("x=a:km,y=b,z=c").contains("\"km\" is not a unit of x: expected m or mm"));
        assert!(err("x=a:b,y=b,z=c").contains("x=a:b:UNIT"));
        assert!(err("qx=a:m,qy=b,qz=c,qw=d").contains("qx has no unit"));
        assert!(err("x=a,y=b").contains("x, y, z are mapped together"));
        assert!(err("qx=a,qy=b,qz=c,qw=d,yaw=e").contains("not both"));
    }

    #[test]
    fn a_lowercase_cflib_log_is_read_in_milliseconds_in_any_case() {
        let text = "timestamp,StateEstimate.X,stateestimate.y,STATEESTIMATE.Z,Stabilizer.Yaw,pm.vbat\n1000,1,2,3,90,3.9\n1010,1.5,2,3,90,\n";
        let imported = import_csv(text.as_bytes(), "cflib.csv", None).unwrap();
        let f = &imported.flight;
        assert_eq!(f.pose.iter().map(|p| p.t).collect::<Vec<_>>(), vec![0.0, 0.01]);
        assert_eq!(f.pose[1].position, Vector3::new(1.5, 2.0, 3.0));
        assert!(f.pose[0].orientation.angle_to(&UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2)) < 1e-12);
        assert_eq!(f.extra, vec![("pm.vbat".to_string(), vec![(0.0, 3.9)])]);
        assert_eq!(imported.notes[0], "columns read as t = timestamp (ms)");
        assert!(imported.notes.iter().any(|n| n.contains("at timestamp 1000 ms")), "{:?}", imported.notes);
        // time and t are seconds; a suffix says otherwise.
        for (header, rows) in [("time", "10.5,1\n10.75,2\n"), ("T", "10.5,1\n10.75,2\n"), ("time_us", "10500000,1\n10750000,2\n")] {
            let imported = import_cfclient(format!("{header},stateEstimate.x\n{rows}").as_bytes(), "s.csv").unwrap();
            assert_eq!(imported.flight.pose.iter().map(|p| (p.t, p.position.x)).collect::<Vec<_>>(), vec![(0.0, 1.0), (0.25, 2.0)], "{header}");
        }
        // The time column may be anywhere; a block in seconds merges in milliseconds.
        assert_eq!(parse_cfclient_block(b"stateEstimate.x,t\n1,0.5\n").unwrap(), vec![("stateEstimate.x".to_string(), vec![(500.0, 1.0)])]);
        assert_eq!(parse_cfclient("a.b,Time\n7,2\n").unwrap(), vec![("a.b".to_string(), vec![(2.0, 7.0)])]);
    }

    #[test]
    fn a_mapped_log_converts_units_and_replaces_default_columns() {
        let text = "time_ms,pos_x,pos_y,pos_z,heading,stateEstimate.x,motor.m1\n500,1000,-250,20,180,9,100\n520,1500,-250,25,,9,\n";
        let mapping = columns("t=time_ms,x=pos_x:mm,y=pos_y:mm,z=pos_z:mm,yaw=heading");
        let imported = import_csv(text.as_bytes(), "own.csv", Some(&mapping)).unwrap();
        let f = &imported.flight;
        assert_eq!(f.pose.iter().map(|p| p.t).collect::<Vec<_>>(), vec![0.0, 0.02]);
        assert_eq!(f.pose.iter().map(|p| p.position).collect::<Vec<_>>(), vec![Vector3::new(1.0, -0.25, 0.02), Vector3::new(1.5, -0.25, 0.025)]);
        assert!(f.pose[1].orientation.angle_to(&UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::PI)) < 1e-12);
        assert_eq!(f.motors.len(), 1, "columns the mapping leaves are read by default");
        assert!(f.extra.is_empty(), "{:?}", f.extra);
        let notes = imported.notes.join("\n");
        assert!(notes.contains("columns read as t = time_ms (ms), x = pos_x (mm), y = pos_y (mm), z = pos_z (mm), yaw = heading (deg)"), "{notes}");
        assert!(notes.contains("not read, the column mapping replaces them: stateEstimate.x"), "{notes}");
        // Header cells match without case when only one does; the exact one wins.
        let mapping = columns("t=TIME:s,x=X,y=y,z=z");
        let f = import_csv(b"time,x,y,z,Y\n0,1,2,3,4\n", "c.csv", Some(&mapping)).unwrap().flight;
        assert_eq!(f.pose[0].position, Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(f.extra, vec![("Y".to_string(), vec![(0.0, 4.0)])]);
    }

    #[test]
    fn mapping_and_header_errors_name_the_fix() {
        let mapping = columns("t=time_ms,x=pos_x,y=pos_y,z=pos_q");
        let err = import_csv(b"time_ms,pos_x,pos_y,pos_z\n0,1,2,3\n", "own.csv", Some(&mapping)).unwrap_err();
        assert_eq!(err.to_string(), "line 1: no column \"pos_q\" for z (mapped z=pos_q); the header has time_ms, pos_x, pos_y, pos_z");
        let err = import_csv(b"stamp,pos_x\n0,1\n", "own.csv", None).unwrap_err();
        assert!(matches!(err, CsvError::At { line: 1, column: 1, .. }));
        assert!(err.to_string().contains("`--columns x=…,y=…,z=…,t=…`") && err.to_string().ends_with("its header: stamp, pos_x"), "{err}");
        let err = parse_cfclient("timestamp,a.b,time\n").unwrap_err();
        assert!(matches!(err, CsvError::At { line: 1, column: 3, .. }) && err.to_string().contains("two time columns"), "{err}");
        let err = parse_cfclient("timestamp,StateEstimate.x,stateEstimate.X\n").unwrap_err();
        assert!(matches!(err, CsvError::At { line: 1, column: 3, .. }) && err.to_string().contains("\"stateEstimate.x\" appears twice"), "{err}");
        let twice = columns("t=a:s,x=b,y=b,z=c");
        assert!(matches!(import_csv(b"a,b,c\n", "x", Some(&twice)).unwrap_err(), CsvError::At { line: 1, column: 2, .. }));
        let mm = columns("t=a:ms,x=b,y=c,z=d");
        let err = import_csv(b"a,b,c,d\n0,1,2,3\n1,1,2,x\n", "x", Some(&mm)).unwrap_err();
        assert_eq!(err.to_string(), "line 3, column 4: cannot read \"x\" as a number (d)");
        let err = import_csv(b"a,b,c,d\n,1,2,3\n", "x", Some(&mm)).unwrap_err();
        assert_eq!(err.to_string(), "line 2, column 1: blank a");
        assert!(import_csv(b"t,motor.m1\n0,1\n", "x", None).unwrap().notes.iter().any(|n| n.starts_with("no position") && n.contains("--columns")));
        let err = import_csv(b"t,x,y,z\n0,1,2,3\n", "x", None).unwrap_err();
        assert!(matches!(err, CsvError::At { line: 1, column: 1, .. }) && err.to_string().contains("its header: t, x, y, z"), "{err}");
    }

    #[test]
    fn crazyflie_headers_and_hints_for_guessing() {
        for yes in [&b"Timestamp,a.b"[..], b"timestamp,", b"\xEF\xBB\xBFTIME,x", b"t,stateEstimate.x", b"time_ms,pos_x", b"time (s),x"] {
            assert!(is_crazyflie_header(yes), "{}", String::from_utf8_lossy(yes));
        }
        for no in [&b"t,x,y,z,qx,qy,qz,qw"[..], b"timestamp", b"stamp,x", b"time\n,x", b"time_m,x", b"\xFF,x", b""] {
            assert!(!is_crazyflie_header(no), "{}", String::from_utf8_lossy(no));
        }
        assert!(mapping_hint(b"\n t_ms , px,\n1,2\n").unwrap().ends_with("its header: t_ms, px"));
        assert_eq!(mapping_hint(b"just text\n"), None);
        assert_eq!(mapping_hint(b"\xBC\x01,\x00"), None);
        assert_eq!(split_unit("pos_x_mm"), ("pos_x", Some("mm")));
        assert_eq!(split_unit("t [us]"), ("t", Some("us")));
        assert_eq!(split_unit("stateEstimate.x"), ("stateEstimate.x", None));
        assert_eq!(split_unit("_ms"), ("_ms", None));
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
