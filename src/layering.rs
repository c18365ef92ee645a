//! The floors of the crate, held by a test: which modules may not import which, and who may
//! print. The rules are the tables below; change them there. Test code (`#[cfg(test)]` items) is
//! exempt: a test may reach anywhere to build its case.

use std::collections::BTreeSet;
use std::path::Path;

/// (floor, its top-level modules, the modules they must never import).
const RULES: &[(&str, &[&str], &[&str])] = &[
    (
        "numerics",
        &["lbm", "plan", "flight", "metrics", "perception", "checks", "crazyflie", "distance", "geometry", "grid", "text", "wind"],
        &["stages", "config", "cli", "store", "report", "dag", "run", "sweep"],
    ),
    ("configuration", &["config"], &["stages", "cli", "store", "report", "dag", "run", "sweep"]),
    ("reports", &["report"], &["stages", "config", "cli", "dag", "run", "sweep"]),
    ("stages", &["stages", "dag", "store", "artifact"], &["cli", "run", "sweep"]),
    ("runs", &["run", "sweep"], &["cli"]),
];

/// The modules that may print to the terminal; everything else logs through `tracing`.
const PRINTERS: &[&str] = &["cli", "main"];

/// The source with comments removed, string and character literals blanked, and every
/// `#[cfg(test)]` item cut out.
fn code(source: &str) -> String {
    let chars: Vec<char> = source.chars().collect();
    let mut out = String::with_capacity(source.len());
    let mut k = 0;
    while k < chars.len() {
        let (c, next) = (chars[k], chars.get(k + 1).copied());
        if c == '/' && next == Some('/') {
            while k < chars.len() && chars[k] != '\n' {
                k += 1;
            }
        } else if c == '/' && next == Some('*') {
            k += 2;
            while k + 1 < chars.len() && !(chars[k] == '*' && chars[k + 1] == '/') {
                k += 1;
            }
            k += 2;
        } else if c == 'r' && matches!(next, Some('"' | '#')) && raw_prefix(&chars, k) {
            // A raw string: r"…", r#"…"#, br"…".
            let hashes = chars[k + 1..].iter().take_while(|&&h| h == '#').count();
            if chars.get(k + 1 + hashes) != Some(&'"') {
                out.push(c);
                k += 1;
                continue;
            }
            k += hashes + 2;
            let closing: Vec<char> = std::iter::once('"').chain(std::iter::repeat_n('#', hashes)).collect();
            while k < chars.len() && !chars[k..].starts_with(&closing) {
                k += 1;
            }
            k += closing.len();
            out.push_str("\"\"");
        } else if c == '"' {
            k += 1;
            while k < chars.len() && chars[k] != '"' {
                k += if chars[k] == '\\' { 2 } else { 1 };
            }
            k += 1;
            out.push_str("\"\"");
        } else if c == '\'' && (next == Some('\\') || chars.get(k + 2) == Some(&'\'')) {
            // A character literal, not a lifetime.
            k += 1;
            while k < chars.len() && chars[k] != '\'' {
                k += if chars[k] == '\\' { 2 } else { 1 };
            }
            k += 1;
            out.push_str("' '");
        } else {
            out.push(c);
            k += 1;
        }
    }
    without_test_items(&out)
}

/// Whether the `r` at `k` starts a raw string rather than ending an identifier (`br` counts).
fn raw_prefix(chars: &[char], k: usize) -> bool {
    let before = |n: usize| k.checked_sub(n).map(|i| chars[i]);
    !is_ident(before(1)) || (before(1) == Some('b') && !is_ident(before(2)))
}

fn is_ident(c: Option<char>) -> bool {
    c.is_some_and(|c| c.is_alphanumeric() || c == '_')
}

/// `code` without the items that follow `#[cfg(test)]`: up to the end of their braces, or to
/// their `;`.
fn without_test_items(code: &str) -> String {
    let mut out = String::new();
    let mut rest = code;
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let item = &rest[at..];
        let end = match (item.find('{'), item.find(';')) {
            (Some(open), semi) if semi.is_none_or(|s| open < s) => {
                let mut depth = 0usize;
                let close = item[open..].char_indices().find_map(|(i, c)| {
                    match c {
                        '{' => depth += 1,
                        '}' => depth -= 1,
                        _ => {}
                    }
                    (depth == 0).then_some(open + i + 1)
                });
                close.unwrap_or(item.len())
            }
            (_, Some(semi)) => semi + 1,
            _ => item.len(),
        };
        rest = &item[end..];
    }
    out.push_str(rest);
    out
}

