//! Files at the edges of the pipeline. Every output is written to a temporary file in the same
//! folder and renamed over the target, so a failed write never leaves a half file and the last
//! good output stays in place. Paths from recipes, the command line and file events are compared
//! after [`normalize`]; it lives here, at the bottom of the layers, because the recipe's includes,
//! the LLM cache and the daemon all need it.

use std::io::Write;
use std::path::{Component, Path, PathBuf};

/// Writes `bytes` to `path` through a temporary file that is flushed to disk (`fsync`) before
/// it is renamed over the target: after a kill or a power cut the target is the old file or the
/// whole new one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_renamed(path, bytes, Durability::Now)
}

/// When a renamed-into-place file reaches the disk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// Flushed (`fsync`) before the rename.
    Now,
    /// Left to the kernel: a killed process still leaves the old file or the whole new one (the
    /// rename is atomic and the data is in the page cache), but a power cut before the caller's
    /// [`sync_filesystem`] may leave an empty or short file, so whoever trusts the file later
    /// checks that it is complete (`batch --resume` reads a GLB's length from its header). One
    /// `fsync` per building cost `batch` more than a millisecond a building.
    Deferred,
}

/// [`write_atomic`] with the flush chosen by `durability`.
pub fn write_renamed(path: &Path, bytes: &[u8], durability: Durability) -> std::io::Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        match durability {
            Durability::Now => f.sync_all()?,
            Durability::Deferred => start_writeback(&f),
        }
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Starts writing `f`'s data to disk without waiting for it (Linux: `sync_file_range`), so the
/// batch's one [`sync_filesystem`] at the end finds little left to write: on this machine's disk
/// it took 34 ms after 31 buildings (9 MB) written without it, a tenth of that batch's time.
fn start_writeback(f: &std::fs::File) {
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        // SAFETY: `f` is an open descriptor for the whole call; the flag only queues writeback.
        // A failure changes nothing: the final flush writes the data.
        let _ = unsafe { libc::sync_file_range(f.as_raw_fd(), 0, 0, libc::SYNC_FILE_RANGE_WRITE) };
    }
    #[cfg(not(target_os = "linux"))]
    let _ = f;
}

/// Flushes everything written to the filesystem that holds `dir` (`syncfs`; elsewhere than
/// Linux, `sync`): what [`Durability::Deferred`] writes leave to the end of a batch.
pub fn sync_filesystem(dir: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        let d = std::fs::File::open(dir)?;
        // SAFETY: `syncfs` takes an open descriptor, which `d` holds until after the call.
        if unsafe { libc::syncfs(d.as_raw_fd()) } != 0 {
            return Err(std::io::Error::last_os_error());
        }
        Ok(())
    }
    #[cfg(all(unix, not(target_os = "linux")))]
    {
        let _ = dir;
        // SAFETY: `sync` takes nothing and cannot fail.
        unsafe { libc::sync() };
        Ok(())
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

/// An absolute path with `.` and `..` resolved lexically (no file access), so paths from the
/// recipe, the command line and file events compare equal.
pub fn normalize(p: &Path) -> PathBuf {
    let abs = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir().map(|c| c.join(p)).unwrap_or_else(|_| p.to_path_buf())
    };
    let mut out = PathBuf::new();
    for c in abs.components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn replaces_and_leaves_no_temporary() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.txt");
        super::write_atomic(&p, b"one").unwrap();
        super::write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1);
        // A folder that does not exist fails and leaves nothing behind.
        assert!(super::write_atomic(&d.path().join("missing/a.txt"), b"x").is_err());
    }
}
