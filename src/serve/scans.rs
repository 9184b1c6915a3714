//! The page's scans: each upload gets a folder under `DATA/scans/ID/` with the files of
//! [`RunFiles`], its mesh stages kept in memory (the 20k-face surface and the quad wireframe,
//! not the scan) so that a change of view, plate or outline only re-runs the pattern, preview
//! and plan.
//!
//! Everything here calls the library's pipeline entry points ([`prepare`], [`make_pattern`],
//! [`build_job`]); the options come from the same flags and parsers as `edgelit run`, so a bad
//! value gets the CLI's message.

use crate::error::{Context, Error, Result};
use crate::gcode::{build_job, GcodeOptions, JobSettings};
use crate::mesh::load::{load_mesh, LoadOptions};
use crate::mesh::Mesh;
use crate::output::write_atomic;
use crate::pattern::save_svg;
use crate::pipeline::flags::PatternFlags;
use crate::pipeline::{prepare, save_views, write_report, MeshStageOptions, MeshStages, PipelineOptions, RunFiles};
use crate::plate_quality::plate_quality;
use crate::profile::Profile;
use crate::view::{make_pattern, PatternOptions};
use serde_json::{json, Map, Value};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Where a scan is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Stage {
    /// The mesh stages (repair, simplify, quad) and the first pattern and plan are running.
    Processing,
    /// Ready: report, preview, pattern and job are there.
    Ready,
    /// A stage failed; the message says which and why.
    Failed(String),
}

/// The settings a scan's current pattern and job were made with.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The pattern flags as given (`view` → `"front"`), merged over the defaults.
    pub flags: Map<String, Value>,
    /// Machine profile name.
    pub profile: String,
    /// Material name.
    pub material: String,
}

/// One uploaded scan.
pub struct Scan {
    /// Its id (also its folder name).
    pub id: String,
    /// The uploaded file's name.
    pub name: String,
    /// Its files.
    pub files: RunFiles,
    state: Mutex<ScanState>,
}

struct ScanState {
    stage: Stage,
    stages: Option<Arc<MeshStages>>,
    settings: Settings,
    report: Value,
}

/// The scans of this server.
pub struct ScanStore {
    root: PathBuf,
    profile_dir: PathBuf,
    scans: Mutex<Vec<Arc<Scan>>>,
}

/// The pattern flags the page may change (the names of `edgelit pattern`'s flags, `-` as `_`).
pub const PATTERN_KEYS: &[&str] = &[
    "view",
    "roll",
    "projection",
    "fov",
    "hidden",
    "silhouette",
    "no_silhouette",
    "style",
    "spacing",
    "lines",
    "outline_offset",
    "base_tab",
    "kerf",
    "bridge_width",
    "plate",
    "margin",
    "scale",
    "mirror",
];

/// Faces the scan is simplified to, quads of the wireframe: `edgelit run`'s defaults.
fn mesh_options() -> MeshStageOptions {
    let mut mesh = MeshStageOptions::default();
    if let Some(s) = mesh.simplify.as_mut() {
        s.goal = crate::mesh::simplify::Goal::TargetFaces(crate::pipeline::DEFAULT_FACES);
    }
    mesh.quad.grid = crate::mesh::quad::GridChoice::TargetQuads(crate::pipeline::DEFAULT_QUADS);
    mesh
}

impl ScanStore {
    /// A store under `root` (`DATA/scans`), with profiles looked up in `profile_dir` first.
    pub fn new(root: PathBuf, profile_dir: PathBuf) -> ScanStore {
        ScanStore { root, profile_dir, scans: Mutex::new(Vec::new()) }
    }

    /// A new, empty folder for an upload named `name`, and the path to write the file to.
    pub fn new_upload(&self, name: &str) -> Result<(String, PathBuf)> {
        let name = safe_name(name)?;
        let stamp = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        let mut n = 0;
        loop {
            let id = format!("{:x}{n}", stamp.as_millis());
            let dir = self.root.join(&id);
            match std::fs::create_dir_all(&self.root).and_then(|_| std::fs::create_dir(&dir)) {
                Ok(()) => return Ok((id, dir.join(name))),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => n += 1,
                Err(e) => return Err(Error::other(format!("{}: cannot create: {e}", dir.display()))),
            }
        }
    }

