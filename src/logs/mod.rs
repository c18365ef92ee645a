//! Flight log importers and the uSD writer: every format becomes a [`crate::flight::FlightLog`].
//!
//! The importers are pure functions over bytes ([`usd::import`], [`csv::import_cfclient`],
//! [`csv::import_mocap`], [`rosbag2::import`]); [`import_file`] is the only place that reads a
//! file. Times in every imported flight are seconds from the log's earliest record.

pub mod csv;
pub mod mocap;
pub mod replay;
pub mod rosbag2;
pub mod usd;
pub mod variables;

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::flight::{Condition, FlightId, FlightLog};
use crate::plan::Planner;

pub use csv::{Columns, CsvError, MocapPoses, import_cfclient, import_csv, import_mocap, parse_cfclient, parse_mocap};
pub use usd::{CrcStatus, Damage, EventType, RecordSpec, RecordTime, Truncation, UsdError, UsdLog, UsdLogSpec, VarSeries, VarType, Variable};
pub use variables::{Series, to_flight};

/// A log file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    /// Crazyflie uSD-deck binary log ([`usd`]).
    Usd,
    /// Crazyflie CSV log: cfclient's `Timestamp,<group.var>,…`, a cflib script's, or any CSV
    /// through a column mapping ([`csv::import_csv`]).
    CfclientCsv,
    /// Motion-capture CSV: `t,x,y,z,qx,qy,qz,qw` ([`csv::import_mocap`]).
    MocapCsv,
    /// ROS 2 bag in MCAP storage (`rosbag2`).
    Rosbag2,
    /// OptiTrack Motive CSV export ([`mocap`]).
    MotiveCsv,
    /// Qualisys QTM 6D TSV export ([`mocap`]).
    QualisysTsv,
    /// Vicon CSV export: Tracker's `Objects`, Nexus's `Segments` or `Model Outputs` ([`mocap`]).
    ViconCsv,
}

impl Format {
    pub const ALL: [Format; 7] =
        [Format::Usd, Format::CfclientCsv, Format::MocapCsv, Format::Rosbag2, Format::MotiveCsv, Format::QualisysTsv, Format::ViconCsv];

    /// The name users type ("usd", "cfclient-csv", "mocap-csv", "rosbag2").
    pub fn name(self) -> &'static str {
        match self {
            Format::Usd => "usd",
            Format::CfclientCsv => "cfclient-csv",
            Format::MocapCsv => "mocap-csv",
            Format::Rosbag2 => "rosbag2",
            Format::MotiveCsv => "motive-csv",
            Format::QualisysTsv => "qualisys-tsv",
            Format::ViconCsv => "vicon-csv",
        }
    }

    /// The importer's name recorded in [`crate::flight::Source::Imported::format`]
    /// ("usd", "cfclient_csv", "mocap_csv", "rosbag2").
    pub fn source_name(self) -> &'static str {
        match self {
            Format::Usd => "usd",
            Format::CfclientCsv => "cfclient_csv",
            Format::MocapCsv => "mocap_csv",
            Format::Rosbag2 => "rosbag2",
            Format::MotiveCsv => mocap::MOTIVE_FORMAT,
            Format::QualisysTsv => mocap::QUALISYS_FORMAT,
            Format::ViconCsv => mocap::VICON_FORMAT,
        }
    }

    /// The format named `name` (see [`Format::name`]; the `source_name` spellings are accepted too).
    pub fn parse(name: &str) -> Option<Format> {
        Format::ALL.into_iter().find(|f| f.name() == name || f.source_name() == name)
    }

    /// Guess from the file's first bytes and its extension: the uSD magic byte 0xBC → usd; a
    /// `.mcap` extension or the MCAP magic → rosbag2; a first cell naming a time column
    /// (`Timestamp`, `timestamp`, `time`, `t`, any case, unit suffixes) → Crazyflie CSV;
    /// text starting `t,x,y,z` → mocap CSV; `Format Version,` → Motive; `NO_OF_FRAMES` or
    /// `FILE_VERSION` → Qualisys; a first cell naming a Vicon section (`Objects`, `Segments`,
    /// `Model Outputs`, `Devices`, `Trajectories`, alone or followed by commas) → Vicon. `None`
    /// when nothing matches.
    pub fn guess(path: &Path, first_bytes: &[u8]) -> Option<Format> {
        let text = first_bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(first_bytes);
        let extension = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        let first_cell = text.split(|&b| matches!(b, b',' | b'\n' | b'\r')).next().unwrap_or_default().trim_ascii();
        if first_bytes.first() == Some(&usd::MAGIC) {
            Some(Format::Usd)
        } else if extension.as_deref() == Some("mcap") || first_bytes.starts_with(MCAP_MAGIC) {
            Some(Format::Rosbag2)
        } else if csv::is_crazyflie_header(text) {
            Some(Format::CfclientCsv)
        } else if text.starts_with(b"t,x,y,z") {
            Some(Format::MocapCsv)
        } else if text.starts_with(b"Format Version,") {
            Some(Format::MotiveCsv)
        } else if text.starts_with(b"NO_OF_FRAMES") || text.starts_with(b"FILE_VERSION") {
            Some(Format::QualisysTsv)
        } else if mocap::VICON_SECTIONS.iter().any(|name| first_cell == name.as_bytes()) {
            Some(Format::ViconCsv)
        } else {
            None
        }
    }
}

