//! The evaluation protocol's two sets, loaded from scenario files by their `set` key: the
//! training scenarios, on which every tuning choice and fit is made, and the validation
//! scenarios, only ever reported on.
use std::path::{Path, PathBuf};

use washout_scenario::{ScenarioError, ScenarioSet};

use crate::load::{load, LoadError, Loaded, MotionSource};

/// Why the sets could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum TrainingError {
    /// Listing the library folder.
    #[error(transparent)]
    Library(#[from] ScenarioError),
    /// Loading one scenario, its platform or its configuration.
    #[error("{}", crate::in_file(file, source))]
    Load {
        /// The scenario file.
        file: PathBuf,
        /// Cause.
        source: Box<LoadError>,
    },
}

/// The scenarios of a library split by the protocol, each with its file, in the order given.
#[derive(Debug, Clone, Default)]
pub struct Sets {
    /// The training scenarios (`set = "training"`, the default).
    pub training: Vec<Loaded>,
    /// Their files.
    pub training_files: Vec<PathBuf>,
    /// The validation scenarios (`set = "validation"`).
    pub validation: Vec<Loaded>,
    /// Their files.
    pub validation_files: Vec<PathBuf>,
}

/// Load every scenario of `files` (with `platform` and `config` for all when given, else each
/// scenario's, else the embedded defaults) and split them by their set.
pub fn load_sets(
    files: &[PathBuf],
    platform: Option<&Path>,
    config: Option<&Path>,
) -> Result<Sets, TrainingError> {
    let mut sets = Sets::default();
    for f in files {
        let l = load(&MotionSource::scenario(f), platform, config).map_err(|source| {
            TrainingError::Load {
                file: f.clone(),
                source: Box::new(source),
            }
        })?;
        let (loaded, names) = match l.set {
            ScenarioSet::Training => (&mut sets.training, &mut sets.training_files),
            ScenarioSet::Validation => (&mut sets.validation, &mut sets.validation_files),
        };
        loaded.push(l);
        names.push(f.clone());
    }
    Ok(sets)
}

/// [`load_sets`] of every scenario file (`*.toml`) of the folder `library`, with each
/// scenario's own platform and configuration.
pub fn library_sets(library: &Path) -> Result<Sets, TrainingError> {
    load_sets(&washout_scenario::library(library)?, None, None)
}

/// The sets of the repository's scenario library, for tests.
#[cfg(test)]
pub(crate) fn repository_sets() -> Sets {
    library_sets(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../problems/scenarios"))
        .expect("the repository's scenario library loads")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The files keep their order and their scenario within each set, and the split follows
    /// each file's own `set` key, read here independently of the loader.
    #[test]
    fn the_split_follows_each_files_set_key() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../problems/scenarios");
        let files = washout_scenario::library(&dir).unwrap();
        let sets = library_sets(&dir).unwrap();
        assert_eq!(
            sets.training.len() + sets.validation.len(),
            files.len(),
            "every file in one set"
        );
        for (loaded, names, set) in [
            (&sets.training, &sets.training_files, "training"),
            (&sets.validation, &sets.validation_files, "validation"),
        ] {
            assert_eq!(loaded.len(), names.len());
            for (l, f) in loaded.iter().zip(names) {
                let text = std::fs::read_to_string(f).unwrap();
                let declared = text
                    .lines()
                    .find_map(|l| l.strip_prefix("set = "))
                    .map(|v| v.trim().trim_matches('"').to_string())
                    .unwrap_or_else(|| "training".into());
                assert_eq!(declared, set, "{}", f.display());
                let scenario = washout_scenario::Scenario::from_file(f).unwrap();
                assert_eq!(l.name, scenario.name);
            }
        }
        assert!(!sets.validation.is_empty() && !sets.training.is_empty());
        let mut sorted = sets.training_files.clone();
        sorted.sort();
        assert_eq!(sorted, sets.training_files, "the library's order kept");
    }

    #[test]
    fn a_missing_file_is_an_error_naming_it() {
        let e = load_sets(&[PathBuf::from("no/such/scenario.toml")], None, None).unwrap_err();
        assert!(e.to_string().contains("no/such/scenario.toml"), "{e}");
    }
}
