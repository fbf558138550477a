//! Arguments shared by several commands.
use std::path::{Path, PathBuf};

/// `--platform` and `--config`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct FileArgs {
    /// Platform file (TOML); default: the scenario's, else the embedded IFV base.
    #[arg(long)]
    pub platform: Option<PathBuf>,
    /// Controller configuration (TOML); default: the scenario's, else the embedded default
    /// (`problems/configs/default.toml`, the tuned baseline).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

impl FileArgs {
    /// The platform file, if given.
    pub fn platform(&self) -> Option<&Path> {
        self.platform.as_deref()
    }

    /// The configuration file, if given.
    pub fn config(&self) -> Option<&Path> {
        self.config.as_deref()
    }
}
