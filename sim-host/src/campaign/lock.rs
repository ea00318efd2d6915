//! An advisory lock on a campaign directory, so that two runs never fly
//! the same parts into it.
//!
//! Shards of one campaign share a directory by design (a job array), so
//! the lock has two levels, both `flock(2)` locks taken without waiting:
//!
//! | run | `campaign.lock` | `shard-K-of-N.lock` |
//! |---|---|---|
//! | every part (no `--shard`) | exclusive | — |
//! | shard `K/N` | shared | exclusive |
//!
//! Two whole runs, a whole run and a shard, or the same shard twice are
//! refused at once; different shards run side by side. The holder writes
//! its pid into the file it holds exclusively, for the refusal to name.
//! The kernel releases a `flock` when its process ends however it ends,
//! so the lock of a killed run is simply taken over (its pid is
//! overwritten).

use super::error::{io_err, CampaignError};
use super::shard::Shard;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};

/// The locks a run holds on its directory, released when dropped.
#[derive(Debug)]
pub struct DirLock {
    held: Vec<(File, PathBuf)>,
    /// The directory, when this lock made it: removed again on drop if
    /// nothing but lock files went into it (a run refused after the lock
    /// leaves nothing behind).
    created: Option<PathBuf>,
}

impl Drop for DirLock {
    fn drop(&mut self) {
        let Some(dir) = &self.created else { return };
        let Ok(entries) = std::fs::read_dir(dir) else { return };
        let names: Vec<PathBuf> = entries.filter_map(Result::ok).map(|e| e.path()).collect();
        if names.iter().all(|p| p.extension().is_some_and(|e| e == "lock")) {
            for (_, path) in &self.held {
                let _ = std::fs::remove_file(path);
            }
            let _ = std::fs::remove_dir(dir);
        }
    }
}

/// The file of `shard`'s exclusive lock in `dir`.
fn shard_lock(dir: &Path, shard: Shard) -> PathBuf {
    dir.join(format!("shard-{}-of-{}.lock", shard.index, shard.count))
}

fn open(path: &Path) -> Result<File, CampaignError> {
    OpenOptions::new().read(true).write(true).create(true).truncate(false).open(path).map_err(io_err(path))
}

/// `flock(file, mode | LOCK_NB)`: `Ok(false)` when another process holds
/// a conflicting lock.
fn try_lock(file: &File, path: &Path, exclusive: bool) -> Result<bool, CampaignError> {
    let mode = if exclusive { libc::LOCK_EX } else { libc::LOCK_SH };
    // SAFETY: flock on a descriptor this process owns for the call.
    if unsafe { libc::flock(file.as_raw_fd(), mode | libc::LOCK_NB) } == 0 {
        return Ok(true);
    }
    let e = std::io::Error::last_os_error();
    if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
        Ok(false)
    } else {
        Err(io_err(path)(e))
    }
}

/// The pid a lock file names, if it holds one.
fn pid_in(path: &Path) -> Option<u32> {
    let mut text = String::new();
    File::open(path).ok()?.read_to_string(&mut text).ok()?;
    text.trim().parse().ok()
}

/// Write this process's pid into a file it holds exclusively.
fn write_pid(mut file: &File, path: &Path) -> Result<(), CampaignError> {
    file.set_len(0).map_err(io_err(path))?;
    file.rewind().map_err(io_err(path))?;
    writeln!(file, "{}", std::process::id()).map_err(io_err(path))
}

/// The pids of the shard runs that hold `dir` now (a shard lock another
/// process holds: ours cannot be taken).
fn shard_holders(dir: &Path) -> Vec<u32> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut pids: Vec<u32> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("shard-") && n.ends_with(".lock")))
        .filter(|p| File::open(p).ok().is_some_and(|f| matches!(try_lock(&f, p, false), Ok(false))))
        .filter_map(|p| pid_in(&p))
        .collect();
    pids.sort_unstable();
    pids
}

