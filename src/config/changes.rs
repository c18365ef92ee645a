//! Keys an earlier wespr read and this one does not, with what each became: one table for
//! every config file (pipelines, scenes, sweeps through `[set]` and `[axes]`), so a file
//! written for an older version is refused with the way forward, not only with the list of
//! keys that exist. `CHANGELOG.md` lists the same changes; a new rename or removal goes in both.

/// What became of an old key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fate {
    /// The key has a new name; `note` says what else changed with it (units, meaning).
    Renamed { to: &'static str, note: &'static str },
    /// The key is gone; `why` says why and what to use instead.
    Removed { why: &'static str },
}

/// One old key: its table (dotted, as in the file: `fly`, `scene.perception`), its name, and
/// what became of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Change {
    pub table: &'static str,
    pub key: &'static str,
    pub fate: Fate,
    /// The date of the wespr that stopped reading it.
    pub since: &'static str,
}

pub const CHANGES: &[Change] = &[
    Change {
        table: "fly",
        key: "estimate_drift_m_per_sqrt_s",
        fate: Fate::Renamed {
            to: "estimate_drift_m_per_sqrt_m",
            note: "per metre flown, m/√m, not per second: optical-flow odometry integrates velocity, so its error grows with distance; \
                   the value is not carried over (the default is 0.02 m/√m)",
        },
        since: "2026-12-17",
    },
    Change {
        table: "fly",
        key: "gust_correlation_s",
        fate: Fate::Renamed {
            to: "gust_length_scale_m",
            note: "the Dryden turbulence's integral length scale L, m, not a correlation time: the gust's time scale is L over the airspeed; \
                   the default is 0.1 m",
        },
        since: "2026-12-17",
    },
    Change {
        table: "fly",
        key: "position_noise_m",
        fate: Fate::Removed {
            why: "the estimator's output (what the controller uses and the lab logs) is filtered, so it has no white position noise: \
                  between camera fixes its error is the drift ([fly] estimate_drift_m_per_sqrt_m), and camera_noise_m is the noise \
                  of one fix",
        },
        since: "2026-12-17",
    },
    Change {
        table: "scene.perception",
        key: "simplify_m",
        fate: Fate::Removed {
            why: "obstacles are always the exact outline of the occupied cells (the old default, 0); to smooth a ragged map, use \
                  open_radius_m and close_radius_m",
        },
        since: "2026-12-12",
    },
];

/// The change recorded for `key` of `table`, if an earlier wespr had it.
pub fn find(table: &str, key: &str) -> Option<&'static Change> {
    CHANGES.iter().find(|c| c.table == table && c.key == key)
}

impl Change {
    /// The refusal: `[table] key` and what it became.
    pub fn message(&self) -> String {
        let what = match self.fate {
            Fate::Renamed { to, note } => format!("was renamed to `{to}` ({note})"),
            Fate::Removed { why } => format!("was removed: {why}"),
        };
        format!("[{}] `{}` is a key of an earlier wespr: it {what} (on {}; see CHANGELOG.md)", self.table, self.key, self.since)
    }
}

/// The first key of `text` (a TOML document) that [`CHANGES`] lists, with its byte span.
/// `None` when there is none, or when the text is not TOML (its own parse error says why).
pub fn first_in(text: &str) -> Option<(&'static Change, std::ops::Range<usize>)> {
    let doc = toml::de::DeTable::parse(text).ok()?;
    first_in_table(doc.get_ref(), "")
}

fn first_in_table(table: &toml::de::DeTable<'_>, path: &str) -> Option<(&'static Change, std::ops::Range<usize>)> {
    use toml::de::DeValue;
    for (key, value) in table {
        if let Some(change) = find(path, key.get_ref()) {
            return Some((change, key.span()));
        }
        let inner = if path.is_empty() { key.get_ref().to_string() } else { format!("{path}.{}", key.get_ref()) };
        let found = match value.get_ref() {
            DeValue::Table(t) => first_in_table(t, &inner),
            DeValue::Array(items) => items.iter().find_map(|item| match item.get_ref() {
                DeValue::Table(t) => first_in_table(t, &inner),
                _ => None,
            }),
            _ => None,
        };
        if found.is_some() {
            return found;
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every entry names a key this wespr no longer reads, and a rename one that it does:
    /// the table cannot list a live key as gone, nor send a user to a key that does not exist.
    #[test]
    fn old_keys_are_refused_and_new_names_accepted() {
        use crate::flight::sim::FlyParams;
        use crate::perception::occupancy::PerceptionParams;
        let parses = |table: &str, key: &str| {
            let one = toml::Table::from_iter([(key.to_owned(), toml::Value::Float(0.05))]);
            match table {
                "fly" => one.try_into::<FlyParams>().is_ok(),
                "scene.perception" => one.try_into::<PerceptionParams>().is_ok(),
                other => panic!("no check for table {other}"),
            }
        };
        for change in CHANGES {
            assert!(!parses(change.table, change.key), "{} is still read", change.key);
            if let Fate::Renamed { to, .. } = change.fate {
                assert!(parses(change.table, to), "{to} is not a key of [{}]", change.table);
            }
        }
    }

    #[test]
    fn old_keys_are_found_with_their_span_in_nested_tables() {
        let text = "name = \"a\"\n[scene]\nfile = \"s.toml\"\n[scene.perception]\nsimplify_m = 0.0\n[fly]\ntrials = 2\n";
        let (change, span) = first_in(text).unwrap();
        assert_eq!((change.key, &text[span]), ("simplify_m", "simplify_m"));
        assert!(first_in("[fly]\ntrials = 2\n").is_none());
        // Only in its own table: a key of that name elsewhere is another key.
        assert!(first_in("[costmap]\nposition_noise_m = 1.0\n").is_none());
        let message = find("fly", "estimate_drift_m_per_sqrt_s").unwrap().message();
        assert!(message.contains("renamed to `estimate_drift_m_per_sqrt_m` (per metre flown"), "{message}");
    }
}
