//! Errors. User errors (bad scenario, impossible model, diverged solve) carry where they
//! happened — file, line and column, the field, or the stage/step — and print without a
//! backtrace.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The scenario file does not parse or a plugin's parameters are invalid.
    #[error("{file}:{line}:{column}: {message}")]
    Scenario {
        file: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    /// The scenario parses but describes an impossible model (a name that is not there, …).
    #[error("{file}: {message}")]
    Model { file: PathBuf, message: String },
    /// The solve failed after every cut-back.
    #[error("solve failed in stage '{stage}' at step {step} (load factor {lambda:.6}): {message}")]
    Solver {
        stage: String,
        step: usize,
        lambda: f64,
        message: String,
    },
    /// Stopped by the user (Ctrl-C, SIGTERM, SIGHUP) or by `--max-steps`; the last converged
    /// step is on disk.
    #[error("interrupted in stage '{stage}' after step {step}; the last converged state is kept")]
    Interrupted { stage: String, step: usize },
    /// The output directory cannot be taken for this run (another run writes into it, or it
    /// holds another run's results); nothing in it was changed.
    #[error("output directory {dir}: {message}")]
    OutputDir { dir: PathBuf, message: String },
    /// A plugin library that cannot be loaded (missing, not a library, not a Tela plugin, built
    /// against another tela-core, or refused by the scenario's permissions); nothing of it was
    /// registered.
    #[error("plugin library {path}: {message}")]
    Library { path: PathBuf, message: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{0}")]
    Other(String),
}

impl Error {
    pub fn model(message: impl Into<String>) -> Self {
        Error::Model {
            file: PathBuf::new(),
            message: message.into(),
        }
    }
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
    /// Attaches the scenario file to a model error and, where the message names a plugin of
    /// the scenario (`conditions[3] (Clamp)`, `probes[0]`, `contact.tools[1]`, `topology`, …),
    /// the line and column where that plugin is written.
    pub fn in_scenario(self, path: &std::path::Path, text: &str) -> Self {
        match self.in_file(path) {
            Error::Model { file, message } => match crate::scenario::locate(text, &message) {
                Some((line, column)) => Error::Scenario {
                    file,
                    line,
                    column,
                    message,
                },
                None => Error::Model { file, message },
            },
            e => e,
        }
    }
    /// Attaches the scenario file to a model error raised while building.
    pub fn in_file(self, path: &std::path::Path) -> Self {
        match self {
            Error::Model { file, message } if file.as_os_str().is_empty() => Error::Model {
                file: path.to_path_buf(),
                message,
            },
            e => e,
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
