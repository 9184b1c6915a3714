//! Where profiles come from, and which copy wins when a name is found in more than one place.
//!
//! A profile is named either by a path (anything ending in `.toml` or containing a path
//! separator), which is read as it is, or by a name, looked up in this order, first found wins:
//!
//! 1. `--profile-dir DIR/NAME.toml`, when a folder is given;
//! 2. the built-in folder `firmware-profiles/NAME.toml` on disk, found at run time next to the
//!    executable or one of its parent folders (`target/debug/edgelit` → the repository), else in
//!    the source tree the binary was built from (`CARGO_MANIFEST_DIR`);
//! 3. the copy of the shipped profile embedded in the binary (`include_str!`), so `edgelit` works
//!    from anywhere.
//!
//! A file on disk wins over the embedded copy because that is where a technician writes calibrated
//! values (`profile set`); the embedded copy is the as-shipped fallback.

use super::{problems_error, schema, Profile};
use crate::error::{Error, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The shipped profiles, embedded in the binary: (name, TOML text).
pub const EMBEDDED: &[(&str, &str)] = &[
    ("grbl-1.1-co2-40w", include_str!("../../firmware-profiles/grbl-1.1-co2-40w.toml")),
    ("grbl-1.1-diode", include_str!("../../firmware-profiles/grbl-1.1-diode.toml")),
    ("grblhal-co2-60w", include_str!("../../firmware-profiles/grblhal-co2-60w.toml")),
];

/// The name of the built-in folder.
pub const BUILTIN_FOLDER: &str = "firmware-profiles";

/// Where a resolved profile's text came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProfileSource {
    /// A path given directly.
    Path,
    /// The `--profile-dir` folder.
    ProfileDir,
    /// The built-in `firmware-profiles/` folder on disk.
    Folder,
    /// The copy embedded in the binary.
    Embedded,
}

/// A profile's text, found but not yet validated.
#[derive(Debug, Clone)]
pub struct ResolvedProfile {
    /// The name (the file name without `.toml`).
    pub name: String,
    /// Where it came from.
    pub source: ProfileSource,
    /// The file on disk; `None` for an embedded copy.
    pub path: Option<PathBuf>,
    /// The TOML text.
    pub text: String,
}

impl ResolvedProfile {
    /// How messages name this profile: its path, or `<embedded>/NAME.toml`.
    pub fn label(&self) -> String {
        match &self.path {
            Some(p) => p.display().to_string(),
            None => format!("<embedded>/{}.toml", self.name),
        }
    }

    /// Validates the text into a [`Profile`]; the `name` key must equal the file name.
    pub fn parse(&self) -> Result<Profile> {
        Profile::parse(&self.text, &self.label(), Some(&self.name))
    }
}

/// The built-in `firmware-profiles/` folder on disk, if there is one (see the module docs).
pub fn builtin_dir() -> Option<PathBuf> {
    let near_exe = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.ancestors().skip(1).take(4).map(|dir| dir.join(BUILTIN_FOLDER)).find(|dir| dir.is_dir()));
    near_exe.or_else(|| {
        let from_source = Path::new(env!("CARGO_MANIFEST_DIR")).join(BUILTIN_FOLDER);
        from_source.is_dir().then_some(from_source)
    })
}

/// Whether `name_or_path` is a path rather than a profile name.
pub fn is_path(name_or_path: &str) -> bool {
    name_or_path.ends_with(".toml") || name_or_path.contains('/') || name_or_path.contains(std::path::MAIN_SEPARATOR)
}

/// Finds a profile by name or path (see the module docs for the order).
pub fn resolve(name_or_path: &str, profile_dir: Option<&Path>) -> Result<ResolvedProfile> {
    resolve_in(name_or_path, profile_dir, builtin_dir().as_deref(), EMBEDDED)
}

/// [`resolve`] with every source explicit (for tests and tools): `builtin` is the on-disk built-in
/// folder, `embedded` the (name, text) pairs.
pub fn resolve_in(
    name_or_path: &str,
    profile_dir: Option<&Path>,
    builtin: Option<&Path>,
    embedded: &[(&str, &str)],
) -> Result<ResolvedProfile> {
    if is_path(name_or_path) {
        let path = PathBuf::from(name_or_path);
        let text = read_text(&path)?;
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        return Ok(ResolvedProfile { name, source: ProfileSource::Path, path: Some(path), text });
    }
    let name = name_or_path;
    if name.is_empty() {
        return Err(Error::input("empty profile name"));
    }
    if let Some(dir) = profile_dir {
        check_dir(dir)?;
    }
    let folders = [(profile_dir, ProfileSource::ProfileDir), (builtin, ProfileSource::Folder)];
    for (dir, source) in folders {
        if let Some(dir) = dir {
            let path = dir.join(format!("{name}.toml"));
            if path.is_file() {
                let text = read_text(&path)?;
                return Ok(ResolvedProfile { name: name.to_string(), source, path: Some(path), text });
            }
        }
    }
    if let Some((_, text)) = embedded.iter().find(|(n, _)| *n == name) {
        let text = text.to_string();
        return Ok(ResolvedProfile { name: name.to_string(), source: ProfileSource::Embedded, path: None, text });
    }
    let available: Vec<String> = list_in(profile_dir, builtin, embedded)?.into_iter().map(|p| p.name).collect();
    let mut looked = Vec::new();
    if let Some(dir) = profile_dir {
        looked.push(dir.display().to_string());
    }
    if let Some(dir) = builtin {
        looked.push(dir.display().to_string());
    }
    looked.push("the built-in profiles".to_string());
    Err(Error::input(format!(
        "no profile named \"{name}\" (looked in {}; available: {})",
        looked.join(", "),
        available.join(", ")
    )))
}

