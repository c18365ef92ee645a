//! Point-cloud files as bytes: PLY (ascii, binary of either byte order) and PCD v0.7 (ascii,
//! binary) read into a `PointCloud` of x, y, z, and written back. No file I/O here: the caller reads
//! the file and puts its path in front of the error.
//!
//! Every count a header claims is checked against the bytes that follow before anything is
//! allocated, so a corrupt or hostile header gives an error, never a huge allocation or a panic.

use std::fmt::{self, Write as _};
use std::path::Path;

use super::PointCloud;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CloudFormat {
    Ply,
    Pcd,
}

impl CloudFormat {
    /// From a file name's extension (case-insensitive "ply"/"pcd"), None otherwise.
    pub fn from_path(path: &Path) -> Option<CloudFormat> {
        let ext = path.extension()?.to_str()?;
        if ext.eq_ignore_ascii_case("ply") {
            Some(CloudFormat::Ply)
        } else if ext.eq_ignore_ascii_case("pcd") {
            Some(CloudFormat::Pcd)
        } else {
            None
        }
    }
}

impl fmt::Display for CloudFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            CloudFormat::Ply => "PLY",
            CloudFormat::Pcd => "PCD",
        })
    }
}

/// Why a cloud's bytes can't be read. Lines are 1-based lines of the file, so the caller can print
/// `path:line`.
#[derive(Debug, thiserror::Error)]
pub enum CloudError {
    #[error("the file is empty; expected a PLY or PCD point cloud")]
    Empty,
    #[error("{format} header line {line}: {message}")]
    Header { format: CloudFormat, line: usize, message: String },
    /// One record of an ascii body.
    #[error("{format} line {line}: {message}")]
    Record { format: CloudFormat, line: usize, message: String },
    #[error("{format} {encoding} body ends after {read} of {expected} {what} (file truncated?)")]
    Truncated { format: CloudFormat, encoding: &'static str, read: usize, expected: usize, what: String },
    #[error("{format} binary body: {message}")]
    Corrupt { format: CloudFormat, message: String },
}

pub fn read_cloud(bytes: &[u8], format: CloudFormat) -> Result<PointCloud, CloudError> {
    if bytes.is_empty() {
        return Err(CloudError::Empty);
    }
    match format {
        CloudFormat::Ply => read_ply(bytes),
        CloudFormat::Pcd => read_pcd(bytes),
    }
}

/// The most compact form other tools read: binary_little_endian 1.0, float x y z.
pub fn write_ply_binary(cloud: &PointCloud) -> Vec<u8> {
    let mut out = ply_header(point_count(cloud), "binary_little_endian").into_bytes();
    push_binary(&mut out, cloud);
    out
}

pub fn write_ply_ascii(cloud: &PointCloud) -> Vec<u8> {
    let mut out = ply_header(point_count(cloud), "ascii");
    push_ascii(&mut out, cloud);
    out.into_bytes()
}

/// PCD v0.7, FIELDS x y z as F 4, unorganised (HEIGHT 1).
pub fn write_pcd(cloud: &PointCloud, binary: bool) -> Vec<u8> {
    let n = point_count(cloud);
    let data = if binary { "binary" } else { "ascii" };
    let mut out = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n\
         WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n"
    );
    if binary {
        let mut out = out.into_bytes();
        push_binary(&mut out, cloud);
        out
    } else {
        push_ascii(&mut out, cloud);
        out.into_bytes()
    }
}

fn ply_header(n: usize, encoding: &str) -> String {
    format!("ply\nformat {encoding} 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nend_header\n")
}

/// The columns are public and could differ in length; writing the shortest keeps the header's
/// count true.
fn point_count(cloud: &PointCloud) -> usize {
    cloud.x.len().min(cloud.y.len()).min(cloud.z.len())
}

fn points(cloud: &PointCloud) -> impl Iterator<Item = [f32; 3]> {
    cloud.x.iter().zip(&cloud.y).zip(&cloud.z).map(|((&x, &y), &z)| [x, y, z])
}

