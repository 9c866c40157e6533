//! One writer per run directory: the process training in it holds an exclusive lock on its
//! `train.lock` (`flock` through std's `File::try_lock`), taken before anything is written and held
//! until the trainer is dropped. The kernel lets it go when the process dies, so a crashed run
//! never leaves a stale lock behind. The file keeps the holder's process id, for the refusal.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::Path;

use crate::Td3Error;

/// The lock file in a run directory.
pub const LOCK_FILE: &str = "train.lock";

/// The held lock of a run directory; released when dropped.
#[derive(Debug)]
pub(crate) struct RunLock {
    _file: File,
}

impl RunLock {
    /// Takes the lock of `dir` (an existing folder), or names the process that holds it.
    pub(crate) fn take(dir: &Path) -> Result<Self, Td3Error> {
        let path = dir.join(LOCK_FILE);
        let io = |source| Td3Error::Io { path: path.clone(), source };
        let mut file =
            OpenOptions::new().read(true).write(true).create(true).truncate(false).open(&path).map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                // The holder writes its id right after locking; a read in between finds it empty.
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                let process =
                    if holder.is_empty() { "another process".to_owned() } else { format!("process {holder}") };
                return Err(Td3Error::RunInUse { dir: dir.to_owned(), process });
            }
            Err(TryLockError::Error(e)) => return Err(io(e)),
        }
        file.set_len(0).and_then(|()| file.rewind()).map_err(io)?;
        writeln!(file, "{}", std::process::id()).and_then(|()| file.flush()).map_err(io)?;
        Ok(Self { _file: file })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_writer_is_refused_with_the_holders_id_until_the_first_lets_go() {
        let dir = tempfile::tempdir().unwrap();
        let first = RunLock::take(dir.path()).unwrap();
        let refused = RunLock::take(dir.path()).unwrap_err().to_string();
        assert!(refused.contains(&format!("process {}", std::process::id())), "{refused}");
        drop(first);
        RunLock::take(dir.path()).expect("free again once the holder is gone");
    }
}