/// The top-level modules `code` names through `crate::`: `crate::a::…`, `crate::{a, b::c}`.
fn imported_modules(code: &str) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    let ident = |s: &str| s.chars().take_while(|&c| c.is_alphanumeric() || c == '_').collect::<String>();
    for (at, _) in code.match_indices("crate::") {
        if is_ident(code[..at].chars().next_back()) {
            continue;
        }
        let path = code[at + "crate::".len()..].trim_start();
        if let Some(group) = path.strip_prefix('{') {
            // Top-level entries of the group, up to its closing brace.
            let mut depth = 0usize;
            let mut entry_start = true;
            for (i, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => entry_start = true,
                    c if entry_start && !c.is_whitespace() => {
                        found.insert(ident(&group[i..]));
                        entry_start = false;
                    }
                    _ => {}
                }
            }
        } else {
            found.insert(ident(path));
        }
    }
    found.retain(|m| !m.is_empty());
    found
}

/// What `code` names through `crate::<module>::`: `crate::stages::fly::X` → fly.
fn imported_from(code: &str, module: &str) -> BTreeSet<String> {
    let prefix = format!("crate::{module}::");
    let statements: String = code
        .match_indices(&prefix)
        .filter(|(at, _)| !is_ident(code[..*at].chars().next_back()))
        .map(|(at, _)| {
            let rest = &code[at + prefix.len()..];
            format!("crate::{};\n", &rest[..rest.find(';').unwrap_or(rest.len())])
        })
        .collect();
    imported_modules(&statements)
}

/// Whether `code` prints to the terminal.
fn prints(code: &str) -> bool {
    ["println!", "print!", "eprintln!", "eprint!"].iter().any(|m| code.match_indices(m).any(|(at, _)| !is_ident(code[..at].chars().next_back())))
}

/// Every .rs file under `dir`, as (path relative to src/, text).
fn sources(src: &Path, dir: &Path, out: &mut Vec<(String, String)>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir).expect("src/ is readable").map(|e| e.expect("a directory entry").path()).collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            sources(src, &path, out);
        } else if path.extension().is_some_and(|x| x == "rs") {
            let relative = path.strip_prefix(src).expect("under src/").to_string_lossy().replace('\\', "/");
            out.push((relative, std::fs::read_to_string(&path).expect("a readable source file")));
        }
    }
}

/// The top-level module a file under src/ belongs to: `lbm/kernel.rs` → lbm, `grid.rs` → grid.
fn module_of(relative: &str) -> &str {
    relative.split('/').next().expect("a path").trim_end_matches(".rs")
}

#[test]
fn a_climbing_import_is_found_in_every_form_and_not_in_comments_strings_or_tests() {
    let source = r##"
        use crate::stages::field::FieldParams;
        use crate::{grid::OccupancyGrid, config::{Pipeline, suite}};
        fn f() { let s = crate::store::Store::open("crate::cli"); let c = '{'; } // crate::report
        /* crate::dag */
        let raw = r#"crate::dag"#;
        fn g<'a>(x: &'a str) -> &'a str { x }
        #[cfg(test)]
        mod tests { use crate::cli::Cli; fn h() { println!("{}", 1); } }
        #[cfg(test)]
        use crate::report::Report;
        use crate::wind::WindField;
    "##;
    let modules: Vec<String> = imported_modules(&code(source)).into_iter().collect();
    assert_eq!(modules, ["config", "grid", "stages", "store", "wind"]);
    let registry = "use crate::stages::{for_pipeline, fly::FlyStage};\nlet d = crate::stages::report::render(x);\nuse crate::stagesx::y;";
    assert_eq!(imported_from(&code(registry), "stages").into_iter().collect::<Vec<_>>(), ["fly", "for_pipeline", "report"]);
    assert!(!prints(&code(source)));
    assert!(prints(&code("fn f() { eprintln!(\"x\"); }")));
    assert!(!prints(&code("fn f() { my_println!(); }")));
}

#[test]
fn no_module_imports_above_its_floor_and_only_the_cli_prints() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, &src, &mut files);
    assert!(files.len() > 50, "src/ was found: {} files", files.len());
    let stage_files: BTreeSet<&str> =
        files.iter().filter_map(|(f, _)| f.strip_prefix("stages/")?.strip_suffix(".rs")).filter(|f| *f != "mod").collect();
    let mut climbs = BTreeSet::new();
    let mut printers = Vec::new();
    for (relative, text) in &files {
        let code = code(text);
        let module = module_of(relative);
        // Outside stages/, stages are reached through the registry (stages/mod.rs), never a
        // stage's own file.
        if module != "stages" {
            for file in imported_from(&code, "stages").into_iter().filter(|f| stage_files.contains(f.as_str())) {
                climbs.insert((relative.clone(), format!("stages::{file}")));
            }
        }
        for (_, _, forbidden) in RULES.iter().filter(|(_, members, _)| members.contains(&module)) {
            for imported in imported_modules(&code).into_iter().filter(|m| forbidden.contains(&m.as_str())) {
                climbs.insert((relative.clone(), imported));
            }
        }
        if prints(&code) && !PRINTERS.contains(&module) {
            printers.push(relative.clone());
        }
    }
    assert!(climbs.is_empty(), "imports that climb a floor (see RULES in src/layering.rs): {climbs:?}");
    assert!(printers.is_empty(), "only {PRINTERS:?} print; log through tracing instead: {printers:?}");
}
