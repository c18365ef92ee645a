//! `wespr gc`: keep what the latest run of each pipeline references, remove the rest.

use std::collections::BTreeSet;
use std::path::Path;

use anyhow::Result;

use super::short;
use crate::store::{Access, Store};

pub fn gc(store_path: &Path, dry_run: bool) -> Result<()> {
    let store = Store::open(store_path)?;
    let _lock = store.lock(Access::Exclusive)?;
    let keep: BTreeSet<String> = store.all_latest_runs()?.into_iter().flat_map(|r| r.stages).map(|s| s.key).collect();
    let (mut removed, mut bytes) = (0usize, 0u64);
    for key in store.keys()?.into_iter().filter(|k| !keep.contains(k)) {
        bytes += store.entry_bytes(&key);
        removed += 1;
        if dry_run {
            println!("would remove {}", short(&key));
        } else {
            store.remove(&key)?;
        }
    }
    let leftovers = if dry_run { 0 } else { store.clean_tmp()? };
    let verb = if dry_run { "would remove" } else { "removed" };
    println!(
        "{verb} {removed} artifacts ({:.1} MiB){}; {} referenced by latest runs kept",
        bytes as f64 / (1024.0 * 1024.0),
        if leftovers > 0 { format!(" and {leftovers} leftovers of interrupted runs") } else { String::new() },
        keep.len()
    );
    Ok(())
}