fn push_binary(out: &mut Vec<u8>, cloud: &PointCloud) {
    out.reserve(point_count(cloud) * 12);
    for p in points(cloud) {
        for v in p {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
}

/// Shortest round-trip decimals (exponent form for tiny and huge values), NaN as "nan", which C's
/// strtod and PCL read.
fn push_ascii(out: &mut String, cloud: &PointCloud) {
    for p in points(cloud) {
        for (v, sep) in p.into_iter().zip([' ', ' ', '\n']) {
            if v.is_nan() {
                out.push_str("nan");
            } else {
                write!(out, "{v:?}").expect("writing to a String cannot fail");
            }
            out.push(sep);
        }
    }
}

/// A binary scalar type: PLY names it, PCD spells it as TYPE and SIZE.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn from_ply(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn from_pcd(ty: &str, size: usize) -> Option<Scalar> {
        Some(match (ty, size) {
            ("I", 1) => Scalar::I8,
            ("U", 1) => Scalar::U8,
            ("I", 2) => Scalar::I16,
            ("U", 2) => Scalar::U16,
            ("I", 4) => Scalar::I32,
            ("U", 4) => Scalar::U32,
            ("F", 4) => Scalar::F32,
            ("F", 8) => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    /// The value at the start of `b`, which the caller has checked holds `size()` bytes. f64 holds
    /// every type exactly.
    fn read(self, b: &[u8], big_endian: bool) -> f64 {
        match self {
            Scalar::I8 => f64::from(i8::from_le_bytes(ordered(b, big_endian))),
            Scalar::U8 => f64::from(b[0]),
            Scalar::I16 => f64::from(i16::from_le_bytes(ordered(b, big_endian))),
            Scalar::U16 => f64::from(u16::from_le_bytes(ordered(b, big_endian))),
            Scalar::I32 => f64::from(i32::from_le_bytes(ordered(b, big_endian))),
            Scalar::U32 => f64::from(u32::from_le_bytes(ordered(b, big_endian))),
            Scalar::F32 => f64::from(f32::from_le_bytes(ordered(b, big_endian))),
            Scalar::F64 => f64::from_le_bytes(ordered(b, big_endian)),
        }
    }
}

/// The first N bytes of `b` in little-endian order, so one `from_le_bytes` serves both orders.
fn ordered<const N: usize>(b: &[u8], big_endian: bool) -> [u8; N] {
    let mut a = [0; N];
    a.copy_from_slice(&b[..N]);
    if big_endian {
        a.reverse();
    }
    a
}

/// Lines of a file with their 1-based numbers, `\r\n` or `\n`; `rest` is what follows the last
/// line taken, i.e. a binary body once the header is read.
struct Lines<'a> {
    rest: &'a [u8],
    number: usize,
}

impl<'a> Iterator for Lines<'a> {
    type Item = (usize, &'a [u8]);

    fn next(&mut self) -> Option<Self::Item> {
        if self.rest.is_empty() {
            return None;
        }
        let (line, rest) = match self.rest.iter().position(|&b| b == b'\n') {
            Some(i) => (&self.rest[..i], &self.rest[i + 1..]),
            None => (self.rest, &[][..]),
        };
        self.rest = rest;
        self.number += 1;
        Some((self.number, line.strip_suffix(b"\r").unwrap_or(line)))
    }
}

/// User text quoted for a message, cut short so a binary blob can't flood the terminal.
fn shown(text: &[u8]) -> String {
    const MAX: usize = 40;
    let quoted = format!("{:?}", String::from_utf8_lossy(&text[..text.len().min(MAX)]));
    if text.len() > MAX { quoted + "…" } else { quoted }
}

fn header_err(format: CloudFormat, line: usize, message: impl Into<String>) -> CloudError {
    CloudError::Header { format, line, message: message.into() }
}

/// Bytes taken by `count` records of `stride` bytes, if that many fit in `available`.
fn fits(count: usize, stride: usize, available: usize) -> Option<usize> {
    count.checked_mul(stride).filter(|&n| n <= available)
}

/// Fixed-stride records with x, y, z at `(type, byte offset)`; the f32 little-endian case, by far
/// the most common, gets a loop without per-value dispatch.
fn read_binary(
    body: &[u8],
    count: usize,
    stride: usize,
    xyz: [(Scalar, usize); 3],
    big_endian: bool,
    format: CloudFormat,
    what: &str,
) -> Result<PointCloud, CloudError> {
    let len = fits(count, stride, body.len()).ok_or_else(|| CloudError::Truncated {
        format,
        encoding: "binary",
        read: body.len() / stride,
        expected: count,
        what: what.to_owned(),
    })?;
    let mut cloud = PointCloud::with_capacity(count);
    let records = body[..len].chunks_exact(stride);
    if !big_endian && xyz.iter().all(|&(s, _)| s == Scalar::F32) {
        let [ox, oy, oz] = xyz.map(|(_, o)| o);
        let f = |r: &[u8], o: usize| f32::from_le_bytes([r[o], r[o + 1], r[o + 2], r[o + 3]]);
        for r in records {
            cloud.push(f(r, ox), f(r, oy), f(r, oz));
        }
    } else {
        for r in records {
            let [x, y, z] = xyz.map(|(s, o)| s.read(&r[o..], big_endian) as f32);
            cloud.push(x, y, z);
        }
    }
    Ok(cloud)
}

/// The next non-blank line: some writers leave blank lines in ascii bodies.
fn next_record<'a>(lines: &mut Lines<'a>) -> Option<(usize, &'a [u8])> {
    lines.find(|(_, l)| !l.trim_ascii().is_empty())
}

fn ascii_truncated(format: CloudFormat, read: usize, expected: usize, what: &str) -> CloudError {
    CloudError::Truncated { format, encoding: "ascii", read, expected, what: what.to_owned() }
}

/// Ascii records of `width` values each, x, y, z at the value indices `xyz`.
fn read_ascii(lines: &mut Lines, count: usize, xyz: [usize; 3], width: usize, format: CloudFormat, what: &str) -> Result<PointCloud, CloudError> {
    // A record takes at least two bytes a value, so this bounds the reservation by the input.
    let mut cloud = PointCloud::with_capacity(count.min(lines.rest.len() / width.saturating_mul(2)));
    for read in 0..count {
        let (line, raw) = next_record(lines).ok_or_else(|| ascii_truncated(format, read, count, what))?;
        let err = |message| CloudError::Record { format, line, message };
        let text = std::str::from_utf8(raw).map_err(|_| err("the line is not text".to_owned()))?;
        let [x, y, z] = ascii_record(text, xyz, width).map_err(err)?;
        cloud.push(x, y, z);
    }
    Ok(cloud)
}

/// Parses only the coordinates (other values are counted, not checked); "nan" and "inf" parse.
fn ascii_record(text: &str, xyz: [usize; 3], width: usize) -> Result<[f32; 3], String> {
    let mut out = [0.0; 3];
    let mut n = 0;
    for token in text.split_ascii_whitespace() {
        if let Some(axis) = xyz.iter().position(|&i| i == n) {
            out[axis] = token.parse().map_err(|_| format!("malformed number {} for {}", shown(token.as_bytes()), AXES[axis]))?;
        }
        n += 1;
    }
    if n != width {
        return Err(format!("expected {width} values as the header declares, found {n}"));
    }
    Ok(out)
}

const AXES: [&str; 3] = ["x", "y", "z"];

#[derive(Debug, Clone, Copy)]
enum PlyKind {
    Scalar(Scalar),
    List { len: Scalar, item: Scalar },
}

struct PlyProperty<'a> {
    name: &'a str,
    line: usize,
    kind: PlyKind,
}

struct PlyElement<'a> {
    name: &'a str,
    line: usize,
    count: usize,
    properties: Vec<PlyProperty<'a>>,
}

#[derive(Debug, Clone, Copy)]
enum PlyEncoding {
    Ascii,
    Binary { big_endian: bool },
}

const PLY_TYPES: &str = "char uchar short ushort int uint float double (or int8 uint8 int16 uint16 int32 uint32 float32 float64)";

