//! The `--rig URL` of `washout drive`: which motion base the drive commands.
//!
//! | URL | backend |
//! |---|---|
//! | `sim` | the in-process simulated hydraulic rig ([`SimRig`]) |
//! | `moog://HOST:PORT` | a Moog 6DOF2000E-compatible base (or `washout rig-emulator`) over UDP ([`MoogLink`]) |
//! | `moog://HOST:PORT?local=ADDR:PORT` | the same from a fixed local address and port (so the base can pin its peer, e.g. the emulator's `--allowed-peer ADDR:PORT`) |
//! | `record:FILE` | a dry run: an ideal rig, every setpoint and feedback written to the CSV `FILE` |
//! | `record:FILE,<rig>` | record in front of `sim` or `moog://...` |
use std::net::SocketAddr;
use std::path::PathBuf;

use washout_kinematics::Platform;
use washout_rig::{Actuator, LinkConfig, MoogLink, Recorder, SimRig};

use crate::error::LiveError;

/// A parsed `--rig` URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RigUrl {
    /// In-process simulated rig.
    Sim,
    /// UDP link to `host:port`, optionally from a fixed local address.
    Moog {
        /// `HOST:PORT` of the base.
        addr: String,
        /// Local address and port to bind (`?local=`); `None`: any, ephemeral port.
        local: Option<SocketAddr>,
    },
    /// Record to a CSV file, in front of an ideal rig (`None`) or another backend.
    Record(PathBuf, Option<Box<RigUrl>>),
}

/// Why a `--rig` URL was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RigUrlError {
    /// Not one of the forms.
    #[error(
        "unknown rig URL `{0}`: expected `sim`, `moog://HOST:PORT[?local=ADDR:PORT]`, `record:FILE` or `record:FILE,<sim|moog://HOST:PORT[?local=ADDR:PORT]>`"
    )]
    Unknown(String),
    /// A `moog://` query other than `local=`.
    #[error("rig URL `{url}`: unknown option `{option}` (only `local=ADDR:PORT`)")]
    Option {
        /// The URL.
        url: String,
        /// The query given.
        option: String,
    },
    /// `local=` not an address and port.
    #[error("rig URL `{url}`: `local={local}` is not an IP address and port")]
    Local {
        /// The URL.
        url: String,
        /// The value given.
        local: String,
    },
    /// `local=` with port 0.
    #[error("rig URL `{0}`: `local=` needs a fixed port (not 0) for the base to pin")]
    LocalPort(String),
    /// No `:PORT`.
    #[error("rig URL `{0}`: missing `:PORT` after the host")]
    MissingPort(String),
    /// No host.
    #[error("rig URL `{0}`: missing host")]
    MissingHost(String),
    /// A port outside 1..=65535.
    #[error("rig URL `{url}`: port `{port}` is not in 1..=65535")]
    Port {
        /// The URL.
        url: String,
        /// The port given.
        port: String,
    },
    /// `record:` without a file.
    #[error("rig URL `{0}`: `record:` needs a file name")]
    NoFile(String),
    /// `record:FILE,record:...`.
    #[error("rig URL `{0}`: a recorder cannot wrap a recorder")]
    Nested(String),
}

impl std::str::FromStr for RigUrl {
    type Err = RigUrlError;
    fn from_str(s: &str) -> Result<RigUrl, RigUrlError> {
        let s = s.trim();
        if s == "sim" {
            return Ok(RigUrl::Sim);
        }
        if let Some(rest) = s.strip_prefix("moog://") {
            parse_moog(s, rest)
        } else if let Some(rest) = s.strip_prefix("record:") {
            let (file, inner) = match rest.split_once(',') {
                Some((f, i)) => (f, Some(i)),
                None => (rest, None),
            };
            if file.is_empty() {
                return Err(RigUrlError::NoFile(s.to_string()));
            }
            let inner = match inner {
                None => None,
                Some(i) => match i.parse::<RigUrl>()? {
                    RigUrl::Record(..) => return Err(RigUrlError::Nested(s.to_string())),
                    other => Some(Box::new(other)),
                },
            };
            Ok(RigUrl::Record(PathBuf::from(file), inner))
        } else {
            Err(RigUrlError::Unknown(s.to_string()))
        }
    }
}