    /// Loads an uploaded file (the CLI's reader and messages, the file named as uploaded), and
    /// on success registers the scan as processing. On failure the upload's folder is removed.
    pub fn load(&self, id: &str, path: &Path) -> Result<(Arc<Scan>, Mesh)> {
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let dir = path.parent().expect("an upload is inside its folder").to_path_buf();
        let loaded = load_mesh(path, &LoadOptions::default()).map_err(|e| {
            let _ = std::fs::remove_dir_all(&dir);
            Error { message: e.message.replace(&path.display().to_string(), &name), ..e }
        })?;
        let scan = Arc::new(Scan {
            id: id.to_string(),
            name,
            files: RunFiles::in_dir(&dir),
            state: Mutex::new(ScanState {
                stage: Stage::Processing,
                stages: None,
                settings: Settings {
                    flags: Map::new(),
                    profile: crate::profile::DEFAULT_PROFILE.into(),
                    material: crate::profile::DEFAULT_MATERIAL.into(),
                },
                report: Value::Null,
            }),
        });
        self.scans.lock().expect("scans lock").push(scan.clone());
        Ok((scan, loaded.mesh))
    }

    /// Runs every stage on a loaded scan (the pipeline of `edgelit run`), then marks it ready or
    /// failed.
    pub fn process(&self, scan: &Scan, mesh: Mesh) {
        let t = Instant::now();
        let result = (|| {
            let settings = scan.state.lock().expect("scan lock").settings.clone();
            let (profile, job_settings) = self.machine(&settings)?;
            drop(profile);
            let options = PipelineOptions {
                mesh: mesh_options(),
                pattern: pattern_options(&settings.flags)?,
                settings: job_settings,
                plan_budget_ms: crate::plan::DEFAULT_BUDGET_MS,
            };
            let prepared = prepare(mesh, &scan.name, &scan.files, &options)?;
            Ok::<_, Error>((prepared.stages, prepared.report))
        })();
        let mut s = scan.state.lock().expect("scan lock");
        match result {
            Ok((stages, mut report)) => {
                report["timings"]["serve_total"] = t.elapsed().as_secs_f64().into();
                s.stages = Some(Arc::new(stages));
                s.report = report;
                s.stage = Stage::Ready;
            }
            Err(e) => s.stage = Stage::Failed(e.message),
        }
    }

    /// The scan `id`.
    pub fn get(&self, id: &str) -> Option<Arc<Scan>> {
        self.scans.lock().expect("scans lock").iter().find(|s| s.id == id).cloned()
    }

    /// Every scan, newest first: id, name, stage.
    pub fn list(&self) -> Vec<Value> {
        let scans = self.scans.lock().expect("scans lock");
        scans.iter().rev().map(|s| json!({ "id": s.id, "name": s.name, "stage": s.stage_json() })).collect()
    }

    /// The profile and job settings of `settings`.
    fn machine(&self, settings: &Settings) -> Result<(Profile, JobSettings)> {
        let profile = Profile::load(&settings.profile, Some(&self.profile_dir))?;
        let job = JobSettings::from_profile(&profile, &settings.material)?;
        Ok((profile, job))
    }

    /// The profile a scan's job is made for.
    pub fn profile_of(&self, scan: &Scan) -> Result<Profile> {
        let settings = scan.settings();
        Ok(self.machine(&settings)?.0)
    }