/// One entry of [`list_profiles`].
#[derive(Debug, Clone, Serialize)]
pub struct ListedProfile {
    /// The name (file name without `.toml`).
    pub name: String,
    /// The file, or `<embedded>/NAME.toml`.
    pub path: String,
    /// The `firmware` key when the file has a readable one.
    pub firmware: Option<String>,
    /// Where the winning copy comes from.
    pub source: ProfileSource,
    /// Whether it passes validation.
    pub valid: bool,
    /// The validation problems, one per line, when it does not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// Every profile reachable by name, sorted by name: one entry per name, the copy that
/// [`resolve`] would pick. A broken file is listed with `valid: false` rather than failing the list.
pub fn list_profiles(profile_dir: Option<&Path>) -> Result<Vec<ListedProfile>> {
    list_in(profile_dir, builtin_dir().as_deref(), EMBEDDED)
}

/// [`list_profiles`] with every source explicit.
pub fn list_in(
    profile_dir: Option<&Path>,
    builtin: Option<&Path>,
    embedded: &[(&str, &str)],
) -> Result<Vec<ListedProfile>> {
    // Each name once, the first found; a file that cannot be read is listed with its reason
    // (and still hides the copies behind it, as it would for `resolve`).
    let mut found: Vec<(ResolvedProfile, Option<String>)> = Vec::new();
    let mut add = |r: ResolvedProfile, unreadable: Option<String>| {
        if !found.iter().any(|(f, _)| f.name == r.name) {
            found.push((r, unreadable));
        }
    };
    let folders = [(profile_dir, ProfileSource::ProfileDir), (builtin, ProfileSource::Folder)];
    for (dir, source) in folders {
        let Some(dir) = dir else { continue };
        if source == ProfileSource::ProfileDir {
            check_dir(dir)?;
        }
        for path in toml_files(dir)? {
            let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let (text, unreadable) = match read_text(&path) {
                Ok(text) => (text, None),
                Err(e) => (String::new(), Some(e.message)),
            };
            add(ResolvedProfile { name, source, text, path: Some(path) }, unreadable);
        }
    }
    for (name, text) in embedded {
        let (name, text) = (name.to_string(), text.to_string());
        add(ResolvedProfile { name, source: ProfileSource::Embedded, path: None, text }, None);
    }
    found.sort_by(|a, b| a.0.name.cmp(&b.0.name));
    Ok(found
        .into_iter()
        .map(|(r, unreadable)| {
            if let Some(error) = unreadable {
                return ListedProfile {
                    path: r.label(),
                    name: r.name,
                    firmware: None,
                    source: r.source,
                    valid: false,
                    error: Some(error),
                };
            }
            let problems = schema::check_text(&r.text, Some(&r.name));
            let firmware = toml_edit::Document::parse(r.text.as_str())
                .ok()
                .and_then(|d| d.get("firmware").and_then(|f| f.as_str()).map(str::to_string));
            let error = (!problems.is_empty()).then(|| problems_error(&r.label(), &problems).message);
            ListedProfile { path: r.label(), name: r.name, firmware, source: r.source, valid: error.is_none(), error }
        })
        .collect())
}

fn check_dir(dir: &Path) -> Result<()> {
    if dir.is_dir() {
        Ok(())
    } else {
        Err(Error::input(format!("{}: profile folder does not exist or is not a folder", dir.display())))
    }
}

/// The `*.toml` files directly in `dir`, sorted.
fn toml_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::input(format!("{}: cannot list: {e}", dir.display())))?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| !p.is_dir() && p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    Ok(files)
}

/// A profile file's text. Errors (exit 2) name the file, and for text that is not UTF-8 the byte
/// offset where it stops being so; devices, pipes and sockets are refused unread.
fn read_text(path: &Path) -> Result<String> {
    let cannot = |e: &dyn std::fmt::Display| Error::input(format!("{}: cannot read profile: {e}", path.display()));
    let meta = std::fs::metadata(path).map_err(|e| cannot(&e))?;
    if !meta.is_file() {
        return Err(cannot(&"not a regular file"));
    }
    let bytes = std::fs::read(path).map_err(|e| cannot(&e))?;
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        Error::input(format!(
            "{}: line {line}, byte {at}: not UTF-8 text (byte 0x{:02X}); a profile is TOML, which is UTF-8",
            path.display(),
            e.as_bytes()[at]
        ))
    })
}
