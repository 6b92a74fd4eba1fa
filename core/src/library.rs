//! Plugins from shared libraries (`tela run --plugin PATH`, a scenario's `plugins: [...]`).
//!
//! A plugin library is a `cdylib` crate that depends on tela-core and ends with
//! [`export_plugins!`](crate::export_plugins), which defines its two C symbols:
//!
//! * `tela_plugin_stamp() -> *const c_char` — the [`stamp`] of the tela-core it was built
//!   against, a NUL-terminated text of `key value` lines. Its signature never changes, so that
//!   any Tela can read any library's stamp;
//! * `tela_plugin_v1(registrar: *mut Registrar) -> i32` — version 1 of the registration: it
//!   adds the library's entries to the [`Registrar`] and returns 0 (1 if it panicked).
//!
//! The registry's entries hold Rust trait objects and function pointers (a `Box<dyn
//! ContactLaw>` made in the library is used by the program), which is only sound when both
//! sides agree on the layout of every type that crosses: the same compiler, the same target,
//! the same tela-core and the same build of its dependencies. The stamp says all of it — the
//! last line (`build`) is a hash of type identities of tela-core, which the compiler derives
//! from the crate's metadata (its version, its dependencies' versions and features, the
//! profile) — and [`load`] compares it with the program's own before it calls the
//! registration. Loading runs the library's initialisers (the dynamic loader does), which is
//! why a scenario's libraries load only when the command line allows it.
//!
//! The entries cross as values of the program's types ([`Registrar::add`] boxes them as
//! `Any`, the program downcasts them per kind) and are registered only when every one of them
//! has a free name. Libraries are never unloaded: their code backs the registered plugins for
//! the program's lifetime.

use crate::error::{Error, Result};
use crate::registry::{find, register_dynamic, Entry, PluginKind};
use sha2::Digest;
use std::any::{Any, TypeId};
use std::ffi::{c_char, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

/// The registration function's symbol (version 1 of the protocol).
pub const REGISTER_SYMBOL: &str = "tela_plugin_v1";
/// The stamp's symbol.
pub const STAMP_SYMBOL: &str = "tela_plugin_stamp";

/// Type identities whose hash is the stamp's `build` line: they differ whenever tela-core or
/// one of the crates whose types cross the boundary was built differently.
fn build_fingerprint() -> String {
    let ids = [
        TypeId::of::<Entry<dyn crate::contact::ContactLaw>>(),
        TypeId::of::<Entry<dyn crate::bc::BoundaryCondition>>(),
        TypeId::of::<Registrar>(),
        TypeId::of::<nalgebra::Vector3<f64>>(),
        TypeId::of::<Box<dyn erased_serde::Deserializer<'static>>>(),
        TypeId::of::<serde_json::Value>(),
    ];
    let text = format!("{ids:?}");
    sha2::Sha256::digest(text.as_bytes())
        .iter()
        .take(8)
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The stamp of this build of tela-core: what a library must have been built with.
pub fn stamp() -> &'static str {
    stamp_c().to_str().unwrap_or("")
}

/// [`stamp`] as the C string `tela_plugin_stamp` returns.
pub fn stamp_c() -> &'static CStr {
    static S: OnceLock<CString> = OnceLock::new();
    S.get_or_init(|| {
        let panic = if cfg!(panic = "unwind") {
            "unwind"
        } else {
            "abort"
        };
        let text = format!(
            "tela-plugin 1\ntela-core {}\nrustc {}\ntarget {}\npanic {panic}\nbuild {}\n",
            crate::VERSION,
            env!("TELA_RUSTC_VERSION"),
            env!("TELA_TARGET"),
            build_fingerprint()
        );
        CString::new(text).expect("no NUL in the stamp")
    })
}

fn stamp_fields(s: &str) -> Vec<(&str, &str)> {
    s.lines()
        .filter_map(|l| l.split_once(' '))
        .map(|(k, v)| (k.trim(), v.trim()))
        .collect()
}

/// Why a library's stamp does not fit this program, or `None` when it does.
pub fn stamp_mismatch(theirs: &str) -> Option<String> {
    let ours = stamp_fields(stamp());
    let them = stamp_fields(theirs);
    let get = |f: &[(&str, &str)], k: &str| {
        f.iter()
            .find(|(key, _)| *key == k)
            .map_or("(none)".to_string(), |(_, v)| v.to_string())
    };
    let differs = |k: &str| get(&them, k) != get(&ours, k);
    if !ours.iter().any(|(k, _)| differs(k)) {
        return None;
    }
    let mut why = format!(
        "it was built against tela-core {} with {}, this tela is tela-core {} with {}",
        get(&them, "tela-core"),
        get(&them, "rustc"),
        get(&ours, "tela-core"),
        get(&ours, "rustc")
    );
    for (k, v) in &ours {
        if matches!(*k, "tela-core" | "rustc") || !differs(k) {
            continue;
        }
        why.push_str(&format!("; {k} {} (this tela: {v})", get(&them, k)));
        if *k == "build" {
            why.push_str(
                ": tela-core or its dependencies were built with other versions, features or profile",
            );
        }
    }
    why.push_str(". Rebuild the library against this tela, in the same cargo command (`cargo build --release -p tela -p PLUGIN` in tela's workspace, see examples/power-law-contact/README.md)");
    Some(why)
}