/// `moog://` URL `s`, `rest` what follows the scheme.
fn parse_moog(s: &str, rest: &str) -> Result<RigUrl, RigUrlError> {
    let url = || s.to_string();
    let (addr, local) = match rest.split_once('?') {
        None => (rest, None),
        Some((a, q)) => {
            let l = q
                .strip_prefix("local=")
                .ok_or_else(|| RigUrlError::Option {
                    url: url(),
                    option: q.to_string(),
                })?;
            let l: SocketAddr = l.parse().map_err(|_| RigUrlError::Local {
                url: url(),
                local: l.to_string(),
            })?;
            if l.port() == 0 {
                return Err(RigUrlError::LocalPort(url()));
            }
            (a, Some(l))
        }
    };
    let (host, port) = addr
        .rsplit_once(':')
        .ok_or_else(|| RigUrlError::MissingPort(url()))?;
    if host.is_empty() {
        return Err(RigUrlError::MissingHost(url()));
    }
    match port.parse::<u16>() {
        Ok(p) if p > 0 => Ok(RigUrl::Moog {
            addr: addr.to_string(),
            local,
        }),
        _ => Err(RigUrlError::Port {
            url: url(),
            port: port.to_string(),
        }),
    }
}

impl std::fmt::Display for RigUrl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RigUrl::Sim => f.write_str("sim"),
            RigUrl::Moog { addr, local: None } => write!(f, "moog://{addr}"),
            RigUrl::Moog {
                addr,
                local: Some(l),
            } => write!(f, "moog://{addr}?local={l}"),
            RigUrl::Record(p, None) => write!(f, "record:{}", p.display()),
            RigUrl::Record(p, Some(i)) => write!(f, "record:{},{i}", p.display()),
        }
    }
}

impl RigUrl {
    /// Open the backend for `platform`.
    pub fn open(&self, platform: &Platform) -> Result<Box<dyn Actuator>, LiveError> {
        Ok(match self {
            RigUrl::Sim => Box::new(SimRig::new(platform)?),
            RigUrl::Moog { addr, local } => {
                let config = LinkConfig {
                    local_addr: *local,
                    ..LinkConfig::default()
                };
                Box::new(
                    MoogLink::connect(addr.as_str(), platform, config).map_err(|source| {
                        LiveError::Link {
                            addr: addr.clone(),
                            source,
                        }
                    })?,
                )
            }
            RigUrl::Record(path, None) => Box::new(Recorder::standalone(platform, path)?),
            RigUrl::Record(path, Some(inner)) => {
                Box::new(Recorder::new(inner.open(platform)?, path)?)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_forms() {
        assert_eq!("sim".parse(), Ok(RigUrl::Sim));
        assert_eq!(
            "moog://127.0.0.1:991".parse(),
            Ok(RigUrl::Moog {
                addr: "127.0.0.1:991".into(),
                local: None
            })
        );
        let pinned: RigUrl = "moog://127.0.0.1:991?local=127.0.0.1:7002".parse().unwrap();
        assert_eq!(
            pinned,
            RigUrl::Moog {
                addr: "127.0.0.1:991".into(),
                local: Some("127.0.0.1:7002".parse().unwrap())
            }
        );
        assert_eq!(
            pinned.to_string(),
            "moog://127.0.0.1:991?local=127.0.0.1:7002"
        );
        assert_eq!(
            "record:out.csv".parse(),
            Ok(RigUrl::Record("out.csv".into(), None))
        );
        assert_eq!(
            "record:a/b.csv,moog://base:5000".parse(),
            Ok(RigUrl::Record(
                "a/b.csv".into(),
                Some(Box::new(RigUrl::Moog {
                    addr: "base:5000".into(),
                    local: None
                }))
            ))
        );
        let u: RigUrl = "record:x.csv,sim".parse().unwrap();
        assert_eq!(u.to_string(), "record:x.csv,sim");
    }

    #[test]
    fn rejects_bad_urls_with_the_reason() {
        let e = |s: &str| s.parse::<RigUrl>().unwrap_err().to_string();
        assert!(e("udp://x:1").contains("unknown rig URL"));
        assert!(e("moog://127.0.0.1").contains("missing `:PORT`"));
        assert!(e("moog://127.0.0.1:0").contains("not in 1..=65535"));
        assert!(e("moog://:80").contains("missing host"));
        assert!(e("record:").contains("needs a file name"));
        assert!(e("record:a.csv,record:b.csv").contains("cannot wrap"));
        assert!(e("record:a.csv,nope").contains("unknown rig URL"));
        assert!(e("moog://h:1?remote=x").contains("unknown option"));
        assert!(e("moog://h:1?local=nowhere").contains("not an IP address"));
        assert!(e("moog://h:1?local=127.0.0.1:0").contains("fixed port"));
    }
}
