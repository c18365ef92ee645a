//! The store lock: runs share it (entries are atomic and content-addressed, so writers of one
//! key agree), `gc` holds it alone (it removes entries a run may be reading).

use std::fs::{File, OpenOptions, TryLockError};
use std::path::Path;

use anyhow::{Context, Result};

/// Held for the life of the value; the OS releases it if the process dies.
#[derive(Debug)]
pub struct StoreLock {
    _file: File,
}

/// Whether the holder shares the store with other runs or needs it alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    Shared,
    Exclusive,
}

impl StoreLock {
    pub fn acquire(path: &Path, access: Access) -> Result<StoreLock> {
        let file = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(path)
            .with_context(|| format!("cannot open the store lock {}", path.display()))?;
        let tried = match access {
            Access::Shared => file.try_lock_shared(),
            Access::Exclusive => file.try_lock(),
        };
        match tried {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let other = if access == Access::Shared { "`wespr gc`" } else { "another wespr process" };
                tracing::warn!("{other} holds {}; waiting for it to finish", path.display());
                match access {
                    Access::Shared => file.lock_shared(),
                    Access::Exclusive => file.lock(),
                }
                .with_context(|| format!("cannot lock {}", path.display()))?;
            }
            Err(TryLockError::Error(e)) => return Err(e).with_context(|| format!("cannot lock {}", path.display())),
        }
        Ok(StoreLock { _file: file })
    }
}