/// What a library's registration function fills: entries of any plugin kind, boxed as the
/// program's own `Entry<dyn Kind>` values.
#[derive(Default)]
pub struct Registrar {
    entries: Vec<Pending>,
}

struct Pending {
    kind: &'static str,
    name: &'static str,
    entry: Box<dyn Any + Send>,
}

impl Registrar {
    /// Adds a plugin of kind `T` (`export_plugins!` calls it for each listed type).
    pub fn add<T: ?Sized + PluginKind>(&mut self, entry: Entry<T>) {
        self.entries.push(Pending {
            kind: T::KIND,
            name: entry.name,
            entry: Box::new(entry),
        });
    }
}

/// Checks (`commit` false) or registers one entry, for whichever kind it is of.
fn admit(p: &Pending, commit: bool) -> std::result::Result<(), String> {
    fn one<T: ?Sized + PluginKind>(e: &Entry<T>, commit: bool) -> std::result::Result<(), String> {
        if commit {
            register_dynamic::<T>(*e)
        } else if find::<T>(e.name).is_some() {
            Err(format!(
                "a {} named '{}' is already registered",
                T::KIND,
                e.name
            ))
        } else {
            Ok(())
        }
    }
    macro_rules! kinds {
        ($($t:ty),* $(,)?) => {
            $(if let Some(e) = p.entry.downcast_ref::<Entry<$t>>() {
                return one::<$t>(e, commit);
            })*
        };
    }
    kinds!(
        dyn crate::topology::Topology,
        dyn crate::material::Material,
        dyn crate::beam::BeamModel,
        dyn crate::bc::BoundaryCondition,
        dyn crate::load::LoadCase,
        dyn crate::linear::LinearSolver,
        dyn crate::output::Output,
        dyn crate::probe::Probe,
        dyn crate::contact::ContactLaw,
        dyn crate::contact::NormalDirectionPolicy,
        dyn crate::contact::GapReduction,
        dyn crate::contact::RigidTool,
    );
    Err(format!(
        "'{}' is of a plugin kind this tela does not know ({})",
        p.name, p.kind
    ))
}

/// A loaded library, as `summary.json` records it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LibraryRecord {
    /// The library's canonical path.
    pub path: PathBuf,
    /// SHA-256 of its bytes.
    pub sha256: String,
    /// What it registered: `kind 'Name'`.
    pub plugins: Vec<String>,
}

struct State {
    records: Vec<LibraryRecord>,
    /// (kind, name) → the library's index in `records`.
    origins: Vec<(&'static str, &'static str, usize)>,
}

fn state() -> &'static Mutex<State> {
    static S: Mutex<State> = Mutex::new(State {
        records: Vec::new(),
        origins: Vec::new(),
    });
    &S
}

/// Every library loaded so far, in load order.
pub fn loaded() -> Vec<LibraryRecord> {
    state()
        .lock()
        .map(|s| s.records.clone())
        .unwrap_or_default()
}

/// The library a plugin of `kind` named `name` was loaded from.
pub fn origin(kind: &str, name: &str) -> Option<PathBuf> {
    let s = state().lock().ok()?;
    s.origins
        .iter()
        .find(|(k, n, _)| *k == kind && *n == name)
        .map(|&(_, _, i)| s.records[i].path.clone())
}

/// Whether the library at `path` is loaded already.
pub fn is_loaded(path: &Path) -> bool {
    let Ok(canonical) = path.canonicalize() else {
        return false;
    };
    state()
        .lock()
        .is_ok_and(|s| s.records.iter().any(|r| r.path == canonical))
}