impl DirLock {
    /// Lock `dir` (created if missing) for a run of `shard`, or refuse
    /// with [`CampaignError::Locked`] naming the holders.
    pub fn acquire(dir: &Path, shard: Shard) -> Result<DirLock, CampaignError> {
        if dir.exists() && !dir.is_dir() {
            return Err(CampaignError::NotADirectory(dir.to_path_buf()));
        }
        let created = (!dir.exists()).then(|| dir.to_path_buf());
        std::fs::create_dir_all(dir).map_err(|source| CampaignError::CreateDir { dir: dir.to_path_buf(), source })?;
        let whole = dir.join("campaign.lock");
        let campaign = open(&whole)?;
        let locked = |holders: Vec<u32>| CampaignError::Locked { dir: dir.to_path_buf(), holders };
        if shard == Shard::ALL {
            if !try_lock(&campaign, &whole, true)? {
                let shards = shard_holders(dir);
                return Err(locked(if shards.is_empty() { pid_in(&whole).into_iter().collect() } else { shards }));
            }
            write_pid(&campaign, &whole)?;
            return Ok(DirLock { held: vec![(campaign, whole)], created });
        }
        if !try_lock(&campaign, &whole, false)? {
            return Err(locked(pid_in(&whole).into_iter().collect()));
        }
        let path = shard_lock(dir, shard);
        let mine = open(&path)?;
        if !try_lock(&mine, &path, true)? {
            return Err(locked(pid_in(&path).into_iter().collect()));
        }
        write_pid(&mine, &path)?;
        Ok(DirLock { held: vec![(campaign, whole), (mine, path)], created })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("sim-host-lock-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    /// `flock` locks belong to open file descriptions, so a second
    /// `acquire` in the same process conflicts as another process would.
    #[test]
    fn whole_runs_and_shards_exclude_each_other_and_shards_coexist() {
        let dir = tmp("levels");
        let me = std::process::id();
        let whole = DirLock::acquire(&dir, Shard::ALL).unwrap();
        let refused = |r: Result<DirLock, CampaignError>| match r {
            Err(CampaignError::Locked { holders, .. }) => holders,
            other => panic!("expected a refusal, got {other:?}"),
        };
        assert_eq!(refused(DirLock::acquire(&dir, Shard::ALL)), vec![me]);
        assert_eq!(refused(DirLock::acquire(&dir, Shard { index: 0, count: 2 })), vec![me]);
        drop(whole);
        let first = DirLock::acquire(&dir, Shard { index: 0, count: 2 }).unwrap();
        let second = DirLock::acquire(&dir, Shard { index: 1, count: 2 }).unwrap();
        assert_eq!(refused(DirLock::acquire(&dir, Shard { index: 1, count: 2 })), vec![me]);
        assert_eq!(refused(DirLock::acquire(&dir, Shard::ALL)), vec![me, me]);
        drop((first, second));
        // Released: taken over, the pid rewritten.
        let again = DirLock::acquire(&dir, Shard::ALL).unwrap();
        assert_eq!(pid_in(&dir.join("campaign.lock")), Some(me));
        drop(again);
        // This lock did not make the directory: it stays.
        assert!(dir.is_dir());
        let _ = std::fs::remove_dir_all(&dir);
        // One that did, with nothing else written, leaves nothing.
        drop(DirLock::acquire(&dir, Shard::ALL).unwrap());
        assert!(!dir.exists());
    }

    #[test]
    fn a_file_or_an_uncreatable_directory_is_named() {
        let file = tmp("file");
        std::fs::write(&file, b"x").unwrap();
        assert!(matches!(DirLock::acquire(&file, Shard::ALL), Err(CampaignError::NotADirectory(_))));
        let _ = std::fs::remove_file(&file);
        let e = DirLock::acquire(Path::new("/proc/sim-host-no-such/x"), Shard::ALL).unwrap_err();
        assert!(e.to_string().starts_with("cannot create the campaign directory /proc/sim-host-no-such/x: "), "{e}");
    }
}