const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Format {
    type Err = String;

    fn from_str(s: &str) -> Result<Format, String> {
        Format::parse(s).ok_or_else(|| format!("unknown log format {s:?}: expected one of {}", names()))
    }
}

/// Every format's name, for help texts and errors: "usd, cfclient-csv, …".
pub fn names() -> String {
    Format::ALL.map(Format::name).join(", ")
}

/// An imported flight and what the importer wants the user to know (what a truncated file
/// lost, which variables were used, time offsets, …).
#[derive(Debug, Clone, PartialEq)]
pub struct Imported {
    pub flight: FlightLog,
    pub notes: Vec<String>,
}

/// A failed [`import_file`]: displays as `<path>: <what went wrong>`. The importer's own error
/// (e.g. [`UsdError`], [`CsvError`]) can be had with `error.downcast_ref`.
#[derive(Debug)]
pub struct ImportError {
    pub path: PathBuf,
    /// The format used, `None` if it could not be guessed.
    pub format: Option<Format>,
    pub error: anyhow::Error,
}

impl fmt::Display for ImportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {:#}", self.path.display(), self.error)
    }
}

impl std::error::Error for ImportError {}

/// How to import: what the user chose beyond the format.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImportOptions {
    /// Refuse a damaged log (a uSD log with a corrupt record or CRC) instead of keeping what
    /// can be read (`--strict`, `[replay] strict`).
    pub strict: bool,
    /// The rigid body of a motion-capture export with several, or a bag's Crazyflie (`--body`).
    pub body: Option<String>,
    /// The variable names of a bag's `LogDataGeneric` topics (`--log-vars`, or `crazyflies.yaml`).
    pub log_vars: std::collections::BTreeMap<String, Vec<String>>,
    /// Which columns of a CSV log hold time, position, … when its header does not say
    /// (`--columns`, `[replay] columns`); a file given it is read as a Crazyflie CSV log.
    pub columns: Option<csv::Columns>,
}

/// Import `bytes` as `format`; `file_name` is recorded in the flight's source. Pure.
pub fn import_bytes(bytes: &[u8], file_name: &str, format: Format, options: &ImportOptions) -> anyhow::Result<Imported> {
    Ok(match format {
        Format::Usd => usd::import(bytes, file_name, options.strict)?,
        Format::CfclientCsv => csv::import_csv(bytes, file_name, options.columns.as_ref())?,
        Format::MocapCsv => csv::import_mocap(bytes, file_name)?,
        Format::Rosbag2 => {
            let bag = rosbag2::BagOptions { robot: options.body.clone(), log_vars: options.log_vars.clone() };
            rosbag2::import(bytes, file_name, &bag)?
        }
        Format::MotiveCsv | Format::QualisysTsv | Format::ViconCsv => mocap::import(bytes, file_name, format.source_name(), options.body.as_deref())?,
    })
}

/// Read and import the file at `path`, as `format` or, if `None`, as [`Format::guess`] says.
/// The flight's source records the file name (not the whole path) and the hash of its bytes.
/// Errors are [`ImportError`]s, prefixed with the path.
/// A wespr flight file (MCAP too, like a ROS bag) is read as it is.
pub fn import_file(path: &Path, format: Option<Format>, options: &ImportOptions) -> anyhow::Result<Imported> {
    let bytes = std::fs::read(path).map_err(|e| ImportError {
        path: path.to_path_buf(),
        format,
        error: anyhow::Error::new(e).context("cannot read the file"),
    })?;
    import_read(path, &bytes, format, options)
}