fn read_ply(bytes: &[u8]) -> Result<PointCloud, CloudError> {
    let err = |line, message: String| header_err(CloudFormat::Ply, line, message);
    let mut lines = Lines { rest: bytes, number: 0 };
    let magic = lines.next().map_or(&[][..], |(_, l)| l);
    if magic.trim_ascii() != b"ply" {
        return Err(err(1, format!("not a PLY file: the first line is {}, expected \"ply\"", shown(magic))));
    }
    let mut encoding = None;
    let mut elements: Vec<PlyElement> = Vec::new();
    let end_line = loop {
        let Some((n, raw)) = lines.next() else {
            return Err(err(lines.number + 1, "the header has no end_header line (file truncated, or not a PLY file?)".into()));
        };
        let text = std::str::from_utf8(raw).map_err(|_| err(n, "the header line is not text; is this a PLY file?".into()))?;
        let words: Vec<&str> = text.split_ascii_whitespace().collect();
        let scalar = |name: &str| {
            Scalar::from_ply(name).ok_or_else(|| err(n, format!("unknown property type {}; PLY types are {PLY_TYPES}", shown(name.as_bytes()))))
        };
        match words[..] {
            [] | ["comment" | "obj_info", ..] => {}
            ["end_header"] => break n,
            ["format", name, version] => {
                if encoding.is_some() {
                    return Err(err(n, "a second format line; keep one".into()));
                }
                encoding = Some(match name {
                    "ascii" => PlyEncoding::Ascii,
                    "binary_little_endian" => PlyEncoding::Binary { big_endian: false },
                    "binary_big_endian" => PlyEncoding::Binary { big_endian: true },
                    _ => {
                        let name = shown(name.as_bytes());
                        return Err(err(n, format!("format {name} is not supported; expected ascii, binary_little_endian or binary_big_endian")));
                    }
                });
                if version != "1.0" {
                    return Err(err(n, format!("format version {} is not supported; expected 1.0", shown(version.as_bytes()))));
                }
            }
            ["element", name, count] => {
                let count = count
                    .parse()
                    .map_err(|_| err(n, format!("element {name:?} count {} is not a whole number of records", shown(count.as_bytes()))))?;
                elements.push(PlyElement { name, line: n, count, properties: Vec::new() });
            }
            ["property", ..] => {
                let Some(element) = elements.last_mut() else {
                    return Err(err(n, "a property before any element line; declare \"element <name> <count>\" first".into()));
                };
                let (name, kind) = match words[1..] {
                    ["list", len, item, name] => {
                        let len = scalar(len)?;
                        if matches!(len, Scalar::F32 | Scalar::F64) {
                            return Err(err(n, format!("list property {name:?} has a float length type; it must be an integer type")));
                        }
                        (name, PlyKind::List { len, item: scalar(item)? })
                    }
                    [ty, name] if ty != "list" => (name, PlyKind::Scalar(scalar(ty)?)),
                    _ => {
                        return Err(err(
                            n,
                            "malformed property; expected \"property <type> <name>\" or \"property list <type> <type> <name>\"".into(),
                        ));
                    }
                };
                element.properties.push(PlyProperty { name, line: n, kind });
            }
            [keyword, ..] => {
                let keyword = shown(keyword.as_bytes());
                return Err(err(
                    n,
                    format!("malformed or unknown header line {keyword}; expected format, comment, obj_info, element, property or end_header"),
                ));
            }
        }
    };
    let Some(encoding) = encoding else {
        return Err(err(end_line, "no format line before end_header; add e.g. \"format binary_little_endian 1.0\" after \"ply\"".into()));
    };
    let Some(vi) = elements.iter().position(|e| e.name == "vertex") else {
        return Err(err(end_line, "no vertex element; a cloud needs \"element vertex <count>\" with float x, y, z properties".into()));
    };
    let vertex = &elements[vi];
    let mut cols = [0; 3];
    for (col, axis) in cols.iter_mut().zip(AXES) {
        let mut found = vertex.properties.iter().enumerate().filter(|(_, p)| p.name == axis);
        let Some((i, first)) = found.next() else {
            return Err(err(vertex.line, format!("vertex property {axis:?} missing; a cloud needs float x, y, z properties")));
        };
        if let Some((_, again)) = found.next() {
            return Err(err(again.line, format!("vertex property {axis:?} declared twice (first on line {})", first.line)));
        }
        *col = i;
    }
    let mut layout = [(Scalar::F32, 0); 3];
    let mut stride = 0;
    for (i, p) in vertex.properties.iter().enumerate() {
        let PlyKind::Scalar(s) = p.kind else {
            return Err(err(p.line, format!("vertex list property {:?} is not supported; save the cloud without per-vertex lists", p.name)));
        };
        if let Some(axis) = cols.iter().position(|&c| c == i) {
            layout[axis] = (s, stride);
        }
        stride += s.size();
    }
    match encoding {
        PlyEncoding::Ascii => {
            // Every record, lists included, is one line, so skipping an element is skipping lines.
            for e in &elements[..vi] {
                for read in 0..e.count {
                    next_record(&mut lines).ok_or_else(|| ascii_truncated(CloudFormat::Ply, read, e.count, &format!("{:?} elements", e.name)))?;
                }
            }
            read_ascii(&mut lines, vertex.count, cols, vertex.properties.len(), CloudFormat::Ply, "vertices")
        }
        PlyEncoding::Binary { big_endian } => {
            let mut body = lines.rest;
            for e in &elements[..vi] {
                body = &body[skip_binary(body, e, big_endian)?..];
            }
            read_binary(body, vertex.count, stride, layout, big_endian, CloudFormat::Ply, "vertices")
        }
    }
}

