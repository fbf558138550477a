//! The shared key of the authenticated input forms `WVM2` and `WVP2` (HMAC-SHA-256 truncated
//! to [`TAG_LEN`] bytes; docs/protocols.md, "UDP vehicle input").
use hmac::{Hmac, Mac};
use sha2::Sha256;

use crate::error::{SecretError, SecretProblem};
use crate::secret::read_private;

/// Length of the authentication tag of a keyed datagram, bytes.
pub const TAG_LEN: usize = 16;
/// Shortest key accepted from a key file, bytes.
pub const KEY_MIN: usize = 16;
/// Longest key file read, bytes.
pub const KEY_MAX: usize = 4096;

/// A shared key for `WVM2` packets (HMAC-SHA-256), read from a file.
#[derive(Clone)]
pub struct InputKey {
    mac: Hmac<Sha256>,
}

impl std::fmt::Debug for InputKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("InputKey(..)")
    }
}

impl InputKey {
    /// A key from its bytes (at least [`KEY_MIN`]).
    pub fn new(key: &[u8]) -> Result<InputKey, SecretProblem> {
        let short = SecretProblem::ShortKey {
            len: key.len(),
            min: KEY_MIN,
        };
        if key.len() < KEY_MIN {
            return Err(short);
        }
        let mac = Hmac::<Sha256>::new_from_slice(key).map_err(|_| short)?;
        Ok(InputKey { mac })
    }

    /// Read a key file: its contents without trailing white space (so `openssl rand -hex 32 >
    /// FILE` works), between [`KEY_MIN`] and [`KEY_MAX`] bytes. On Unix a file readable by group
    /// or others is refused (anyone who can read it can forge packets).
    pub fn from_file(path: &std::path::Path) -> Result<InputKey, SecretError> {
        let origin = format!("--input-key {}", path.display());
        let bytes = read_private(path, &origin, KEY_MAX, |p| std::fs::read(p))?;
        let end = bytes
            .iter()
            .rposition(|b| !b.is_ascii_whitespace())
            .map_or(0, |i| i + 1);
        InputKey::new(&bytes[..end]).map_err(|problem| SecretError { origin, problem })
    }

    /// The tag of `body`.
    pub(crate) fn tag(&self, body: &[u8]) -> [u8; TAG_LEN] {
        let mut mac = self.mac.clone();
        mac.update(body);
        let full = mac.finalize().into_bytes();
        let mut tag = [0u8; TAG_LEN];
        tag.copy_from_slice(&full[..TAG_LEN]);
        tag
    }

    /// Is `tag` the tag of `body`?
    pub(crate) fn verify(&self, body: &[u8], tag: &[u8]) -> bool {
        let mut mac = self.mac.clone();
        mac.update(body);
        mac.verify_truncated_left(tag).is_ok()
    }
}
