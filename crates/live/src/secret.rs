//! Reading a secret (an input key, the console's token) from a file that only its owner may
//! read.
use std::path::Path;

use crate::error::{SecretError, SecretProblem};

/// Read the file at `path` with `read`, refusing one longer than `max` bytes or (Unix)
/// readable by group or others; errors name `origin` (the option and the file).
pub(crate) fn read_private<T>(
    path: &Path,
    origin: &str,
    max: usize,
    read: impl FnOnce(&Path) -> std::io::Result<T>,
) -> Result<T, SecretError> {
    let err = |problem| SecretError {
        origin: origin.to_string(),
        problem,
    };
    let meta = std::fs::metadata(path).map_err(|e| err(SecretProblem::Read(e)))?;
    if meta.len() > max as u64 {
        return Err(err(SecretProblem::TooLong {
            len: meta.len(),
            max,
        }));
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = meta.permissions().mode();
        if mode & 0o077 != 0 {
            return Err(err(SecretProblem::Readable { mode: mode & 0o777 }));
        }
    }
    read(path).map_err(|e| err(SecretProblem::Read(e)))
}