/// Bytes taken by all of `element`'s records at the start of `body`, following list lengths
/// record by record when there are lists.
fn skip_binary(body: &[u8], element: &PlyElement, big_endian: bool) -> Result<usize, CloudError> {
    let truncated = |read| CloudError::Truncated {
        format: CloudFormat::Ply,
        encoding: "binary",
        read,
        expected: element.count,
        what: format!("{:?} elements", element.name),
    };
    let scalars: Option<Vec<usize>> = element
        .properties
        .iter()
        .map(|p| match p.kind {
            PlyKind::Scalar(s) => Some(s.size()),
            PlyKind::List { .. } => None,
        })
        .collect();
    if let Some(sizes) = scalars {
        let stride = sizes.iter().sum();
        // A zero stride always fits, so the division only runs with stride > 0.
        return fits(element.count, stride, body.len()).ok_or_else(|| truncated(body.len() / stride));
    }
    // Each record holds a list length of at least one byte, so this loop is bounded by the body.
    let mut pos = 0;
    for read in 0..element.count {
        for p in &element.properties {
            pos = match p.kind {
                PlyKind::Scalar(s) => pos + s.size(),
                PlyKind::List { len, item } => {
                    let b = body.get(pos..pos + len.size()).ok_or_else(|| truncated(read))?;
                    let n = len.read(b, big_endian);
                    if n < 0.0 {
                        return Err(CloudError::Corrupt {
                            format: CloudFormat::Ply,
                            message: format!("{:?} record {read} has a negative list length {n} (file corrupt?)", element.name),
                        });
                    }
                    (pos + len.size()).saturating_add((n as usize).saturating_mul(item.size()))
                }
            };
            if pos > body.len() {
                return Err(truncated(read));
            }
        }
    }
    Ok(pos)
}

/// PCD header lists and numbers with the line they came from, for errors and duplicate checks.
type Listed<'a> = Option<(usize, Vec<&'a str>)>;