/// [`import_file`] for a file whose bytes the caller has already read (and checked).
pub fn import_read(path: &Path, bytes: &[u8], format: Option<Format>, options: &ImportOptions) -> anyhow::Result<Imported> {
    if format.is_none() && is_wespr_flight(path) {
        use crate::artifact::Artifact;
        let (flight, _) = FlightLog::read(path)?;
        return Ok(Imported { flight, notes: vec!["a wespr flight file: read as it is".into()] });
    }
    let fail = |format, error| ImportError { path: path.to_path_buf(), format, error };
    let head = &bytes[..bytes.len().min(64)];
    let guessed = || match Format::guess(path, head) {
        // A column mapping is for CSV text: what no other format claims, and a header that
        // merely starts like wespr's mocap CSV, is read with it.
        None | Some(Format::MocapCsv) if options.columns.is_some() => Some(Format::CfclientCsv),
        guessed => guessed,
    };
    let format = match format.or_else(guessed) {
        Some(f) => f,
        None => {
            let hint = csv::mapping_hint(bytes).map(|fix| format!("; for a CSV log, {fix}")).unwrap_or_default();
            return Err(fail(None, anyhow::anyhow!("cannot tell the log format: pass one of {}{hint}", names())).into());
        }
    };
    let file_name = path.file_name().map_or_else(|| path.to_string_lossy(), |n| n.to_string_lossy());
    let with_config;
    let options = match (format, crazyflies_yaml(path)) {
        (Format::Rosbag2, Some(config)) => {
            let text = std::fs::read_to_string(&config)
                .map_err(|e| fail(Some(format), anyhow::Error::new(e).context(format!("cannot read {}", config.display()))))?;
            let mut log_vars = rosbag2::custom_log_topics(&text).map_err(|e| fail(Some(format), e.context(format!("{}", config.display()))))?;
            log_vars.extend(options.log_vars.clone());
            with_config = ImportOptions { log_vars, ..options.clone() };
            &with_config
        }
        _ => options,
    };
    import_bytes(bytes, &file_name, format, options).map_err(|e| fail(Some(format), e).into())
}

/// A Crazyswarm2 `crazyflies.yaml` beside a bag's `.mcap` (in the bag directory or the one above).
fn crazyflies_yaml(path: &Path) -> Option<PathBuf> {
    path.ancestors().skip(1).take(2).map(|dir| dir.join("crazyflies.yaml")).find(|p| p.is_file())
}

/// A log file's name up to its first dot: `base-wind-03` for `base-wind-03.flight.mcap`.
pub fn file_stem(path: &Path) -> &str {
    path.file_name().and_then(|n| n.to_str()).map(|n| n.split('.').next().unwrap_or(n)).unwrap_or_default()
}

/// Whether `path` is a wespr flight artifact (`*.flight.mcap` with its wespr metadata).
fn is_wespr_flight(path: &Path) -> bool {
    use crate::artifact::Artifact;
    path.to_string_lossy().ends_with(FlightLog::FILE_NAME) && crate::artifact::read_meta(path).is_ok_and(|m| m.schema == FlightLog::SCHEMA)
}

/// Log files grouped into flights by [`file_stem`], in the order the stems first appear: the
/// files of one flight share a stem (`base-wind-00.pose.csv`, `base-wind-00.setpoint.csv`).
pub fn group_by_stem<T>(items: &[T], path: impl Fn(&T) -> &Path) -> Vec<Vec<&T>> {
    let mut groups: Vec<(&str, Vec<&T>)> = Vec::new();
    for p in items {
        let stem = file_stem(path(p));
        match groups.iter_mut().find(|g| g.0 == stem) {
            Some(g) => g.1.push(p),
            None => groups.push((stem, vec![p])),
        }
    }
    groups.into_iter().map(|g| g.1).collect()
}

/// Import the files of one flight (see [`group_by_stem`]): one file as [`import_read`] does;
/// several only when they are cfclient CSV log blocks of one session, merged on Timestamp.
pub fn import_flight(files: &[(&Path, &[u8])], format: Option<Format>, options: &ImportOptions) -> anyhow::Result<Imported> {
    let [(path, bytes)] = files else { return import_blocks(files, format) };
    import_read(path, bytes, format, options)
}

