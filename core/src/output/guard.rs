//! The output directory of a run, guarded for the run's lifetime:
//!
//! * **one run at a time**: an exclusive lock on `DIR/.tela.lock` (the operating system's file
//!   lock, released when the process ends, however it ends), so that a second run into the
//!   same directory is refused instead of racing on its files;
//! * **no silent merge, no lost run**: a directory that holds another run's files
//!   ([`RUN_FILES`]) is refused unless the run resumes it (`--resume`) or replaces it
//!   (`--overwrite`, which first removes what the old run wrote — its summary's file list, its
//!   ParaView series, its report and pictures — and nothing else);
//! * **no leftovers**: temporary files (`*.tmp`, of an atomic write cut short) are removed
//!   when the guard is taken and when it is dropped, on every exit path.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Files whose presence means a directory holds a run.
pub const RUN_FILES: [&str; 4] = [
    "summary.json",
    "checkpoint.json",
    "history.csv",
    "state.bin",
];

const LOCK: &str = ".tela.lock";

/// The copy of the scenario a run writes into its directory (what `tela post` redraws from).
pub const SCENARIO_COPY: &str = "scenario_copy.ron";

/// The run's rigid tools as placed (the scenario's and its load case's, RON), for `tela post`.
pub const TOOLS: &str = "tools.ron";

/// The lock on an output directory; dropping it removes temporary files and releases it.
#[derive(Debug)]
pub struct DirGuard {
    dir: PathBuf,
    _lock: std::fs::File,
}

fn refused(dir: &Path, message: String) -> Error {
    Error::OutputDir {
        dir: dir.to_path_buf(),
        message,
    }
}

impl DirGuard {
    /// Creates `dir` if needed and takes it for a run: `resume` continues the run it holds,
    /// `overwrite` replaces it.
    pub fn acquire(dir: &Path, resume: bool, overwrite: bool) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let path = dir.join(LOCK);
        let mut lock = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let holder = std::fs::read_to_string(&path).unwrap_or_default();
                return Err(refused(
                    dir,
                    format!(
                        "another tela run is writing into it{}; wait for it to end or choose another --out",
                        match holder.trim() {
                            "" => String::new(),
                            pid => format!(" (process {pid})"),
                        }
                    ),
                ));
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(Error::io(&path, e)),
        }
        {
            use std::io::{Seek, Write};
            let _ = lock.set_len(0);
            let _ = lock.seek(std::io::SeekFrom::Start(0));
            let _ = write!(lock, "{}", std::process::id());
        }
        let guard = Self {
            dir: dir.to_path_buf(),
            _lock: lock,
        };
        remove_temporaries(dir);
        let held: Vec<&str> = RUN_FILES
            .iter()
            .copied()
            .filter(|f| dir.join(f).exists())
            .collect();
        if !resume && !held.is_empty() {
            if !overwrite {
                return Err(refused(
                    dir,
                    format!(
                        "it holds another run ({}); continue it with --resume, replace it with --overwrite, or choose another --out",
                        held.join(", ")
                    ),
                ));
            }
            clear_run(dir)?;
        }
        Ok(guard)
    }
}

impl Drop for DirGuard {
    fn drop(&mut self) {
        remove_temporaries(&self.dir);
    }
}

/// Removes `*.tmp` files (of atomic writes cut short) in `dir` and its subdirectories.
fn remove_temporaries(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            remove_temporaries(&p);
        } else if p.extension().is_some_and(|x| x == "tmp") {
            let _ = std::fs::remove_file(&p);
        }
    }
}

/// Removes what a run wrote into `dir`: the files its summary lists, every ParaView series
/// (`*.pvd` and the files they reference), the reports, the section pictures and those
/// `tela post` drew (`sections/`, `post/`), the run files; directories left empty go too. Other files (a scenario kept there) stay.
fn clear_run(dir: &Path) -> Result<()> {
    let mut files: Vec<PathBuf> = RUN_FILES.iter().map(PathBuf::from).collect();
    files.extend(["report.txt", "report.json", SCENARIO_COPY, TOOLS].map(PathBuf::from));
    if let Ok(text) = std::fs::read_to_string(dir.join("summary.json")) {
        if let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) {
            for f in v["files"].as_array().into_iter().flatten() {
                if let Some(f) = f.as_str() {
                    files.push(PathBuf::from(f));
                }
            }
        }
    }
    let mut dirs = vec![PathBuf::from("sections"), PathBuf::from("post")];
    for e in std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .flatten()
    {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "pvd") {
            if let Ok(text) = std::fs::read_to_string(&p) {
                for part in text.split("file=\"").skip(1) {
                    if let Some(f) = part.split('"').next() {
                        let f = PathBuf::from(f);
                        if let Some(parent) = f.parent().filter(|p| !p.as_os_str().is_empty()) {
                            dirs.push(parent.to_path_buf());
                        }
                        files.push(f);
                    }
                }
            }
            files.push(PathBuf::from(e.file_name()));
        }
    }
    for f in &files {
        // Only relative paths inside the directory.
        if f.is_absolute() || f.components().any(|c| c == std::path::Component::ParentDir) {
            continue;
        }
        let p = dir.join(f);
        if p.is_file() {
            std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
        }
    }
    for pictures in ["sections", "post"] {
        let Ok(entries) = std::fs::read_dir(dir.join(pictures)) else {
            continue;
        };
        for e in entries.flatten() {
            if e.path()
                .extension()
                .is_some_and(|x| x == "svg" || x == "png")
            {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    for d in dirs {
        if !(d.is_absolute() || d.components().any(|c| c == std::path::Component::ParentDir)) {
            // Fails (and is kept) unless empty.
            let _ = std::fs::remove_dir(dir.join(d));
        }
    }
    Ok(())
}
