//! How model files are loaded: the package search folders of `package://` mesh URIs (the
//! CLI's `--package-path`) and where the notices about loaded files go. Given by the caller
//! (the command line, the Python front) and carried with the scenario to every load.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// The options of loading model files; the default searches only `ROS_PACKAGE_PATH` and
/// drops the notices.
#[derive(Clone, Default)]
pub struct LoadOptions {
    /// Folders searched for ROS packages before the entries of `ROS_PACKAGE_PATH`.
    pub package_paths: Vec<PathBuf>,
    /// Where notices about loaded files go; none: they are dropped.
    pub notices: Option<Arc<NoticeSink>>,
}

impl std::fmt::Debug for LoadOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoadOptions")
            .field("package_paths", &self.package_paths)
            .field("notices", &self.notices.is_some())
            .finish()
    }
}

/// A notice printer that passes each distinct notice on once (a sweep loads the same file
/// once per sample), and keeps them for [`LoadOptions::notices_about`].
pub struct NoticeSink {
    print: fn(&str),
    seen: Mutex<Vec<String>>,
}

impl NoticeSink {
    pub fn new(print: fn(&str)) -> Arc<Self> {
        Arc::new(NoticeSink {
            print,
            seen: Mutex::new(Vec::new()),
        })
    }
}

impl LoadOptions {
    /// Passes a notice on to the sink, once; without a sink it is dropped.
    pub fn notice(&self, text: &str) {
        let Some(sink) = &self.notices else {
            return;
        };
        let mut seen = sink.seen.lock().unwrap_or_else(|e| e.into_inner());
        if seen.iter().any(|s| s == text) || seen.len() > 1000 {
            return;
        }
        seen.push(text.to_string());
        drop(seen);
        (sink.print)(text);
    }

    /// The notices passed on so far (once each) about the file `path`, for the inventory and
    /// the report of a run whose model it is: the sink printed them when the file was loaded.
    pub(crate) fn notices_about(&self, path: &Path) -> Vec<String> {
        let Some(sink) = &self.notices else {
            return Vec::new();
        };
        let Some(name) = path.file_name().map(|n| n.to_string_lossy().into_owned()) else {
            return Vec::new();
        };
        let seen = sink.seen.lock().unwrap_or_else(|e| e.into_inner());
        seen.iter()
            .filter(|n| n.split(": ").next().is_some_and(|f| f.ends_with(&name)))
            .cloned()
            .collect()
    }
}