/// cfclient writes one CSV per log block (26 bytes of variables each): a session logged in
/// several blocks is several files, one flight.
fn import_blocks(files: &[(&Path, &[u8])], format: Option<Format>) -> anyhow::Result<Imported> {
    let names: Vec<String> =
        files.iter().map(|(p, _)| p.file_name().map_or_else(|| p.to_string_lossy(), |n| n.to_string_lossy()).into_owned()).collect();
    let mut vars = Vec::new();
    let mut notes = Vec::new();
    for ((path, bytes), name) in files.iter().zip(&names) {
        let fail = |format, error| ImportError { path: path.to_path_buf(), format, error };
        let guessed = format.or_else(|| Format::guess(path, &bytes[..bytes.len().min(64)]));
        if guessed != Some(Format::CfclientCsv) {
            let error = anyhow::anyhow!(
                "{} files are named {:?} ({}): only cfclient CSV log blocks of one session are merged into one flight; give each other log its own <planner>-<condition>-<trial> name",
                files.len(),
                file_stem(path),
                names.join(", ")
            );
            return Err(fail(guessed, error).into());
        }
        let block = csv::parse_cfclient_block(bytes).map_err(|e| fail(guessed, e.into()))?;
        notes.push(format!("{name}: {}", block.iter().map(|v| v.0.as_str()).collect::<Vec<_>>().join(", ")));
        vars.extend(block);
    }
    let joined: Vec<u8> = files.iter().flat_map(|(_, b)| b.iter().copied()).collect();
    let meta = crate::flight::FlightMeta {
        planner: None,
        condition: None,
        trial: None,
        source: crate::flight::Source::imported(&names.join("+"), Format::CfclientCsv.source_name(), &joined),
    };
    let mut imported = csv::cfclient_flight(vars, meta);
    notes.insert(0, format!("merged {} cfclient log blocks on Timestamp:", files.len()));
    notes.append(&mut imported.notes);
    imported.notes = notes;
    Ok(imported)
}

/// Imports the `files` of one flight (see [`import_flight`]) and labels it: flags first, then
/// the file stem, then what the log said.
pub fn import_labelled(
    files: &[(&Path, &[u8])],
    format: Option<Format>,
    options: &ImportOptions,
    planner: Option<Planner>,
    condition: Option<Condition>,
    trial: Option<u32>,
) -> anyhow::Result<(FlightLog, Vec<String>)> {
    let imported = import_flight(files, format, options)?;
    let mut flight = imported.flight;
    let from_stem = files.first().and_then(|f| file_stem(f.0).parse::<FlightId>().ok());
    let meta = &mut flight.meta;
    meta.planner = planner.or(from_stem.map(|id| id.planner)).or(meta.planner);
    meta.condition = condition.or(from_stem.map(|id| id.condition)).or(meta.condition);
    meta.trial = trial.or(from_stem.map(|id| id.trial)).or(meta.trial);
    Ok((flight, imported.notes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_names_round_trip() {
        for f in Format::ALL {
            assert_eq!(Format::parse(f.name()), Some(f));
            assert_eq!(Format::parse(f.source_name()), Some(f));
            assert_eq!(f.name().parse::<Format>(), Ok(f));
        }
        assert_eq!(Format::parse("csv"), None);
        assert!("csv".parse::<Format>().unwrap_err().contains("cfclient-csv"));
    }

    #[test]
    fn guess_by_magic_extension_and_header() {
        let p = Path::new("log.bin");
        assert_eq!(Format::guess(p, &[0xBC, 2, 0]), Some(Format::Usd));
        assert_eq!(Format::guess(Path::new("bag_0.MCAP"), b""), Some(Format::Rosbag2));
        assert_eq!(Format::guess(p, b"\x89MCAP0\r\n..."), Some(Format::Rosbag2));
        assert_eq!(Format::guess(p, b"Timestamp,stateEstimate.x\n"), Some(Format::CfclientCsv));
        assert_eq!(Format::guess(p, b"\xEF\xBB\xBFTimestamp,a.b\n"), Some(Format::CfclientCsv));
        assert_eq!(Format::guess(p, b"t,x,y,z,qx,qy,qz,qw\n"), Some(Format::MocapCsv));
        for vicon in [&b"Objects\n100\n"[..], b"Objects,,,,,,,\r\n100", b"Segments\n", b"Model Outputs,,\n", b"\xEF\xBB\xBFDevices\n1000\n"] {
            assert_eq!(Format::guess(p, vicon), Some(Format::ViconCsv), "{:?}", String::from_utf8_lossy(vicon));
        }
        assert_eq!(Format::guess(p, b"Objectsx\n"), None);
        assert_eq!(Format::guess(p, b"time,x\n"), Some(Format::CfclientCsv));
        assert_eq!(Format::guess(p, b"TIMESTAMP,stateEstimate.x\n"), Some(Format::CfclientCsv));
        assert_eq!(Format::guess(p, b"x,time\n"), None);
        assert_eq!(Format::guess(p, b""), None);
    }

    #[test]
    fn rosbag2_garbage_is_an_error() {
        let e = import_bytes(b"", "x.mcap", Format::Rosbag2, &ImportOptions::default()).unwrap_err();
        assert!(!e.to_string().is_empty());
    }
}