fn read_pcd(bytes: &[u8]) -> Result<PointCloud, CloudError> {
    let err = |line, message: String| header_err(CloudFormat::Pcd, line, message);
    let mut lines = Lines { rest: bytes, number: 0 };
    let (mut fields, mut sizes, mut types, mut counts): (Listed, Listed, Listed, Listed) = (None, None, None, None);
    let (mut width, mut height, mut points) = (None, None, None);
    let mut first = true;
    let (data_line, binary) = loop {
        let Some((n, raw)) = lines.next() else {
            return Err(err(lines.number + 1, "the header has no DATA line (file truncated, or not a PCD file?)".into()));
        };
        let text = std::str::from_utf8(raw).map_err(|_| err(n, "the header line is not text; is this a PCD file?".into()))?;
        let mut words = text.split_ascii_whitespace();
        let Some(key) = words.next() else { continue };
        if key.starts_with('#') {
            continue;
        }
        if std::mem::take(&mut first) && !matches!(key, "VERSION" | "FIELDS") {
            return Err(err(n, format!("not a PCD file: expected a \"# .PCD\" comment or a VERSION line, found {}", shown(raw))));
        }
        let values: Vec<&str> = words.collect();
        let duplicate = |first: usize| err(n, format!("a second {key} line (first on line {first}); keep one"));
        match key {
            "VERSION" | "VIEWPOINT" => {}
            "FIELDS" | "SIZE" | "TYPE" | "COUNT" => {
                let slot = match key {
                    "FIELDS" => &mut fields,
                    "SIZE" => &mut sizes,
                    "TYPE" => &mut types,
                    _ => &mut counts,
                };
                if let Some((first, _)) = slot {
                    return Err(duplicate(*first));
                }
                *slot = Some((n, values));
            }
            "WIDTH" | "HEIGHT" | "POINTS" => {
                let slot = match key {
                    "WIDTH" => &mut width,
                    "HEIGHT" => &mut height,
                    _ => &mut points,
                };
                if let Some((first, _)) = slot {
                    return Err(duplicate(*first));
                }
                let value = match values[..] {
                    [v] => v.parse::<usize>().ok(),
                    _ => None,
                };
                let value = value.ok_or_else(|| err(n, format!("{key} must be one whole number, found {}", shown(values.join(" ").as_bytes()))))?;
                *slot = Some((n, value));
            }
            "DATA" => match values[..] {
                ["ascii"] => break (n, false),
                ["binary"] => break (n, true),
                ["binary_compressed"] => {
                    return Err(err(
                        n,
                        "DATA binary_compressed is not supported; save as ascii or binary (e.g. pcl_convert_pcd_ascii_binary in.pcd out.pcd 1)"
                            .into(),
                    ));
                }
                _ => return Err(err(n, format!("DATA {} is not supported; expected ascii or binary", shown(values.join(" ").as_bytes())))),
            },
            _ => {
                let key = shown(key.as_bytes());
                return Err(err(
                    n,
                    format!("unknown header keyword {key}; expected VERSION, FIELDS, SIZE, TYPE, COUNT, WIDTH, HEIGHT, VIEWPOINT, POINTS or DATA"),
                ));
            }
        }
    };

    let Some((fields_line, names)) = fields else {
        return Err(err(data_line, "no FIELDS line; a cloud needs FIELDS x y z".into()));
    };
    let per_field = |listed: Option<(usize, Vec<_>)>, key: &str| match listed {
        None => Err(err(data_line, format!("no {key} line; the header needs FIELDS, SIZE, TYPE and DATA"))),
        Some((line, values)) if values.len() != names.len() => {
            Err(err(line, format!("{key} has {} entries but FIELDS has {}; give one per field", values.len(), names.len())))
        }
        Some(listed) => Ok(listed),
    };
    let (size_line, sizes) = per_field(sizes, "SIZE")?;
    let (type_line, types) = per_field(types, "TYPE")?;
    // COUNT is optional and defaults to 1 (PCD v0.6 has none).
    let (count_line, counts) = match counts {
        None => (fields_line, vec!["1"; names.len()]),
        listed => per_field(listed, "COUNT")?,
    };

    let mut layout = [None; 3];
    let (mut stride, mut tokens) = (0usize, 0usize);
    for (i, &name) in names.iter().enumerate() {
        let size = sizes[i].parse::<usize>().ok().filter(|s| matches!(s, 1 | 2 | 4 | 8));
        let size: usize = size.ok_or_else(|| err(size_line, format!("SIZE {} of field {name:?} is not 1, 2, 4 or 8", shown(sizes[i].as_bytes()))))?;
        let ty = types[i];
        if !matches!(ty, "F" | "I" | "U") {
            let ty = shown(ty.as_bytes());
            return Err(err(type_line, format!("unknown TYPE {ty} of field {name:?}; PCD types are F (float), I (signed) and U (unsigned)")));
        }
        let count = counts[i].parse().ok().filter(|&c: &usize| c > 0);
        let count = count
            .ok_or_else(|| err(count_line, format!("COUNT {} of field {name:?} is not a positive whole number", shown(counts[i].as_bytes()))))?;
        if let Some(axis) = AXES.iter().position(|&a| a == name) {
            if layout[axis].is_some() {
                return Err(err(fields_line, format!("field {name:?} appears twice in FIELDS; keep one")));
            }
            if count != 1 {
                return Err(err(count_line, format!("field {name:?} has COUNT {count}; coordinates need COUNT 1")));
            }
            let scalar = Scalar::from_pcd(ty, size).ok_or_else(|| {
                err(type_line, format!("field {name:?} has TYPE {ty} SIZE {size}; coordinates need TYPE F with SIZE 4 or 8 (or I, U up to SIZE 4)"))
            })?;
            layout[axis] = Some((scalar, stride, tokens));
        }
        let overflow = || err(count_line, "the fields' COUNTs are too large: a record would not fit in memory".to_owned());
        stride = size.checked_mul(count).and_then(|b| stride.checked_add(b)).ok_or_else(overflow)?;
        tokens = tokens.checked_add(count).ok_or_else(overflow)?;
    }
    let mut xyz = [(Scalar::F32, 0, 0); 3];
    for ((slot, found), axis) in xyz.iter_mut().zip(layout).zip(AXES) {
        *slot = found.ok_or_else(|| err(fields_line, format!("field {axis:?} missing; a cloud needs FIELDS x y z (TYPE F, SIZE 4 or 8)")))?;
    }

    let count = match (points, width.zip(height)) {
        (Some((_, p)), None) => p,
        (Some((line, p)), Some(((_, w), (_, h)))) => {
            if w.checked_mul(h) != Some(p) {
                return Err(err(line, format!("POINTS {p} disagrees with WIDTH {w} × HEIGHT {h}; make them match")));
            }
            p
        }
        (None, Some(((line, w), (_, h)))) => {
            w.checked_mul(h).ok_or_else(|| err(line, format!("WIDTH {w} × HEIGHT {h} is too many points to count")))?
        }
        (None, None) => return Err(err(data_line, "no POINTS line, nor WIDTH and HEIGHT; the point count is unknown".into())),
    };
    if binary {
        let layout = xyz.map(|(s, offset, _)| (s, offset));
        read_binary(lines.rest, count, stride, layout, false, CloudFormat::Pcd, "points")
    } else {
        read_ascii(&mut lines, count, xyz.map(|(_, _, token)| token), tokens, CloudFormat::Pcd, "points")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(points: &[[f32; 3]]) -> PointCloud {
        let mut c = PointCloud::with_capacity(points.len());
        for &[x, y, z] in points {
            c.push(x, y, z);
        }
        c
    }

    fn bits(c: &PointCloud) -> Vec<[u32; 3]> {
        points(c).map(|p| p.map(f32::to_bits)).collect()
    }

    fn ply(bytes: impl AsRef<[u8]>) -> Result<PointCloud, CloudError> {
        read_cloud(bytes.as_ref(), CloudFormat::Ply)
    }

    fn pcd(bytes: impl AsRef<[u8]>) -> Result<PointCloud, CloudError> {
        read_cloud(bytes.as_ref(), CloudFormat::Pcd)
    }

    fn error(result: Result<PointCloud, CloudError>) -> String {
        result.expect_err("expected an error").to_string()
    }

    /// `base` with one edit, checking that the edit applies so a case can't silently test `base`.
    /// A 'ÿ' in `to` stands for the byte 0xff, which no UTF-8 text holds.
    fn edit(base: &str, from: &str, to: &str) -> Vec<u8> {
        assert!(base.contains(from), "{from:?} not in the base text");
        let mut out = Vec::new();
        for (i, part) in base.replacen(from, to, 1).split('ÿ').enumerate() {
            if i > 0 {
                out.push(0xff);
            }
            out.extend_from_slice(part.as_bytes());
        }
        out
    }

    /// Little-endian bytes, reversed for a big-endian file.
    fn put(out: &mut Vec<u8>, le: &[u8], big_endian: bool) {
        if big_endian {
            out.extend(le.iter().rev());
        } else {
            out.extend_from_slice(le);
        }
    }

    const SAMPLE: [[f32; 3]; 6] = [
        [0.0, -0.0, 1.0],
        [1.25, -3.5, 2.0e-3],
        [0.1, 0.2, 0.3],
        [f32::MAX, f32::MIN, f32::MIN_POSITIVE],
        [1.0e-45, -1.0e30, 123_456.79],
        [-7.0e-7, 42.0, -0.000_123],
    ];

    #[test]
    fn formats_from_extensions() {
        assert_eq!(CloudFormat::from_path(Path::new("a/scan.ply")), Some(CloudFormat::Ply));
        assert_eq!(CloudFormat::from_path(Path::new("scan.PCD")), Some(CloudFormat::Pcd));
        assert_eq!(CloudFormat::from_path(Path::new("scan.Ply")), Some(CloudFormat::Ply));
        assert_eq!(CloudFormat::from_path(Path::new("scan.xyz")), None);
        assert_eq!(CloudFormat::from_path(Path::new("ply")), None);
    }

    #[test]
    fn every_writer_round_trips_bit_for_bit() {
        let mut c = cloud(&SAMPLE);
        c.push(f32::NAN, f32::INFINITY, f32::NEG_INFINITY);
        let written = [
            (write_ply_binary(&c), CloudFormat::Ply),
            (write_ply_ascii(&c), CloudFormat::Ply),
            (write_pcd(&c, false), CloudFormat::Pcd),
            (write_pcd(&c, true), CloudFormat::Pcd),
        ];
        for (i, (bytes, format)) in written.iter().enumerate() {
            let back = read_cloud(bytes, *format).unwrap_or_else(|e| panic!("writer {i}: {e}"));
            assert_eq!(back.len(), c.len(), "writer {i}");
            assert_eq!(bits(&back)[..SAMPLE.len()], bits(&cloud(&SAMPLE))[..], "writer {i}");
            let last = SAMPLE.len();
            assert!(back.x[last].is_nan() && back.y[last] == f32::INFINITY && back.z[last] == f32::NEG_INFINITY, "writer {i}");
        }
        assert_eq!(written[0].0.len(), ply_header(7, "binary_little_endian").len() + 7 * 12);
        let ascii = String::from_utf8(written[2].0.clone()).unwrap();
        assert!(ascii.ends_with("\nnan inf -inf\n"), "{ascii}");
        assert!(ascii.contains("WIDTH 7\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 7\nDATA ascii\n"), "{ascii}");
    }

    #[test]
    fn empty_clouds_round_trip() {
        let empty = PointCloud::default();
        for (bytes, format) in [
            (write_ply_binary(&empty), CloudFormat::Ply),
            (write_ply_ascii(&empty), CloudFormat::Ply),
            (write_pcd(&empty, false), CloudFormat::Pcd),
            (write_pcd(&empty, true), CloudFormat::Pcd),
        ] {
            assert_eq!(read_cloud(&bytes, format).unwrap(), empty);
        }
    }

    #[test]
    fn ascii_ply_with_extra_properties_and_elements() {
        let text = "ply\r\nformat ascii 1.0\r\ncomment scanner output\r\nobj_info sensor 7\r\n\
                    element face 2\r\nproperty list uchar int vertex_indices\r\n\
                    element vertex 3\r\nproperty float nx\r\nproperty double y\r\nproperty uchar red\r\n\
                    property float x\r\nproperty float32 z\r\nproperty float intensity\r\n\
                    element edge 1\r\nproperty int a\r\nproperty int b\r\nend_header\r\n\
                    3 0 1 2\r\n4 0 1 2 0\r\n\
                    0.5 2.25 255 1.5 -3 0.9\r\n\r\n0 -1e-3 0 nan 7 1\r\n0 0 0 4 5 6\r\n0 1\r\n";
        let c = ply(text).unwrap();
        assert_eq!(c.x.len(), 3);
        assert_eq!((c.x[0], c.y[0], c.z[0]), (1.5, 2.25, -3.0));
        assert!(c.x[1].is_nan());
        assert_eq!((c.y[1], c.z[1]), (-1e-3, 7.0));
        assert_eq!((c.x[2], c.y[2], c.z[2]), (4.0, 0.0, 5.0));
    }

    /// A face element with lists before the vertices, x y z of mixed types among other properties,
    /// and an element after them.
    fn binary_ply(big_endian: bool) -> Vec<u8> {
        let order = if big_endian { "big" } else { "little" };
        let mut b = format!(
            "ply\nformat binary_{order}_endian 1.0\ncomment by hand\nelement face 2\nproperty list uchar int vertex_indices\n\
             property uchar flags\nelement vertex 3\nproperty uchar red\nproperty float x\nproperty double y\nproperty short label\n\
             property float z\nproperty float intensity\nelement edge 1\nproperty int a\nproperty int b\nend_header\n"
        )
        .into_bytes();
        for face in [&[0, 1, 2][..], &[2, 1, 0, 1]] {
            b.push(face.len() as u8);
            for &i in face {
                put(&mut b, &i32::to_le_bytes(i), big_endian);
            }
            b.push(9);
        }
        for (i, [x, y, z]) in [[1.5f32, -2.0, 3.0], [f32::NAN, 1e-3, -0.5], [7.0, 8.0, 9.0]].into_iter().enumerate() {
            b.push(200 + i as u8);
            put(&mut b, &x.to_le_bytes(), big_endian);
            put(&mut b, &f64::from(y).to_le_bytes(), big_endian);
            put(&mut b, &(-3i16).to_le_bytes(), big_endian);
            put(&mut b, &z.to_le_bytes(), big_endian);
            put(&mut b, &0.25f32.to_le_bytes(), big_endian);
        }
        b.extend([0; 8]);
        b
    }

    #[test]
    fn binary_ply_skips_list_elements_before_the_vertices() {
        for big_endian in [false, true] {
            let c = read_cloud(&binary_ply(big_endian), CloudFormat::Ply).unwrap();
            assert_eq!(c.len(), 3, "big endian {big_endian}");
            assert_eq!((c.x[0], c.y[0], c.z[0]), (1.5, -2.0, 3.0), "big endian {big_endian}");
            assert!(c.x[1].is_nan());
            assert_eq!((c.y[1], c.z[1]), (1e-3, -0.5));
            assert_eq!((c.x[2], c.y[2], c.z[2]), (7.0, 8.0, 9.0));
        }
    }

    #[test]
    fn binary_ply_integer_coordinates() {
        let mut b =
            b"ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty char x\nproperty ushort y\nproperty int z\nend_header\n".to_vec();
        for (x, y, z) in [(-5i8, 65_535u16, -100_000i32), (127, 0, 7)] {
            b.extend(x.to_le_bytes());
            b.extend(y.to_le_bytes());
            b.extend(z.to_le_bytes());
        }
        let c = read_cloud(&b, CloudFormat::Ply).unwrap();
        assert_eq!(bits(&c), bits(&cloud(&[[-5.0, 65_535.0, -100_000.0], [127.0, 0.0, 7.0]])));
    }

    const ORGANISED: &str = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS rgb x y z normal _ intensity\n\
                             SIZE 4 4 4 8 4 1 4\nTYPE U F F F F U F\nCOUNT 1 1 1 1 3 2 1\nWIDTH 2\nHEIGHT 2\n\
                             VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA ";

    fn expect_organised(c: &PointCloud) {
        assert_eq!(c.len(), 4);
        assert_eq!((c.x[0], c.y[0], c.z[0]), (1.0, -2.5, 0.125));
        for i in [1, 2] {
            assert!(c.x[i].is_nan() && c.y[i].is_nan() && c.z[i].is_nan(), "point {i}");
        }
        assert_eq!((c.x[3], c.y[3], c.z[3]), (4.0, 5.0, 6.0));
    }

    #[test]
    fn pcd_ascii_with_extra_fields_and_nan() {
        let text = format!(
            "{ORGANISED}ascii\n4278190080 1 -2.5 0.125 0 0 1 0 0 0.5\nnan nan nan nan nan nan nan 0 0 nan\n\
             0 NaN -nan NAN 0 0 0 0 0 0\n\n12 4 5 6e0 0.1 0.2 0.3 255 255 1\n"
        );
        expect_organised(&pcd(text).unwrap());
    }

    #[test]
    fn pcd_binary_with_extra_fields_and_nan() {
        let mut b = format!("{ORGANISED}binary\n").into_bytes();
        for [x, y, z] in [[1.0f32, -2.5, 0.125], [f32::NAN; 3], [f32::NAN; 3], [4.0, 5.0, 6.0]] {
            b.extend(0xff00_00ffu32.to_le_bytes());
            b.extend(x.to_le_bytes());
            b.extend(y.to_le_bytes());
            b.extend(f64::from(z).to_le_bytes());
            b.extend([0; 14]);
            b.extend(1.5f32.to_le_bytes());
        }
        assert_eq!(b.len(), ORGANISED.len() + "binary\n".len() + 4 * 38);
        expect_organised(&read_cloud(&b, CloudFormat::Pcd).unwrap());
    }

    #[test]
    fn pcd_without_count_or_points() {
        let text = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nDATA ascii\n1 2 3\n";
        assert_eq!(pcd(text).unwrap(), cloud(&[[1.0, 2.0, 3.0]]));
        let text = "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA ascii\n1 2 3";
        assert_eq!(pcd(text).unwrap(), cloud(&[[1.0, 2.0, 3.0]]));
    }

    #[test]
    fn empty_input_errors() {
        assert!(error(read_cloud(b"", CloudFormat::Ply)).contains("empty"));
        assert!(error(read_cloud(b"", CloudFormat::Pcd)).contains("empty"));
    }

    const PLY_BASE: &str = "ply\nformat ascii 1.0\ncomment c\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n\
                            end_header\n1 2 3\n4 5 6\n";

    #[test]
    fn ply_header_errors_say_what_and_where() {
        assert_eq!(ply(PLY_BASE).unwrap(), cloud(&[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]));
        assert_eq!(
            error(ply(edit(PLY_BASE, "property float x\n", ""))),
            "PLY header line 4: vertex property \"x\" missing; a cloud needs float x, y, z properties"
        );
        let cases = [
            ("ply\n", "plyx\n", "header line 1: not a PLY file"),
            ("ply\n", "# .PCD v0.7\n", "not a PLY file"),
            ("end_header\n1 2 3\n4 5 6\n", "", "line 8: the header has no end_header line"),
            ("end_header\n", "end_headerÿ\n", "line 8: the header line is not text"),
            ("format ascii 1.0\n", "", "no format line"),
            ("format ascii 1.0\n", "format binary_little_endian 2.0\n", "version"),
            ("format ascii 1.0\n", "format ascii_le 1.0\n", "format \"ascii_le\" is not supported"),
            ("comment c\n", "format ascii 1.0\n", "second format"),
            ("comment c\n", "property float w\n", "line 3: a property before any element"),
            ("property float y\n", "property floaty y\n", "line 6: unknown property type \"floaty\""),
            ("property float y\n", "property list float int y\n", "integer type"),
            ("property float y\n", "property list uchar intt y\n", "unknown property type"),
            ("property float y\n", "property float\n", "malformed property"),
            ("property float z\n", "property float z\nproperty double y\n", "line 8: vertex property \"y\" declared twice (first on line 6)"),
            ("property float z\n", "property float z\nproperty list uchar int n\n", "line 8: vertex list property \"n\" is not supported"),
            ("element vertex 2\n", "element vertex two\n", "line 4: element \"vertex\" count \"two\""),
            ("element vertex 2\n", "element vertex -2\n", "is not a whole number"),
            ("element vertex 2\n", "element point 2\n", "no vertex element"),
            ("comment c\n", "kommentar c\n", "unknown header line \"kommentar\""),
        ];
        for (from, to, want) in cases {
            let got = error(ply(edit(PLY_BASE, from, to)));
            assert!(got.contains(want), "{from:?} -> {to:?}: {got}");
        }
    }

    #[test]
    fn ply_ascii_body_errors_name_the_line() {
        let cases = [
            ("4 5 6\n", "4 5,0 6\n", "PLY line 10: malformed number \"5,0\" for y"),
            ("4 5 6\n", "4 5\n", "line 10: expected 3 values as the header declares, found 2"),
            ("4 5 6\n", "4 5 6 7\n", "found 4"),
            ("4 5 6\n", "4 5 ÿ\n", "line 10: the line is not text"),
            ("4 5 6\n", "", "ascii body ends after 1 of 2 vertices (file truncated?)"),
            ("element vertex 2\n", "element vertex 1000000000000\n", "ends after 2 of 1000000000000 vertices"),
            ("element vertex 2\n", "element face 3\nproperty list uchar int i\nelement vertex 2\n", "ends after 2 of 3 \"face\" elements"),
        ];
        for (from, to, want) in cases {
            let got = error(ply(edit(PLY_BASE, from, to)));
            assert!(got.contains(want), "{from:?} -> {to:?}: {got}");
        }
    }

    #[test]
    fn ply_binary_body_errors() {
        let whole = binary_ply(false);
        let body_at = whole.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        let vertices_at = body_at + 2 * (1 + 3 * 4 + 1) + 4;
        let cut = |at: usize| error(read_cloud(&whole[..at], CloudFormat::Ply));
        assert!(cut(vertices_at + 23 * 2 + 5).contains("binary body ends after 2 of 3 vertices (file truncated?)"));
        assert!(cut(vertices_at - 1).contains("ends after 1 of 2 \"face\" elements"));
        assert!(cut(body_at).contains("ends after 0 of 2 \"face\" elements"));
        assert!(read_cloud(&whole[..vertices_at + 23 * 3], CloudFormat::Ply).is_ok());

        let header = String::from_utf8(whole[..body_at].to_vec()).unwrap();
        let mut negative = header.replace("list uchar int", "list char int").into_bytes();
        negative.push(0xff);
        negative.extend(whole[body_at + 1..].iter());
        assert!(error(read_cloud(&negative, CloudFormat::Ply)).contains("\"face\" record 0 has a negative list length -1"));
    }

    #[test]
    fn huge_counts_error_without_allocating() {
        let header = |count: &str| {
            format!(
                "ply\nformat binary_little_endian 1.0\nelement vertex {count}\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
            )
        };
        let mut b = header("1000000000000").into_bytes();
        b.extend([0; 40]);
        assert!(error(read_cloud(&b, CloudFormat::Ply)).contains("ends after 3 of 1000000000000 vertices"));
        let max = usize::MAX.to_string();
        let mut b = header(&max).into_bytes();
        b.extend([0; 40]);
        assert!(error(read_cloud(&b, CloudFormat::Ply)).contains(&format!("ends after 3 of {max} vertices")));

        let face = "ply\nformat binary_little_endian 1.0\nelement face 1000000000000\nproperty int a\nelement vertex 0\nproperty float x\n\
                    property float y\nproperty float z\nend_header\n";
        assert!(error(ply(format!("{face}abcdefghi"))).contains("ends after 2 of 1000000000000 \"face\" elements"));
        let big_list = face.replace("property int a", "property list uint float a");
        let mut b = big_list.into_bytes();
        b.extend(u32::MAX.to_le_bytes());
        assert!(error(read_cloud(&b, CloudFormat::Ply)).contains("ends after 0 of"));
        // Zero-sized records take no bytes however many there are.
        let empty_records = face.replace("property int a\n", "");
        assert_eq!(ply(empty_records).unwrap(), PointCloud::default());

        let pcd_header = |data: &str| format!("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1000000000000\nDATA {data}\n");
        assert!(error(pcd(format!("{}{}", pcd_header("binary"), "x".repeat(30)))).contains("binary body ends after 2 of 1000000000000 points"));
        assert!(error(pcd(format!("{}1 2 3\n", pcd_header("ascii")))).contains("ascii body ends after 1 of 1000000000000 points"));
        let wide = "FIELDS x y z w\nSIZE 4 4 4 8\nTYPE F F F F\nCOUNT 1 1 1 3000000000000000000\nPOINTS 1\nDATA binary\n";
        assert!(error(pcd(wide)).contains("header line 4: the fields' COUNTs are too large"));
    }

    const PCD_BASE: &str = "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\n\
                            VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n1 2 3\n4 5 6\n";

    #[test]
    fn pcd_errors_say_what_and_where() {
        assert_eq!(pcd(PCD_BASE).unwrap(), cloud(&[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]));
        let cases = [
            ("# .PCD v0.7\nVERSION 0.7\n", "ply\n", "header line 1: not a PCD file"),
            ("DATA ascii\n1 2 3\n4 5 6\n", "", "no DATA line"),
            ("DATA ascii", "DATA binary_compressed", "PCD header line 11: DATA binary_compressed is not supported; save as ascii or binary"),
            ("DATA ascii", "DATA text", "DATA \"text\" is not supported"),
            ("FIELDS x y z\n", "FIELDS x yy z\n", "header line 3: field \"y\" missing"),
            ("FIELDS x y z\n", "FIELDS x z z\n", "field \"z\" appears twice"),
            ("FIELDS x y z\n", "", "no FIELDS line"),
            ("SIZE 4 4 4\n", "", "no SIZE line"),
            ("TYPE F F F\n", "TYPE F Q F\n", "header line 5: unknown TYPE \"Q\" of field \"y\""),
            ("TYPE F F F\n", "TYPE F F\n", "TYPE has 2 entries but FIELDS has 3"),
            ("SIZE 4 4 4\nTYPE F F F\n", "SIZE 4 4 8\nTYPE F F U\n", "line 5: field \"z\" has TYPE U SIZE 8; coordinates need TYPE F"),
            ("SIZE 4 4 4\n", "SIZE 4 3 4\n", "SIZE \"3\" of field \"y\" is not 1, 2, 4 or 8"),
            ("SIZE 4 4 4\n", "SIZE 4 4 4\nSIZE 4 4 4\n", "line 5: a second SIZE line (first on line 4)"),
            ("COUNT 1 1 1\n", "COUNT 1 2 1\n", "field \"y\" has COUNT 2"),
            ("COUNT 1 1 1\n", "COUNT 1 0 1\n", "not a positive whole number"),
            ("POINTS 2\n", "POINTS 3\n", "POINTS 3 disagrees with WIDTH 2 × HEIGHT 1"),
            ("POINTS 2\n", "POINTS two\n", "POINTS must be one whole number"),
            ("WIDTH 2\nHEIGHT 1\n", "WIDTH 4294967296\nHEIGHT 4294967296\n", "disagrees"),
            ("VIEWPOINT", "VIEW", "unknown header keyword \"VIEW\""),
            ("VERSION 0.7\n", "VERSION 0.7ÿ\n", "header line 2: the header line is not text"),
        ];
        for (from, to, want) in cases {
            let got = error(pcd(edit(PCD_BASE, from, to)));
            assert!(got.contains(want), "{from:?} -> {to:?}: {got}");
        }
        let no_points = PCD_BASE.replace("POINTS 2\n", "");
        let overflow = edit(&no_points, "WIDTH 2\nHEIGHT 1\n", "WIDTH 4294967296\nHEIGHT 4294967296\n");
        assert!(error(pcd(overflow)).contains("WIDTH 4294967296 × HEIGHT 4294967296 is too many points"));
        let uncounted = edit(&no_points, "WIDTH 2\n", "");
        assert!(error(pcd(uncounted)).contains("no POINTS line, nor WIDTH and HEIGHT"));
        assert_eq!(pcd(no_points).unwrap().len(), 2);
    }

    #[test]
    fn pcd_body_errors() {
        let cases = [
            ("4 5 6\n", "4 five 6\n", "PCD line 13: malformed number \"five\" for y"),
            ("4 5 6\n", "4 5 6 7\n", "line 13: expected 3 values as the header declares, found 4"),
            ("4 5 6\n", "", "ascii body ends after 1 of 2 points"),
        ];
        for (from, to, want) in cases {
            let got = error(pcd(edit(PCD_BASE, from, to)));
            assert!(got.contains(want), "{from:?} -> {to:?}: {got}");
        }
        let binary = write_pcd(&cloud(&SAMPLE[..3]), true);
        assert!(error(read_cloud(&binary[..binary.len() - 1], CloudFormat::Pcd)).contains("binary body ends after 2 of 3 points"));
    }
}
