//! Editing a profile file in place (`profile set`): comments, blank lines, key order and the
//! spacing around every value are kept byte for byte; only the edited values change.

use super::schema::{check_text, MACHINE_KEYS, MATERIAL_KEYS, OPERATIONS, OPERATION_KEYS};
use super::{problems_error, sources::ResolvedProfile};
use crate::error::{Error, Result};
use crate::output::write_atomic;
use serde::Serialize;
use std::io::Write;
use toml_edit::{DocumentMut, Item, Value};

/// One edited key: its dotted path, the value before (as written in the file; `None` if the key
/// was absent) and after.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Change {
    /// Dotted key, e.g. `materials.acrylic-3mm-cast.cut.power_pct`.
    pub key: String,
    /// The old value as TOML text, or `None` when the key was added.
    pub old: Option<String>,
    /// The new value as TOML text.
    pub new: String,
}

/// Parses a `KEY=VALUE` argument. VALUE is read as a TOML value (`72`, `0.15`, `true`,
/// `[400, 400]`, `"M3"`); anything that is not one is taken as a bare string (`origin=rear-left`).
pub fn parse_assignment(arg: &str) -> Result<(String, Value)> {
    let Some((key, value)) = arg.split_once('=') else {
        return Err(Error::input(format!("\"{arg}\": expected KEY=VALUE")));
    };
    let (key, value) = (key.trim(), value.trim());
    if key.is_empty() {
        return Err(Error::input(format!("\"{arg}\": empty key")));
    }
    let value = value.parse::<Value>().unwrap_or_else(|_| Value::from(value));
    Ok((key.to_string(), value))
}

/// Applies `assignments` to profile text and validates the result. Returns the new text and the
/// changes. `label` names the file in messages, `file_stem` is the name the `name` key must equal.
///
/// Errors (exit 2, nothing applied): a key that the schema does not have, a material that is not
/// in the file (adding a material is done by copying a `[materials.NAME]` block by hand), or any
/// problem the edited profile would have (listed like `profile check` does).
pub fn set_values(
    text: &str,
    assignments: &[(String, Value)],
    label: &str,
    file_stem: Option<&str>,
) -> Result<(String, Vec<Change>)> {
    let mut doc: DocumentMut =
        text.parse().map_err(|e: toml_edit::TomlError| Error::input(format!("{label}: {}", e.message().trim_end())))?;
    let mut changes = Vec::new();
    for (key, value) in assignments {
        let path: Vec<&str> = key.split('.').collect();
        check_key_path(&doc, &path).map_err(|m| Error::input(format!("{label}: {key}: {m}")))?;
        let old = set_path(&mut doc, &path, value.clone()).map_err(|m| Error::input(format!("{label}: {key}: {m}")))?;
        changes.push(Change { key: key.clone(), old, new: bare(value) });
    }
    let edited = doc.to_string();
    let problems = check_text(&edited, file_stem);
    if !problems.is_empty() {
        let e = problems_error(label, &problems);
        return Err(Error::input(format!("not written, the edited profile would be invalid:\n{}", e.message)));
    }
    Ok((edited, changes))
}

/// Edits a resolved profile's file in place (atomically). An embedded copy has no file to edit.
pub fn set_in_file(resolved: &ResolvedProfile, assignments: &[(String, Value)]) -> Result<Vec<Change>> {
    let path = match &resolved.path {
        Some(p) => p.clone(),
        None => {
            return Err(Error::input(format!(
                "profile \"{}\" exists only as the copy built into edgelit (no firmware-profiles/ folder found): \
                 copy it to a folder and name that file or pass --profile-dir",
                resolved.name
            )))
        }
    };
    let (edited, changes) = set_values(&resolved.text, assignments, &resolved.label(), Some(&resolved.name))?;
    write_atomic(&path, |w| w.write_all(edited.as_bytes()))?;
    Ok(changes)
}

/// Checks a dotted key against the schema; `Err` says why it is not a profile key.
fn check_key_path(doc: &DocumentMut, path: &[&str]) -> std::result::Result<(), String> {
    let machine_keys: Vec<&str> = MACHINE_KEYS.iter().copied().filter(|k| *k != "materials").collect();
    let leaf_known = |known: &[&str], leaf: &str, table: &str| {
        if known.contains(&leaf) {
            Ok(())
        } else {
            Err(format!("unknown key (expected one of {table}: {})", known.join(", ")))
        }
    };
    match path {
        [leaf] => leaf_known(&machine_keys, leaf, "the machine keys"),
        ["materials", material, rest @ ..] if !rest.is_empty() => {
            let materials = doc.get("materials").and_then(Item::as_table_like);
            let exists = materials.is_some_and(|m| m.contains_key(material));
            if !exists {
                let names: Vec<String> =
                    materials.map(|m| m.iter().map(|(k, _)| k.to_string()).collect()).unwrap_or_default();
                return Err(format!("no material named \"{material}\" (available: {})", names.join(", ")));
            }
            match rest {
                [leaf] if !OPERATIONS.contains(leaf) => leaf_known(MATERIAL_KEYS, leaf, "a material"),
                [op, leaf] if OPERATIONS.contains(op) => leaf_known(OPERATION_KEYS, leaf, "[engrave] and [cut]"),
                _ => Err("not a value key: expected materials.NAME.KEY or materials.NAME.engrave|cut.KEY".into()),
            }
        }
        _ => Err("not a value key of a profile".into()),
    }
}

/// Sets the value at `path`, creating missing tables on the way, keeping the old value's
/// surrounding whitespace and trailing comment. Returns the old value's text (`None` if it was
/// absent); `Err` when something on the way is not a table.
fn set_path(doc: &mut DocumentMut, path: &[&str], mut value: Value) -> std::result::Result<Option<String>, String> {
    let (leaf, tables) = path.split_last().expect("a checked path is not empty");
    let mut table: &mut dyn toml_edit::TableLike = doc.as_table_mut();
    for (depth, name) in tables.iter().enumerate() {
        if !table.contains_key(name) {
            let mut t = toml_edit::Table::new();
            t.set_implicit(true);
            table.insert(name, Item::Table(t));
        }
        let item = table.get_mut(name).expect("just ensured");
        let type_name = item.type_name();
        table = item
            .as_table_like_mut()
            .ok_or_else(|| format!("{} is {type_name}, not a table", tables[..=depth].join(".")))?;
    }
    Ok(match table.get_mut(leaf) {
        Some(Item::Value(old)) => {
            let old_text = bare(old);
            *value.decor_mut() = old.decor().clone();
            *old = value;
            Some(old_text)
        }
        Some(item) => {
            let old_text = item.to_string().trim().to_string();
            *item = Item::Value(value);
            Some(old_text)
        }
        None => {
            table.insert(leaf, Item::Value(value));
            None
        }
    })
}

/// A value's TOML text without the whitespace and comments around it.
fn bare(value: &Value) -> String {
    let mut v = value.clone();
    v.decor_mut().clear();
    v.to_string()
}