    /// Re-makes the pattern, preview and job of a ready scan with `changes` (pattern flags,
    /// `profile`, `material`) over its current settings, and the candidate views' sheet
    /// (`views.png`, the report's `views`) when a change reaches it: every pattern flag but `view`
    /// (the sheet shows every named view with the style, spacing, accents, plate, outline and
    /// roll in force; which one is `auto` does not depend on the view picked). Returns the new
    /// report; nothing changes when a value is bad (the CLI's message, exit-2 kind).
    pub fn repattern(&self, scan: &Scan, changes: &Map<String, Value>) -> Result<Value> {
        let (stages, mut settings, mut report) = {
            let s = scan.state.lock().expect("scan lock");
            match &s.stage {
                Stage::Ready => {}
                Stage::Processing => return Err(Error::refused(format!("scan {}: still processing", scan.id))),
                Stage::Failed(m) => return Err(Error::input(format!("scan {}: failed: {m}", scan.id))),
            }
            (s.stages.clone().expect("a ready scan has stages"), s.settings.clone(), s.report.clone())
        };
        for (k, v) in changes {
            match k.as_str() {
                "profile" | "material" => {
                    let text = v.as_str().ok_or_else(|| Error::input(format!("{k}: expected a name (a string)")))?;
                    if k == "profile" {
                        settings.profile = text.to_string();
                    } else {
                        settings.material = text.to_string();
                    }
                }
                _ if PATTERN_KEYS.contains(&k.as_str()) => {
                    if v.is_null() {
                        settings.flags.remove(k);
                    } else {
                        settings.flags.insert(k.clone(), v.clone());
                    }
                }
                _ => {
                    return Err(Error::input(format!(
                        "{k}: unknown setting (expected profile, material, or one of {})",
                        PATTERN_KEYS.join(", ")
                    )));
                }
            }
        }
        let sheet_changes = changes.keys().any(|k| k != "view" && PATTERN_KEYS.contains(&k.as_str()));
        let mut options = pattern_options(&settings.flags)?;
        // The subject's frame found when the scan was processed decides `auto` and the named
        // views, as in `edgelit run` (and it is not searched for again on every change).
        options.subject = Some(stages.frame.clone());
        let (_, job_settings) = self.machine(&settings)?;
        let files = &scan.files;

        let t = Instant::now();
        let (pattern, pattern_report) = make_pattern(&stages.quads, &stages.triangles, &options).context("pattern")?;
        let pattern_secs = t.elapsed().as_secs_f64();
        // The preview first (what the page waits for), the SVG and the plan beside it.
        let preview = || -> Result<f64> {
            crate::preview::save_lamp_png(
                &files.preview,
                &pattern,
                options.plate_mm,
                pattern_report.tab_mm,
                &crate::preview::LampOptions { mirrored: options.mirror, ..Default::default() },
            )
            .context("preview.png")?;
            Ok(t.elapsed().as_secs_f64())
        };
        let plan = || -> Result<(crate::gcode::Job, f64)> {
            save_svg(&files.pattern, &pattern, options.plate_mm).context("pattern.svg")?;
            let t = Instant::now();
            let job_options = GcodeOptions {
                source: scan.name.clone(),
                plan: crate::plan::PlanOptions { budget_ms: crate::plan::DEFAULT_BUDGET_MS, ..Default::default() },
                plate_height_mm: Some(options.plate_mm[1]),
            };
            let job = build_job(&pattern, &job_settings, &job_options).context("gcode")?;
            let secs = t.elapsed().as_secs_f64();
            write_atomic(&files.job, |w| w.write_all(job.text().as_bytes())).context("job.gcode")?;
            Ok((job, secs))
        };
        // The sheet beside the plan, from the same meshes and options; the plate just made is
        // the candidate of its own view, as in `edgelit run`.
        let sheet = || -> Result<Option<(Value, f64)>> {
            if !sheet_changes {
                return Ok(None);
            }
            let t = Instant::now();
            let views = save_views(&files.views, &stages, &options, (&pattern, &pattern_report))?;
            Ok(Some((views, t.elapsed().as_secs_f64())))
        };
        let (preview_ready, (planned, sheet)) = rayon::join(preview, || rayon::join(plan, sheet));
        let preview_ready = preview_ready?;
        let (job, plan_secs) = planned?;
        if let Some((views, views_secs)) = sheet? {
            report["views"] = views;
            report["timings"]["views"] = views_secs.into();
        }

        let quality =
            plate_quality(&pattern, pattern_report.tab_mm, options.outline.offset_mm, options.outline.kerf_mm);
        report["plate_quality"] = serde_json::to_value(&quality).expect("report serialises");
        report["pattern"] = serde_json::to_value(&pattern_report).expect("report serialises");
        // The view's keys at the top, as `edgelit run` writes them.
        for key in ["view_dir", "up_dir", "front_source", "up_source", "symmetry_error", "confidence"] {
            report[key] = report["pattern"][key].clone();
        }
        report["gcode"] = serde_json::to_value(&job.report).expect("report serialises");
        report["timings"]["pattern"] = pattern_secs.into();
        report["timings"]["plan_gcode"] = plan_secs.into();
        report["timings"]["preview_ready"] = preview_ready.into();
        report["timings"]["repattern"] = t.elapsed().as_secs_f64().into();
        write_report(&files.report, &report)?;
        let mut s = scan.state.lock().expect("scan lock");
        s.settings = settings;
        s.report = report.clone();
        Ok(report)
    }