fn fail(path: &Path, message: impl Into<String>) -> Error {
    Error::Library {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Loads the plugin library at `path` and registers its plugins (once: a library already
/// loaded is not loaded again). Refuses, without registering anything, a missing file, a
/// file the system cannot load as a library, a library without Tela's symbols, one whose
/// stamp differs from this program's, and one whose plugins' names are taken.
pub fn load(path: &Path) -> Result<LibraryRecord> {
    let canonical = path
        .canonicalize()
        .map_err(|e| fail(path, format!("cannot open the plugin library: {e}")))?;
    let mut st = state()
        .lock()
        .map_err(|_| fail(path, "the library registry is poisoned"))?;
    if let Some(r) = st.records.iter().find(|r| r.path == canonical) {
        return Ok(r.clone());
    }
    let bytes = std::fs::read(&canonical).map_err(|e| fail(path, e.to_string()))?;
    let sha256: String = sha2::Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    // SAFETY: loading runs the library's initialisers; the caller has been allowed to run
    // this library's code (`--plugin`, or `--allow-scenario-plugins` for a scenario's list).
    let lib = unsafe { libloading::Library::new(&canonical) }.map_err(|e| {
        let detail = std::error::Error::source(&e).map_or(e.to_string(), |s| s.to_string());
        fail(
            path,
            format!("not a shared library this system can load ({detail})"),
        )
    })?;
    // The library stays mapped whatever happens next: its initialisers have run, and
    // unloading Rust code that may have registered thread-local destructors is not safe.
    let lib: &'static libloading::Library = Box::leak(Box::new(lib));
    let not_tela = |what: &str| {
        fail(
            path,
            format!("not a Tela plugin library: it has no `{what}` symbol (a plugin crate defines it with `tela_core::export_plugins!`)"),
        )
    };
    // SAFETY: the stamp function's signature is fixed for every version of the protocol.
    let stamp_fn =
        unsafe { lib.get::<unsafe extern "C" fn() -> *const c_char>(STAMP_SYMBOL.as_bytes()) }
            .map_err(|_| not_tela(STAMP_SYMBOL))?;
    // SAFETY: it returns a NUL-terminated string with static lifetime.
    let theirs = unsafe {
        let p = stamp_fn();
        if p.is_null() {
            return Err(fail(path, "its stamp is empty"));
        }
        CStr::from_ptr(p).to_string_lossy().into_owned()
    };
    if let Some(why) = stamp_mismatch(&theirs) {
        return Err(fail(path, why));
    }
    // SAFETY: the stamps agree, so `Registrar` has the same layout on both sides.
    let register = unsafe {
        lib.get::<unsafe extern "C" fn(*mut Registrar) -> i32>(REGISTER_SYMBOL.as_bytes())
    }
    .map_err(|_| not_tela(REGISTER_SYMBOL))?;
    let mut registrar = Registrar::default();
    // SAFETY: as above; the function only adds entries to the registrar.
    let code = unsafe { register(&mut registrar) };
    if code != 0 {
        return Err(fail(
            path,
            format!("its registration function failed (code {code}: it panicked)"),
        ));
    }
    let mut seen: Vec<(&str, &str)> = Vec::new();
    for p in &registrar.entries {
        if seen.contains(&(p.kind, p.name)) {
            return Err(fail(
                path,
                format!("it registers the {} '{}' twice", p.kind, p.name),
            ));
        }
        seen.push((p.kind, p.name));
        admit(p, false).map_err(|e| fail(path, e))?;
    }
    for p in &registrar.entries {
        admit(p, true).map_err(|e| fail(path, e))?;
    }
    let index = st.records.len();
    st.origins
        .extend(registrar.entries.iter().map(|p| (p.kind, p.name, index)));
    let record = LibraryRecord {
        path: canonical,
        sha256,
        plugins: registrar
            .entries
            .iter()
            .map(|p| format!("{} '{}'", p.kind, p.name))
            .collect(),
    };
    st.records.push(record.clone());
    Ok(record)
}

/// Defines a plugin library's two symbols (`tela_plugin_stamp`, `tela_plugin_v1`; see
/// [`crate::library`]) and registers the listed types, each already registered with
/// `register_plugin!` for the kind given:
///
/// ```ignore
/// tela_core::export_plugins! {
///     tela_core::contact::ContactLaw: PowerLaw,
/// }
/// ```
#[macro_export]
macro_rules! export_plugins {
    ($($tr:path : $ty:ty),+ $(,)?) => {
        /// The stamp of the tela-core this library was built against.
        #[no_mangle]
        pub extern "C" fn tela_plugin_stamp() -> *const ::std::ffi::c_char {
            $crate::library::stamp_c().as_ptr()
        }

        /// Registers this library's plugins (version 1 of the protocol): 0 on success.
        ///
        /// # Safety
        /// `registrar` points to a live `Registrar` of a program whose stamp equals this
        /// library's.
        #[no_mangle]
        pub unsafe extern "C" fn tela_plugin_v1(
            registrar: *mut $crate::library::Registrar,
        ) -> i32 {
            let r = unsafe { &mut *registrar };
            let ok = ::std::panic::catch_unwind(::std::panic::AssertUnwindSafe(|| {
                $(r.add::<dyn $tr>(<$ty as $crate::registry::PluginEntry<dyn $tr>>::ENTRY);)+
            }));
            if ok.is_ok() { 0 } else { 1 }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The program's own stamp fits; one that differs says both builds and what differs.
    #[test]
    fn a_stamp_fits_only_its_own_build() {
        assert_eq!(stamp_mismatch(stamp()), None);
        let ours = stamp_fields(stamp());
        let rustc = ours.iter().find(|(k, _)| *k == "rustc").unwrap().1;
        let other = stamp().replace(rustc, "rustc 1.0.0");
        let why = stamp_mismatch(&other).expect("refused");
        let expect = format!(
            "it was built against tela-core {} with rustc 1.0.0, this tela is tela-core {} with {rustc}. Rebuild",
            crate::VERSION,
            crate::VERSION
        );
        assert!(why.starts_with(&expect), "{why}");
        let build = ours.iter().find(|(k, _)| *k == "build").unwrap().1;
        let why = stamp_mismatch(&stamp().replace(build, "0123")).expect("refused");
        assert!(
            why.contains(&format!("; build 0123 (this tela: {build}): ")),
            "{why}"
        );
        assert!(stamp_mismatch("not a stamp").is_some());
    }
}