    /// The profile folder the page edits (`DATA/profiles`).
    pub fn profile_dir(&self) -> &Path {
        &self.profile_dir
    }
}

impl Scan {
    /// `processing`, `ready` or `failed`.
    pub fn stage(&self) -> Stage {
        self.state.lock().expect("scan lock").stage.clone()
    }

    fn stage_json(&self) -> &'static str {
        match self.state.lock().expect("scan lock").stage {
            Stage::Processing => "processing",
            Stage::Ready => "ready",
            Stage::Failed(_) => "failed",
        }
    }

    /// The current settings.
    pub fn settings(&self) -> Settings {
        self.state.lock().expect("scan lock").settings.clone()
    }

    /// `GET /api/scans/{id}`: the stage, the settings and the report of every stage.
    pub fn summary(&self) -> Value {
        let s = self.state.lock().expect("scan lock");
        let (stage, error) = match &s.stage {
            Stage::Processing => ("processing", None),
            Stage::Ready => ("ready", None),
            Stage::Failed(m) => ("failed", Some(m.clone())),
        };
        json!({
            "id": self.id,
            "name": self.name,
            "stage": stage,
            "error": error,
            "settings": {
                "flags": s.settings.flags,
                "profile": s.settings.profile,
                "material": s.settings.material,
            },
            "report": s.report,
        })
    }
}

/// The upload's file name as given, without folders; refuses names that are not STL or OBJ files.
fn safe_name(name: &str) -> Result<String> {
    let base = name.rsplit(['/', '\\']).next().unwrap_or("").trim();
    let ok = !base.is_empty()
        && !base.starts_with('.')
        && base.chars().all(|c| c.is_ascii_alphanumeric() || "-_.+ ()".contains(c));
    if !ok {
        return Err(Error::input(format!(
            "upload name {name:?}: expected a plain file name such as bust.stl (letters, digits, - _ . + space)"
        )));
    }
    let lower = base.to_ascii_lowercase();
    if !(lower.ends_with(".stl") || lower.ends_with(".obj")) {
        return Err(Error::input(format!("upload {base:?}: expected a scan, a .stl or .obj file")));
    }
    Ok(base.to_string())
}

/// The library's pattern options from the page's flags, through the command line's own parser
/// ([`PatternFlags::from_json`]): each key becomes its `--flag`, so values get the CLI's checks
/// and messages.
pub fn pattern_options(flags: &Map<String, Value>) -> Result<PatternOptions> {
    let options = PatternFlags::from_json(flags)?.options()?;
    options.validate()?;
    Ok(options)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_go_through_the_clis_parser() {
        let mut f = Map::new();
        f.insert("view".into(), json!("30,10"));
        f.insert("roll".into(), json!(-15));
        f.insert("plate".into(), json!("120x160"));
        f.insert("mirror".into(), json!(true));
        let o = pattern_options(&f).unwrap();
        assert_eq!(o.view, crate::view::orient::ViewChoice::Angles { az: 30.0, el: 10.0 });
        assert_eq!(o.roll_deg, -15.0);
        assert_eq!(o.plate_mm, [120.0, 160.0]);
        assert!(o.mirror);
        f.insert("view".into(), json!("sideways"));
        let e = pattern_options(&f).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.message.contains("--view \"sideways\": unknown view"), "{e}");
        f.insert("view".into(), json!("front"));
        f.insert("plate".into(), json!("big"));
        assert!(pattern_options(&f).unwrap_err().message.contains("--plate \"big\": expected WxH"));
    }

    #[test]
    fn upload_names_are_plain_scan_files() {
        assert_eq!(safe_name("C:\\scans\\bust.STL").unwrap(), "bust.STL");
        assert_eq!(safe_name("../../etc/head.obj").unwrap(), "head.obj");
        assert!(safe_name("../").is_err());
        assert!(safe_name(".hidden.stl").is_err());
        assert!(safe_name("notes.txt").is_err());
        assert!(safe_name("a;rm.stl").is_err());
    }
}
